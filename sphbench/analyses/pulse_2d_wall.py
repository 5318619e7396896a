"""Paper §3.1: where each method's walls reflect the 2-D pulse.

The scene's rigid walls (3 s inside the paper's particle square) are an assumption; SPH's
fixed layers are compressible particles and may reflect elsewhere. On the snapshots after the
pulse reaches the walls, the wall offset delta (every wall moved outward by delta) is fitted
with the wave speed against the exact mode series in the widened box (`_wall_position`,
docs/wave-speed.md): jointly with c' (2 parameters, with the fit's conditioning), and alone
with c' held at the case's own speed before the reflection (the field fit of pulse_2d_speed on
the snapshots before the pulse reaches a wall), which separates wall from speed.
"""
from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
import numpy as np  # noqa: E402

from .. import exact  # noqa: E402
from ..report import failed_cases_lines, markdown_table, save_figure, write_table, write_text  # noqa: E402
from ..sampling import sample_pressure  # noqa: E402
from . import _wall_position as P  # noqa: E402
from . import _wave_speed as W  # noqa: E402
from .pulse_2d import COMMON_N, common_grid  # noqa: E402
from .pulse_2d_speed import _field_fit  # noqa: E402  (the same pre-reflection speed)

WALL_COLUMNS = ["series", "family", "method", "h_over_s", "fixed_layers", "speed_pre_rel",
                "delta1_m", "delta1_s", "delta_c_s", "speed2_rel", "delta2_m", "delta2_s", "condition2",
                "correlation2", "trade_off2", "condition_last", "correlation_last",
                "residual1", "residual2"]
ERROR_COLUMNS = ["series", "family", "h_over_s", "fixed_layers", "rel_l2_assumed",
                 "rel_l2_amplitude", "rel_l2_speed", "rel_l2_wall", "rel_l2_fit",
                 "amplitude_last"]


def wall_arrival(scene):
    """Time [s] at which the exact pulse's peak reaches the nearest wall (at c)."""
    centre, _ = W.pulse_geometry(scene)
    d = min(min(x - lo, hi - x) for x, lo, hi in zip(centre, scene.lower, scene.upper))
    return d / scene.medium.c


def split_snapshots(scene):
    """(indices before, indices after) the peak reaches the nearest wall."""
    t_wall = wall_arrival(scene)
    before = [k for k, t in enumerate(scene.snapshots) if t <= t_wall]
    return before, [k for k, t in enumerate(scene.snapshots) if t > t_wall]


def common_spacing(scene):
    """The spacing s [m] offsets are counted in: that of the 94 x 94 common lattice."""
    return scene.length[0] / COMMON_N


class _Model:
    """q_k(c', delta): the exact pressure in the box widened by delta, at the late snapshots'
    times, on the common points (the widened scene kept while delta repeats)."""

    def __init__(self, scene, pts, times):
        self.scene, self.pts, self.times = scene, pts, times
        self._delta, self._box = None, None

    def __call__(self, k, cp, delta):
        if delta != self._delta:
            self._delta, self._box = delta, P.widened(self.scene, delta)
        return exact.pressure(self._box, self.pts, self.times[k], c=cp)


def case_metrics(case, result, study):
    scene = case.scene
    c, s = scene.medium.c, common_spacing(scene)
    _, pts = common_grid(scene)
    st = case.settings
    out = {"family": case.family,
           "h_over_s": st["h"] / st["spacing"] if case.method == "sph" else math.nan,
           "fixed_layers": st.get("fixed_layers", math.nan) if case.method == "sph"
           else math.nan}
    before, after = split_snapshots(scene)
    fields = [sample_pressure(result, result.snapshot_at(t), pts, scene)
              for t in scene.snapshots]
    masks = [W.unreflected(scene, pts, t, c) if k in before else np.zeros(len(pts), bool)
             for k, t in enumerate(scene.snapshots)]
    c_pre, _ = _field_fit(scene, fields, pts, masks)
    out["speed_pre_rel"] = c_pre / c - 1.0
    late = [fields[k] for k in after]
    model = _Model(scene, pts, [scene.snapshots[k] for k in after])
    one = P.fit_offset(late, model, c, s, c_pre) if math.isfinite(c_pre) else None
    out["delta1_m"] = one.delta if one else math.nan
    out["delta1_s"] = one.delta_spacings if one else math.nan
    out["residual1"] = one.rel_residual if one else math.nan
    # the same with c' held at the scene's c: where the valley crosses the nominal speed
    out["delta_c_s"] = P.fit_offset(late, model, c, s, c).delta_spacings
    start = (c_pre, one.delta) if one and math.isfinite(one.delta) else (c, 0.0)
    two = P.fit_offset_and_speed(late, model, c, s, start)
    out.update(speed2_rel=two.speed / c - 1.0, delta2_m=two.delta,
               delta2_s=two.delta_spacings, residual2=two.rel_residual,
               condition2=two.condition, correlation2=two.correlation,
               trade_off2=two.trade_off)
    # the last snapshot alone, at the joint optimum: what a one-snapshot fit could separate
    k_last = len(after) - 1
    if math.isfinite(two.delta):
        cond, corr, _ = P.conditioning([late[-1]], lambda _k, cp, d: model(k_last, cp, d),
                                       c, s, two.speed, two.delta)
    else:
        cond = corr = math.nan
    out["condition_last"], out["correlation_last"] = cond, corr
    out.update(_late_errors(late[-1], lambda cp, d: model(k_last, cp, d), c, c_pre, one, two))
    return out


