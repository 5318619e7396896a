"""Report of the `scaling` benchmark study (sphbench.bench.scaling): cost per step against
particle count for SPH and FDTD, the fitted exponents, neighbour pairs per second and memory
per particle with the projection to the largest size.

Called by sphbench.bench.scaling.run_study as report(study, table, summary, out_dir): the table
has one row per lattice size, `summary` the fits (sphbench.bench.scaling.summarise).
"""
from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ..bench.fits import fit_exponent  # noqa: E402
from ..report import failed_cases_lines, markdown_table, save_figure, write_table, write_text  # noqa: E402
from ._claims import CLAIMS_RULE, claim_row, paper_claims  # noqa: E402

EXPONENT_GOAL = 1.05     # the goal: time per step ~ N^p with p <= 1.05 from 132,651 up


def per_method(table):
    """Long table: one row per size and method (N, time per step, pairs/s, memory)."""
    rows = []
    for r in table[table.status == "ok"].itertuples():
        rows.append({"N": int(r.particles), "method": "sph", "step_ms": r.sph_step_ms,
                     "us_per_unknown_step": 1e3 * r.sph_step_ms / r.particles,
                     "neighbours_per_particle": r.neighbours_per_particle,
                     "pairs_per_s": r.sph_pairs_per_s, "peak_rss_mb": r.peak_rss_mb,
                     "bytes_per_particle": r.bytes_per_particle})
        rows.append({"N": int(r.fdtd_nodes), "method": "fdtd", "step_ms": r.fdtd_step_ms,
                     "us_per_unknown_step": 1e3 * r.fdtd_step_ms / r.fdtd_nodes,
                     "neighbours_per_particle": math.nan, "pairs_per_s": math.nan,
                     "peak_rss_mb": math.nan, "bytes_per_particle": math.nan})
    return pd.DataFrame(rows, columns=["N", "method", "step_ms", "us_per_unknown_step",
                                       "neighbours_per_particle", "pairs_per_s", "peak_rss_mb",
                                       "bytes_per_particle"])


CLAIM = "cost-linear"


def claims(table, fit_from):
    """The claim of §3.4 / Fig. 9 for SPH from sizes N >= fit_from: the exponent of the measured
    time per step and of the counted neighbour pairs per step, each within the claim's band
    around 1 (works from the committed results.csv: no run, no clock)."""
    ok = table[table.status == "ok"]
    band = paper_claims()[CLAIM]["linear_within"]
    sizes = int((ok.particles >= fit_from).sum()) if "particles" in ok else 0
    outcomes = []
    for col in ("sph_step_ms", "sph_pairs_per_step"):
        if col not in ok or ok.empty:
            outcomes.append((None, "no size finished"))
            continue
        p = fit_exponent(ok.particles, ok[col], fit_from)
        outcomes.append((bool(abs(p - 1.0) <= band) if np.isfinite(p) else None, f"{p:.3f}"))
    return pd.DataFrame([claim_row(CLAIM, outcomes, sizes=sizes, from_N=fit_from)])


def _figure(long, summ, budget_gib, out_dir):
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.8))
    for meth, g in long.groupby("method", sort=False):
        p = summ.get(f"{meth}_exponent", math.nan)
        ax.loglog(g.N, g.step_ms, "o-", label=f"{meth} (exponent {p:.3f} from "
                                              f"N >= {summ['fit_from']:,})")
    if not long.empty:
        n = np.array([long.N.min(), long.N.max()])
        t0 = long[long.method == "sph"].step_ms.min()
        ax.loglog(n, t0 * n / n[0], "k:", lw=0.8, label="slope 1")
    ax.set_xlabel("particles / grid nodes N")
    ax.set_ylabel("time per step [ms]")
    ax.set_title("Cost per step (3-D, h = 1.2 s)")
    ax.grid(alpha=0.3, which="both")
    if ax.get_legend_handles_labels()[0]:      # nothing measured: no lines to name
        ax.legend(fontsize=8)
    sph = long[long.method == "sph"]
    bx.plot(sph.N / 1e6, sph.peak_rss_mb / 1024, "o-", label="SPH peak resident memory")
    slope = summ.get("marginal_bytes_per_particle", math.nan)
    if np.isfinite(slope):
        n_max = summ["projected_for_particles"]
        n = np.array([0.0, n_max])
        icpt = summ["projected_peak_gib"] - slope * n_max / 2**30
        bx.plot(n / 1e6, icpt + slope * n / 2**30, "k:", lw=0.8,
                label=f"fit: {slope:.0f} B / particle")
    bx.axhline(budget_gib, color="r", lw=0.8, ls="--", label=f"budget {budget_gib:g} GiB")
    bx.set_xlabel("particles N [millions]")
    bx.set_ylabel("memory [GiB]")
    bx.set_title("Memory")
    bx.grid(alpha=0.3)
    bx.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out_dir / "scaling.png")


def report(study, table, summ, out_dir):
    out_dir.mkdir(parents=True, exist_ok=True)
    long = per_method(table)
    write_table(long, out_dir / "per_method")
    cl = claims(table, study.fit_from)
    write_table(cl, out_dir / "claims")
    _figure(long, summ, study.memory_budget_gib, out_dir)
    fit_from = summ["fit_from"]
    ex = pd.DataFrame([{"method": m, "exponent": summ[f"{m}_exponent"],
                        "fitted_sizes": summ["fitted_sizes"], "goal": f"<= {EXPONENT_GOAL}",
                        "meets_goal": (bool(summ[f"{m}_exponent"] <= EXPONENT_GOAL)
                                       if np.isfinite(summ[f"{m}_exponent"]) else None)}
                       for m in ("sph", "fdtd")])
    n_max = summ["projected_for_particles"]
    proj = summ["projected_peak_gib"]
    mem = [f"- marginal memory per particle (slope of peak memory against N, N >= {fit_from:,}):"
           f" {summ['marginal_bytes_per_particle']:.0f} B",
           f"- projected peak at {n_max:,} particles: {proj:.2f} GiB against the budget of "
           f"{study.memory_budget_gib:g} GiB"
           + ("" if not np.isfinite(proj) else
              (" (fits)" if proj <= study.memory_budget_gib else " (does not fit)"))]
    if "measured_peak_gib" in summ:
        mem.append(f"- measured peak at {n_max:,} particles: {summ['measured_peak_gib']:.2f} GiB")
    lines = [f"# {study.name}: cost per step against particle count", "",
             study.description, "",
             f"Sizes {', '.join(f'{s}^3' for s in study.sides)}; SPH: periodic lattice, "
             f"h = 1.2 s, cubic spline, one step (one evaluation, one kick, one drift) timed over "
             f"{study.steps} steps after one untimed; pairs are directed neighbour pairs within "
             "the support per evaluation; memory: the process's peak resident memory, and "
             "(peak - resident before the particles were built) / N. FDTD: rigid box with N "
             "nodes. Each size in a fresh process; timings reflect the machine's load when "
             "they were taken (results.csv has every column).", "",
             f"## Fitted exponent of time per step against N (N >= {fit_from:,})", "",
             markdown_table(ex), "", "## Claims", "",
             CLAIMS_RULE + f" Criterion: each exponent within "
             f"{paper_claims()[CLAIM]['linear_within']:g} of 1. The time per step is a clock "
             "reading (the machine's load enters), the pairs per step a count of the work.", "",
             markdown_table(cl), "", "## Memory", "", *mem, "",
             "![scaling](scaling.png)", "", "## Per size and method", "",
             markdown_table(long), ""]
    lines += failed_cases_lines(table)
    write_text(out_dir / "report.md", "\n".join(lines))
