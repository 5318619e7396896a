"""Paper §3.1: the speed at which each method carries the 2-D pulse, before any reflection.

Two independent estimators (`_wave_speed`, docs/wave-speed.md), each against the exact mode
series run at a trial speed c', on the unreflected part of the field only: a field fit with a
free amplitude per snapshot (all directions, and the sectors around the lattice axes and the
diagonals), and the peak radius along the x axis and along the diagonal against time. They
must agree to `_wave_speed.AGREEMENT`; the verdict on the paper's claim needs both.
"""
from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .. import exact  # noqa: E402
from ..methods import fdtd_dispersion  # noqa: E402
from ..methods.sph.theory import dispersion  # noqa: E402
from ..report import failed_cases_lines, markdown_table, save_figure, write_table, write_text  # noqa: E402
from ..sampling import sample_pressure  # noqa: E402
from . import _dispersed_field  # noqa: E402
from . import _wave_speed as W  # noqa: E402
from ._claims import paper_claims  # noqa: E402
from ._speed_verdict import CLAIM, claim_verdict  # noqa: E402
from .pulse_2d import common_grid  # noqa: E402


def peak_wavenumber(scene):
    """|k| [1/m] where the pressure pulse's spectrum peaks: p starts at zero with
    p_t = -rho c^2 div v, and for a Gaussian velocity exp(-(r/w)^2) |FT div v| is
    proportional to |k| exp(-k^2 w^2 / 4), largest at k = sqrt(2) / w in every direction."""
    return math.sqrt(2.0) / W.pulse_geometry(scene)[1]


def propagated_field(case, scene):
    """A Result holding the field the case's linear dispersion relation predicts, before any
    reflection (`_dispersed_field`): FDTD's scheme by Fourier propagation, SPH's lattice
    relation (uncorrected kernels only); None for the other methods and for several media
    (the relations here are for one)."""
    if scene.media:
        return None
    if case.method == "sph" and not case.settings.get("gradient_correction"):
        return _dispersed_field.sph_field(scene, case.settings)
    if case.method == "fdtd":
        return _dispersed_field.fdtd_field(scene, case.settings)
    return None


def predictions(case, scene):
    """The linear dispersion relation's speeds for this case (c'/c - 1), per direction: the
    long-wave limit and the phase and group speeds at the pulse's spectral peak (SPH lattice,
    `methods/sph/theory/dispersion.py`; FDTD's von Neumann relation,
    `methods/fdtd_dispersion.py`), and what the two estimators measure on the field that
    relation propagates (`propagated_field`); nan for methods without one here."""
    c, k = scene.medium.c, peak_wavenumber(scene)
    out = {}
    st = case.settings
    field = propagated_field(case, scene)
    measured = (speed_estimates(scene, field, directional_only=True) if field is not None
                else {})
    for name, n in W.DIRECTIONS.items():
        long = phase = group = math.nan
        if case.method == "sph" and not st.get("gradient_correction"):
            hs, s = st["h"] / st["spacing"], st["spacing"]
            form = "background-subtracted" if st["background_pressure"] else "full"
            args = dict(dim=scene.dim, direction=n, formulation=form, medium=scene.medium)
            long = dispersion.long_wave_speed_nd(st["kernel"], hs, **args) / c - 1.0
            phase = dispersion.phase_speed_nd(st["kernel"], hs, k * s, **args) / c - 1.0
            group = dispersion.group_speed_nd(st["kernel"], hs, k * s, **args) / c - 1.0
        elif case.method == "fdtd":
            cm = st.get("c") or c
            dt = st.get("dt") or fdtd_dispersion.default_dt(scene.dim, st["dx"], cm)
            long = cm / c - 1.0
            phase = fdtd_dispersion.phase_speed(k, n, st["dx"], dt, cm) / c - 1.0
        elif case.method in ("kwave", "exact"):     # exact in time and space for this case
            long = phase = group = 0.0
        out[f"predicted_long_wave_rel_{name}"] = long
        out[f"predicted_phase_rel_{name}"] = phase
        out[f"predicted_group_rel_{name}"] = group
        out[f"predicted_field_fit_rel_{name}"] = measured.get(f"field_speed_rel_{name}",
                                                              math.nan)
        out[f"predicted_front_rel_{name}"] = measured.get(f"front_speed_rel_{name}", math.nan)
    return out


