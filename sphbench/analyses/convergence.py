"""Paper §3.4 ("converge with second order accuracy"): errors against the exact solution of a
smooth case over successive resolutions, and the experimental order between them.

Series labels are `family@cells` (particles or cells per unit axis count). The error is the
relative L2 norm of the gauge pressure at the last snapshot on each method's own points
(particles for SPH, nodes or cells for grids) against the exact solution there.
"""
from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .. import metrics  # noqa: E402
from ..methods import exact  # noqa: E402
from ..report import markdown_table, save_figure, write_table, write_text  # noqa: E402


def family(series):
    return series.split("@")[0]


def case_metrics(case, result, study):
    scene, st = case.scene, case.settings
    t = scene.snapshots[-1]
    snap = result.snapshot_at(t)
    x, p = snap.x, snap.p
    if "kind" in snap.extra:
        fluid = snap.extra["kind"] == 0
        x, p = x[fluid], p[fluid]
    res = st.get("spacing") or st.get("dx") or math.nan
    return {"family": family(case.series), "resolution_m": res,
            "h_over_s": st["h"] / st["spacing"] if case.method == "sph" else math.nan,
            "rel_l2": metrics.rel_l2(p, exact.pressure(scene, x, t))}


def orders(table):
    """Experimental order between successive resolutions of each family."""
    rows = []
    ok = table[(table.status == "ok") & (table.method != "exact")]
    for fam, g in ok.groupby("family", sort=False):
        g = g.sort_values("resolution_m", ascending=False)
        h, e = g.resolution_m.to_numpy(), g.rel_l2.to_numpy()
        order = np.full(len(g), np.nan)
        if len(g) > 1:
            order[1:] = metrics.observed_order(h, e)
        for k in range(len(g)):
            rows.append({"family": fam, "resolution_m": h[k],
                         "h_over_s": g.h_over_s.iloc[k], "rel_l2": e[k], "order": order[k],
                         "wall_time_s": g.wall_time_s.iloc[k]})
    return pd.DataFrame(rows)


def report(study, table, results, out_dir):
    out_dir.mkdir(parents=True, exist_ok=True)
    od = orders(table)
    write_table(od, out_dir / "orders")
    fig, ax = plt.subplots(figsize=(7.5, 5))
    for fam, g in od.groupby("family", sort=False):
        ax.loglog(g.resolution_m, np.maximum(g.rel_l2, 1e-16), "o-", label=fam)
    h = od.resolution_m.dropna()
    if not h.empty:
        ref = np.array([h.min(), h.max()])
        ax.loglog(ref, 1e-2 * (ref / ref.max()) ** 2, "k:", lw=0.8, label="slope 2")
    ax.set_xlabel("spacing s or dx [m]")
    ax.set_ylabel("relative L2 error of p - p0 at the last snapshot [-]")
    ax.set_title(f"Convergence on {study.scene.name}")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out_dir / "convergence.png")
    lines = [f"# {study.name}: convergence against the exact solution", "",
             f"Scene `{study.scene_path.name}`: {study.scene.description}. Error: relative L2 "
             "norm of the gauge pressure at the last snapshot, on each method's own points, "
             "against the exact solution; order: log(e_k / e_k+1) / log(s_k / s_k+1) between "
             "successive resolutions.", "", "![convergence](convergence.png)", "",
             markdown_table(od), ""]
    write_text(out_dir / "report.md", "\n".join(lines))
