"""Bad input ends with one clear error naming the file, the key, the value and what is allowed."""
import copy
import tomllib
from pathlib import Path

import pytest

from sphbench.errors import ConfigError
from sphbench.methods.sph import solver
from sphbench.methods.sph.terms import select_terms
from sphbench.scene import load_scene, scene_from_dict
from sphbench.settings import parse_override, resolve

ROOT = Path(__file__).resolve().parents[1]
PISTON = ROOT / "studies" / "scenes" / "piston-1d.toml"
BASE = tomllib.loads(PISTON.read_text())


def _scene_error(mutate):
    data = copy.deepcopy(BASE)
    mutate(data)
    with pytest.raises(ConfigError) as err:
        scene_from_dict(data, "bad.toml")
    return err.value


def _set(path, value):
    def f(d):
        *head, last = path
        for k in head:
            d = d[k]
        if value is KeyError:
            del d[last]
        else:
            d[last] = value
    return f


@pytest.mark.parametrize("path,value,key,fragment", [
    (("medium", "colour"), "red", "medium.colour", "unknown key"),
    (("medium", "gamma"), KeyError, "medium.gamma", "required"),
    (("time", "end"), -1.0, "time.end", "> 0"),
    (("time", "end"), 0.0, "time.end", "> 0"),
    (("domain", "upper"), [-0.1], "domain.upper", "length must be > 0"),
    (("medium", "rho0"), 0.0, "medium.rho0", "> 0"),
    (("walls", "x_upper"), "sticky", "walls.x_upper", "allowed: periodic, piston, rigid"),
    (("initial", "profile"), "wobble", "initial.profile", "allowed:"),
    (("record", "snapshots"), [1.0], "record.snapshots", "must lie in [0, time.end"),
    (("scene", "dim"), 4, "scene.dim", "<= 3"),
])
def test_scene_errors_name_file_key_value(path, value, key, fragment):
    err = _scene_error(_set(path, value))
    assert err.source == "bad.toml" and err.key == key
    text = str(err)
    assert text.startswith("bad.toml: key '" + key + "'") and fragment in text


def test_piston_wall_needs_a_source():
    err = _scene_error(lambda d: d.pop("sources"))
    assert err.key == "walls.x_lower" and "[[sources]]" in str(err)


def test_missing_scene_file_is_clear(tmp_path):
    with pytest.raises(ConfigError) as err:
        load_scene(tmp_path / "nope.toml")
    assert "does not exist" in str(err.value)


def _settings(**kw):
    base = {"spacing": 1e-3, "h": 1e-3, "dt": 5e-7}
    base.update(kw)
    return resolve("sph", [("s.toml", base)])


@pytest.mark.parametrize("kw,key,fragment", [
    ({"kernel": "gauss"}, "sph.kernel", "allowed: cubic_spline, quintic_spline, wendland_c2"),
    ({"boundary": "magic"}, "sph.boundary", "allowed: adami, fixed_layers, mirror"),
    ({"h": -1e-3}, "sph.h", "> 0"),
    ({"hh": 1.0}, "sph.hh", "unknown setting"),
    ({"alpha": "big"}, "sph.alpha", "finite number"),
])
def test_settings_errors(kw, key, fragment):
    with pytest.raises(ConfigError) as err:
        _settings(**kw)
    assert err.value.key == key and fragment in str(err.value)
    assert str(err.value).startswith("s.toml: key")


def test_missing_required_setting():
    with pytest.raises(ConfigError) as err:
        resolve("sph", [("s.toml", {"h": 1e-3})])
    assert err.value.key == "sph.spacing" and "required" in str(err.value)


def test_override_parsing():
    assert parse_override("sph.h=1.5e-3") == ("sph", "h", 1.5e-3)
    assert parse_override("sph.kernel=wendland_c2") == ("sph", "kernel", "wendland_c2")
    assert resolve("sph", [("s", {"spacing": 1e-3, "h": 1e-3})], ["sph.h=2e-3"])["h"] == 2e-3
    with pytest.raises(ConfigError):
        parse_override("h=1")


@pytest.mark.parametrize("kw,key,fragment", [
    ({"h": 0.5e-3}, "sph.h", "outside the sensible range [0.75, 8.0]"),
    ({"h": 9e-3}, "sph.h", "outside the sensible range"),
    ({"dt": 2e-6}, "sph.dt", "stability limit"),
    ({"spacing": 0.7e-3, "h": 1e-3}, "sph.spacing", "whole number of particles"),
    ({"boundary": "fixed_layers", "fixed_layers": 1}, "sph.fixed_layers", "need >= 2"),
])
def test_sph_check_rejects_before_work(kw, key, fragment):
    scene = load_scene(PISTON)
    with pytest.raises(ConfigError) as err:
        solver.check(scene, _settings(**kw))
    assert err.value.key == key and fragment in str(err.value)
    assert str(err.value).startswith(str(PISTON))


def test_dt_limit_is_the_documented_formula():
    scene = load_scene(PISTON)
    st = _settings(h=1e-3)
    limit = solver.stability_limit(scene, st)
    assert limit == pytest.approx(0.4 * 1e-3 / (scene.medium.c + 2e-3), rel=1e-12)
    solver.check(scene, _settings(dt=0.999 * limit))


def test_terms_selected_by_scene_and_settings():
    piston = load_scene(PISTON)
    assert select_terms(piston, _settings()).names() == (
        "continuity", "momentum", "energy", "mirror_walls", "moving_wall")
    t = select_terms(piston, _settings(alpha=1.0, background_pressure=True,
                                       boundary="fixed_layers"))
    assert t.names() == ("continuity", "momentum", "energy", "artificial_viscosity",
                         "background_pressure", "fixed_layers", "moving_wall")
    data = copy.deepcopy(BASE)
    data["walls"] = {"x_lower": "periodic", "x_upper": "periodic"}
    data.pop("sources")
    box = scene_from_dict(data)
    assert select_terms(box, _settings()).names() == ("continuity", "momentum", "energy",
                                                      "periodic")
    assert piston.effects == ("moving_wall", "rigid_wall")
