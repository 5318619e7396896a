"""Looking at a run: the VTKHDF file read back (h5py; VTK's own reader where `vtk` is
importable) and `sphbench plot`'s panels against the snapshots and the exact solution.

One small SPH run and one FDTD run of a 2-D pulse in a 36 mm box (the Gaussian 1e-16 of its
peak at the walls, so the exact mode series converges in a few dozen modes), with the SPH
variant of tests/test_sampling.py (spacing 1 mm, h = 1.3 mm, three fixed layers; 40 steps),
made through the CLI with --vtk, serve most tests of this file; the 1-D cases use the fake
method, the 3-D one the exact method."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import fake_method as fake
from sphbench import cli, exact, metrics
from sphbench.result import load_result
from sphbench.sampling import sample_pressure
from sphbench.view import plot_run as P
from sphbench.view.rundir import open_run

BOX = """
[scene]
name = "box"
dim = 2
[domain]
lower = [0.0, 0.0]
upper = [0.036, 0.036]
[medium]
gamma = 1.4
rho0 = 1.0
u0 = 253300.0
[initial]
profile = "gaussian_pressure"
amplitude = 50.0
center = [0.018, 0.018]
width = 0.003
[walls]
x_lower = "rigid"
x_upper = "rigid"
y_lower = "rigid"
y_upper = "rigid"
[time]
end = 2.0e-5
[record]
snapshots = [1.0e-5, 2.0e-5]
probes = [[0.018, 0.018], [0.024, 0.018]]
"""
SPH = ["--set", "sph.spacing=1e-3", "--set", "sph.h=1.3e-3", "--set", "sph.dt=5e-7",
       "--set", 'sph.boundary="fixed_layers"', "--set", "sph.fixed_layers=3"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("view")
    scene = tmp / "box.toml"
    scene.write_text(BOX)
    out = {}
    for method, sets in (("sph", SPH), ("fdtd", ["--set", "fdtd.dx=1e-3"])):
        out[method] = tmp / method
        assert cli.main(["run", str(scene), "--method", method, *sets, "--out",
                         str(out[method]), "--no-progress", "--vtk"]) == 0
    return out


def _h5(path):
    h5py = pytest.importorskip("h5py")
    return h5py.File(path, "r")


def _text(attr):
    return attr.decode() if isinstance(attr, bytes) else str(attr)


# ---------------------------------------------------------------------------------------------
# VTKHDF


def test_sph_particles_read_back_as_temporal_polydata(runs):
    res = load_result(runs["sph"])
    with _h5(runs["sph"] / "run.vtkhdf") as f:
        root = f["VTKHDF"]
        assert _text(root.attrs["Type"]) == "PolyData" and list(root.attrs["Version"]) == [2, 0]
        steps = root["Steps"]
        assert steps.attrs["NSteps"] == len(res.snapshots) == 2
        np.testing.assert_array_equal(steps["Values"][:], [s.t for s in res.snapshots])
        for k, snap in enumerate(res.snapshots):
            n, start = len(snap.x), int(steps["PointOffsets"][k])
            assert root["NumberOfPoints"][k] == n and start == k * n
            sl = slice(start, start + n)
            # positions, padded with z = 0; every field of the particles
            np.testing.assert_array_equal(root["Points"][sl, :2], snap.x)
            assert not np.any(root["Points"][sl, 2])
            pdata = root["PointData"]
            np.testing.assert_array_equal(pdata["p"][sl], snap.p)
            np.testing.assert_array_equal(pdata["velocity"][sl, :2], snap.v)
            for key in ("rho", "u", "kind", "m"):
                np.testing.assert_array_equal(pdata[key][sl], snap.extra[key])
            assert int(steps["PointDataOffsets"]["p"][k]) == start
            # one vertex cell per particle, numbered within its step
            vert = root["Vertices"]
            assert vert["NumberOfCells"][k] == n == vert["NumberOfConnectivityIds"][k]
            c0, i0 = steps["CellOffsets"][k], steps["ConnectivityIdOffsets"][k]
            assert list(c0) == list(i0) == [start, 0, 0, 0]
            np.testing.assert_array_equal(vert["Connectivity"][i0[0]:i0[0] + n], np.arange(n))
            np.testing.assert_array_equal(vert["Offsets"][start + k:start + k + n + 1],
                                          np.arange(n + 1))
        assert 0 < np.sum(pdata["kind"][:n] == 1) < n          # fixed layers are there
        # sphbench's own metadata beside /VTKHDF: meta.json and scene.json as written
        meta = json.loads(_text(f["sphbench"].attrs["meta_json"]))
        assert meta == json.loads((runs["sph"] / "meta.json").read_text())
        scene = json.loads(_text(f["sphbench"].attrs["scene_json"]))
        assert scene["table"]["initial"]["width"] == 0.003
        np.testing.assert_array_equal(f["sphbench/probes/p_probe0"][:], res.probes["p_probe0"])
        np.testing.assert_array_equal(f["sphbench/diagnostics/kinetic_energy"][:],
                                      res.diagnostics["kinetic_energy"])


def test_grid_run_reads_back_as_temporal_imagedata(runs):
    res = load_result(runs["fdtd"])
    with _h5(runs["fdtd"] / "run.vtkhdf") as f:
        root = f["VTKHDF"]
        assert _text(root.attrs["Type"]) == "ImageData"
        ext, origin = root.attrs["WholeExtent"], root.attrs["Origin"]
        spacing = root.attrs["Spacing"]
        assert list(ext) == [0, 36, 0, 36, 0, 0]            # FDTD nodes, dx = 1 mm
        np.testing.assert_allclose(spacing[:2], 1e-3, rtol=1e-12)
        np.testing.assert_array_equal(root["Steps"]["Values"][:], [s.t for s in res.snapshots])
        p, v = root["PointData"]["p"][:], root["PointData"]["velocity"][:]
        assert p.shape == (2, 37, 37) and v.shape == (2, 37, 37, 3)     # (time, y, x)
        for k, snap in enumerate(res.snapshots):
            # each sample point found at its (i, j) from Origin and Spacing
            ij = np.rint((snap.x - origin[:2]) / spacing[:2]).astype(int)
            np.testing.assert_allclose(origin[:2] + ij * spacing[:2], snap.x, atol=1e-15)
            np.testing.assert_array_equal(p[k, ij[:, 1], ij[:, 0]], snap.p)
            np.testing.assert_array_equal(v[k, ij[:, 1], ij[:, 0], :2], snap.v)


def test_vtk_reader_opens_the_file_as_written(runs):
    """VTK's own reader (ParaView's) sees the same points, fields and times."""
    pytest.importorskip("vtkmodules.vtkIOHDF")
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOHDF import vtkHDFReader
    for method in ("sph", "fdtd"):
        res = load_result(runs[method])
        reader = vtkHDFReader()
        reader.SetFileName(str(runs[method] / "run.vtkhdf"))
        reader.UpdateInformation()
        assert reader.GetNumberOfSteps() == len(res.snapshots)
        for k, snap in enumerate(res.snapshots):
            reader.SetStep(k)
            reader.Update()
            out = reader.GetOutput()
            pts = np.array([out.GetPoint(i) for i in range(out.GetNumberOfPoints())])
            p = vtk_to_numpy(out.GetPointData().GetArray("p"))
            # same set of (point, value) pairs, whatever order the reader gives
            a = np.lexsort(pts[:, :2].T[::-1])
            b = np.lexsort(snap.x.T[::-1])
            np.testing.assert_allclose(pts[a, :2], snap.x[b], atol=1e-15)
            np.testing.assert_array_equal(p[a], snap.p[b])


def test_export_writes_elsewhere_and_atomically(runs, tmp_path, capsys):
    target = tmp_path / "copy.vtkhdf"
    assert cli.main(["export", str(runs["fdtd"]), "--out", str(target)]) == 0
    assert str(target) in capsys.readouterr().out
    assert [p.name for p in tmp_path.iterdir()] == ["copy.vtkhdf"]     # no temporary left
    with _h5(target) as a, _h5(runs["fdtd"] / "run.vtkhdf") as b:
        np.testing.assert_array_equal(a["VTKHDF/PointData/p"][:], b["VTKHDF/PointData/p"][:])


# ---------------------------------------------------------------------------------------------
# plot


def test_plot_sph_panels_are_the_field_the_exact_solution_and_their_difference(runs, tmp_path):
    out = P.plot_run(runs["sph"], tmp_path)
    assert sorted(p.name for p in out["files"]) == ["diagnostics.png", "fields.png",
                                                    "probes.png"]
    _png_ok(tmp_path / "fields.png", min_w=1200, min_h=700)
    res, scene = out["result"], out["scene"]
    for snap, panel, drawn in zip(res.snapshots, out["panels"], out["drawn"]):
        field, ex, diff = drawn
        pts = panel["points"]
        assert field.shape == (72, 72)                     # two points per particle spacing
        # what is drawn: Shepard samples of the snapshot, the exact series, their difference
        np.testing.assert_array_equal(field.ravel(), sample_pressure(res, snap, pts, scene))
        want = exact.pressure(scene, pts, snap.t).reshape(field.shape)
        np.testing.assert_allclose(ex, want, rtol=0, atol=1e-12 * np.abs(want).max())
        np.testing.assert_allclose(diff, field - want, rtol=0, atol=1e-12 * np.abs(want).max())
        # the error shown in the title (and printed by the command) is the analyses' measure
        assert P._rel_l2(panel) == pytest.approx(metrics.rel_l2(field, want), rel=1e-12)
    printed = P.error_lines(out["panels"])
    assert len(printed) == 2 and all(f"{P._rel_l2(p):.3g}" in line
                                     for p, line in zip(out["panels"], printed))


def _drawn(run_dir):
    import matplotlib.pyplot as plt
    res, scene = open_run(run_dir)
    panels = [P.field_panel(res, scene, s) for s in res.snapshots]
    fig, drawn = P.fields_figure(res, scene, panels)
    plt.close(fig)
    return res, scene, panels, drawn


def test_plot_grid_run_draws_the_grid_as_it_is(runs):
    res, scene, panels, drawn = _drawn(runs["fdtd"])
    for snap, (field, ex, diff) in zip(res.snapshots, drawn):
        ij = np.rint(snap.x / 1e-3).astype(int)
        np.testing.assert_array_equal(field[ij[:, 0], ij[:, 1]], snap.p)
        np.testing.assert_allclose(diff, field - ex, atol=1e-12)
        # FDTD at three cells per pulse width against the exact series (measured: 0.098 at
        # 0.01 ms, 0.206 at 0.02 ms)
        assert metrics.rel_l2(field, ex) < 0.25


def test_many_snapshots_show_eight_rows_from_first_to_last():
    assert P.rows_shown(3) == [0, 1, 2]
    assert P.rows_shown(20) == [0, 3, 5, 8, 11, 14, 16, 19]


def test_probe_figure_draws_the_probes_and_the_exact_histories(runs):
    res, scene = open_run(runs["fdtd"])
    fig = P.probes_figure(res, scene)
    lines = fig.axes[0].get_lines()
    assert [ln.get_label().split(",")[0] for ln in lines] == ["fdtd", "exact"]
    np.testing.assert_array_equal(lines[0].get_ydata(), res.probes["p_probe0"])
    # probe 0 sits on the pulse centre: the exact history starts at the amplitude, 50 Pa
    assert lines[1].get_ydata()[0] == pytest.approx(50.0, rel=1e-9)
    assert fig.axes[0].get_ylabel() == "p - p0 [Pa]" and "[ms]" in fig.axes[-1].get_xlabel()
    fig = P.diagnostics_figure(res, scene)
    energy = [ax for ax in fig.axes if ax.get_ylabel() == "acoustic_energy [J / m]"]
    np.testing.assert_array_equal(energy[0].get_lines()[0].get_ydata(),
                                  res.diagnostics["acoustic_energy"])


def _png_ok(path, min_w, min_h):
    from PIL import Image
    with Image.open(path) as im:
        assert im.format == "PNG" and im.size[0] >= min_w and im.size[1] >= min_h
        # not blank: a figure has many colours
        assert len(im.convert("RGB").getcolors(maxcolors=1 << 20) or []) > 50


@pytest.fixture
def fake_run(monkeypatch, tmp_path):
    fake.cli_workspace(monkeypatch, tmp_path)
    assert cli.main(["run", "scenes/tiny.toml", "--method", "fake", "--set", "fake.h=1e-3",
                     "--out", "run", "--no-progress"]) == 0
    return tmp_path / "run"


def test_plot_1d_draws_lines_and_animates(fake_run, capsys):
    assert cli.main(["plot", str(fake_run), "--animate"]) == 0
    printed = [ln for ln in capsys.readouterr().out.splitlines()
               if ln.endswith((".png", ".gif", ".mp4"))]
    names = sorted(Path(p).name for p in printed)
    assert names[:2] == ["fields.gif", "fields.png"] or names[:2] == ["fields.mp4", "fields.png"]
    res, _, _, drawn = _drawn(fake_run)
    for snap, (field, ex, diff) in zip(res.snapshots, drawn):
        # a gas at rest: the exact field is zero and the difference is the field itself
        np.testing.assert_array_equal(field, snap.p)
        assert not np.any(ex) and np.array_equal(diff, snap.p)
    anim = next(Path(p) for p in printed if "fields." in p and not p.endswith(".png"))
    if anim.suffix == ".gif":
        from PIL import Image
        with Image.open(anim) as im:
            assert im.n_frames == len(res.snapshots) == 2


def test_plot_3d_is_the_mid_plane_of_the_grid(tmp_path):
    """A 3-D run is drawn on its grid plane nearest z = (z_lower + z_upper) / 2; the exact
    method's own field there equals the exact solution (the difference panel vanishes)."""
    scene = tmp_path / "box3.toml"
    scene.write_text(BOX.replace('dim = 2', 'dim = 3')
                     .replace("[0.0, 0.0]", "[0.0, 0.0, 0.0]")
                     .replace("[0.036, 0.036]", "[0.036, 0.036, 0.036]")
                     .replace("[0.018, 0.018]", "[0.018, 0.018, 0.018]")
                     .replace('y_upper = "rigid"', 'y_upper = "rigid"\nz_lower = "rigid"\n'
                                                   'z_upper = "rigid"')
                     .replace("probes = [[0.018, 0.018, 0.018], [0.024, 0.018]]",
                              "probes = [[0.018, 0.018, 0.018]]")
                     .replace("[1.0e-5, 2.0e-5]", "[2.0e-5]"))
    out = tmp_path / "run"
    assert cli.main(["run", str(scene), "--method", "exact", "--set", "exact.spacing=3e-3",
                     "--out", str(out), "--no-progress"]) == 0
    res, sc, panels, drawn = _drawn(out)
    (panel,), ((field, ex, diff),) = panels, drawn
    assert field.shape == (12, 12)
    assert abs(panel["z"] - 0.018) == pytest.approx(0.0015, rel=1e-9)   # cell centres
    snap = res.snapshots[0]
    on_plane = np.abs(snap.x[:, 2] - panel["z"]) < 1e-12
    assert on_plane.sum() == 144
    ij = np.rint((snap.x[on_plane, :2] - 0.0015) / 3e-3).astype(int)
    np.testing.assert_array_equal(field[ij[:, 0], ij[:, 1]], snap.p[on_plane])
    assert np.max(np.abs(diff)) < 1e-9 * np.max(np.abs(ex))
    # its VTKHDF image: cell centres, (time, z, y, x)
    assert cli.main(["export", str(out)]) == 0
    with _h5(out / "run.vtkhdf") as f:
        root = f["VTKHDF"]
        np.testing.assert_allclose(root.attrs["Origin"], [0.0015] * 3, rtol=1e-12)
        assert list(root.attrs["WholeExtent"]) == [0, 11] * 3
        p = root["PointData"]["p"][:]
        assert p.shape == (1, 12, 12, 12)
        ijk = np.rint((snap.x - 0.0015) / 3e-3).astype(int)
        np.testing.assert_array_equal(p[0, ijk[:, 2], ijk[:, 1], ijk[:, 0]], snap.p)


