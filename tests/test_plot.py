"""Figures (--plot) drawn for real: every kind rendered to a file and its artists checked; and
the progress bar."""

from __future__ import annotations

import io
import struct
import subprocess
import sys

import numpy as np
import pytest

from slameval import ape
from slameval.core.errors import SlamevalError
from slameval.metrics.relative import rpe
from slameval.synthetic import make_pair

mpl = pytest.importorskip("matplotlib")

from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from slameval.formats import read_trajectory  # noqa: E402
from slameval.output import figures as plot  # noqa: E402
from slameval.output import progress, trajectory_panel, view  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::slameval.core.errors.SlamevalWarning")  # fr2's repeated stamp


def png_size(path) -> tuple[int, int]:
    data = open(path, "rb").read(32)
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG file"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def axes_by_label(fig, label):
    found = [ax for ax in fig.axes if ax.get_label() == label]
    assert len(found) == 1, f"expected one axes {label!r}, found {[a.get_label() for a in fig.axes]}"
    return found[0]


def by_gid(ax, kind, gid):
    children = ax.lines if kind is Line2D else ax.collections
    return [a for a in children if isinstance(a, kind) and a.get_gid() == gid]


@pytest.fixture(scope="module")
def pair():
    return make_pair(3000, seed=1)


@pytest.fixture(scope="module")
def ape_result(pair):
    ref, est, _ = pair
    return ape(ref, est, align="se3")


@pytest.fixture(scope="module")
def ape_two(pair):
    ref, est, _ = pair
    _, est2, _ = make_pair(3000, seed=2, noise_m=0.03)
    return [(ape(ref, est, align="se3"), {"path": "runs/a/est.txt"}),
            (ape(ref, est2, align="se3"), {"path": "runs/b/orb.txt"})]


# --------------------------------------------------------------------------- ape


def test_ape_png_has_its_pixel_size_and_the_expected_artists(tmp_path, ape_result):
    out = tmp_path / "ape.png"
    fig = plot.plot_results([(ape_result, {"path": "data/est.txt"})], str(out))
    assert out.stat().st_size > 20_000
    w, h = plot.figure_size("ape")
    assert png_size(out) == (int(w * plot.DPI), int(h * plot.DPI)) == (1400, 1200)

    traj = axes_by_label(fig, "trajectory")
    assert len(by_gid(traj, Line2D, "ref")) == 1
    est = by_gid(traj, LineCollection, "est:0")
    assert len(est) == 1, "one LineCollection for the colour-mapped estimate, not a call per segment"
    lc = est[0]
    assert lc.colorbar is not None and "APE translation (m)" in lc.colorbar.ax.get_ylabel()
    assert lc.get_clim() == (ape_result.stats.min, ape_result.stats.max)
    vectors = by_gid(traj, LineCollection, "error-vectors")
    assert len(vectors) == 1 and 2 <= len(vectors[0].get_segments()) <= trajectory_panel.MAX_ERROR_VECTORS
    assert len(by_gid(traj, Line2D, "start")) == 1 and len(by_gid(traj, Line2D, "end")) == 1
    assert traj.get_aspect() == 1.0, "equal axis scale"
    assert traj.get_xlabel() == "x (m)" and traj.get_ylabel() == "y (m)"
    assert "APE translation (m)" in fig.get_suptitle() and "SE(3) Umeyama alignment" in fig.get_suptitle()
    assert "est.txt" in fig.get_suptitle()

    err = axes_by_label(fig, "errors")
    (curve,) = by_gid(err, Line2D, "error:0")
    assert len(curve.get_xdata()) == len(ape_result.errors)  # 3000 < 20k: not decimated
    np.testing.assert_array_equal(np.sort(curve.get_ydata()), np.sort(ape_result.errors))
    for name in ("rmse", "median", "mean"):
        (line,) = by_gid(err, Line2D, f"{name}:0")
        assert line.get_ydata()[0] == getattr(ape_result.stats, name)
    assert err.get_xlabel() == "time (s)" and err.get_ylabel() == "error (m)"

    hist = axes_by_label(fig, "histogram")
    (stairs,) = [p for p in hist.patches if p.get_gid() == "hist:0"]
    assert int(stairs.get_data().values.sum()) == len(ape_result.errors)
    box = axes_by_label(fig, "box")
    assert len([p for p in box.patches]) == 1  # one box


