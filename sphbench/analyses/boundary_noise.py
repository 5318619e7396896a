"""Paper §3.3: the piston-driven plane wave in the tube, and the noise each wall treatment adds.

For a plane wave every cross-section is uniform, so any spread of pressure across the tube, any
velocity across its axis and any deviation from the exact plateau is noise (all zero for the
exact solution; `sphbench.metrics.plane_wave_noise`). They are measured at every snapshot away
from the exact fronts (a margin of 3 h, or 3 dx), and their growth rate is fitted over time.
The plateau level error is reported before the reflection at the far end and after it.
"""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .. import metrics  # noqa: E402
from .. import exact  # noqa: E402
from ..report import failed_cases_lines, markdown_table, save_figure, write_table, write_text  # noqa: E402
from ._claims import CLAIMS_RULE, claim_row, paper_claims  # noqa: E402

NOISE = ("plateau_rms", "cross_p_rms", "transverse_rms", "plateau_error")


def _tag(t):
    return f"{t * 1e3:.2f}ms"


def fronts(scene, t, c):
    """Positions of the exact solution's jumps along the tube at time t (piston at lower x)."""
    L, lo = scene.length[0], scene.lower[0]
    out, n = [], 0
    while c * t - 2 * n * L > -L:
        for pos in (c * t - 2 * n * L, 2 * (n + 1) * L - c * t):
            if 0.0 <= pos <= L:
                out.append(lo + pos)
        n += 1
    return out


def _fluid(snap):
    if "kind" in snap.extra:
        f = snap.extra["kind"] == 0
        return snap.x[f], snap.p[f], snap.v[f]
    return snap.x, snap.p, snap.v


def case_metrics(case, result, study):
    scene = case.scene
    med, piston = scene.medium, scene.pistons[0]
    plateau = med.impedance * piston.v0
    st = case.settings
    res = st.get("spacing") or st.get("dx") or 0.0
    margin = 3.0 * (st.get("h") or res)
    treatment = st.get("boundary", case.method)
    if st.get("gradient_correction"):
        treatment += "+csph"
    out = {"scene": scene.name, "dim": scene.dim, "treatment": treatment, "resolution_m": res}
    reflect = scene.length[0] / med.c
    before = [t for t in scene.snapshots if t < reflect]
    for t in scene.snapshots:
        x, p, v = _fluid(result.snapshot_at(t))
        pe = exact.pressure(scene, x, t)
        m = metrics.plane_wave_noise(x, p, v, pe, plateau, piston.v0, slab=res or None,
                                     margin=margin, fronts=fronts(scene, t, med.c))
        for k in NOISE:
            out[f"{k}@{_tag(t)}"] = m.get(k, math.nan)
    times = np.asarray(scene.snapshots)
    for k in ("plateau_rms", "cross_p_rms", "transverse_rms"):
        out[f"{k}_growth_per_ms"] = 1e-3 * metrics.growth_rate(
            times, [out[f"{k}@{_tag(t)}"] for t in times])
    out["plateau_error_before"] = out[f"plateau_error@{_tag(before[-1])}"] if before else math.nan
    out["plateau_error_after"] = out[f"plateau_error@{_tag(times[-1])}"]
    return out


# ---------------------------------------------------------------- claims
CLAIM = "tube-noise-grows"
CLAIM_NOISE = ("plateau_rms", "cross_p_rms")     # the claim file's two measures, in its order


def _last_time(row, fdtd, q):
    """The latest snapshot tag at which both rows have the noise measure q."""
    tags = [c.split("@", 1)[1] for c in row.index if c.startswith(f"{q}@")]
    ok = [t for t in tags if np.isfinite(row[f"{q}@{t}"]) and np.isfinite(fdtd[f"{q}@{t}"])]
    return max(ok, key=lambda t: float(t[:-2]), default=None)


def _high_and_growing(row, fdtd, q, factor):
    """(passed, text): the level at the last snapshot and the growth per ms of noise q are both
    at least `factor` times FDTD's at the same resolution (growth also > 0)."""
    t = _last_time(row, fdtd, q)
    g, g_fd = row[f"{q}_growth_per_ms"], fdtd[f"{q}_growth_per_ms"]
    if t is None or not (np.isfinite(g) and np.isfinite(g_fd)):
        return None, "not measured"
    level, level_fd = row[f"{q}@{t}"], fdtd[f"{q}@{t}"]
    high = level >= factor * level_fd
    grows = g > 0 and g >= factor * max(g_fd, 0.0)
    return bool(high and grows), (f"{level:.3g} at {t[:-2]} ms (FDTD {level_fd:.3g}), growth "
                                  f"{g:.3g} / ms (FDTD {g_fd:.3g})")


