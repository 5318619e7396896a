"""`sphbench plot RUN_DIR`: a run's fields beside the exact solution and their difference, its
probe histories and its diagnostics over time, as PNG (and, on request, an animation).

Fields: SPH is sampled by Shepard interpolation (`sphbench.sampling`, as the analyses sample
it) on a cell-centred grid of about two points per particle spacing; a grid method is drawn on
its own sample points, as it is. 2-D scenes are images, 1-D scenes lines, 3-D scenes the
mid-plane z = (z_lower + z_upper) / 2 (a grid method's plane nearest to it). The exact solution
(`sphbench.exact`, the physical wave speed, as the analyses' errors use) is evaluated on the
same points; the difference is field - exact. A scene without an exact solution shows the
field alone.
"""
from __future__ import annotations

import math
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .. import exact, metrics  # noqa: E402
from ..errors import ConfigError  # noqa: E402
from ..sampling import sample_pressure  # noqa: E402
from .rundir import open_run  # noqa: E402
from .vtkhdf import regular_grid  # noqa: E402

DPI = 110
MAX_ROWS = 8                   # snapshots in fields.png (evenly chosen, first and last kept)
MAX_POINTS_PER_AXIS = 400      # SPH sampling grid, per axis (2-D image, 3-D slice, 1-D line)
PA = "p - p0 [Pa]"


# ---------------------------------------------------------------------------------------------
# what is drawn


def exact_or_none(scene):
    """Why there is no exact solution (text), or None when there is one."""
    try:
        exact.kind(scene)
        return None
    except ConfigError as exc:
        return str(exc.allowed)


def _sph_axes(result, scene, dims):
    spacing = float(result.settings.get("spacing") or min(scene.length) / 100)
    axes = []
    for d in dims:
        n = int(min(MAX_POINTS_PER_AXIS, max(20, math.ceil(2 * scene.length[d] / spacing))))
        axes.append(scene.lower[d] + (np.arange(n) + 0.5) * scene.length[d] / n)
    return axes


def field_panel(result, scene, snap):
    """The field of one snapshot where it is drawn: dict with `axes` (one coordinate array per
    drawn axis), `dims` (which scene axes they are), `points` (N, dim) the sample points,
    `field` (shape of the drawn grid), `exact` and `diff` (same shape, or None), `z` (the
    slice coordinate of a 3-D scene, else None)."""
    dims = list(range(min(scene.dim, 2)))
    z = None
    grid = None if result.method == "sph" else regular_grid([snap])
    if grid is not None:
        gaxes, index = grid
        values = np.empty([len(a) for a in gaxes])
        values[index] = snap.p
        if scene.dim == 3:
            zmid = 0.5 * (scene.lower[2] + scene.upper[2])
            k = int(np.argmin(np.abs(gaxes[2] - zmid)))
            z, values = float(gaxes[2][k]), values[:, :, k]
        axes = gaxes[:len(dims)]
        field = values
    else:
        axes = _sph_axes(result, scene, dims)
        if scene.dim == 3:
            z = 0.5 * (scene.lower[2] + scene.upper[2])
        field = None
    mesh = np.meshgrid(*axes, indexing="ij")
    cols = [m.ravel() for m in mesh] + ([np.full(mesh[0].size, z)] if z is not None else [])
    points = np.stack(cols, axis=1)
    if field is None:
        field = sample_pressure(result, snap, points, scene).reshape(mesh[0].shape)
    panel = {"t": snap.t, "axes": axes, "dims": dims, "points": points, "field": field,
             "z": z, "exact": None, "diff": None}
    if exact_or_none(scene) is None:
        ex = _exact_on_grid(scene, axes, z, points, snap.t).reshape(field.shape)
        panel.update(exact=ex, diff=field - ex)
    return panel


def _exact_on_grid(scene, axes, z, points, t):
    """The exact gauge pressure on the drawn grid: a mode series on its tensor grid (one
    matrix product per axis, as methods/exact.py does), any other solution point by point."""
    if exact.kind(scene) == "box_modal":
        coords = list(axes) + ([np.array([z])] if z is not None else [])
        return exact.modal_solution(scene).pressure_grid(coords, t)
    return exact.pressure(scene, points, t)


