"""NEES (core/nees.py) and the covariances the readers give it: estimates drawn from their own
covariances have a mean NEES of 3 (position and orientation, through se3 and sim3 alignments,
ov_eval's 20-column files and ROS bags), the frames by hand, and the errors for a covariance
that is not one."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from slameval import SlamevalError, SyncOptions, ape, read_trajectory
from slameval.core.nees import CHI2_3_BOUNDS_95, anees_bounds_95, chi2_cdf, chi2_quantile, nees
from slameval.core.trajectory import Trajectory
from slameval.formats import detect_format

# ------------------------------------------------------------------------- quaternions by hand (x y z w)


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a * b row by row, written out here."""
    ax, ay, az, aw = a.T
    bx, by, bz, bw = b.T
    return np.stack([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz], axis=1)


def qexp(v: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation vectors (N, 3)."""
    angle = np.linalg.norm(v, axis=1, keepdims=True)
    axis = v / np.where(angle > 0, angle, 1.0)
    return np.hstack([axis * np.sin(angle / 2), np.cos(angle / 2)])


def qmat(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q.T
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                     np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                     np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], axis=1)


def random_quats(n: int, rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def random_psd(n: int, dim: int, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Random covariances (n, dim, dim) of standard deviations about ``sigma``, well conditioned."""
    a = rng.normal(size=(n, dim, dim)) * sigma
    return a @ np.swapaxes(a, 1, 2) / dim + (0.05 * sigma) ** 2 * np.eye(dim)


def draws(cov: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One draw of N(0, cov_i) per pose."""
    return np.einsum("nij,nj->ni", np.linalg.cholesky(cov), rng.normal(size=cov.shape[:2]))


# ------------------------------------------------------------------------- synthetic estimates


def synthetic(n: int, seed: int, scale: float = 1.0, rotation_frame: str = "body"):
    """A reference, and an estimate of it drawn from its own covariances, in a random world frame
    at 1 / ``scale``: (ref, est positions, est quaternions, P (n, 3, 3) in the estimate's units and
    frame, O (n, 3, 3) in ``rotation_frame`` body or world, stamps, joint 6x6 covariances)."""
    rng = np.random.default_rng(seed)
    stamps = 1_000_000_000_000 + np.arange(n, dtype=np.int64) * 50_000_000
    p_ref = np.cumsum(rng.normal(size=(n, 3)) * 0.3, axis=0)
    q_ref = random_quats(n, rng)
    q_w = random_quats(1, rng)
    r_w, t_w = qmat(q_w)[0], rng.normal(size=3) * 50
    sigma = np.array([0.05] * 3 + [0.02] * 3)  # m, rad
    joint = random_psd(n, 6, 1.0, rng) * np.outer(sigma, sigma)  # D A D: x y z, then rotation, correlated
    e = draws(joint, rng)
    p_est = (p_ref @ r_w.T + t_w + e[:, :3]) / scale
    q_true = qmul(np.repeat(q_w, n, axis=0), q_ref)  # the reference's orientations in the estimate's frame
    if rotation_frame == "body":  # R_true = R_est Exp(d)
        q_est = qmul(q_true, qexp(-e[:, 3:]))
    else:  # R_true = Exp(d) R_est: rotations about the fixed axes of the parent frame (ROS)
        q_est = qmul(qexp(-e[:, 3:]), q_true)
    ref = Trajectory(p_ref, q_ref, stamps, "ref")
    return ref, p_est, q_est, joint[:, :3, :3] / scale ** 2, joint[:, 3:, 3:], stamps, joint


def nees_of(ref: Trajectory, est: Trajectory, align: str):
    res = ape(ref, est, align=align)
    return nees(res.ref, res.est_aligned, res.alignment.rotation, res.alignment.scale)


def assert_consistent(got) -> None:
    """Both means are 3 within 10 %, about 5 % of the poses are outside the 95 % bounds."""
    assert got is not None and got.position is not None and got.orientation is not None
    for part in (got.position, got.orientation):
        assert abs(part.mean - 3.0) < 0.3, part
        assert 0.03 < part.frac_outside_95 < 0.07, part
        assert part.n_singular == 0


@pytest.mark.parametrize("align, scale", [("se3", 1.0), ("sim3", 3.7)])
def test_estimates_drawn_from_their_covariances_have_nees_3(align, scale):
    ref, p, q, pos_cov, rot_cov, stamps, _ = synthetic(4000, seed=1, scale=scale)
    est = Trajectory(p, q, stamps, "est", position_cov=pos_cov, orientation_cov=rot_cov)
    got = nees_of(ref, est, align)
    assert_consistent(got)
    assert got.to_dict()["position"].keys() >= {"mean", "frac_outside_95"}


def test_an_overconfident_estimate_has_a_large_nees():
    ref, p, q, pos_cov, rot_cov, stamps, _ = synthetic(2000, seed=2)
    est = Trajectory(p, q, stamps, "est", position_cov=pos_cov / 4, orientation_cov=rot_cov / 4)
    got = nees_of(ref, est, "se3")
    assert got is not None and got.position is not None and got.orientation is not None
    assert abs(got.position.mean - 12) < 1.2 and abs(got.orientation.mean - 12) < 1.2
    assert got.position.frac_outside_95 > 0.3


def test_chi2_bounds_solve_the_cdf():
    lo, hi = CHI2_3_BOUNDS_95
    assert abs(chi2_cdf(lo, 3) - 0.025) < 1e-14 and abs(chi2_cdf(hi, 3) - 0.975) < 1e-14
    assert abs(lo - 0.215795) < 1e-6 and abs(hi - 9.348404) < 1e-6  # the tables' chi2(3) quantiles
    # the CDF by numerical integration of the density sqrt(x / (2 pi)) exp(-x / 2)
    x = np.linspace(0.0, hi, 200_001)
    density = np.sqrt(x / (2 * math.pi)) * np.exp(-x / 2)
    assert abs(float(np.sum((density[1:] + density[:-1]) / 2 * np.diff(x))) - 0.975) < 1e-6


# ------------------------------------------------------------------------- frames by hand


def test_position_covariance_is_rotated_and_scaled_by_the_alignment():
    """The NEES in the reference frame (P rotated by the alignment) equals the NEES in the
    estimate's own frame, the reference mapped there by the inverse alignment (ov_eval's way)."""
    rng = np.random.default_rng(5)
    n = 50
    r = qmat(random_quats(1, rng))[0]
    s, t = 2.5, rng.normal(size=3)
    p_est = rng.normal(size=(n, 3))
    cov = random_psd(n, 3, 0.1, rng)
    p_ref = p_est @ (s * r).T + t + rng.normal(size=(n, 3)) * 0.2
    ref = Trajectory(p_ref)
    aligned = Trajectory(p_est @ (s * r).T + t, position_cov=cov)
    got = nees(ref, aligned, r, s)
    assert got is not None and got.position is not None and got.orientation is None
    ref_in_est = (p_ref - t) @ r / s
    e = p_est - ref_in_est
    expected = np.einsum("ni,ni->n", e, np.linalg.solve(cov, e[:, :, None])[:, :, 0])
    assert np.allclose(got.position.values, expected, rtol=1e-10)
    assert got.position.mean == pytest.approx(expected.mean(), rel=1e-10)


def test_orientation_error_is_in_the_body_frame():
    # the reference turned by 0.1 rad about the estimate's body x axis: NEES 0.1^2 / var_x
    q_est = random_quats(1, np.random.default_rng(0))
    q_ref = qmul(q_est, qexp(np.array([[0.1, 0.0, 0.0]])))
    cov = np.diag([0.01, 1.0, 4.0])[None]
    got = nees(Trajectory(np.zeros((1, 3)), q_ref), Trajectory(np.zeros((1, 3)), q_est, orientation_cov=cov),
               np.eye(3), 1.0)
    assert got is not None and got.position is None and got.orientation is not None
    assert got.orientation.values[0] == pytest.approx(1.0, rel=1e-9)
    # a change of world frame (both turned alike) leaves a body-frame NEES as it is
    turn = np.repeat(random_quats(1, np.random.default_rng(9)), 1, axis=0)
    again = nees(Trajectory(np.zeros((1, 3)), qmul(turn, q_ref)),
                 Trajectory(np.zeros((1, 3)), qmul(turn, q_est), orientation_cov=cov), np.eye(3), 1.0)
    assert again is not None and again.orientation is not None
    assert again.orientation.values[0] == pytest.approx(1.0, rel=1e-9)


def test_no_covariance_no_nees_and_singular_ones_are_left_out():
    ref = Trajectory(np.zeros((4, 3)))
    assert nees(ref, Trajectory(np.ones((4, 3))), np.eye(3), 1.0) is None
    cov = np.repeat(np.diag([1.0, 1.0, 0.0])[None], 4, axis=0)  # a planar estimator: no z variance
    cov[:2] = np.eye(3)
    got = nees(ref, Trajectory(np.ones((4, 3)), position_cov=cov), np.eye(3), 1.0)
    assert got is not None and got.position is not None
    assert (got.position.n, got.position.n_singular, got.position.mean) == (2, 2, 3.0)
    assert np.isnan(got.position.values[2:]).all()
    assert [w.code for w in got.warnings] == ["nees_singular_position"]
    planar = nees(ref, Trajectory(np.ones((4, 3)), position_cov=cov[2:].repeat(2, axis=0)), np.eye(3), 1.0)
    assert planar is not None and planar.position is None and planar.to_dict()["position"] is None


def test_covariances_follow_subsets_sorting_and_poses():
    rng = np.random.default_rng(3)
    cov = random_psd(5, 3, 1.0, rng)
    t = Trajectory(rng.normal(size=(5, 3)), random_quats(5, rng), np.arange(5, dtype=np.int64), "t",
                   position_cov=cov, orientation_cov=2 * cov)
    sub = t.subset(np.array([4, 1]))
    assert np.array_equal(sub.position_cov, cov[[4, 1]]) and np.array_equal(sub.orientation_cov, 2 * cov[[4, 1]])
    assert t.subset(np.arange(5) % 2 == 0).position_cov.shape == (3, 3, 3)
    moved = t.with_poses(t.positions + 1, t.orientations_xyzw)
    assert moved.position_cov is t.position_cov and moved.orientation_cov is t.orientation_cov
    with pytest.raises(ValueError, match="position_cov"):
        Trajectory(np.zeros((2, 3)), position_cov=np.zeros((3, 3, 3)))


# ------------------------------------------------------------------------- ov_eval's 20-column files


def upper(c: np.ndarray) -> np.ndarray:
    return c[:, [0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]


def write_ov_eval(path, stamps, p, q, rot_cov, pos_cov, header=True) -> None:
    rows = np.hstack([(stamps / 1e9)[:, None], p, q, upper(rot_cov), upper(pos_cov)])
    head = "# timestamp(s) tx ty tz qx qy qz qw Pr11 Pr12 Pr13 Pr22 Pr23 Pr33 Pt11 Pt12 Pt13 Pt22 Pt23 Pt33\n"
    body = "".join(f"{r[0]:.9f} " + " ".join(f"{x:.17g}" for x in r[1:]) + "\n" for r in rows)
    path.write_text((head if header else "") + body)


def test_ov_eval_file_through_the_reader(tmp_path):
    ref, p, q, pos_cov, rot_cov, stamps, _ = synthetic(2000, seed=4)
    f = tmp_path / "traj_log.txt"
    write_ov_eval(f, stamps, p, q, rot_cov, pos_cov)
    assert detect_format(str(f)) == "tum"
    est = read_trajectory(str(f))
    assert np.array_equal(est.stamps_ns, stamps)
    assert np.allclose(est.position_cov, pos_cov, rtol=1e-15, atol=0)
    assert np.allclose(est.orientation_cov, rot_cov, rtol=1e-15, atol=0)
    assert_consistent(nees_of(ref, est, "se3"))
    plain = read_trajectory(str(f), ignore_covariances=True)
    assert not plain.has_covariances and nees_of(ref, plain, "se3") is None
    g = tmp_path / "no_header.txt"
    write_ov_eval(g, stamps[:20], p[:20], q[:20], rot_cov[:20], pos_cov[:20], header=False)
    assert read_trajectory(str(g)).position_cov.shape == (20, 3, 3)


@pytest.mark.parametrize("where, value, why", [
    (8, "-1.0", "orientation covariance .* is not positive semi-definite"),  # Pr11 < 0
    (14, "nan", "column 15 is not a finite number"),  # Pt11: the text reader refuses it first
    (18, "10.0", "position covariance .* is not positive semi-definite"),  # Pt23 far beyond sqrt(Pt22 Pt33)
])
def test_a_bad_covariance_is_an_error_at_its_line(tmp_path, where, value, why):
    ref, p, q, pos_cov, rot_cov, stamps, _ = synthetic(6, seed=6)
    f = tmp_path / "bad.txt"
    write_ov_eval(f, stamps, p, q, rot_cov, pos_cov)
    lines = f.read_text().splitlines()
    fields = lines[4].split()  # the 4th pose, line 5
    fields[where] = value
    lines[4] = " ".join(fields)
    f.write_text("\n".join(lines) + "\n")
    with pytest.raises(SlamevalError, match=why) as e:
        read_trajectory(str(f))
    assert (e.value.path, e.value.line) == (str(f), 5)
    if value != "nan":  # a NaN is no number at all, whatever is read of it
        assert "`ignore_covariances`" in e.value.message
        assert read_trajectory(str(f), ignore_covariances=True).position_cov is None


# ------------------------------------------------------------------------- ROS messages


def test_ros_pose_with_covariance_through_a_bag(tmp_path):
    pytest.importorskip("rosbags")
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ref, p, q, pos_cov, rot_cov_world, stamps, joint = synthetic(1500, seed=7, rotation_frame="world")
    ts = get_typestore(Stores.ROS1_NOETIC)
    T = ts.types
    kind = "geometry_msgs/msg/PoseWithCovarianceStamped"
    path = tmp_path / "est.bag"
    with Writer(path) as w:
        c = w.add_connection("/pose", kind, typestore=ts)
        for i, ns in enumerate(stamps.tolist()):
            sec, nsec = divmod(ns, 10**9)
            h = T["std_msgs/msg/Header"](seq=i, stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec),
                                         frame_id="map")
            pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=p[i, 0], y=p[i, 1], z=p[i, 2]),
                                               orientation=T["geometry_msgs/msg/Quaternion"](
                                                   x=q[i, 0], y=q[i, 1], z=q[i, 2], w=q[i, 3]))
            with_cov = T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=joint[i].ravel())
            m = T[kind](header=h, pose=with_cov)
            w.write(c, ns, ts.serialize_ros1(m, kind))
    est = read_trajectory(str(path))
    assert np.array_equal(est.position_cov, 0.5 * (joint[:, :3, :3] + np.swapaxes(joint[:, :3, :3], 1, 2)))
    r = qmat(est.orientations_xyzw)  # the parent-frame rotation covariance in the body frame: R^T C R
    assert np.allclose(est.orientation_cov, np.swapaxes(r, 1, 2) @ rot_cov_world @ r, rtol=1e-12, atol=1e-18)
    assert_consistent(nees_of(ref, est, "se3"))


def test_ros_non_covariance_is_an_error_at_its_message(tmp_path):
    pytest.importorskip("rosbags")
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.LATEST)
    T = ts.types
    kind = "nav_msgs/msg/Odometry"
    bag = tmp_path / "odom"
    with Writer(bag, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/odom", kind, typestore=ts)
        for i in range(5):
            cov = np.diag([0.1, 0.1, 0.1, 0.01, 0.01, 0.01])
            if i == 3:
                cov[0, 1] = 5.0  # not symmetric
            h = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=10 + i, nanosec=0), frame_id="odom")
            unit = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
            pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=float(i), y=0.0, z=0.0),
                                               orientation=unit)
            zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
            m = T[kind](header=h, child_frame_id="base",
                        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov.ravel()),
                        twist=T["geometry_msgs/msg/TwistWithCovariance"](
                            twist=T["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36)))
            w.write(c, (10 + i) * 10**9, ts.serialize_cdr(m, kind))
    with pytest.raises(SlamevalError, match="position covariance .* is not symmetric") as e:
        read_trajectory(str(bag), "bag2")
    assert e.value.line == 4  # the 4th message of the topic
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert read_trajectory(str(bag), "bag2", ignore_covariances=True).position_cov is None


def test_all_zero_ros_covariance_is_unknown(real):
    pytest.importorskip("rosbags")
    path = real("nav2_turtlebot.mcap")
    odom = read_trajectory(path, topic="/odom")  # every covariance 0: ROS's "unknown"
    assert not odom.has_covariances
    amcl = read_trajectory(path, topic="/amcl_pose")  # planar: no z, roll or pitch variance
    assert amcl.position_cov is not None and amcl.orientation_cov is not None
    res = ape(odom, amcl, align="se3", sync=SyncOptions(max_dt=0.05))
    got = nees(res.ref, res.est_aligned, res.alignment.rotation, res.alignment.scale)
    assert got is not None and got.position is None and got.orientation is None  # all singular: no 3-dof NEES
    assert {w.code for w in got.warnings} == {"nees_singular_position", "nees_singular_orientation"}
    # ... but the planar NEES in (x, y, yaw), here by hand: yaw angles from the quaternions
    assert got.planar is not None and (got.planar.n, got.planar.n_singular, got.planar.dof) == (134, 0, 3)
    r = res.alignment.rotation
    assert np.allclose(r[2], [0, 0, 1]) and np.allclose(r[:, 2], [0, 0, 1])  # a turn about z: the plane kept
    e_xy = (res.est_aligned.positions - res.ref.positions)[:, :2]
    p_xy = (r @ amcl_matched_cov(res, amcl, "position_cov") @ r.T)[:, :2, :2]

    def yaw(q):
        return np.arctan2(2 * (q[:, 3] * q[:, 2] + q[:, 0] * q[:, 1]), 1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2))

    e_yaw = np.angle(np.exp(1j * (yaw(res.ref.orientations_xyzw) - yaw(res.est_aligned.orientations_xyzw))))
    by_hand = (np.einsum("ni,ni->n", e_xy, np.linalg.solve(p_xy, e_xy[:, :, None])[:, :, 0])
               + e_yaw ** 2 / amcl_matched_cov(res, amcl, "orientation_cov")[:, 2, 2])
    np.testing.assert_allclose(got.planar.values, by_hand, rtol=1e-6)
    assert got.planar.mean == pytest.approx(by_hand.mean(), rel=1e-6)
    lo, hi = CHI2_3_BOUNDS_95
    assert got.planar.frac_outside_95 == pytest.approx(((by_hand < lo) | (by_hand > hi)).mean())
    assert res.to_dict()["nees"]["planar"]["dof"] == 3 and res.values()["nees_planar_mean"] == got.planar.mean


def amcl_matched_cov(res, amcl: Trajectory, attr: str) -> np.ndarray:
    """The covariances of the AMCL poses that ape matched (by stamp)."""
    return getattr(amcl, attr)[np.searchsorted(amcl.stamps_ns, res.est_aligned.stamps_ns)]


def test_planar_estimates_drawn_from_their_covariances_have_planar_nees_3():
    """A ground robot: x, y, yaw errors drawn from covariances with no z, roll or pitch variance;
    the 3-D NEES is singular, the planar one has mean 3 and 5 % of its poses outside."""
    rng = np.random.default_rng(11)
    n = 4000
    stamps = np.arange(n, dtype=np.int64) * 100_000_000
    p_ref = np.column_stack([np.cumsum(rng.normal(size=(n, 2)) * 0.1, axis=0), np.zeros(n)])
    yaw_ref = np.cumsum(rng.normal(size=n) * 0.05)
    q_ref = qexp(np.column_stack([np.zeros((n, 2)), yaw_ref]))
    joint = random_psd(n, 3, 1.0, rng) * np.outer([0.2, 0.2, 0.05], [0.2, 0.2, 0.05])  # x, y, yaw correlated
    e = draws(joint, rng)
    pos_cov = np.zeros((n, 3, 3))
    pos_cov[:, :2, :2] = joint[:, :2, :2]
    rot_cov = np.zeros((n, 3, 3))
    rot_cov[:, 2, 2] = joint[:, 2, 2]
    # the block between x y and yaw is not kept (as the readers): draw yaw alone from its variance
    e[:, 2] = rng.normal(size=n) * np.sqrt(joint[:, 2, 2])
    est = Trajectory(p_ref + np.column_stack([e[:, :2], np.zeros(n)]), qexp(np.column_stack(
        [np.zeros((n, 2)), yaw_ref - e[:, 2]])), stamps, "est", position_cov=pos_cov, orientation_cov=rot_cov)
    got = nees(Trajectory(p_ref, q_ref, stamps), est, np.eye(3), 1.0)
    assert got is not None and got.position is None and got.orientation is None and got.planar is not None
    assert abs(got.planar.mean - 3.0) < 0.2 and 0.035 < got.planar.frac_outside_95 < 0.065
    assert "the planar NEES in x, y, yaw is given" in got.warnings[0].message
    # 3-D NEES where it exists: the regular poses keep their 3-dof NEES beside the planar one
    full = est.position_cov.copy()
    full[: n // 2, 2, 2] = 0.01
    mixed = nees(Trajectory(p_ref, q_ref, stamps), Trajectory(est.positions, est.orientations_xyzw, stamps,
                 position_cov=full, orientation_cov=rot_cov), np.eye(3), 1.0)
    assert mixed is not None and mixed.position is not None and mixed.planar is not None
    assert (mixed.position.n, mixed.position.n_singular, mixed.planar.n) == (n // 2, n - n // 2, n)
    assert np.isnan(mixed.position.values[n // 2:]).all()


def test_no_planar_nees_when_every_covariance_is_regular():
    ref, p, q, pos_cov, rot_cov, stamps, _ = synthetic(50, seed=12)
    got = nees_of(ref, Trajectory(p, q, stamps, "est", position_cov=pos_cov, orientation_cov=rot_cov), "se3")
    assert got is not None and got.planar is None and "planar" not in got.to_dict()


def test_chi2_of_any_degrees_of_freedom():
    # the closed forms of 2 and 3 degrees of freedom
    for x in (0.01, 0.5, 3.0, 9.0, 40.0):
        assert chi2_cdf(x, 2) == pytest.approx(1 - math.exp(-x / 2), abs=1e-14)
        closed_3 = math.erf(math.sqrt(x / 2)) - math.sqrt(2 * x / math.pi) * math.exp(-x / 2)
        assert chi2_cdf(x, 3) == pytest.approx(closed_3, abs=1e-14)
    # the tables' quantiles (NIST / Abramowitz and Stegun), and a large dof by the Wilson-Hilferty approximation
    assert chi2_quantile(0.975, 1) == pytest.approx(5.023886, abs=1e-6)
    assert chi2_quantile(0.025, 30) == pytest.approx(16.790772, abs=1e-6)
    assert chi2_quantile(0.975, 30) == pytest.approx(46.979242, abs=1e-6)
    k, z = 3000, 1.959963984540054
    assert chi2_quantile(0.975, k) == pytest.approx(k * (1 - 2 / (9 * k) + z * math.sqrt(2 / (9 * k))) ** 3, rel=1e-5)
    # N runs of d dof: the bounds of the average, chi2(N d) / N
    lo, hi = anees_bounds_95(3, 10)
    assert lo == pytest.approx(chi2_quantile(0.025, 30) / 10) and hi == pytest.approx(chi2_quantile(0.975, 30) / 10)
    assert anees_bounds_95(3) == CHI2_3_BOUNDS_95


def test_interpolated_association_takes_the_nearer_poses_covariance() -> None:
    from slameval.core.associate import interpolate_at

    n = 5
    cov = np.eye(3)[None] * np.arange(1.0, n + 1)[:, None, None]
    traj = Trajectory(np.zeros((n, 3)), np.tile([0.0, 0, 0, 1], (n, 1)), np.arange(n, dtype=np.int64) * 10,
                      position_cov=cov, orientation_cov=2 * cov)
    at = interpolate_at(traj, np.array([0, 4, 6, 15, 39], dtype=np.int64))
    np.testing.assert_array_equal(at.position_cov[:, 0, 0], [1, 1, 2, 2, 5])  # 15 is a tie: the earlier pose
    np.testing.assert_array_equal(at.orientation_cov, 2 * at.position_cov)