@pytest.mark.parametrize("x_axis, label", [("distance", "distance travelled (m)"), ("index", "pose index")])
def test_ape_error_axis_by_distance_or_index(ape_result, x_axis, label):
    fig = plot.make_figure([(ape_result, {"path": "e.txt"})], x_axis=x_axis)
    err = axes_by_label(fig, "errors")
    (curve,) = by_gid(err, Line2D, "error:0")
    x = curve.get_xdata()
    if x_axis == "index":
        np.testing.assert_array_equal(x, np.arange(len(ape_result.errors)))
    else:
        assert x[0] == 0 and x[-1] == pytest.approx(ape_result.path_length)
    assert err.get_xlabel() == label


def test_several_estimates_one_figure_a_panel_each_on_one_colour_scale(tmp_path, ape_two):
    out = tmp_path / "two.svg"
    fig = plot.plot_results(ape_two, str(out))
    text = out.read_text()
    assert text.lstrip().startswith("<?xml") and "<svg" in text
    panels = [axes_by_label(fig, f"trajectory:{i}") for i in range(2)]
    lcs = [by_gid(ax, LineCollection, f"est:{i}") for i, ax in enumerate(panels)]
    assert all(len(x) == 1 for x in lcs), "each estimate coloured by its error in its own panel"
    assert lcs[0][0].norm is lcs[1][0].norm, "one colour scale"
    assert len([x for x in lcs if x[0].colorbar is not None]) == 1, "one colorbar"
    assert [ax.get_title() for ax in panels] == ["xy: est.txt", "xy: orb.txt"]
    legend = [t.get_text() for t in panels[0].get_legend().get_texts()]
    assert "est.txt" in legend and "reference" in legend
    err = axes_by_label(fig, "errors")
    assert len(by_gid(err, Line2D, "error:0")) == 1 and len(by_gid(err, Line2D, "error:1")) == 1
    assert len(axes_by_label(fig, "box").patches) == 2
    assert "2 estimates" in fig.get_suptitle()


def test_same_file_names_are_told_apart_by_path():
    assert view.labels_for(["a/est.txt", "b/est.txt", "c/x.txt"]) == ["a/est.txt", "b/est.txt", "x.txt"]


def test_3d_mode_pdf(tmp_path, ape_result):
    from mpl_toolkits.mplot3d import Axes3D
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    out = tmp_path / "ape3d.pdf"
    fig = plot.plot_results([(ape_result, {"path": "e.txt"})], str(out), mode="xyz")
    assert out.read_bytes()[:5] == b"%PDF-" and out.stat().st_size > 10_000
    traj = axes_by_label(fig, "trajectory")
    assert isinstance(traj, Axes3D)
    assert [c for c in traj.collections if isinstance(c, Line3DCollection) and c.get_gid() == "est:0"]
    assert traj.get_zlabel() == "z (m)"
    lo, hi = traj.get_xlim(), traj.get_zlim()
    assert lo[1] - lo[0] == pytest.approx(hi[1] - hi[0]), "equal scale on every axis"


@pytest.mark.parametrize("mode", ["xz", "yz"])
def test_2d_projections(ape_result, mode):
    fig = plot.make_figure([(ape_result, {"path": "e.txt"})], mode=mode)
    traj = axes_by_label(fig, "trajectory")
    assert traj.get_xlabel() == f"{mode[0]} (m)" and traj.get_ylabel() == f"{mode[1]} (m)"
    seg = by_gid(traj, LineCollection, "est:0")[0].get_segments()
    a, b = trajectory_panel.AXES[mode[0]], trajectory_panel.AXES[mode[1]]
    assert seg[0][0][0] == ape_result.est_aligned.positions[0, a]
    assert seg[0][0][1] == ape_result.est_aligned.positions[0, b]


def test_auto_mode_picks_the_plane_the_motion_spans():
    flat_xz = np.array([[0, 0, 0], [100, 1, 0], [100, 2, 300], [0, 1, 300]], dtype=float)
    assert view.best_plane(flat_xz) == "xz"
    assert view.best_plane(flat_xz[:, [0, 2, 1]]) == "xy"
    assert view.best_plane(flat_xz[:, [1, 0, 2]]) == "yz"


