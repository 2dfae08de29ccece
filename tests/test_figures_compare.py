"""Figures that compare methods (issue 22, point 4): one error colour scale over the estimates
of a figure (and --plot-range), box plots grouped by delta with a box per method, rpe's per-axis
breakdown, the multi-delta title and labels, bench box plots on one scale and grouped by delta,
and ``slameval plot`` picking the plane and drawing the trajectories as read."""

from __future__ import annotations

import numpy as np
import pytest

from slameval import ape, read_trajectory
from slameval.metrics.relative import rpe
from slameval.synthetic import make_pair

pytest.importorskip("matplotlib")

from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from slameval.output import figures as plot  # noqa: E402
from slameval.output.plot_options import TrajectoryPlotOptions
from slameval.output.trajectories import plotted_trajectories, trajectory_figure  # noqa: E402
from test_plot_command import axes, run_cli  # noqa: E402  (tests/test_plot_command.py: one copy)


def artist(ax, kind, gid):
    children = ax.lines if kind is Line2D else ax.collections if kind is not None else ax.patches
    (found,) = [a for a in children if (kind is None or isinstance(a, kind)) and a.get_gid() == gid]
    return found


@pytest.fixture(scope="module")
def pairs():
    ref, est, _ = make_pair(2000, seed=1)
    _, est2, _ = make_pair(2000, seed=2, noise_m=0.03)
    return ref, est, est2


@pytest.fixture(scope="module")
def ape_two(pairs):
    ref, est, est2 = pairs
    return [(ape(ref, est, align="se3"), {"path": "a/est.txt"}), (ape(ref, est2, align="se3"), {"path": "b/orb.txt"})]


def test_two_estimates_share_one_colour_scale_and_one_colorbar(ape_two):
    fig = plot.make_figure(ape_two)
    lo = min(float(r.errors.min()) for r, _ in ape_two)
    hi = max(float(r.errors.max()) for r, _ in ape_two)
    lcs = [artist(axes(fig, f"trajectory:{i}"), LineCollection, f"est:{i}") for i in range(2)]
    assert [lc.get_clim() for lc in lcs] == [(lo, hi), (lo, hi)]
    assert lcs[0].norm is lcs[1].norm, "one normaliser"
    assert len([lc for lc in lcs if lc.colorbar is not None]) == 1, "one colorbar"
    assert axes(fig, "trajectory:0").get_title().endswith("est.txt")
    assert axes(fig, "trajectory:1").get_title().endswith("orb.txt")
    assert "2 estimates" in fig.get_suptitle()


def test_plot_range_fixes_the_scale_of_one_and_of_several(ape_two):
    fig = plot.make_figure(ape_two, plot_range=(0.0, 0.25))
    for i in range(2):
        assert artist(axes(fig, f"trajectory:{i}"), LineCollection, f"est:{i}").get_clim() == (0.0, 0.25)
    fig = plot.make_figure(ape_two[:1], plot_range=(0.01, 0.02))
    assert artist(axes(fig, "trajectory"), LineCollection, "est:0").get_clim() == (0.01, 0.02)


@pytest.mark.parametrize("values, message", [
    (["0", "nan"], "'nan' is not a finite number"), (["2", "1"], "MIN must be below MAX"),
    (["1", "1"], "MIN must be below MAX"), (["a", "1"], "'a' is not a number"),
    (["0", "inf"], "'inf' is not a finite number"), (["0", "1", "--plot-range", "0", "2"], "given twice"),
])
def test_plot_range_refused_exit_2_one_line(synthetic, tmp_path, values, message):
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    r = run_cli("ape", gt, est, "--plot", tmp_path / "x.png", "--plot-range", *values)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("slameval: error: ") and message in lines[0], r.stderr
    assert not (tmp_path / "x.png").exists()


def test_plot_range_on_the_command_line(synthetic, tmp_path):
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    r = run_cli("rpe", gt, est, "--plot", tmp_path / "x.png", "--plot-range", "0", "0.5", "-q")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "x.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def rpe_results(pairs, deltas):
    ref, est, est2 = pairs
    return [(rpe(ref, e, delta=d, delta_unit="m", align="se3"), {"path": p})
            for e, p in ((est, "a/est.txt"), (est2, "b/orb.txt")) for d in deltas]