def _tag(t):
    return f"{t * 1e3:.3f}ms"


def _field_fit(scene, fields, pts, masks):
    """c' (and amplitudes) of the joint field fit over the snapshots' fields (sampled once on
    all common points) restricted to the given point masks, one per snapshot; nan if none."""
    use = [k for k, m in enumerate(masks) if m.sum() > 0]
    if not use:
        return math.nan, []
    times = [scene.snapshots[k] for k in use]
    return W.fit_field_speed([fields[k][masks[k]] for k in use],
                             lambda j, cp: exact.pressure(scene, pts[masks[use[j]]], times[j],
                                                          c=cp),
                             scene.medium.c)


def _sample(scene, result, pts, rays):
    """The result's pressure at the common points (one array per snapshot) and along each ray
    ({direction: {t: p}}), with one interpolator per snapshot for all of them (a grid
    method's spline is built once; every point is sampled on its own either way)."""
    fields, along = [], {name: {} for name in rays}
    for t in scene.snapshots:
        parts = [(name, rays[name][t][0]) for name in rays if t in rays[name]]
        vals = sample_pressure(result, result.snapshot_at(t),
                               np.concatenate([pts] + [x for _, x in parts]), scene)
        fields.append(vals[:len(pts)])
        start = len(pts)
        for name, x in parts:
            along[name][t] = vals[start:start + len(x)]
            start += len(x)
    return fields, along


def _front(scene, rays, along):
    """(c' of the front estimator, [(t, r_peak)]) along one ray: rays {t: (points, radii)},
    along {t: the method's p at those points}."""
    times = sorted(rays)
    r_num = [W.peak_radius(rays[t][1], along[t]) for t in times]

    def exact_radius(t, cp):
        return W.peak_radius(rays[t][1], exact.pressure(scene, rays[t][0], t, c=cp))
    return W.front_speed(times, r_num, exact_radius, scene.medium.c), list(zip(times, r_num))


def speed_estimates(scene, result, directional_only=False):
    """The estimators' speeds (c'/c - 1) on one result's snapshots: the field fit along each
    direction's sector and the front along each ray, plus (unless directional_only) the fit
    over all points, its mean amplitude, the peak radii and each snapshot's own fit."""
    c = scene.medium.c
    _, pts = common_grid(scene)
    masks = [W.unreflected(scene, pts, t, c) for t in scene.snapshots]
    front_times = W.front_times(scene, scene.snapshots, c)
    rays = {name: {t: W.ray_points(scene, n, t, c) for t in front_times}
            for name, n in W.DIRECTIONS.items()}
    fields, along = _sample(scene, result, pts, rays)
    out = {}
    if not directional_only:
        cp, amps = _field_fit(scene, fields, pts, masks)
        out["field_speed_rel"] = cp / c - 1.0
        out["field_amplitude"] = float(np.mean(amps)) if amps else math.nan
    for name, n in W.DIRECTIONS.items():
        sect = W.sector(scene, pts, n)
        cp_dir, _ = _field_fit(scene, fields, pts, [m & sect for m in masks])
        out[f"field_speed_rel_{name}"] = cp_dir / c - 1.0
        cp_front, peaks = _front(scene, rays[name], along[name])
        out[f"front_speed_rel_{name}"] = cp_front / c - 1.0
        if not directional_only:
            for t, r in peaks:
                out[f"peak_radius_mm_{name}@{_tag(t)}"] = r * 1e3
    if not directional_only:
        for k, t in enumerate(scene.snapshots):    # each snapshot on its own (all directions)
            one = [m if j == k else np.zeros_like(m) for j, m in enumerate(masks)]
            out[f"field_speed_rel@{_tag(t)}"] = _field_fit(scene, fields, pts, one)[0] / c - 1.0
    return out


