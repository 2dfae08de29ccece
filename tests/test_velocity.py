"""ape --relation velocity (metrics/velocity.py): central differences on the reference's clock,
the velocities files store (EuRoC ground truth, Odometry's twist turned into the parent frame)
and the alignment applied to the estimate's; checked on the real V1_02 ground truth and the
nav2 recording."""

from __future__ import annotations

import json

import numpy as np
import pytest

from slameval import SlamevalError, SyncOptions, ape, read_trajectory
from slameval.core.associate import interpolate_at
from slameval.core.trajectory import Trajectory
from slameval.metrics.velocity import central_velocities
from test_nees import qexp, qmat, qmul, random_quats


def moving(n: int = 500, seed: int = 0) -> tuple[Trajectory, np.ndarray]:
    """A smooth path p(t) (positions, quaternions, 100 Hz) with its exact velocity p'(t)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    w, a = rng.uniform(0.5, 2.0, size=3), rng.uniform(0.5, 3.0, size=3)
    p = a * np.sin(np.outer(t, w))
    v = a * w * np.cos(np.outer(t, w))
    q = qexp(np.column_stack([0.1 * np.sin(t), 0.2 * t, t]))
    return Trajectory(p, q, (t * 1e9).round().astype(np.int64) + 10**12, "ref"), v


def test_central_differences_by_hand():
    stamps = np.array([0, 10, 20, 40, 50], dtype=np.int64) * 10**8  # s: 0, 1, 2, 4, 5
    p = np.outer([0.0, 1.0, 4.0, 16.0, 25.0], [1.0, -2.0, 0.5])  # x = t^2
    v = central_velocities(p, stamps)
    # ends one-sided; inside (p_{i+1} - p_{i-1}) / (t_{i+1} - t_{i-1})
    np.testing.assert_allclose(v[:, 0], [1.0, 2.0, 5.0, 7.0, 9.0], rtol=1e-15)
    np.testing.assert_allclose(v[:, 1], -2 * v[:, 0], rtol=1e-15)
    with pytest.raises(SlamevalError, match="at least 2"):
        central_velocities(p[:1], stamps[:1])
    with pytest.raises(SlamevalError, match="repeat a reference stamp"):
        central_velocities(p[:3], np.array([0, 0, 0], dtype=np.int64))


def test_an_exact_copy_in_another_frame_has_no_velocity_error_from_poses_or_stored():
    ref, v_true = moving()
    rng = np.random.default_rng(1)
    q_r = random_quats(1, rng)
    r, s, t = qmat(q_r)[0], 2.5, rng.normal(size=3) * 10
    # the estimate in its own world frame at 1 / s: p_est = R^T (p - t) / s, q_est = R^T q, v_est = R^T v / s
    p_est = (ref.positions - t) @ r / s
    q_est = qmul(np.repeat(q_r * [-1, -1, -1, 1], len(ref), axis=0), ref.orientations_xyzw)
    est = Trajectory(p_est, q_est, ref.stamps_ns, "est", velocities=v_true @ r / s)
    stored = ape(Trajectory(ref.positions, ref.orientations_xyzw, ref.stamps_ns, velocities=v_true), est,
                 relation="velocity", align="sim3")
    assert stored.unit == "m/s" and stored.stats.max < 1e-9  # s R v_est is the reference's velocity
    from_poses = ape(ref, est.with_poses(p_est, q_est), relation="velocity", align="sim3", velocity_source="poses")
    assert from_poses.stats.max < 1e-9
    # the differences of a smooth path approach its true velocity (error of order a w^3 dt^2)
    inside = slice(1, -1)
    np.testing.assert_allclose(central_velocities(ref.positions, ref.stamps_ns)[inside], v_true[inside], atol=2e-3)


def test_velocity_errors_are_the_difference_of_the_velocities():
    ref, v_true = moving(seed=2)
    rng = np.random.default_rng(3)
    noise = rng.normal(size=(len(ref), 3)) * 0.01
    est = Trajectory(ref.positions + noise, ref.orientations_xyzw, ref.stamps_ns + 2_000_000, "est")
    got = ape(ref, est, relation="velocity", sync=SyncOptions(max_dt=0.005))
    expected = np.linalg.norm(central_velocities(ref.positions + noise, ref.stamps_ns)
                              - central_velocities(ref.positions, ref.stamps_ns), axis=1)
    np.testing.assert_allclose(got.errors, expected, rtol=1e-12)
    assert got.rmse_pct is None and got.to_dict()["unit"] == "m/s"
    # the estimate's own stamp jitter adds nothing: it is differenced on the reference's clock
    jittered = Trajectory(est.positions, None, est.stamps_ns + rng.integers(-2_000_000, 2_000_000, len(ref)))
    again = ape(ref, jittered, relation="velocity", sync=SyncOptions(max_dt=0.005))
    np.testing.assert_allclose(again.errors, expected, rtol=1e-12)


def test_option_errors():
    ref, _ = moving(20)
    with pytest.raises(SlamevalError, match="`velocity_source` poses is for `relation` velocity"):
        ape(ref, ref, velocity_source="poses")
    with pytest.raises(SlamevalError, match="leave `project_to_plane` out"):
        ape(ref, ref, relation="velocity", project_to_plane="xy")
    index_only = Trajectory(ref.positions)
    with pytest.raises(SlamevalError, match="needs timestamps"):
        ape(index_only, index_only, relation="velocity")


def test_interpolation_and_subsets_carry_velocities():
    ref, v = moving(50)
    traj = Trajectory(ref.positions, ref.orientations_xyzw, ref.stamps_ns, velocities=v)
    at = interpolate_at(traj, ref.stamps_ns[:-1] + 2_500_000)  # a quarter of the way to the next pose
    np.testing.assert_allclose(at.velocities, 0.75 * v[:-1] + 0.25 * v[1:], rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(traj.subset(np.array([3, 1])).velocities, v[[3, 1]])
    assert traj.with_poses(ref.positions + 1, None).velocities is traj.velocities
    with pytest.raises(ValueError, match="velocities"):
        Trajectory(ref.positions, velocities=v[:3])


def test_euroc_ground_truth_velocity_is_read_with_its_rows(tmp_path):
    ref, v = moving(30)
    rows = np.hstack([ref.positions, ref.orientations_xyzw[:, [3, 0, 1, 2]], v, np.zeros((30, 6))])
    lines = [f"{s}," + ",".join(f"{x:.17g}" for x in r) for s, r in zip(ref.stamps_ns.tolist(), rows)]
    lines[4], lines[5] = lines[5], lines[4]  # out of order: sorted, the velocities with their poses
    f = tmp_path / "gt.csv"
    f.write_text("#timestamp, p_x, p_y, p_z, q_w, q_x, q_y, q_z, v_x, v_y, v_z, bw_x, bw_y, bw_z, ba_x, ba_y, ba_z\n"
                 + "\n".join(lines) + "\n")
    with pytest.warns(Warning, match="sorted by time"):
        got = read_trajectory(str(f))
    np.testing.assert_array_equal(got.velocities, v)
    short = tmp_path / "est.csv"  # 8 columns: no velocity
    short.write_text("\n".join(",".join(line.split(",")[:8]) for line in lines) + "\n")
    with pytest.warns(Warning):
        assert read_trajectory(str(short)).velocities is None


def test_v102_ground_truth_velocity_is_the_derivative_of_its_positions(real):
    path = real("V102_groundtruth.csv")
    gt = read_trajectory(path)
    columns = np.loadtxt(path, delimiter=",", comments="#", usecols=(8, 9, 10))
    np.testing.assert_array_equal(gt.velocities, columns)
    # the stored velocity against the central differences of the 200 Hz positions
    diff = np.linalg.norm(central_velocities(gt.positions, gt.stamps_ns) - gt.velocities, axis=1)
    assert np.median(diff) < 0.005
    est = read_trajectory(real("V102.txt"))
    stored = ape(gt, est, relation="velocity", align="se3")
    poses = ape(gt, est, relation="velocity", align="se3", velocity_source="poses")
    assert stored.stats.n == poses.stats.n == 798
    # V102.txt stores no velocity: both are differenced from the poses, whatever the source
    assert np.array_equal(stored.errors, poses.errors)
    # a stored velocity is used only where both store one: the ground truth against itself, subsampled with a gap
    keep = np.ones(len(gt), bool)
    keep[5000:5600] = False  # 3 s without poses
    sub = gt.subset(np.flatnonzero(keep)[::10])
    both = ape(gt, sub, relation="velocity")  # both stored: v_RS_R against itself
    assert both.stats.max == 0.0
    mixed = ape(gt, Trajectory(sub.positions, sub.orientations_xyzw, sub.stamps_ns), relation="velocity")
    assert mixed.stats.max < 1e-9  # the same poses differenced alike: no error at the gap either


def test_odometry_twist_is_turned_into_the_parent_frame(real):
    pytest.importorskip("rosbags")
    odom = read_trajectory(real("nav2_turtlebot.mcap"), topic="/odom")
    assert odom.velocities is not None
    # the twist is in the child (base) frame: rotated by the orientation it is the derivative of the positions
    diff = np.linalg.norm(central_velocities(odom.positions, odom.stamps_ns) - odom.velocities, axis=1)
    speed = np.linalg.norm(odom.velocities, axis=1)
    assert np.median(diff) < 0.01 and np.median(speed) > 0.1
    body = np.einsum("nji,nj->ni", qmat(odom.orientations_xyzw), odom.velocities)  # R^T v: back in the child frame
    assert np.median(np.abs(body[:, 1])) < 0.2 * np.median(np.abs(body[:, 0]))  # a diff drive moves along its x


def test_command_line_relation_velocity(real):
    import subprocess
    import sys

    code = "import sys; from slameval.cli import main; sys.exit(main())"
    got = subprocess.run([sys.executable, "-c", code, "ape", real("fr2_desk_groundtruth.txt"),
                          real("fr2_desk_ORB.txt"), "--align", "se3", "--relation", "velocity", "--json", "-q"],
                         capture_output=True, text=True)
    assert got.returncode == 0, got.stderr
    obj = json.loads(got.stdout)
    assert obj["relation"] == "velocity" and obj["unit"] == "m/s" and obj["rmse_pct"] is None
    direct = ape(read_trajectory(real("fr2_desk_groundtruth.txt")), read_trajectory(real("fr2_desk_ORB.txt")),
                 relation="velocity", align="se3")
    assert obj["stats"]["rmse"] == pytest.approx(direct.stats.rmse, rel=1e-12)