def test_multi_delta_figure_titled_and_labelled_by_delta(pairs):
    fig = plot.make_figure(rpe_results(pairs, (1.0, 0.5))[:2])
    assert fig.get_suptitle().startswith("RPE translation (m), deltas 1, 0.5 m, SE(3) Umeyama alignment: est.txt")
    assert "2 estimates" not in fig.get_suptitle()
    err = axes(fig, "errors")
    labels = [line.get_label() for line in (artist(err, Line2D, f"error:{i}") for i in range(2))]
    assert labels[0].startswith("est.txt, delta 1 m") and labels[1].startswith("est.txt, delta 0.5 m")
    assert axes(fig, "trajectory:1").get_title().endswith("est.txt, delta 0.5 m")


def test_rpe_boxes_grouped_by_delta_one_box_per_method_with_a_legend(pairs):
    results = rpe_results(pairs, (1.0, 2.0))  # est 1 m, est 2 m, orb 1 m, orb 2 m
    fig = plot.make_figure(results)
    ax = axes(fig, "by-delta")
    assert [t.get_text() for t in ax.get_xticklabels()] == ["1 m", "2 m"]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["est.txt", "orb.txt"]
    for group, delta in enumerate((1.0, 2.0)):
        for method in range(2):
            res = results[2 * method + group][0]
            assert res.delta == delta
            box = artist(ax, None, f"box:{group}:{method}")
            assert box.get_facecolor()[:3] == pytest.approx(to_rgb(f"C{method}"))
            q1, q3 = np.percentile(res.errors, [25, 75])
            ys = box.get_path().vertices[:, 1]
            assert (ys.min(), ys.max()) == pytest.approx((q1, q3))
            xs = box.get_path().vertices[:, 0]
            assert (xs.min() + xs.max()) / 2 == pytest.approx(group + (method - 0.5) * 0.4)


def independent_rpe_components(res):
    """x, y, z and roll, pitch, yaw of each relative error from 4x4 matrices (rigid inverses:
    KITTI's stored rotations are orthonormal to ~1e-6 only, and every tool inverts by R^T)."""
    def poses(t):
        m = np.tile(np.eye(4), (len(t), 1, 1))
        m[:, :3, :3] = t.rotations()
        m[:, :3, 3] = t.positions
        return m
    g, e = poses(res.ref), poses(res.est_aligned)
    i, j = res.first, res.second
    def inv(m):
        out = np.tile(np.eye(4), (len(m), 1, 1))
        out[:, :3, :3] = np.swapaxes(m[:, :3, :3], 1, 2)
        out[:, :3, 3] = -np.einsum("nij,nj->ni", out[:, :3, :3], m[:, :3, 3])
        return out
    dg = inv(g[i]) @ g[j]
    de = inv(e[i]) @ e[j]
    err = inv(dg) @ de
    t = np.einsum("nij,nj->ni", dg[:, :3, :3], err[:, :3, 3])  # t(E) back into the pair's first frame
    r = err[:, :3, :3]
    roll = np.degrees(np.arctan2(r[:, 2, 1], r[:, 2, 2]))
    pitch = np.degrees(np.arctan2(-r[:, 2, 0], np.hypot(r[:, 0, 0], r[:, 1, 0])))
    yaw = np.degrees(np.arctan2(r[:, 1, 0], r[:, 0, 0]))
    return {"x": t[:, 0], "y": t[:, 1], "z": t[:, 2], "roll": roll, "pitch": pitch, "yaw": yaw}