def _late_errors(p, q, c, c_pre, one, two):
    """Errors at the last snapshot, each ||p - a q|| / ||q_0|| with q_0 the exact field with
    the assumed wall and c (one denominator, so the columns compare): against q_0 itself
    (a = 1), and with the best amplitude against q_0, the assumed wall at the pre-reflection
    speed, that speed with the 1-parameter wall, the 2-parameter (c', delta)."""
    q0 = q(c, 0.0)
    norm = float(np.linalg.norm(q0))

    def err(cp, delta, free=True):
        if not (math.isfinite(cp) and math.isfinite(delta)):
            return math.nan, math.nan
        ref = q(cp, delta)
        r, a = P.projected(p, ref) if free else (p - ref, 1.0)
        return float(np.linalg.norm(r)) / norm, a
    out = {"rel_l2_assumed": err(c, 0.0, free=False)[0],
           "rel_l2_amplitude": err(c, 0.0)[0],
           "rel_l2_speed": err(c_pre, 0.0)[0],
           "rel_l2_wall": err(c_pre, one.delta if one else math.nan)[0]}
    out["rel_l2_fit"], out["amplitude_last"] = err(two.speed, two.delta)
    return out


# ---------------------------------------------------------------- report
def wall_table(table):
    ok = table[table.status == "ok"]
    return ok[[c for c in WALL_COLUMNS if c in ok.columns]].reset_index(drop=True)


def error_table(table):
    ok = table[table.status == "ok"]
    return ok[[c for c in ERROR_COLUMNS if c in ok.columns]].reset_index(drop=True)