# --------------------------------------------------------------------------- rpe, kitti, rel


def test_rpe_figure_has_boxes_against_delta(tmp_path, pair):
    ref, est, _ = pair
    res = rpe(ref, est, delta=2, delta_unit="m", align="se3")
    out = tmp_path / "rpe.png"
    fig = plot.plot_results([(res, {"path": "e.txt"})], str(out), x_axis="distance")
    assert png_size(out) == (1400, 1200), "a third row: the relative error per axis"
    traj = axes_by_label(fig, "trajectory")
    # the relative errors sit on the reference at each pair's start; no line joins the two frames
    (dots,) = [c for c in traj.collections if c.get_gid() == "est:0"]
    assert dots.colorbar is not None
    first = np.sort(res.first)
    np.testing.assert_allclose(dots.get_offsets(), res.ref.positions[first][:, :2])
    np.testing.assert_array_equal(np.sort(dots.get_array()), np.sort(res.errors))
    assert by_gid(traj, LineCollection, "error-vectors") == []
    (start,), (end,) = by_gid(traj, Line2D, "start"), by_gid(traj, Line2D, "end")
    assert len(start.get_xdata()) == 1 and len(end.get_xdata()) == 1, "one start and one end marker"
    assert start.get_xdata()[0] == res.ref.positions[0, 0]
    err = axes_by_label(fig, "errors")
    (curve,) = by_gid(err, Line2D, "error:0")
    assert len(curve.get_ydata()) == len(res.errors)
    by_delta = axes_by_label(fig, "by-delta")
    assert [t.get_text() for t in by_delta.get_xticklabels()] == ["2 m"]
    assert len(by_delta.patches) == 1
    assert "RPE translation (m), delta 2 m" in fig.get_suptitle()


def test_kitti_figure(tmp_path, synthetic):
    from slameval.metrics.kitti import kitti_odometry

    gt = read_trajectory(synthetic("kitti_groundtruth.txt"))
    est = read_trajectory(synthetic("kitti_estimate.txt"))
    res = kitti_odometry(gt, est)
    out = tmp_path / "kitti.png"
    fig = plot.plot_results([(res, {"path": "kitti_estimate.txt"})], str(out), mode="auto")
    assert png_size(out) == (1400, 800) and out.stat().st_size > 30_000
    traj = axes_by_label(fig, "trajectory")
    assert traj.get_ylabel() == "z (m)", "KITTI's camera frame drives in x-z"
    assert by_gid(traj, LineCollection, "est:0")[0].colorbar is not None
    (lt,) = by_gid(axes_by_label(fig, "length-t"), Line2D, "length-t:0")
    np.testing.assert_array_equal(lt.get_xdata(), [g.key for g in res.lengths])
    np.testing.assert_array_equal(lt.get_ydata(), [g.t_err_pct for g in res.lengths])
    (lr,) = by_gid(axes_by_label(fig, "length-r"), Line2D, "length-r:0")
    np.testing.assert_array_equal(lr.get_ydata(), [g.r_err_deg_per_100m for g in res.lengths])
    (st,) = by_gid(axes_by_label(fig, "speed-t"), Line2D, "speed-t:0")
    assert len(st.get_xdata()) == len(res.speeds)
    box = axes_by_label(fig, "by-length")
    assert [t.get_text() for t in box.get_xticklabels()] == ["100", "200", "300", "400", "500", "600", "700", "800"]
    assert len(box.patches) == 8


def test_rel_figure(tmp_path, synthetic):
    from slameval.metrics.subtrajectory import rel

    ref = read_trajectory(synthetic("tum_groundtruth.txt"))
    est = read_trajectory(synthetic("tum_estimate.txt"))
    res = rel(ref, est, align="se3")
    out = tmp_path / "rel.png"
    fig = plot.plot_results([(res, {"path": "tum_estimate.txt"})], str(out))
    assert png_size(out) == (1400, 800)
    traj = axes_by_label(fig, "trajectory")
    assert by_gid(traj, LineCollection, "est:0")[0].colorbar is not None
    for name, _ in view.REL_ERRORS:
        ax = axes_by_label(fig, f"by-length:{name}")
        assert len(ax.patches) == len(res.lengths)
        assert [t.get_text() for t in ax.get_xticklabels()] == [f"{x.length:g}" for x in res.lengths]


