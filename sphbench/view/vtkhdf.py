"""One run as one VTKHDF file (HDF5, written with h5py) that ParaView and VTK's vtkHDFReader
open as a time series.

- SPH: temporal PolyData, one part per snapshot: the particles (fluid and fixed) as points, one
  vertex cell each, with point data p (gauge pressure p - p0 [Pa]), rho [kg/m^3], u [J/kg],
  m (mass), kind (0 fluid, 1 fixed) and velocity [m/s] (3 components).
- Grid methods (fdtd nodes, kwave, pypde and exact cell centres): temporal ImageData whose
  points are the method's own sample points, with point data p and velocity (and any other
  per-point array the snapshots hold). Arrays are (time, z, y, x[, component]) without the
  axes of length one: (time, y, x) in 2-D, (time, x) in 1-D, as vtkHDFReader reads them.
- A snapshot set that is not one fixed regular grid falls back to PolyData.
- /sphbench beside /VTKHDF: meta.json and scene.json as text (attributes `meta_json`,
  `scene_json`), method, scene, status, the snapshot times, and the probes and diagnostics
  tables as one dataset per column. Readers of VTKHDF ignore groups outside /VTKHDF.

Coordinates of 1-D and 2-D runs are padded with zeros to three; so is the velocity.
Layout: docs/viewing.md (and the VTKHDF specification).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..result import atomic_write, json_default
from .rundir import open_run, scene_json

VERSION = (2, 0)          # what it uses (temporal PolyData and ImageData) is VTKHDF 2.0
TOPOLOGIES = ("Vertices", "Lines", "Polygons", "Strips")    # the order of CellOffsets columns
FILE_NAME = "run.vtkhdf"


def export_run(run_dir, out=None):
    """Write the VTKHDF file of run directory `run_dir` (default RUN_DIR/run.vtkhdf)."""
    run_dir = Path(run_dir)
    result, _ = open_run(run_dir, need_scene=False)
    out = run_dir / FILE_NAME if out is None else Path(out)
    meta_text = (run_dir / "meta.json").read_text()
    write(result, out, meta_text, scene_json(run_dir))
    return out


def _pad3(a):
    a = np.asarray(a, dtype=float)
    a = a.reshape(len(a), -1)
    return np.hstack([a, np.zeros((len(a), 3 - a.shape[1]))]) if a.shape[1] < 3 else a


def _string_attr(group, name, text):
    """A fixed-length string attribute, as VTK writes Type (ASCII where the text is)."""
    import h5py
    data = text.encode("utf-8")
    kind = "ascii" if data.isascii() else "utf-8"
    group.attrs.create(name, data, dtype=h5py.string_dtype(kind, max(1, len(data))))


def regular_grid(snapshots):
    """(axes, index) if every snapshot samples the same full regular grid with uniform
    spacing along each axis, else None. axes: one coordinate array per axis; index: for each
    sample point, its grid index per axis (a tuple of arrays)."""
    x = np.asarray(snapshots[0].x, dtype=float)
    if any(s.x.shape != x.shape or not np.array_equal(s.x, x) for s in snapshots[1:]):
        return None
    axes = [np.unique(x[:, d]) for d in range(x.shape[1])]
    if int(np.prod([len(a) for a in axes])) != len(x):
        return None
    for a in axes:
        if len(a) > 2:
            dx = np.diff(a)
            if np.max(np.abs(dx - dx.mean())) > 1e-6 * dx.mean():
                return None
    index = tuple(np.searchsorted(a, x[:, d]) for d, a in enumerate(axes))
    return axes, index


def _point_arrays(snap, n):
    """Name -> per-point array (n,) or (n, k) of a snapshot: p, velocity (as v), the extras of
    length n (rho, u, m, kind, p_t...); line samples are not per point and are left out."""
    arrays = {"p": np.asarray(snap.p), "velocity": _pad3(snap.v)}
    for k, a in snap.extra.items():
        a = np.asarray(a)
        if k.startswith("line") or a.ndim == 0 or len(a) != n or a.ndim > 2:
            continue
        arrays[k] = a
    return arrays


def write(result, path, meta_text, scene_text=None):
    """Write `result` (a Result with snapshots) to `path` atomically."""
    import h5py

    grid = None if result.method == "sph" else regular_grid(result.snapshots)

    def writer(tmp):
        with h5py.File(tmp, "w") as f:
            root = f.create_group("VTKHDF")
            root.attrs.create("Version", np.array(VERSION, dtype=np.int64))
            if grid is None:
                _poly_data(root, result.snapshots)
            else:
                _image_data(root, result.snapshots, *grid)
            _sphbench_group(f, result, meta_text, scene_text)
    atomic_write(path, writer)


def _steps(root, snapshots):
    steps = root.create_group("Steps")
    steps.attrs.create("NSteps", np.int64(len(snapshots)))
    steps.create_dataset("Values", data=np.array([s.t for s in snapshots], dtype=float))
    return steps


def _poly_data(root, snapshots):
    _string_attr(root, "Type", "PolyData")
    counts = np.array([len(s.x) for s in snapshots], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    nsteps = len(snapshots)
    root.create_dataset("NumberOfPoints", data=counts)
    root.create_dataset("Points", data=np.concatenate([_pad3(s.x) for s in snapshots]))
    # one vertex cell per point: connectivity 0..n-1 and offsets 0..n within each part
    vert = root.create_group("Vertices")
    vert.create_dataset("NumberOfCells", data=counts)
    vert.create_dataset("NumberOfConnectivityIds", data=counts)
    vert.create_dataset("Connectivity", data=np.concatenate(
        [np.arange(n, dtype=np.int64) for n in counts]))
    vert.create_dataset("Offsets", data=np.concatenate(
        [np.arange(n + 1, dtype=np.int64) for n in counts]))
    for name in TOPOLOGIES[1:]:
        g = root.create_group(name)
        g.create_dataset("NumberOfCells", data=np.zeros(nsteps, dtype=np.int64))
        g.create_dataset("NumberOfConnectivityIds", data=np.zeros(nsteps, dtype=np.int64))
        g.create_dataset("Connectivity", data=np.zeros(0, dtype=np.int64))
        g.create_dataset("Offsets", data=np.zeros(nsteps, dtype=np.int64))
    per_step = [_point_arrays(s, n) for s, n in zip(snapshots, counts)]
    names = [k for k in per_step[0] if all(k in a for a in per_step)]
    pd_group = root.create_group("PointData")
    for k in names:
        pd_group.create_dataset(k, data=np.concatenate([a[k] for a in per_step]))
    steps = _steps(root, snapshots)
    steps.create_dataset("PartOffsets", data=np.arange(nsteps, dtype=np.int64))
    steps.create_dataset("NumberOfParts", data=np.ones(nsteps, dtype=np.int64))
    steps.create_dataset("PointOffsets", data=starts)
    cells = np.zeros((nsteps, len(TOPOLOGIES)), dtype=np.int64)
    cells[:, 0] = starts                      # vertices: n cells and n ids per step
    steps.create_dataset("CellOffsets", data=cells)
    steps.create_dataset("ConnectivityIdOffsets", data=cells)
    offs = steps.create_group("PointDataOffsets")
    for k in names:
        offs.create_dataset(k, data=starts)


def _image_data(root, snapshots, axes, index):
    _string_attr(root, "Type", "ImageData")
    dim = len(axes)
    shape = [len(a) for a in axes] + [1] * (3 - dim)
    origin = [a[0] for a in axes] + [0.0] * (3 - dim)
    spacing = [(a[-1] - a[0]) / (len(a) - 1) if len(a) > 1 else 1.0 for a in axes]
    spacing += [1.0] * (3 - dim)
    root.attrs.create("WholeExtent", np.array([v for n in shape for v in (0, n - 1)],
                                              dtype=np.int64))
    root.attrs.create("Origin", np.array(origin, dtype=float))
    root.attrs.create("Spacing", np.array(spacing, dtype=float))
    root.attrs.create("Direction", np.eye(3).ravel())
    idx = tuple(index) + tuple(np.zeros(len(index[0]), dtype=np.int64)
                               for _ in range(3 - dim))
    n = len(index[0])
    per_step = [_point_arrays(s, n) for s in snapshots]
    names = [k for k in per_step[0] if all(k in a for a in per_step)]
    pd_group = root.create_group("PointData")
    for k in names:
        first = np.asarray(per_step[0][k])
        comps = first.shape[1:]
        out = np.zeros((len(snapshots), shape[2], shape[1], shape[0]) + comps,
                       dtype=first.dtype)
        for s, arrays in enumerate(per_step):
            # (x, y, z) index order of the sample points -> the file's (z, y, x)
            out[(s, idx[2], idx[1], idx[0])] = arrays[k]
        # vtkHDFReader (VTK 9.7) takes the axes of one point out of a temporal image's
        # arrays: a 2-D run is (time, y, x), a 1-D run (time, x); (time, 1, y, x) is misread
        kept = [len(snapshots)] + [n for n in shape[::-1] if n > 1] + list(comps)
        pd_group.create_dataset(k, data=out.reshape(kept))
    _steps(root, snapshots)


def _sphbench_group(f, result, meta_text, scene_text):
    g = f.create_group("sphbench")
    _string_attr(g, "meta_json", meta_text)
    if scene_text is not None:
        _string_attr(g, "scene_json", scene_text)
    _string_attr(g, "settings_json", json.dumps(result.settings, default=json_default))
    for key in ("method", "scene"):
        _string_attr(g, key, str(getattr(result, key)))
    _string_attr(g, "status", str(result.meta.get("status", "")))
    g.create_dataset("times", data=np.array([s.t for s in result.snapshots], dtype=float))
    for name in ("probes", "diagnostics"):
        df = getattr(result, name)
        if df is None:
            continue
        sub = g.create_group(name)
        for col in df.columns:
            values = df[col].to_numpy()
            if values.dtype.kind in "biuf":
                sub.create_dataset(str(col).replace("/", "_"), data=values)
