"""The package's import graph keeps its rooms apart (stdlib `ast` over sphbench/; imports at
module level and inside functions both count, absolute and relative alike):

- no import cycles (one test per module, so a failure names the modules on a cycle);
- sphbench/exact/ imports nothing from sphbench.methods;
- no method reaches an analysis;
- the study runner reaches no benchmark code (study kinds are found by name).
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE_DIR = Path(__file__).resolve().parents[1] / "sphbench"


def _module_name(path):
    rel = path.relative_to(PACKAGE_DIR.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(f): f for f in sorted(PACKAGE_DIR.rglob("*.py"))
           if "__pycache__" not in f.parts}


def _imports(name, path):
    """The sphbench modules `name` imports: `from P import x` is an edge to P.x when x is a
    module, else to P (a package's __init__ runs before its submodules anyway)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_bytes(), filename=str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            for a in node.names:
                sub = f"{target}.{a.name}"
                out.add(sub if sub in MODULES else target)
    return {m for m in out if m in MODULES and m != name}


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _reachable(roots):
    seen, todo = set(), list(roots)
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo += GRAPH.get(m, ())
    return seen


def _cycle_through(module):
    """A shortest import cycle from `module` back to itself, or None."""
    paths, seen = [[module]], {module}
    while paths:
        nxt = []
        for path in paths:
            for m in sorted(GRAPH[path[-1]]):
                if m == module:
                    return path + [m]
                if m not in seen:
                    seen.add(m)
                    nxt.append(path + [m])
        paths = nxt
    return None


def _under(prefix):
    return [m for m in MODULES if m == prefix or m.startswith(prefix + ".")]


def test_the_walk_sees_the_package():
    assert "sphbench.cli" in MODULES and GRAPH["sphbench.cli"]
    # relative and function-level imports are edges: cli imports the study runner in a function
    assert "sphbench.study.run" in GRAPH["sphbench.cli"]


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_import_cycle_through(module):
    cycle = _cycle_through(module)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_exact_imports_nothing_from_methods():
    if not (PACKAGE_DIR / "exact").is_dir():
        pytest.skip("sphbench/exact/ does not exist in this tree yet (exact theory still in "
                    "methods/ and the top-level modules)")
    bad = {m: sorted(i for i in GRAPH[m] if i.startswith("sphbench.methods"))
           for m in _under("sphbench.exact")}
    assert not {m: i for m, i in bad.items() if i}


def test_methods_reach_no_analysis():
    for m in _under("sphbench.methods"):
        reached = sorted(r for r in _reachable([m]) if r.startswith("sphbench.analyses"))
        assert not reached, f"{m} reaches {reached}"


def test_study_runner_reaches_no_benchmark_code():
    runner = _under("sphbench.study")
    assert runner, "the study runner package is missing"
    reached = sorted(r for r in _reachable(runner) if r.startswith("sphbench.bench"))
    assert not reached, f"the study runner reaches {reached}"
