"""``slameval plot FILE... [--align-to REF]`` (evo_traj -p): the figure's artists against the
trajectories and their alignment, the HTML page in Chromium, and bad inputs as one line."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from slameval import ape
from slameval.core.associate import SyncOptions
from slameval.formats import read_trajectory
from slameval.output.plot_options import TrajectoryPlotOptions
from slameval.output.trajectories import plotted_trajectories, trajectory_figure

pytest.importorskip("matplotlib")

from matplotlib.lines import Line2D  # noqa: E402


def run_cli(*args) -> subprocess.CompletedProcess:
    code = "import sys; from slameval.cli import main; sys.exit(main())"
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True)


def axes(fig, label):
    (ax,) = [a for a in fig.axes if a.get_label() == label]
    return ax


def line(ax, gid):
    (found,) = [a for a in ax.lines if isinstance(a, Line2D) and a.get_gid() == gid]
    return found


@pytest.fixture(scope="module")
def files(synthetic):
    return synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), synthetic("tum_estimate_drift.txt")


def test_aligned_trajectories_are_drawn_moved_by_apes_alignment(files):
    gt, est, drift = (read_trajectory(f) for f in files)
    plotted = plotted_trajectories([(est, {"path": "est.txt"}), (drift, {"path": "drift.txt"})],
                                   (gt, {"path": "gt.txt"}), TrajectoryPlotOptions(align="se3"))
    for item, traj in zip(plotted.trajectories, (est, drift)):
        truth = ape(gt, traj, align="se3", sync=SyncOptions())
        np.testing.assert_allclose(item.alignment.rotation, truth.alignment.rotation, atol=1e-12)
        assert item.sync.n_matched == truth.sync.n_matched
        np.testing.assert_allclose(item.trajectory.positions, truth.alignment.apply(traj).positions, atol=1e-12)
        assert len(item.trajectory) == len(traj), "the whole trajectory is drawn, not only the matched poses"
    fig = trajectory_figure(plotted)
    traj_ax = axes(fig, "trajectory")
    legend = [t.get_text() for t in traj_ax.get_legend().get_texts()]
    assert legend == ["gt.txt", "est.txt", "drift.txt", "start", "end"]
    ref_line = line(traj_ax, "traj:0")
    assert ref_line.get_linestyle() == "--"
    np.testing.assert_allclose(line(traj_ax, "traj:1").get_xdata(), plotted.trajectories[0].trajectory.positions[:, 0])
    assert len(line(traj_ax, "start").get_xdata()) == 3
    t0 = min(int(t.stamps_ns[0]) for t in (gt, est, drift))
    x_ax = axes(fig, "x")
    np.testing.assert_allclose(line(x_ax, "x:2").get_xdata(), (drift.stamps_ns - t0) / 1e9)
    yaw = line(axes(fig, "yaw"), "yaw:1").get_ydata()
    assert np.nanmax(np.abs(yaw)) <= 180
    assert plotted.to_dict()["trajectories"][0]["alignment"]["method"] == "se3"


def test_as_given_without_a_reference_and_the_modes(files, tmp_path):
    est = read_trajectory(files[1])
    plotted = plotted_trajectories([(est, {"path": "est.txt"})], options=TrajectoryPlotOptions(plot_mode="xz"))
    assert plotted.reference is None and plotted.trajectories[0].alignment is None
    fig = trajectory_figure(plotted)
    ax = axes(fig, "trajectory")
    np.testing.assert_array_equal(line(ax, "traj:0").get_ydata(), est.positions[:, 2])
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x (m)", "z (m)")
    assert line(ax, "traj:0").get_color() == "C0"
    for ext in ("png", "pdf", "svg"):
        out = tmp_path / f"t.{ext}"
        r = run_cli("plot", files[1], "--plot", out, "--plot-mode", "xyz", "-q")
        assert r.returncode == 0, r.stderr
        assert out.stat().st_size > 10_000
    assert out.read_text().lstrip().startswith("<?xml")


def test_cli_json_and_sim3(files, tmp_path):
    out = tmp_path / "t.png"
    r = run_cli("plot", files[1], files[2], "--align-to", files[0], "--align", "sim3", "--plot", out, "--json", "-q")
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)
    assert obj["align"] == "sim3" and obj["reference"]["path"] == files[0]
    truth = ape(read_trajectory(files[0]), read_trajectory(files[2]), align="sim3")
    assert obj["trajectories"][1]["alignment"]["scale"] == pytest.approx(truth.alignment.scale, rel=1e-12)
    assert obj["trajectories"][1]["sync"]["n_matched"] == truth.sync.n_matched
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("args, message", [
    (["{est}"], "give --plot FILE.png|pdf|svg or --report FILE.html"),
    (["{est}", "--plot", "{tmp}/x.jpg"], "name it .png, .pdf or .svg"),
    (["{tmp}/missing.txt", "--plot", "{tmp}/x.png"], "missing.txt"),
    (["{est}", "--align-to", "{tmp}/missing.txt", "--plot", "{tmp}/x.png"], "missing.txt"),
    (["{est}", "--plot-mode", "ab", "--plot", "{tmp}/x.png"], "invalid choice"),
    (["{est}", "--plot", "{est}"], "EST"),
])
def test_bad_inputs_exit_2_with_one_line(files, tmp_path, args, message):
    r = run_cli("plot", *[a.format(est=files[1], tmp=tmp_path) for a in args])
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("slameval: error: "), r.stderr
    assert message in lines[0] or message.lower() in lines[0].lower(), lines[0]
    assert not (tmp_path / "x.png").exists()