def figure_offsets(table, out_dir):
    ok = table[(table.status == "ok") & (table.method == "sph")]
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    for fam, g in ok.groupby("family", sort=False):
        g = g.sort_values("fixed_layers")
        hs = float(g.h_over_s.iloc[0])
        line = ax.plot(g.fixed_layers, g.delta2_s, "o-", label=f"{fam} (h/s = {hs:.3g}): "
                       "c' and delta fitted")[0]
        ax.plot(g.fixed_layers, g.delta1_s, "s--", color=line.get_color(), mfc="none",
                label=f"{fam} (h/s = {hs:.3g}): delta with c' from before the reflection")
    controls = table[(table.status == "ok") & (table.method != "sph")]
    for (_, r), ls in zip(controls.iterrows(), (":", "-.", "--")):
        if math.isfinite(r.delta2_s):
            ax.axhline(r.delta2_s, color="grey", ls=ls, lw=1,
                       label=f"{r.series}: c' and delta fitted ({r.delta2_s:+.3f} s)")
    ax.axhline(0.0, color="black", lw=0.6, label="the scene's wall (3 s inside the square)")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("fixed layers per wall [-]")
    ax.set_ylabel("effective wall offset delta, outward [spacings s = 1.875 mm]")
    ax.set_title("Where SPH's fixed layers reflect the 2-D pulse (after the reflection)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out_dir / "wall_offset.png")


def summary_lines(walls, errors):
    """Per family: the offsets (and whether the layer count changes them), and what the fitted
    wall does to the late-time error."""
    lines = []
    for fam, g in walls.groupby("family", sort=False):
        r = g.iloc[0]
        e = errors[errors.series == r.series].iloc[0]
        counts = ", ".join(str(int(n)) for n in g.fixed_layers if math.isfinite(n))
        spread = float(g.delta2_s.max() - g.delta2_s.min())
        what = f"{fam} ({r.series}" + (f", h/s = {r.h_over_s:.3g}" if math.isfinite(
            r.h_over_s) else "") + ")"
        lines.append(
            f"- {what}: speed before the reflection {r.speed_pre_rel:+.2%}; wall "
            f"{r.delta1_s:+.3f} s with that speed held, {r.delta2_s:+.3f} s at c' "
            f"{r.speed2_rel:+.2%} fitted jointly (correlation {r.correlation2:.3f}, condition "
            f"{r.condition2:.3g}; the last snapshot alone: {r.correlation_last:.3f}, "
            f"{r.condition_last:.3g})"
            + (f"; over {counts} layers it varies by {spread:.1g} s" if len(g) > 1 else "")
            + f". Error at the last snapshot {e.rel_l2_assumed:.3g} (assumed wall and c) -> "
            f"{e.rel_l2_speed:.3g} (assumed wall, own speed) -> {e.rel_l2_wall:.3g} (own "
            f"speed, fitted wall) -> {e.rel_l2_fit:.3g} (both fitted).")
    return lines


def report(study, table, results, out_dir):
    out_dir.mkdir(parents=True, exist_ok=True)
    scene = study.scene
    before, after = split_snapshots(scene)
    walls, errors = wall_table(table), error_table(table)
    write_table(walls, out_dir / "walls")
    write_table(errors, out_dir / "late_errors")
    figure_offsets(table, out_dir)
    s = common_spacing(scene)
    ts = scene.snapshots
    lines = [
        f"# {study.name}: where the walls reflect the 2-D pulse (Hahn & Negrut 2010, §3.1)", "",
        f"Scene `{study.scene_path.name}`: {scene.description}; c = {scene.medium.c:.3f} m/s, "
        f"walls assumed at [{scene.lower[0]}, {scene.upper[0]}] m (3 s inside the paper's "
        f"particle square), s = {s * 1e3:.4g} mm. The pulse's peak reaches the nearest wall at "
        f"{wall_arrival(scene) * 1e3:.3f} ms: snapshots before it "
        f"({', '.join(f'{ts[k] * 1e3:.2f}' for k in before)} ms) give each case's own speed, "
        f"those after it ({', '.join(f'{ts[k] * 1e3:.2f}' for k in after)} ms) its wall.", "",
        "**Fits** (docs/wave-speed.md, \"Where the walls reflect\"). The exact mode series in "
        "the box widened by delta on every side (same pulse centre) at speed c', against a "
        "method's pressure on the 94 x 94 common points (the whole gas region), all snapshots "
        "after the reflection, a free amplitude per snapshot. *2-parameter*: (c', delta) "
        "jointly; its conditioning from the Gauss-Newton normal matrix H = J^T J of the scaled "
        "parameters (c'/c, delta/s): condition2 is the condition number of H scaled to a unit "
        "diagonal ((1 + |rho|) / (1 - |rho|)), correlation2 the correlation rho of the two "
        "estimates, trade_off2 = -H_12 / H_11 the change of the best c'/c per spacing the wall "
        "is moved; condition_last / correlation_last the same for the last snapshot alone. "
        "*1-parameter*: delta with c' held at the case's own field-fit speed before the "
        "reflection (speed_pre_rel; pulse-2d-speed's estimator, same snapshots and points), "
        "which separates the wall from the speed; delta_c_s the same with c' held at the "
        "scene's c. residual1/2: ||r|| / ||p||. delta > 0: the "
        "effective wall lies outside the assumed one. Offsets are searched in "
        f"[{P.DELTA_BOUNDS[0]:g}, {P.DELTA_BOUNDS[1]:g}] s; a fit on an edge is blank.", "",
        "SPH's guard refuses fewer fixed layers than fill the kernel support (2h = 2.67 s at "
        "h/s = 4/3: 3 layers; 4 s at h/s = 2: 4 layers), so the counts start there. The fluid "
        "particle nearest a wall sits s/2 inside it and layer j at (j - 1/2) s outside, so "
        "layer j is j s from it: at h/s = 4/3 layers 3 and beyond, at h/s = 2 layers 4 and "
        "beyond lie outside every fluid particle's support.", "",
        "## Effective wall offset", "", *summary_lines(walls, errors), "",
        markdown_table(walls) if not walls.empty else "(no finished cases)", "",
        "![wall offset](wall_offset.png)", "",
        "## How much of the late-time error the wall explains", "",
        f"L2 error of the pressure at t = {ts[after[-1]] * 1e3:.2f} ms on the common points, "
        "||p - a q|| relative to the norm of the exact field with the assumed wall and c (one "
        "denominator for every column), with q: the exact field with the assumed wall and c, "
        "a = 1 (rel_l2_assumed, the error pulse-2d reports); then each with its best "
        "amplitude a: the assumed wall and c (rel_l2_amplitude), the assumed wall and the "
        "pre-reflection speed (rel_l2_speed), that speed and the 1-parameter wall "
        "(rel_l2_wall), the 2-parameter (c', delta) (rel_l2_fit; amplitude_last its a). "
        "What remains in rel_l2_fit is what no wall offset, single speed or amplitude "
        "describes: the shape of the field (dispersion, noise).", "",
        markdown_table(errors) if not errors.empty else "(no finished cases)", "",
    ]
    lines += failed_cases_lines(table)
    write_text(out_dir / "report.md", "\n".join(lines))
