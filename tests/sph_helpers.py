"""Small scenes for the SPH tests."""
from sphbench.scene import scene_from_dict
from sphbench.settings import resolve


def box_scene(dim, walls="rigid", profile=None, length=0.02, steps=1000, dt=5e-7,
              t_end=None, snapshots=None):
    """A square box with a 50 Pa Gaussian pressure pulse (or `profile`), run for steps * dt
    (or t_end), recorded at the end (or at `snapshots`)."""
    profile = profile or {"profile": "gaussian_pressure", "amplitude": 50.0,
                          "center": [0.4 * length] * dim, "width": 0.15 * length}
    t_end = steps * dt if t_end is None else t_end
    return scene_from_dict({
        "scene": {"name": "box", "dim": dim},
        "domain": {"lower": [0.0] * dim, "upper": [length] * dim},
        "medium": {"gamma": 1.4, "rho0": 1.0, "u0": 253300.0},
        "initial": profile,
        "walls": {f"{a}_{e}": walls for a in "xyz"[:dim] for e in ("lower", "upper")},
        "time": {"end": t_end},
        "record": {"snapshots": list(snapshots) if snapshots is not None else [t_end]}})


def sph_settings(**kw):
    base = {"spacing": 1e-3, "h": 1.3e-3, "dt": 5e-7}
    base.update(kw)
    return resolve("sph", [("test", base)])