def _rel_l2(panel):
    try:
        return metrics.rel_l2(panel["field"], panel["exact"])
    except ValueError:            # an exact field identically zero (a gas at rest)
        return math.nan


# ---------------------------------------------------------------------------------------------
# figures


def _axis_label(d):
    return f"{'xyz'[d]} [m]"


def _title(result, panel):
    where = "" if panel["z"] is None else f", slice z = {panel['z']:.4g} m"
    return f"{result.method}, t = {panel['t'] * 1e3:.4g} ms{where}"


def _edges(a):
    """Outer edges of pixels centred on the sample coordinates `a`."""
    half = 0.5 * (a[-1] - a[0]) / (len(a) - 1) if len(a) > 1 else 0.5
    return a[0] - half, a[-1] + half


def _images(fig, axs, result, panel, no_exact, caxes=None):
    """Three images of one snapshot (field, exact, difference); the artists drawn. `caxes`:
    fixed axes for the colour bars (an animation redraws into the same places)."""
    ext = [e for a in panel["axes"] for e in _edges(a)]
    vmax = float(np.max(np.abs(panel["field"])))
    if panel["exact"] is not None:
        vmax = max(vmax, float(np.max(np.abs(panel["exact"]))))
    vmax = vmax or 1.0
    arts = []
    titles = [_title(result, panel), "exact", "field - exact"]
    data = [panel["field"], panel["exact"], panel["diff"]]
    for k, (ax, arr, title) in enumerate(zip(axs, data, titles)):
        if arr is None:
            ax.text(0.5, 0.5, f"no exact solution:\n{no_exact}", ha="center", va="center",
                    wrap=True, fontsize=7, transform=ax.transAxes)
            ax.set_axis_off()
            arts.append(None)
            continue
        lim = vmax if k < 2 else (float(np.max(np.abs(arr))) or 1.0)
        im = ax.imshow(arr.T, origin="lower", extent=ext, cmap="RdBu_r", vmin=-lim, vmax=lim,
                       interpolation="nearest", aspect="equal")
        cb = (fig.colorbar(im, ax=ax, shrink=0.85) if caxes is None
              else fig.colorbar(im, cax=caxes[k]))
        cb.set_label(PA if k < 2 else f"difference {PA}")
        if k == 2:
            title += f" (rel. L2 {_rel_l2(panel):.3g})"
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(_axis_label(panel["dims"][0]))
        ax.set_ylabel(_axis_label(panel["dims"][1]))
        arts.append(im)
    return arts


def _lines(axs, result, panel):
    """A 1-D snapshot: field and exact on one axes, their difference below; the lines drawn."""
    x = panel["axes"][0]
    top, bottom = axs
    arts = [top.plot(x, panel["field"], label=result.method)[0]]
    if panel["exact"] is not None:
        arts.append(top.plot(x, panel["exact"], "k--", lw=1, label="exact")[0])
        arts.append(bottom.plot(x, panel["diff"], color="C3",
                                label=f"{result.method} - exact "
                                      f"(rel. L2 {_rel_l2(panel):.3g})")[0])
        bottom.legend(fontsize=7)
    else:
        bottom.text(0.5, 0.5, "no exact solution", ha="center", va="center",
                    transform=bottom.transAxes)
    top.set_title(_title(result, panel), fontsize=9)
    top.legend(fontsize=7)
    top.set_ylabel(PA)
    bottom.set_ylabel(f"difference {PA}")
    bottom.set_xlabel(_axis_label(0))
    return arts