def claims(table):
    """The claim of §3.3 per SPH wall treatment in the 3-D tube, from its two noise measures
    against FDTD at the same resolution; the verdict from both (_claims.verdict_of_tests)."""
    ok = table[(table.status == "ok") & (table["dim"] == 3)] if "dim" in table else table.iloc[:0]
    factor = paper_claims()[CLAIM]["vs_fdtd"]
    out = []
    for _, row in ok[ok.method == "sph"].iterrows():
        fd = ok[(ok.method == "fdtd") & (ok.scene == row.scene)
                & np.isclose(ok.resolution_m, row.resolution_m)]
        outcomes = ([_high_and_growing(row, fd.iloc[0], q, factor) for q in CLAIM_NOISE]
                    if not fd.empty else [(None, "no FDTD run at this resolution")] * 2)
        out.append(claim_row(CLAIM, outcomes, treatment=row.treatment))
    return pd.DataFrame(out)


def claims_lines(cl):
    """The report's "Claims" section around the claims table."""
    return ["## Claims", "", CLAIMS_RULE + " Criterion: against FDTD at the same resolution, "
            "the level at the last snapshot and the growth per ms are both at least "
            f"{paper_claims()[CLAIM]['vs_fdtd']:g} times FDTD's.", "",
            markdown_table(cl) if not cl.empty else "(no 3-D SPH cases finished)", ""]


def _scenes(study, table):
    """(scene as its cases ran it, rows of its cases), per scene of the study, in file order
    (series may override a scene's snapshot times, or bring their own scene)."""
    out = []
    for name in dict.fromkeys(c.scene.name for c in study.cases):
        scene = next(c.scene for c in study.cases if c.scene.name == name)
        rows = table[table["scene"] == name] if "scene" in table else table.iloc[:0]
        out.append((scene, rows))
    return out


def figure_plane(scene, table, results, out_path):
    """Fig. 8 analogue: pressure on the lattice plane nearest y = 0 (particles / nodes within
    half a spacing of it); in 2-D the whole channel."""
    ok = table[(table.status == "ok") & (table.method != "exact")]
    plateau = scene.medium.impedance * scene.pistons[0].v0
    nrow, ncol = len(ok), len(scene.snapshots)
    # the same limits on every panel, set by hand: sharex/sharey over this many panels makes
    # matplotlib re-sync every sibling's limits and ticks on each draw (about 2x slower)
    fig, ax = plt.subplots(nrow, ncol, figsize=(2.2 * ncol + 1.5, 1.3 * nrow + 1),
                           squeeze=False)
    vert = scene.dim - 1
    sc = None
    for r, (_, row) in enumerate(ok.iterrows()):
        res = results[row.key]
        for c, t in enumerate(scene.snapshots):
            x, p, _ = _fluid(res.snapshot_at(t))
            if scene.dim == 3:
                # the lattice plane nearest y = 0 (a plane at y = 0 may fall between two rows)
                y_row = x[np.argmin(np.abs(x[:, 1])), 1]
                sel = np.abs(x[:, 1] - y_row) < 0.5 * row.resolution_m
            else:
                sel = np.ones(len(x), dtype=bool)
            a = ax[r, c]
            sc = a.scatter(x[sel, 0], x[sel, vert], c=p[sel] / plateau, s=3, cmap="viridis",
                           vmin=-0.5, vmax=2.5, rasterized=True)
            a.set_xlim(scene.lower[0], scene.upper[0])
            a.set_ylim(scene.lower[vert], scene.upper[vert])
            a.tick_params(labelleft=c == 0, labelbottom=r == nrow - 1)
            if r == 0:
                a.set_title(f"{t * 1e3:.2f} ms", fontsize=8)
        ax[r, 0].set_ylabel(f"{row.series}\n{'yz'[scene.dim - 2]} [m]", fontsize=7)
    for c in range(ncol):
        ax[-1, c].set_xlabel("x [m]")
    fig.colorbar(sc, ax=ax, shrink=0.7, label="(p - p0) / (rho0 c v0) [-]")
    fig.suptitle(f"{scene.name}: pressure on the lattice plane nearest y = 0 (paper Fig. 8)"
                 if scene.dim == 3 else f"{scene.name}: pressure in the channel")
    save_figure(fig, out_path)