def case_metrics(case, result, study):
    scene = case.scene
    c = scene.medium.c
    st = case.settings
    out = {"family": case.family, "resolution_m": st.get("spacing") or st.get("dx"),
           "h_over_s": st["h"] / st["spacing"] if case.method == "sph" else math.nan}
    out.update(predictions(case, scene))
    for key, value in speed_estimates(scene, result).items():
        out[key] = value
        if key.startswith("front_speed_rel_"):      # both estimators of a direction known
            name = key[len("front_speed_rel_"):]
            out[f"agree_{name}"] = W.agree((1 + out[f"field_speed_rel_{name}"]) * c,
                                           (1 + value) * c, c)
    return out


# ---------------------------------------------------------------- tables and verdict
SPEED_COLUMNS = ["field_speed_rel", "field_speed_rel_x", "front_speed_rel_x", "agree_x",
                 "field_speed_rel_diagonal", "front_speed_rel_diagonal", "agree_diagonal"]
PREDICTION_COLUMNS = [f"predicted_{q}_rel_{d}" for d in W.DIRECTIONS
                      for q in ("long_wave", "phase", "group", "field_fit", "front")]


def speed_table(table):
    ok = table[table.status == "ok"]
    cols = ["series", "family", "method", "resolution_m", "h_over_s", *SPEED_COLUMNS,
            "field_amplitude", "wall_time_s"]
    return ok[[c for c in cols if c in ok.columns]].reset_index(drop=True)


def prediction_table(table):
    ok = table[table.status == "ok"]
    cols = ["series", *PREDICTION_COLUMNS]
    return ok[[c for c in cols if c in ok.columns]].reset_index(drop=True)


def dispersion_gap_table(table):
    """Measured minus propagated-field prediction [percentage points], per estimator and
    direction, for the cases that have one."""
    ok = table[table.status == "ok"]
    rows = []
    for _, r in ok.iterrows():
        row = {"series": r.series}
        for d in W.DIRECTIONS:
            for est, pred in (("field", "field_fit"), ("front", "front")):
                row[f"{est}_{d}_pp"] = 100.0 * (r.get(f"{est}_speed_rel_{d}", math.nan)
                                                - r.get(f"predicted_{pred}_rel_{d}", math.nan))
        if any(math.isfinite(v) for k, v in row.items() if k != "series"):
            rows.append(row)
    return pd.DataFrame(rows)


def snapshot_table(table, scene):
    rows = []
    for _, r in table[table.status == "ok"].iterrows():
        for t in scene.snapshots:
            row = {"series": r.series, "t_ms": t * 1e3,
                   "field_speed_rel": r.get(f"field_speed_rel@{_tag(t)}", math.nan)}
            for name in W.DIRECTIONS:
                row[f"peak_radius_mm_{name}"] = r.get(f"peak_radius_mm_{name}@{_tag(t)}",
                                                      math.nan)
            rows.append(row)
    return pd.DataFrame(rows)


def figure_peaks(table, scene, out_dir):
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    c = scene.medium.c
    ok = table[table.status == "ok"]
    for ax, name in zip(axes, W.DIRECTIONS):
        for _, r in ok.iterrows():
            ts = [t for t in scene.snapshots if f"peak_radius_mm_{name}@{_tag(t)}" in r
                  and math.isfinite(r[f"peak_radius_mm_{name}@{_tag(t)}"])]
            if not ts:
                continue
            rad = [r[f"peak_radius_mm_{name}@{_tag(t)}"] for t in ts]
            ax.plot(np.array(ts) * 1e3, np.array(rad) - c * np.array(ts) * 1e3, "o-",
                    label=r.series, ms=3)
        ax.set_xlabel("time t [ms]")
        ax.set_title(f"peak of |p| along the {W.DIRECTION_NAMES[name]}")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(f"peak radius - c t [mm] (c = {c:.2f} m/s)")
    axes[1].legend(fontsize=7)
    fig.suptitle("Pulse front against the exact speed, before any reflection")
    fig.tight_layout()
    save_figure(fig, out_dir / "peak_radius.png")