# --------------------------------------------------------------------------- decimation


def test_decimation_keeps_extremes_and_changes_no_number():
    rng = np.random.default_rng(0)
    v = rng.normal(size=100_000)
    v[12345], v[67890] = 50.0, -50.0
    k = view.decimate_indices(v, 20_000)
    assert len(k) <= 20_001 and np.all(np.diff(k) > 0)
    assert {0, 99_999, 12345, 67890} <= set(k.tolist())
    for a in range(0, 100_000, 10_000):  # every stretch keeps its own min and max
        seg = v[a:a + 10_000]
        kk = k[(k >= a) & (k < a + 10_000)]
        assert v[kk].max() == seg.max() and v[kk].min() == seg.min()
    assert len(view.decimate_indices(v[:500])) == 500


def test_100k_pose_figure_is_decimated_for_display(tmp_path):
    # its speed is measured by the speed scripts (perf/), not asserted here
    ref, est, _ = make_pair(100_000, seed=3)
    res = ape(ref, est, align="se3")
    out = tmp_path / "big.png"
    fig = plot.plot_results([(res, {"path": "e.txt"})], str(out))
    assert png_size(out) == (1400, 1200)
    traj = axes_by_label(fig, "trajectory")
    (lc,) = by_gid(traj, LineCollection, "est:0")
    assert len(lc.get_segments()) <= view.MAX_DISPLAY_POINTS
    assert lc.get_clim() == (res.stats.min, res.stats.max), "the colour scale spans every value"
    err = axes_by_label(fig, "errors")
    (curve,) = by_gid(err, Line2D, "error:0")
    assert curve.get_ydata().max() == res.stats.max and curve.get_ydata().min() == res.stats.min
    (rmse,) = by_gid(err, Line2D, "rmse:0")
    assert rmse.get_ydata()[0] == res.stats.rmse
    hist = axes_by_label(fig, "histogram")
    (stairs,) = [p for p in hist.patches if p.get_gid() == "hist:0"]
    assert int(stairs.get_data().values.sum()) == 100_000, "the histogram counts every value"


# --------------------------------------------------------------------------- errors and the command line


def test_bad_requests_are_one_line_errors(tmp_path, ape_result):
    with pytest.raises(SlamevalError, match="name it .png, .pdf or .svg"):
        plot.plot_results([(ape_result, {"path": "e"})], str(tmp_path / "x.jpg"))
    with pytest.raises(SlamevalError, match="folder does not exist"):
        plot.plot_results([(ape_result, {"path": "e"})], str(tmp_path / "nope" / "x.png"))
    with pytest.raises(SlamevalError, match="plot-mode"):
        plot.make_figure([(ape_result, {"path": "e"})], mode="zz")
    assert not list(tmp_path.iterdir()), "nothing half-written"


def run_cli(*args, cwd=None):
    code = "import sys; from slameval.cli import main; sys.exit(main())"
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True, cwd=cwd)


def test_cli_plot(tmp_path, synthetic):
    out = tmp_path / "tum.png"
    r = run_cli("ape", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), "--align", "se3",
                "--plot", out, "--plot-x", "distance", "-q")
    assert r.returncode == 0, r.stderr
    assert png_size(out) == (1400, 1200)
    assert r.stderr == "", "no progress output when stderr is not a terminal"


def test_matplotlib_is_imported_only_for_a_figure(tmp_path, synthetic):
    code = ("import sys; from slameval.cli import main; main(sys.argv[1:]); "
            "print('MPL', 'matplotlib' in sys.modules, file=sys.stderr)")
    args = ["ape", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), "-q"]
    r = subprocess.run([sys.executable, "-c", code, *args, "--report", str(tmp_path / "r.html")],
                       capture_output=True, text=True)
    assert "MPL False" in r.stderr, r.stderr
    r = subprocess.run([sys.executable, "-c", code, *args, "--plot", str(tmp_path / "p.png")],
                       capture_output=True, text=True)
    assert "MPL True" in r.stderr, r.stderr


# --------------------------------------------------------------------------- progress


class Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_draws_on_a_terminal_and_clears_its_line():
    s = Tty()
    with progress.Progress(10, "reading", stream=s, delay=0, interval=0) as bar:
        for _ in range(10):
            bar.update()
        assert "reading" in s.getvalue() and "100%" in s.getvalue()
        assert "#" in bar.line()
    assert s.getvalue().endswith("\r\x1b[K")


def test_progress_is_silent_off_a_terminal_when_quiet_or_quick():
    plain = io.StringIO()
    with progress.Progress(3, "x", stream=plain, delay=0, interval=0) as bar:
        bar.update(3)
    assert plain.getvalue() == ""
    s = Tty()
    with progress.Progress(3, "x", enabled=False, stream=s, delay=0, interval=0) as bar:
        bar.update(3)
    with progress.Progress(3, "x", stream=s) as bar:  # default 1 s delay: quick work prints nothing
        bar.update(3)
    progress.set_quiet(True)
    try:
        with progress.Progress(3, "x", stream=s, delay=0, interval=0) as bar:
            bar.update(3)
    finally:
        progress.set_quiet(False)
    assert s.getvalue() == ""


def test_progress_iterate_and_unknown_total():
    s = Tty()
    assert list(progress.iterate(range(5), "items", stream=s, delay=0, interval=0)) == [0, 1, 2, 3, 4]
    assert "items" in s.getvalue()
    bar = progress.Progress(None, "lines", stream=s, delay=0, interval=0)
    bar.set(1234, label="lines read")
    assert "lines read 1234" in bar.line()
    bar.close()


# --------------------------------------------------------------------------- plots that tell the truth


def _with_gap(traj, lo: int, hi: int):
    keep = np.ones(len(traj), dtype=bool)
    keep[lo:hi] = False
    return traj.subset(keep)


def test_lines_break_at_gaps_longer_than_5_median_periods(pair):
    ref, est, _ = pair  # estimate at 20 Hz: a 10 s hole is 200 periods
    res = ape(ref, _with_gap(est, 1000, 1200), align="se3")
    stamps = res.ref.stamps_ns
    hole = int(np.argmax(np.diff(stamps)))
    fig = plot.make_figure([(res, {"path": "e.txt"})])
    (curve,) = by_gid(axes_by_label(fig, "errors"), Line2D, "error:0")
    y, x = np.asarray(curve.get_ydata()), np.asarray(curve.get_xdata())
    assert np.isnan(y).sum() == 1, "one break, at the one gap"
    k = int(np.flatnonzero(np.isnan(y))[0])
    t = (stamps - res.time_origin_ns) / 1e9  # seconds from the reference's first stamp
    assert x[k - 1] == t[hole] and x[k + 1] == t[hole + 1]
    np.testing.assert_array_equal(y[np.isfinite(y)], res.errors)
    traj = axes_by_label(fig, "trajectory")
    (ref_line,) = by_gid(traj, Line2D, "ref")
    assert np.isnan(ref_line.get_xdata()).sum() == 1
    (lc,) = by_gid(traj, LineCollection, "est:0")
    assert len(lc.get_segments()) == res.ref.positions.shape[0] - 2, "no segment across the gap"
    for name in ("x", "roll"):
        (part,) = by_gid(axes_by_label(fig, "breakdown-position" if name == "x" else "breakdown-rotation"),
                         Line2D, f"{name}:0")
        assert np.isnan(part.get_ydata()).sum() == 1


def test_a_short_irregularity_is_no_gap():
    stamps = np.cumsum(np.r_[0, np.full(50, 100), 400, np.full(50, 100)]).astype(np.int64)
    assert view.gap_starts(stamps).tolist() == []  # 4 periods
    stamps[51:] += 200  # 6 periods
    assert view.gap_starts(stamps).tolist() == [51]