@pytest.mark.parametrize("which", ["synthetic", "kitti"])
def test_rpe_per_axis_panels_equal_an_independent_computation(pairs, request, which):
    if which == "kitti":
        real = request.getfixturevalue("real")  # the synthetic case needs no reference data
        ref = read_trajectory(real("KITTI_00_gt.txt"))
        est = read_trajectory(real("KITTI_00_ORB.txt"))
        res = rpe(ref, est, delta=10, delta_unit="m", align="se3")
    else:
        res = rpe(pairs[0], pairs[1], delta=1, delta_unit="m", align="se3")
    truth = independent_rpe_components(res)
    # KITTI's stored rotations are orthonormal to ~1e-7 only: R R^T = I up to that, no closer
    tol = 1e-6 if which == "kitti" else 1e-9
    np.testing.assert_allclose(np.linalg.norm(np.stack([truth[c] for c in "xyz"], axis=1), axis=1), res.errors,
                               rtol=tol, atol=1e-12)
    fig = plot.make_figure([(res, {"path": "est.txt"})], x_axis="index")
    order = np.argsort(res.first, kind="stable")
    for label, names in (("breakdown-position", "xyz"), ("breakdown-rotation", ("roll", "pitch", "yaw"))):
        ax = axes(fig, label)
        for name in names:
            line = artist(ax, Line2D, f"{name}:0")
            np.testing.assert_array_equal(line.get_xdata(), res.first[order])  # fewer than 20k: every pair
            np.testing.assert_allclose(line.get_ydata(), truth[name][order], atol=tol)


# --------------------------------------------------------------------------- bench


@pytest.fixture(scope="module")
def bench_results(tmp_path_factory):
    from slameval.formats import write_trajectory
    from slameval.runs import load_config, run_bench

    root = tmp_path_factory.mktemp("bench")
    for s, start in (("seqA", 1.7e9), ("seqB", 1.8e9)):
        for a, noise in (("good", 0.005), ("bad", 0.03)):
            (root / a).mkdir(exist_ok=True)
            for t in range(2):
                ref, est, _ = make_pair(1200, start_s=start, seed=100 * t + int(noise * 1000), noise_m=noise)
                write_trajectory(str(root / f"gt_{s}.txt"), ref, "tum")
                write_trajectory(str(root / a / f"{s}_{t}.txt"), est, "tum")
    (root / "b.yaml").write_text(
        "sequences: {seqA: gt_seqA.txt, seqB: gt_seqB.txt}\n"
        "algorithms:\n  good: {estimate: \"good/{sequence}_{trial}.txt\"}\n"
        "  bad: {estimate: \"bad/{sequence}_{trial}.txt\"}\n"
        "metrics:\n  ape: {align: se3}\n  rpe_5m: {type: rpe, delta: 5, delta_unit: m}\n"
        "  rpe_1m: {type: rpe, delta: 1, delta_unit: m}\n")
    return run_bench(load_config(str(root / "b.yaml")), jobs=1, progress=False)


def pooled(results, alg, seq, metric):
    return np.concatenate([o.errors for o in results.outcomes if (o.algorithm, o.sequence, o.metric) == (alg, seq,
                                                                                                         metric)])


def test_bench_box_plots_of_one_metric_share_one_scale(bench_results):
    from slameval.runs import figures as bench_figures

    figs = dict(bench_figures.figures(bench_results))
    assert {"rpe_1m_rpe_5m_seqA_by_delta_box.png", "rpe_1m_rpe_5m_seqB_by_delta_box.png"} <= set(figs)
    scale = bench_figures.box_range(bench_results, ["ape"])
    for s in ("seqA", "seqB"):
        assert axes(figs[f"ape_{s}_box.png"], "box").get_ylim() == pytest.approx(scale)
    whiskers = []
    for s in ("seqA", "seqB"):
        for a in ("good", "bad"):
            e = pooled(bench_results, a, s, "ape")
            q1, q3 = np.percentile(e, [25, 75])
            inside = e[(e >= q1 - 1.5 * (q3 - q1)) & (e <= q3 + 1.5 * (q3 - q1))]
            whiskers += [inside.min(), inside.max()]
    lo, hi = min(whiskers), max(whiskers)
    assert scale == pytest.approx((lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo)))