def fields_figure(result, scene, panels):
    """One row per snapshot. Returns (figure, drawn arrays per snapshot)."""
    no_exact = exact_or_none(scene)
    n = len(panels)
    if scene.dim == 1:
        fig, axs = plt.subplots(2 * n, 1, figsize=(7, 3.2 * n), squeeze=False,
                                gridspec_kw={"height_ratios": [2, 1] * n})
        drawn = [_lines(axs[2 * i:2 * i + 2, 0], result, p) for i, p in enumerate(panels)]
        drawn = [[ln.get_ydata() for ln in d] for d in drawn]
    else:
        fig, axs = plt.subplots(n, 3, figsize=(14, 4.0 * n), squeeze=False)
        drawn = [_images(fig, axs[i], result, p, no_exact) for i, p in enumerate(panels)]
        drawn = [[None if im is None else np.asarray(im.get_array()).T for im in d]
                 for d in drawn]
    status = result.meta.get("status", "ok")
    fig.suptitle(f"{result.scene}: {result.method} gauge pressure"
                 + ("" if status == "ok" else f" (run status: {status})"), fontsize=11)
    fig.tight_layout()
    return fig, drawn


def rows_shown(n, most=MAX_ROWS):
    """Indices of the snapshots fields.png shows: all of them up to `most`, else `most`
    evenly spread from the first to the last."""
    if n <= most:
        return list(range(n))
    return sorted({int(round(k * (n - 1) / (most - 1))) for k in range(most)})


def probes_figure(result, scene):
    """One axes per probe: the run's history and the exact one. None without probes."""
    df = result.probes
    if df is None or "t" not in df or len(df.columns) < 2:
        return None
    cols = [c for c in df.columns if c != "t"]
    t = df["t"].to_numpy()
    no_exact = exact_or_none(scene)
    fig, axs = plt.subplots(len(cols), 1, figsize=(8, 2.4 * len(cols) + 0.6), squeeze=False,
                            sharex=True)
    t_ex = np.linspace(0.0, float(t.max()) if len(t) else scene.t_end, 501)
    for k, (ax, col) in enumerate(zip(axs[:, 0], cols)):
        where = ""
        if k < len(scene.probes):
            where = " at (" + ", ".join(f"{v:.4g}" for v in scene.probes[k]) + ") m"
        ax.plot(t * 1e3, df[col].to_numpy(), label=f"{result.method}, {col}{where}")
        if no_exact is None and k < len(scene.probes):
            ax.plot(t_ex * 1e3, exact.pressure_history(scene, scene.probes[k], t_ex), "k--",
                    lw=1, label="exact")
        ax.set_ylabel(PA)
        ax.legend(fontsize=7, loc="upper right")
    axs[-1, 0].set_xlabel("t [ms]")
    fig.suptitle(f"{result.scene}: {result.method} probe pressure histories", fontsize=11)
    fig.tight_layout()
    return fig


def _units(dim):
    per = {1: " / m^2", 2: " / m", 3: ""}[dim]         # per unit cross-section or depth
    return {"mass": f"kg{per}", "kinetic_energy": f"J{per}", "total_energy": f"J{per}",
            "acoustic_energy": f"J{per}", "wave_energy": f"Pa^2 m^{dim - 2}",
            "energy_half_step": f"J{per}", "piston_work": f"J{per}",
            "energy_injected_bound": f"J{per}", "volume": f"m^{dim}", "max_abs_p": "Pa",
            "max_speed": "m/s", "min_rho": "kg/m^3", "max_rho": "kg/m^3",
            "momentum_x": f"kg m/s{per}", "momentum_y": f"kg m/s{per}",
            "momentum_z": f"kg m/s{per}"}


def diagnostics_figure(result, scene):
    """One axes per diagnostics column over time. None without diagnostics."""
    df = result.diagnostics
    if df is None or "t" not in df:
        return None
    cols = [c for c in df.columns if c not in ("t", "step") and df[c].dtype.kind in "biuf"]
    if not cols:
        return None
    units = _units(scene.dim)
    ncol = 2 if len(cols) > 1 else 1
    nrow = math.ceil(len(cols) / ncol)
    fig, axs = plt.subplots(nrow, ncol, figsize=(6 * ncol, 2.6 * nrow + 0.6), squeeze=False)
    t = df["t"].to_numpy() * 1e3
    for ax, col in zip(axs.ravel(), cols):
        ax.plot(t, df[col].to_numpy(), marker="." if len(t) < 50 else None,
                label=f"{result.method}: {col}")
        ax.set_ylabel(f"{col} [{units.get(col, 'as the method writes it')}]", fontsize=8)
        ax.set_xlabel("t [ms]")
        ax.legend(fontsize=7)
    for ax in axs.ravel()[len(cols):]:
        ax.set_axis_off()
    fig.suptitle(f"{result.scene}: {result.method} diagnostics", fontsize=11)
    fig.tight_layout()
    return fig