def report(study, table, results, out_dir):
    out_dir.mkdir(parents=True, exist_ok=True)
    scene = study.scene
    speeds = speed_table(table)
    write_table(speeds, out_dir / "speeds")
    write_table(snapshot_table(table, scene), out_dir / "snapshots")
    pred = prediction_table(table)
    write_table(pred, out_dir / "predictions")
    gap = dispersion_gap_table(table)
    figure_peaks(table, scene, out_dir)
    overall, vlines = claim_verdict(table)
    claim = paper_claims()[CLAIM]
    times = W.front_times(scene, scene.snapshots, scene.medium.c)
    lines = [
        f"# {study.name}: how fast each method carries the 2-D pulse (Hahn & Negrut 2010, "
        "§3.1)", "",
        f"Scene `{study.scene_path.name}`: {scene.description}; snapshots at "
        f"{', '.join(f'{t * 1e3:.2f}' for t in scene.snapshots)} ms, c = "
        f"{scene.medium.c:.3f} m/s.", "",
        "**Estimators** (docs/wave-speed.md). Both compare a method with the exact mode series "
        "run at a trial speed c', only on points no wall reflection can have reached "
        f"(farther than c t + {W.REFLECTION_MARGIN} pulse widths from every image of the pulse "
        "centre), so the wall's position plays no part. *Field fit*: the c' minimising "
        "sum_k min_a ||p_k - a p_exact(c', t_k)||^2 over all snapshots, with a free amplitude "
        "per snapshot, on the 94 x 94 common points (all of them, and the sectors of +-22.5 "
        "degrees around the lattice axes and the diagonals). *Front*: the radius of the peak "
        "of |p| along the ray from the pulse centre along x and along the diagonal (parabola "
        f"through the largest sample), at {', '.join(f'{t * 1e3:.2f}' for t in times)} ms; "
        "the c' whose exact solution, sampled the same way, moves its peak the same way up to "
        f"a constant offset. The two agree when they differ by <= {W.AGREEMENT:.1%} of c.", "",
        "## The paper's claim", "",
        f"The paper (§{claim['section']}) says: {claim['text']}. SPH at its settings (cubic "
        "spline, h/s = 4/3, full pressure, 3 fixed rows, s = 1.875 mm), claimed "
        f"{claim['value']:+.2%} within {claim['tolerance']:.1%}: **{overall}**. Measures: "
        + "; ".join(claim["measures"]) + ".", "",
        *vlines, "",
        "## Every method", "",
        "Speeds relative to c (c'/c - 1); field_amplitude is the mean fitted amplitude a.", "",
        markdown_table(speeds) if not speeds.empty else "(no finished cases)", "",
        "## What the dispersion relations predict", "",
        "The same speeds from the linear dispersion relation of each discretisation, no run "
        "involved: the long-wave limit, and the phase and group speeds at the pulse's spectral "
        f"peak |k| = sqrt(2) / w = {peak_wavenumber(scene):.2f} 1/m (SPH: the 2-D lattice "
        "relation, docs/sph-dispersion.md; FDTD: its von Neumann relation, docs/fdtd.md; "
        "k-Wave and the exact series: none; py-pde: not derived here).", "",
        "A single wavenumber is not what a broadband estimator measures, so the table also "
        "gives what the two estimators measure on the field the relation itself propagates "
        "from the initial state (predicted_field_fit_rel_*, predicted_front_rel_*; "
        "docs/wave-speed.md, \"Propagated-field predictions\"): FDTD's scheme by Fourier "
        "propagation with its amplification matrices (equal to running it, on a periodic grid "
        "twice the box), SPH's lattice relation mode by mode on the particle lattice, sampled "
        "as a run's particles are. The gap to the measured speeds is in the last table.", "",
        markdown_table(pred) if not pred.empty else "(no finished cases)", "",
        "Measured minus propagated-field prediction, per estimator and direction "
        "(percentage points):", "",
        markdown_table(gap) if not gap.empty else "(no case with a propagated field)", "",
        "![peak radius](peak_radius.png)", "",
        "Each snapshot on its own and the peak radii: [snapshots.md](snapshots.md).", "",
    ]
    lines += failed_cases_lines(table)
    write_text(out_dir / "report.md", "\n".join(lines))
