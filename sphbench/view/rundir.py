"""Open a run directory (what `sphbench run --out` and the study cache write) for viewing:
its Result and the Scene it ran, or one ConfigError saying what is wrong with it."""
from __future__ import annotations

import json
import warnings
import zipfile
from pathlib import Path

from ..errors import ConfigError, SceneWarning
from ..result import load_result


def _fail(path, why):
    raise ConfigError("RUN_DIR", "run_dir", str(path), why)


def open_run(path, need_scene=True):
    """(Result, Scene or None) of the run directory `path`. A run with no snapshots, or with
    `need_scene` and no scene.json, is refused: there is nothing to show."""
    path = Path(path)
    if not path.exists():
        _fail(path, "no such directory")
    if not path.is_dir():
        _fail(path, "is a file, not a run directory (give the directory `sphbench run "
                    "--out` wrote)")
    if not (path / "meta.json").is_file():
        _fail(path, "not a run directory: it has no meta.json (a run directory is what "
                    "`sphbench run --out DIR` writes)")
    try:
        result = load_result(path)
    except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile) as exc:
        what = f"{type(exc).__name__}: {exc}".rstrip(": ")
        _fail(path, f"damaged run directory, cannot read it ({what})")
    if not result.snapshots:
        status = result.meta.get("status", "?")
        _fail(path, f"the run has no snapshots (status {status!r}): nothing to show (a run "
                    "keeps the snapshots of record.snapshots that it reached)")
    scene = None
    scene_file = path / "scene.json"
    if scene_file.is_file():
        scene = _scene(scene_file)
    elif need_scene:
        _fail(path, "has no scene.json (the scene the run ran): run it with `sphbench run` "
                    "again")
    return result, scene


def scene_json(path):
    """The scene.json of a run directory as text, or None."""
    f = Path(path) / "scene.json"
    return f.read_text() if f.is_file() else None


def _scene(scene_file):
    from ..scene import scene_from_dict
    try:
        data = json.loads(scene_file.read_text())
        table, source = data["table"], data.get("file") or str(scene_file)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(str(scene_file), "table", "?", f"unreadable scene.json: {exc}") \
            from None
    with warnings.catch_warnings():
        # the run already said so when it started; viewing it is not the place to repeat it
        warnings.simplefilter("ignore", SceneWarning)
        return scene_from_dict(table, str(source))
