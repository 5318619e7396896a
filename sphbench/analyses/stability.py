"""The stability suite: each hard case's physical metrics, pass or fail against the
bounds stated in references/stability-bounds.toml, and the wall time.

Each series names its hard case in `family` (e.g. `family = "shock"`); the case names the
metrics (one function per case below) and the bounds. A bound is `metric = { max = X }` or `{ min = X }` (absolute values of
signed errors are compared with `abs_max`), with a `why` that says what it protects. A case
that fails its bounds is a finding, not an error: the table says which check failed.
"""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..exact import piston_shock, simple_wave, two_media
from . import _hardcases as hardcases
from ..report import failed_cases_lines, markdown_table, write_table, write_text

BOUNDS_FILE = Path(__file__).resolve().parents[2] / "references" / "stability-bounds.toml"


def load_bounds(path=BOUNDS_FILE):
    return tomllib.loads(Path(path).read_text())


# ---------------------------------------------------------------- metrics per hard case
def _long_time(case, result):
    """Energy over the whole run: SPH total energy with the p0 V work (E + p0 V is what the
    background-subtracted scheme keeps), relative to the initial kinetic energy; FDTD its
    acoustic energy relative to the initial one. Kinetic-energy growth and escaped particles
    (the guard stops a run with any) as well."""
    out = _noise_growth(case, result)
    d = result.diagnostics
    if case.method == "sph":
        p0 = case.scene.medium.p0
        E = (d.total_energy + p0 * d.volume).to_numpy()
        e0 = float(d.kinetic_energy.iloc[0])
        fluid = result.snapshots[-1].extra["kind"] == 0
        x = result.snapshots[-1].x[fluid]
        inside = (x > np.asarray(case.scene.lower)) & (x < np.asarray(case.scene.upper))
        return {"energy_error": float(np.max(np.abs(E - E[0])) / e0),
                "energy_growth": float(d.kinetic_energy.max() / e0),
                "escaped": int(np.sum(~inside.all(axis=1))), **out}
    E = d.acoustic_energy.to_numpy()
    return {"energy_error": float(np.max(np.abs(E - E[0])) / E[0]),
            "energy_growth": float(E.max() / E[0]), "escaped": 0, **out}


def _noise_growth(case, result):
    """Grid-scale noise (`hardcases.grid_scale_noise`: p minus its kernel average at the
    spacing) at the first and last snapshot, relative to the largest |p| of the first, and its
    growth per ms fitted over all snapshots."""
    st = case.settings
    h = st["h"] if case.method == "sph" else 1.3 * st["dx"]
    kern = st.get("kernel", "cubic_spline")
    times, noise, scale = [], [], None
    for snap in result.snapshots:
        x, p = snap.x, snap.p
        if "kind" in snap.extra:
            f = snap.extra["kind"] == 0
            x, p = x[f], p[f]
        if scale is None:
            scale = float(np.max(np.abs(p))) or 1.0
        times.append(snap.t)
        noise.append(hardcases.grid_scale_noise(x, p, h, kern) / scale)
    from .. import metrics
    return {"noise_first": noise[0], "noise_last": noise[-1],
            "noise_growth_per_ms": 1e-3 * metrics.growth_rate(times, noise)
            if len(times) > 1 else math.nan}


def _shock(case, result):
    err = piston_shock.shock_errors(case.scene, case.settings["h"], result)
    return {f"{k}_err": v for k, v in err.items() if k != "plateau_particles"}


def _steepening(case, result):
    m = simple_wave.steepening_metrics(case.scene, result)
    return {k: m[k] for k in ("rel_l2_p_fit", "rel_l2_p_last", "x_form_est", "x_form_exact",
                              "x_form_classical", "x_form_rel_err", "x_form_rel_err_classical")}


def _disorder(case, result):
    m = hardcases.relax_metrics(case.scene, result)
    return {k: m[k] for k in ("disorder", "relax_steps", "kernel_sum_rms_before",
                              "kernel_sum_rms_after", "l2_error", "particle_noise")}


def _media(case, result):
    m = two_media.rt_metrics(case.scene, result)
    return {k: m[k] for k in ("R_exact", "R_measured", "R_err", "T_exact", "T_measured",
                              "T_err", "E_err")}