def test_bench_boxes_grouped_by_delta_one_box_per_algorithm(bench_results):
    from slameval.runs import figures as bench_figures

    assert bench_figures.delta_groups(bench_results) == [["rpe_1m", "rpe_5m"]]
    fig = bench_figures.delta_box_figure(bench_results, ["rpe_1m", "rpe_5m"], "seqB")
    ax = axes(fig, "by-delta")
    assert [t.get_text() for t in ax.get_xticklabels()] == ["1 m", "5 m"]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["good", "bad"]
    for g, metric in enumerate(("rpe_1m", "rpe_5m")):
        for a, alg in enumerate(("good", "bad")):
            box = artist(ax, None, f"box:{g}:{alg}")
            ys = box.get_path().vertices[:, 1]
            assert (ys.min(), ys.max()) == pytest.approx(tuple(np.percentile(pooled(bench_results, alg, "seqB", metric),
                                                                             [25, 75])))
            xs = box.get_path().vertices[:, 0]
            assert (xs.min() + xs.max()) / 2 == pytest.approx(g + (a - 0.5) * 0.4)
    assert ax.get_ylim() == pytest.approx(bench_figures.box_range(bench_results, ["rpe_1m", "rpe_5m"]))


# --------------------------------------------------------------------------- slameval plot


def test_plot_on_kitti_picks_xz_and_draws_positions_as_read(real, tmp_path):
    gt_path, orb_path = real("KITTI_00_gt.txt"), real("KITTI_00_ORB.txt")
    gt, orb = read_trajectory(gt_path), read_trajectory(orb_path)
    plotted = plotted_trajectories([(gt, {"path": gt_path}), (orb, {"path": orb_path})])
    assert plotted.options.plot_mode == "auto" and plotted.plane == "xz"
    fig = trajectory_figure(plotted)
    ax = axes(fig, "trajectory")
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x (m)", "z (m)")
    for i, traj in enumerate((gt, orb)):
        line = artist(ax, Line2D, f"traj:{i}")
        np.testing.assert_array_equal(line.get_xdata(), traj.positions[:, 0])  # unaligned, exactly as read
        np.testing.assert_array_equal(line.get_ydata(), traj.positions[:, 2])
    assert plotted.trajectories[1].alignment is None
    aligned = plotted_trajectories([(orb, {"path": orb_path})], (gt, {"path": gt_path}))
    assert aligned.plane == "xz" and aligned.trajectories[0].alignment.method == "se3"
    assert not np.array_equal(aligned.trajectories[0].trajectory.positions, orb.positions)
    forced = plotted_trajectories([(orb, {"path": orb_path})], options=TrajectoryPlotOptions(plot_mode="xy"))
    assert forced.plane == "xy"
    r = run_cli("plot", gt_path, orb_path, "--plot", tmp_path / "k.png", "--json", "-q")
    assert r.returncode == 0, r.stderr
    assert '"plot_mode": "xz"' in r.stdout and '"align": "none"' in r.stdout


def test_bench_plot_range_fixes_every_box_plot(bench_results):
    from slameval.runs import figures as bench_figures

    figs = dict(bench_figures.figures(bench_results, value_range=(0.0, 0.25)))
    for name in ("ape_seqA_box.png", "ape_seqB_box.png", "rpe_5m_seqA_box.png"):
        assert axes(figs[name], "box").get_ylim() == (0.0, 0.25)
    assert axes(figs["rpe_1m_rpe_5m_seqA_by_delta_box.png"], "by-delta").get_ylim() == (0.0, 0.25)


def test_the_bench_report_shows_the_boxes_grouped_by_delta(bench_results):
    from slameval.runs.report import bench_page

    html = bench_page(bench_results).html()
    assert "<h2>rpe_1m, rpe_5m by delta</h2>" in html
    assert html.count('alt="rpe_1m, rpe_5m by delta on seq') == 2


def test_a_plot_range_the_errors_leave_is_shown_by_the_colorbars_ends(ape_two):
    errors = np.concatenate([r.errors for r, _ in ape_two])
    lo, hi = float(errors.min()), float(errors.max())
    cases = {(lo, hi): "neither", (lo + 0.5 * (hi - lo), hi + 1): "min", (lo - 1, lo + 0.5 * (hi - lo)): "max",
             (lo + 0.2 * (hi - lo), lo + 0.8 * (hi - lo)): "both"}
    for plot_range, extend in cases.items():
        fig = plot.make_figure(ape_two, plot_range=plot_range)
        (bar,) = [a for a in fig.axes if a.get_label() == "<colorbar>"]
        assert bar._colorbar.extend == extend, (plot_range, extend)