def test_utm_coordinates_are_shown_from_a_stated_origin_without_offset_text(pair):
    from slameval.core.trajectory import Trajectory

    ref, est, _ = pair
    shift = np.array([458_073.4, 5_429_380.2, 162.9])
    moved = [Trajectory(t.positions + shift, t.orientations_xyzw, t.stamps_ns) for t in (ref, est)]
    res = ape(*moved, align="se3")
    origin = view.display_origin(res.ref.positions)
    extent = np.ptp(res.ref.positions, axis=0).max()
    assert 1 < extent <= 10
    assert origin.tolist() == [458_070.0, 5_429_380.0, 160.0]  # the first pose rounded down to 10 m
    fig = plot.make_figure([(res, {"path": "geo.tum"})])
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig).draw()
    traj = axes_by_label(fig, "trajectory")
    assert traj.get_xlabel() == "x \u2212 458070 (m)" and traj.get_ylabel() == "y \u2212 5429380 (m)"
    assert traj.xaxis.get_offset_text().get_text() == "" and traj.yaxis.get_offset_text().get_text() == ""
    (ref_line,) = by_gid(traj, Line2D, "ref")
    assert np.nanmin(ref_line.get_xdata()) == pytest.approx(res.ref.positions[:, 0].min() - 458_070.0)
    # small coordinates stay absolute, as the files give them
    assert view.display_origin(ref.positions).tolist() == [0.0, 0.0, 0.0]
    assert view.origin_note(np.zeros(3)) == "absolute coordinates (m)"


def test_breakdown_of_a_known_error():
    from slameval.core.rotations import axis_quat, quat_multiply
    from slameval.core.trajectory import Trajectory

    ref, _, _ = make_pair(400, seed=4)
    yaw = np.radians(2.0)
    q = quat_multiply(ref.orientations_xyzw, np.tile(axis_quat(2, np.array(yaw)), (len(ref), 1)))
    est = Trajectory(ref.positions + [0.1, -0.2, 0.3], q, ref.stamps_ns)
    res = ape(ref, est)
    parts = res.breakdown()
    np.testing.assert_allclose([parts[k].mean() for k in "xyz"], [0.1, -0.2, 0.3], atol=1e-9)
    np.testing.assert_allclose(parts["yaw"], 2.0, atol=1e-9)  # R_ref^T R_est = Rz(2 deg)
    np.testing.assert_allclose(parts["roll"], 0.0, atol=1e-9)
    np.testing.assert_allclose(parts["pitch"], 0.0, atol=1e-9)
    fig = plot.make_figure([(res, {"path": "e.txt"})])
    (yaw_line,) = by_gid(axes_by_label(fig, "breakdown-rotation"), Line2D, "yaw:0")
    np.testing.assert_allclose(yaw_line.get_ydata(), 2.0, atol=1e-9)


def test_coverage_and_warnings_beside_the_number(pair):
    ref, est, _ = pair
    part = ape(ref, est.subset(slice(0, 1200)), align={"method": "se3", "first": 3})
    assert [w.code for w in part.warnings] == ["alignment_degenerate"]
    note = "coverage 40 %, warning alignment_degenerate"  # 1200 of the estimate's 3000 poses: 40 % of the time
    assert view.result_note(part) == note
    fig = plot.make_figure([(part, {"path": "part.txt"})])
    assert fig.get_suptitle().endswith(f"part.txt ({note})")
    full = ape(ref, est, align="se3")
    fig = plot.make_figure([(full, {"path": "a/e.txt"}), (part, {"path": "b/e.txt"})])
    labels = [t.get_text() for t in axes_by_label(fig, "errors").get_legend().get_texts()]
    assert labels[:2] == ["a/e.txt (coverage 99.9 %)", f"b/e.txt ({note})"]


def test_diagnosed_jumps_are_marked_on_the_trajectory_and_the_error_curve():
    from slameval.synthetic import make_run

    ref, est, truth = make_run("jumps", seed=1)
    res = ape(ref, est, align="se3")
    jumps = res.diagnosis.jumps
    assert len(jumps) == 2 and all(abs(j.stamp_s - s) < 0.1 for j, s in zip(jumps, truth.jump_stamps_s))
    fig = plot.make_figure([(res, {"path": "jumps.txt"})], x_axis="time")
    traj = axes_by_label(fig, "trajectory")
    marks = [a for a in traj.lines if str(a.get_gid()).startswith("jumps:0:")]
    xs = np.sort(np.concatenate([m.get_xdata() for m in marks]))
    np.testing.assert_allclose(xs, np.sort(res.est_aligned.positions[[j.index for j in jumps], 0]))
    assert [t.get_text() for t in traj.texts] == ["J1", "J2"]
    err = axes_by_label(fig, "errors")
    t = (res.ref.stamps_ns - ref.stamps_ns[0]) / 1e9  # seconds from the reference's first stamp
    for k, j in enumerate(jumps):
        assert t[j.index] == pytest.approx(j.t_s, abs=1e-9)
        (line,) = by_gid(err, Line2D, f"jump:0:{k}")
        assert line.get_xdata()[0] == t[j.index]
    fig = plot.make_figure([(res, {"path": "jumps.txt"})], x_axis="distance")
    (line,) = by_gid(axes_by_label(fig, "errors"), Line2D, "jump:0:1")
    assert line.get_xdata()[0] == pytest.approx(res.ref.distances()[jumps[1].index])