def animate_fields(result, scene, panels, path):
    """The fields over the snapshots as an animation; MP4 where ffmpeg is available, else GIF.
    Returns the path written."""
    from matplotlib import animation
    mp4 = animation.writers.is_available("ffmpeg")
    path = Path(path).with_suffix(".mp4" if mp4 else ".gif")
    no_exact = exact_or_none(scene)
    caxes = None
    if scene.dim == 1:
        fig, axs = plt.subplots(2, 1, figsize=(7, 4.5), gridspec_kw={"height_ratios": [2, 1]})
    else:
        # image, its colour bar, room for the bar's label and the next image's y label
        fig, grid = plt.subplots(1, 9, figsize=(15, 4.4),
                                 gridspec_kw={"width_ratios": [1, 0.05, 0.3] * 3})
        axs, caxes = grid[0::3], grid[1::3]
        for spacer in grid[2::3]:
            spacer.set_axis_off()

    def frame(i):
        for ax in np.ravel(axs):
            ax.clear()
        if scene.dim == 1:
            _lines(axs, result, panels[i])
        else:
            for cax in caxes:
                cax.clear()
            _images(fig, axs, result, panels[i], no_exact, caxes)
        return []

    fig.subplots_adjust(left=0.05, right=0.97, wspace=0.1, bottom=0.14, top=0.9)
    anim = animation.FuncAnimation(fig, frame, frames=len(panels), blit=False)
    writer = animation.FFMpegWriter(fps=2) if mp4 else animation.PillowWriter(fps=2)
    tmp = path.with_name(f".{path.name}.tmp{path.suffix}")
    try:
        anim.save(tmp, writer=writer, dpi=80)
        tmp.replace(path)
    finally:
        if tmp.exists():
            tmp.unlink()
        plt.close(fig)
    return path


# ---------------------------------------------------------------------------------------------
# the command


def _save(fig, path):
    from ..result import atomic_write
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=DPI, format="png"))
    plt.close(fig)
    return path


def plot_run(run_dir, out_dir=None, animate=False):
    """Write fields.png, probes.png, diagnostics.png (and fields.gif / .mp4 with `animate`)
    of run directory `run_dir` into `out_dir` (default RUN_DIR/plots). Returns a dict: `files`
    (paths written), `panels` (per snapshot: `field_panel`), `shown` (the snapshots
    fields.png shows), `drawn` (per row shown, the arrays the figure shows: field, exact,
    difference; for 1-D the line data)."""
    result, scene = open_run(run_dir)
    out = Path(run_dir) / "plots" if out_dir is None else Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)       # tight_layout and the like
        panels = [field_panel(result, scene, s) for s in result.snapshots]
        shown = rows_shown(len(panels))
        fig, drawn = fields_figure(result, scene, [panels[i] for i in shown])
        files = [_save(fig, out / "fields.png")]
        for name, make in (("probes", probes_figure), ("diagnostics", diagnostics_figure)):
            fig = make(result, scene)
            if fig is not None:
                files.append(_save(fig, out / f"{name}.png"))
        if animate:
            files.append(animate_fields(result, scene, panels, out / "fields"))
    return {"files": files, "panels": panels, "shown": shown, "drawn": drawn,
            "result": result, "scene": scene}


def error_lines(panels):
    """One line per snapshot: its relative L2 error against the exact solution."""
    lines = []
    for p in panels:
        if p["exact"] is not None:
            lines.append(f"t = {p['t'] * 1e3:.4g} ms: relative L2 error against the exact "
                         f"solution {_rel_l2(p):.3g}")
    return lines