def _dt_limit(case, result):
    """At 0.9 of the stability limit: the run finishes and its energy stays bounded (relative
    drift against the initial energy)."""
    return _long_time(case, result)


def _tensile(case, result):
    m = hardcases.tensile_metrics(case.scene, result)
    return {k: m[k] for k in ("min_pair_min", "kernel_sum_rms_final", "error_final",
                              "max_speed")}


# table columns that are not a case's own metrics
SKIP = {"case", "series", "method", "status", "message", "passed", "failed_checks", "checks",
        "key", "wall_time_s", "compile_time_s", "steps", "dof"}

CASES = {"long-time": _long_time, "shock": _shock, "steepening": _steepening,
         "disorder": _disorder, "media": _media, "dt-limit": _dt_limit, "tensile": _tensile}


def _check(metrics, bounds):
    """(passed, failed checks as text, all checks as text)."""
    failed, checks = [], []
    for key, b in bounds.items():
        if not isinstance(b, dict):
            continue
        value = metrics.get(key, math.nan)
        for op in ("max", "abs_max", "min"):
            if op not in b:
                continue
            lim = b[op]
            v = abs(value) if op == "abs_max" else value
            ok = (v <= lim) if op in ("max", "abs_max") else (v >= lim)
            ok = bool(ok) and not (isinstance(v, float) and math.isnan(v))
            text = f"{'|' + key + '|' if op == 'abs_max' else key} {'>=' if op == 'min' else '<='} {lim:g}"
            checks.append(text)
            if not ok:
                failed.append(f"{text} (got {value:.4g})")
    return not failed, "; ".join(failed), "; ".join(checks)


def check_study(study):
    """Every series names a hard case this analysis has metrics for."""
    for i, s in enumerate(study.series):
        if s.family not in CASES:
            raise ConfigError(str(study.path), f"series[{i}].family", s.family,
                              f"the hard case of series '{s.label}': one of {', '.join(CASES)}")


def case_metrics(case, result, study):
    name = case.family
    metrics = CASES[name](case, result)
    bounds = load_bounds().get(name, {})
    passed, failed, checks = _check(metrics, bounds)
    return {"case": name, "passed": passed, "failed_checks": failed, "checks": checks,
            **metrics}


def report(study, table, results, out_dir):
    out_dir.mkdir(parents=True, exist_ok=True)
    bounds = load_bounds()
    summary_cols = ["case", "series", "method", "status", "passed", "failed_checks",
                    "wall_time_s", "steps", "dof"]
    summary = table[[c for c in summary_cols if c in table.columns]]
    write_table(summary, out_dir / "summary")
    lines = [f"# {study.name}: hard cases, their physical checks and cost", "",
             "Each hard case at its stated bounds (references/stability-bounds.toml). A failed "
             "check is a finding about the method in that regime; a case stopped by a "
             "runtime guard is listed under failed cases with the guard's diagnosis.", "",
             markdown_table(summary), ""]
    ok = table[table.status == "ok"]
    for name in dict.fromkeys(ok["case"]) if "case" in ok else ():
        rows = ok[ok["case"] == name]
        keys = [k for k in rows.columns if k not in SKIP and rows[k].notna().any()]
        part = rows[["series", "method", *keys, "passed", "wall_time_s"]]
        write_table(part, out_dir / f"case_{name}")
        lines += [f"## {name}", ""]
        b = bounds.get(name, {})
        if b:
            lines += [f"- bounds: {', '.join(f'`{k}` {_bound_text(v)}' for k, v in b.items() if isinstance(v, dict))}"]
            lines += [f"  - `{k}`: {v['why']}" for k, v in b.items()
                      if isinstance(v, dict) and "why" in v]
            lines.append("")
        lines += [markdown_table(part), ""]
    lines += failed_cases_lines(table)
    write_text(out_dir / "report.md", "\n".join(lines))


def _bound_text(b):
    parts = []
    if "max" in b:
        parts.append(f"<= {b['max']:g}")
    if "abs_max" in b:
        parts.append(f"|.| <= {b['abs_max']:g}")
    if "min" in b:
        parts.append(f">= {b['min']:g}")
    return " and ".join(parts)