def test_the_trend_line_is_the_fit_of_the_drawn_curve_or_not_drawn(ape_result):
    """Over distance, the dashed line is the least-squares line of the error curve drawn there
    (numpy's polyfit of the same points); a weak trend (R^2 < 0.3) draws none; over time, none."""
    ref, est, _ = make_pair(3000, seed=1, drift_m_per_m=0.02)  # the error grows with the distance
    res = ape(ref, est, align="none")
    trend = res.diagnosis.drift.trend
    assert not trend.weak
    fig = plot.make_figure([(res, {"path": "e.txt"})], x_axis="distance")
    err = axes_by_label(fig, "errors")
    (curve,) = by_gid(err, Line2D, "error:0")
    (fit,) = by_gid(err, Line2D, "trend-line:0")
    x = np.asarray(fit.get_xdata(), dtype=float)
    slope, intercept = np.polyfit(res.ref.distances(), res.errors, 1)
    np.testing.assert_allclose(fit.get_ydata(), intercept + slope * x, rtol=1e-9)
    assert trend.slope_m_per_m == pytest.approx(slope, rel=1e-9)
    r = np.corrcoef(res.ref.distances(), res.errors)[0, 1]
    assert trend.r2 == pytest.approx(r * r, rel=1e-9)
    assert fit.get_label() == f"least-squares line {100 * slope:+.2g} m per 100 m (R^2 {r * r:.2f})"
    timed = axes_by_label(plot.make_figure([(res, {"path": "e.txt"})], x_axis="time"), "errors")
    assert not by_gid(timed, Line2D, "trend-line:0")
    assert ape_result.diagnosis.drift.trend.weak  # the plain pair: its error does not grow
    flat = axes_by_label(plot.make_figure([(ape_result, {"path": "e.txt"})], x_axis="distance"), "errors")
    assert not by_gid(flat, Line2D, "trend-line:0")


def test_figures_mark_the_ten_largest_jumps():
    from slameval.core.trajectory import Trajectory

    t = np.arange(6000) / 20.0
    p = np.stack([np.cos(0.02 * t) * 30, np.sin(0.02 * t) * 30, 0.1 * t], axis=1)
    stamps = 10**12 + np.round(t * 1e9).astype(np.int64)
    ref = Trajectory(p, None, stamps)
    rng = np.random.default_rng(3)
    e = p + rng.normal(scale=0.002, size=p.shape)
    sizes = 0.1 + 0.02 * np.arange(14)
    for k, size in enumerate(rng.permutation(sizes)):
        e[200 + 400 * k:, 1] += size
    res = ape(ref, ref.with_poses(e, None), align="none")
    assert len(res.diagnosis.jumps) == 14
    fig = plot.make_figure([(res, {"path": "e.txt"})], x_axis="time")
    marked = [line for line in axes_by_label(fig, "errors").lines if str(line.get_gid()).startswith("jump:0:")]
    assert len(marked) == 10
    big = sorted(res.diagnosis.jumps, key=lambda j: -j.size_m)[:10]
    assert sorted(line.get_xdata()[0] for line in marked) == pytest.approx(sorted(j.t_s for j in big))
    assert [x.get_text() for x in axes_by_label(fig, "trajectory").texts] == [f"J{k}" for k in range(1, 11)]


def test_figures_name_estimates_by_their_label(ape_result):
    from slameval.output.view import views_of

    figs = views_of([(ape_result, {"path": "a.bag", "label": "a.bag:ORB"}), (ape_result, {"path": "a.bag"}),
                     (ape_result, {"path": "a.bag", "label": "a.bag:S-PTAM"})])
    labels = [v.label for v in figs.views]
    assert labels[0] == "a.bag:ORB" and labels[2] == "a.bag:S-PTAM" and labels[1] not in labels[::2]