def test_1d_grid_run_is_an_image_of_one_row(fake_run, capsys):
    assert cli.main(["export", str(fake_run)]) == 0
    res = load_result(fake_run)
    with _h5(fake_run / "run.vtkhdf") as f:
        root = f["VTKHDF"]
        assert list(root.attrs["WholeExtent"]) == [0, 7, 0, 0, 0, 0]
        p = root["PointData"]["p"][:]
        assert p.shape == (2, 8)                      # (time, x): the axes of one point left out
        np.testing.assert_array_equal(p, [s.p for s in res.snapshots])
    try:
        from vtkmodules.util.numpy_support import vtk_to_numpy
        from vtkmodules.vtkIOHDF import vtkHDFReader
    except ImportError:
        return
    reader = vtkHDFReader()
    reader.SetFileName(str(fake_run / "run.vtkhdf"))
    reader.UpdateInformation()
    for k, snap in enumerate(res.snapshots):
        reader.SetStep(k)
        reader.Update()
        out = reader.GetOutput()
        assert out.GetDimensions() == (8, 1, 1)
        np.testing.assert_array_equal(vtk_to_numpy(out.GetPointData().GetArray("p")), snap.p)


def test_an_unstable_run_can_be_exported_and_plotted(monkeypatch, tmp_path, capsys):
    """The run that stopped is the one to look at: its scene.json is written before it runs,
    its kept snapshots export and plot, and the figure says its status."""
    fake.cli_workspace(monkeypatch, tmp_path)
    fake.CONTROL["unstable_h"] = (1e-3,)          # the guard stops it after one snapshot
    assert cli.main(["run", "scenes/tiny.toml", "--method", "fake", "--set", "fake.h=1e-3",
                     "--out", "run", "--no-progress", "--vtk"]) == 3
    assert cli.main(["export", "run"]) == 0
    with _h5(tmp_path / "run" / "run.vtkhdf") as f:
        assert _text(f["sphbench"].attrs["status"]) == "unstable"
        np.testing.assert_array_equal(f["VTKHDF/Steps/Values"][:], [5e-4])
    res, scene, panels, drawn = _drawn(tmp_path / "run")
    assert len(drawn) == 1 and np.array_equal(drawn[0][0], res.snapshots[0].p)
    assert cli.main(["plot", "run"]) == 0
    assert (tmp_path / "run" / "plots" / "fields.png").is_file()
