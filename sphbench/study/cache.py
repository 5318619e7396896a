"""The run cache: case keys, the hash of the code a run executes, and committing a finished
run directory into place.

Each case is stored in <cache>/<key>/ (a run directory, see sphbench.result), where
key = sha256(canonical JSON of scene table, method, resolved settings, code version). A run
goes into <cache>/.tmp-*/ and is renamed into place only once finished (`commit`), so an
interrupted study loses nothing it finished and a re-run skips it. Benchmark studies
(sphbench.bench) store their points through the same `new_entry` / `commit`.

The code version hashes every sphbench module a run can execute: the registered method
modules, sphbench.scene, .settings, .result and .kernels, and everything they import
(module-level or inside functions, absolute or relative), found by reading the import
statements (`reachable_modules`). Analyses, reports and the CLI only read results, so editing
them keeps the cache.
"""
from __future__ import annotations

import ast
import functools
import hashlib
import json
import os
import shutil
import tempfile
import warnings
import zipfile
from pathlib import Path

from .. import methods
from ..result import current_umask, atomic_write_text, json_default, load_result, read_meta

CACHE_ENV = "SPHBENCH_CACHE"
PACKAGE = "sphbench"
PACKAGE_DIR = Path(__file__).resolve().parents[1]
# Beside the method modules: what every run goes through.
RUN_MODULES = ("sphbench.scene", "sphbench.settings", "sphbench.result", "sphbench.methods.sph.kernels")


def canonical_json(obj):
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=json_default)


# ---------------------------------------------------------------------------------------------
# Code version


def module_file(package_dir, name):
    """The source file of sphbench module `name` under package_dir, or None."""
    parts = name.split(".")
    if parts[0] != PACKAGE:
        return None
    base = Path(package_dir).joinpath(*parts[1:])
    for f in (base / "__init__.py", base.with_suffix(".py")):
        if f.is_file():
            return f
    return None


def imported_modules(name, path):
    """Names of the sphbench modules that module `name` (source `path`) imports anywhere in its
    body: `import a.b`, `from a import b` (b a module or a name in a), relative forms."""
    return list(_imports_in(name, Path(path).name == "__init__.py", Path(path).read_bytes()))


@functools.lru_cache(maxsize=1024)
def _imports_in(name, is_package, source):
    # keyed by the source text itself, so an edited file is parsed again and nothing is stale
    tree = ast.parse(source)
    package = name if is_package else name.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            found.append(target)
            found += [f"{target}.{a.name}" for a in node.names if a.name != "*"]
    return tuple(m for m in found if m == PACKAGE or m.startswith(PACKAGE + "."))


def _with_parents(name):
    """Importing a.b.c runs a/__init__ and a/b/__init__ first."""
    parts = name.split(".")
    return [".".join(parts[:k]) for k in range(1, len(parts) + 1)]


def reachable_modules(package_dir, roots):
    """{module name: source file} of every sphbench module the roots import, transitively
    (the roots and their parent packages included)."""
    seen, todo = {}, list(roots)
    while todo:
        name = todo.pop()
        for mod in _with_parents(name):
            if mod in seen:
                continue
            f = module_file(package_dir, mod)
            if f is None:          # a name imported from a module, not a module itself
                continue
            seen[mod] = f
            todo += imported_modules(mod, f)
    return seen


def code_hash(package_dir, roots, extra_files=()):
    """sha256 of the paths and contents of the modules reachable from `roots`, plus
    `extra_files` (root modules outside the package, e.g. a plug-in method)."""
    package_dir = Path(package_dir)
    h = hashlib.sha256()
    for f in sorted(reachable_modules(package_dir, roots).values()):
        h.update(f.relative_to(package_dir).as_posix().encode() + b"\0")
        h.update(f.read_bytes() + b"\0")
    for f in sorted(Path(p) for p in extra_files):
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def run_roots():
    """(sphbench root modules, files of registered methods outside sphbench) a run executes."""
    names, outside = list(RUN_MODULES), []
    for m in methods.names():
        module = methods.get(m)
        if module.__name__.split(".")[0] == PACKAGE:
            names.append(module.__name__)
        elif getattr(module, "__file__", None):
            outside.append(module.__file__)
    return tuple(names), tuple(outside)


@functools.lru_cache(maxsize=None)
def _cached_code_hash(package_dir, roots, outside):
    return code_hash(package_dir, roots, outside)


def code_version():
    """sha256 of the code that computes runs: changing any of it invalidates the cache."""
    return _cached_code_hash(PACKAGE_DIR, *run_roots())


# ---------------------------------------------------------------------------------------------
# Keys and entries


def key_inputs(scene_raw, method, settings):
    return {"scene": scene_raw, "method": method, "settings": settings, "code": code_version()}


def cache_key(scene_raw, method, settings):
    text = canonical_json(key_inputs(scene_raw, method, settings))
    return hashlib.sha256(text.encode()).hexdigest()


def cache_root(cache_dir=None):
    """Argument, else $SPHBENCH_CACHE, else ./.sphbench_cache."""
    return Path(cache_dir or os.environ.get(CACHE_ENV) or Path.cwd() / ".sphbench_cache")


def new_entry(root, key):
    """A fresh temporary directory in the cache root for the entry `key` (see `commit`)."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=root, prefix=f".tmp-{key[:16]}-"))
    # mkdtemp makes it private; cache entries are plain directories, as the umask allows
    tmp.chmod(0o777 & ~current_umask())
    return tmp


def commit(tmp, final, key_record=None):
    """Move the finished entry `tmp` to `final`, replacing a stale or failed entry there.

    `key_record` (a JSON-able dict) is written to cache_key.json first. When another process
    finished the same entry first (its meta.json says "ok"), its copy is kept.
    """
    tmp, final = Path(tmp), Path(final)
    if key_record is not None:
        atomic_write_text(tmp / "cache_key.json",
                          json.dumps(key_record, indent=2, default=json_default))
    old = None
    if final.exists():
        old = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".old-{final.name[:16]}-"))
        os.replace(final, old / "run")
    try:
        os.replace(tmp, final)
    except OSError:
        if (read_meta(final) or {}).get("status") != "ok":
            raise
        shutil.rmtree(tmp, ignore_errors=True)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


# What reading a half-written or corrupted entry raises (np.load of a truncated .npz raises
# BadZipFile or EOFError; a truncated CSV or JSON raises ValueError).
DAMAGE_ERRORS = (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile)


def load_entry(final):
    """The run stored in entry `final`, or None when a file of it cannot be read: the entry is
    reported (a warning naming it) and the caller runs the case again, replacing it."""
    try:
        return load_result(final)
    except DAMAGE_ERRORS as exc:
        warnings.warn(f"damaged cache entry {final}: {type(exc).__name__}: {exc}; "
                      "running that case again", stacklevel=2)
        return None


def discard(tmp):
    shutil.rmtree(tmp, ignore_errors=True)