def figure_noise(scene, table, out_path):
    t = np.asarray(scene.snapshots) * 1e3
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for _, row in table[(table.status == "ok") & (table.method != "exact")].iterrows():
        for a, k in zip(ax, ("plateau_rms", "cross_p_rms")):
            a.plot(t, [row[f"{k}@{_tag(s)}"] for s in scene.snapshots], "o-", ms=3,
                   label=row.series)
    for a, title in zip(ax, ("RMS deviation from the exact plateau",
                             "RMS cross-sectional spread of p")):
        a.set_xlabel("t [ms]")
        a.set_ylabel(f"{title} / (rho0 c v0) [-]")
        a.set_yscale("log")
        a.grid(alpha=0.3, which="both")
    ax[0].axvline(1e3 * scene.length[0] / scene.medium.c, color="grey", ls=":", lw=0.8)
    ax[1].legend(fontsize=7)
    fig.suptitle(f"{scene.name}: boundary noise against time (reflection at the far end: "
                 "dotted)")
    fig.tight_layout()
    save_figure(fig, out_path)


def report(study, table, results, out_dir):
    out_dir.mkdir(parents=True, exist_ok=True)
    groups = _scenes(study, table)
    ok = table[table.status == "ok"]
    times = sorted({t for scene, _ in groups for t in scene.snapshots})
    cols = (["scene", "series", "treatment", "resolution_m", "plateau_error_before",
             "plateau_error_after"]
            + [f"plateau_rms@{_tag(t)}" for t in times]
            + ["plateau_rms_growth_per_ms", "cross_p_rms_growth_per_ms",
               "transverse_rms_growth_per_ms", "wall_time_s", "steps", "dof"])
    summary = ok[[c for c in cols if c in ok.columns]]
    write_table(summary, out_dir / "noise")
    lines = [
        f"# {study.name}: boundary noise in the piston-driven tube (Hahn & Negrut 2010, §3.3)",
        "", "Noise measures (zero for the exact plane wave), relative to the plateau rho0 c v0 "
        "(or v0 for velocity), over the fluid away from the exact fronts (3 h or 3 dx): "
        "plateau_rms = RMS of p - p_exact; cross_p_rms = RMS over slabs one spacing thick of the "
        "spread of p within the slab; transverse_rms = RMS of the velocity across the axis; "
        "plateau_error = mean of p - p_exact where the exact pressure is non-zero. Growth rates "
        "are least-squares slopes over the snapshots. Treatment `+csph`: with the kernel-"
        "gradient correction (sph.gradient_correction).", ""]
    for scene, rows in groups:
        good = rows[rows.status == "ok"]
        reflect = scene.length[0] / scene.medium.c
        # a series' own scene reads "<study> [series '...' scene_set, on <scene file>]"
        src = scene.source.rsplit(" on ", 1)[-1].rstrip("]")
        lines += [f"## {scene.name}", "", f"{scene.description} (`{Path(src).name}`). "
                  f"The front reaches the far end at {reflect * 1e3:.2f} ms; snapshots at "
                  f"{', '.join(f'{t * 1e3:.2f}' for t in scene.snapshots)} ms.", ""]
        if not good.empty:
            plane = out_dir / (f"fig8_plane_{scene.name}.png" if len(groups) > 1
                               else "fig8_plane.png")
            noise = out_dir / (f"noise_vs_time_{scene.name}.png" if len(groups) > 1
                               else "noise_vs_time.png")
            if scene.dim >= 2:
                figure_plane(scene, rows, results, plane)
                lines += [f"![plane]({plane.name})", ""]
            figure_noise(scene, rows, noise)
            lines += [f"![noise]({noise.name})", ""]
        lines += [markdown_table(summary[summary["scene"] == scene.name]
                                 if "scene" in summary else summary), ""]
    cl = claims(table)
    write_table(cl, out_dir / "claims")
    lines += claims_lines(cl)
    lines += failed_cases_lines(table)
    write_text(out_dir / "report.md", "\n".join(lines))
