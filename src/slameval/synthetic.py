"""Realistic synthetic trajectory pairs for demos, tests and benchmarks.

:func:`make_pair` draws a smooth 3D ground-truth path (a wandering figure of Lissajous loops
with a yawing, gently pitching body) at a high rate, and an estimate of it as a SLAM system
would report it: at a lower rate, with a clock offset, white noise, a slow drift, one
loop-closure jump, and expressed in an arbitrary world frame (a random rigid transform).

:func:`write_fixtures` writes the small files the test suite runs on (tests/data: TUM, KITTI
with a times file, EuRoC, a ROS 1 bag and an MCAP file), made once and committed with evo's
numbers on them (tests/data/make_fixtures.py).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from slameval.core.rotations import quat_multiply, quat_normalize, quat_rotate
from slameval.core.trajectory import Trajectory


@dataclass(frozen=True)
class SyntheticTruth:
    """What was done to the estimate, so that a test can check it is recovered."""

    time_offset_s: float
    world_rotation_xyzw: np.ndarray
    world_translation: np.ndarray
    jump_time_s: float
    jump: np.ndarray


def _ground_truth_at(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (m) and orientations along the path at times t (s from the start)."""
    w = 2 * np.pi / 60.0
    p = np.stack(
        [4.0 * np.sin(w * t) + 0.5 * np.sin(3.1 * w * t), 3.0 * np.sin(2 * w * t + 0.3),
         1.2 + 0.3 * np.sin(0.7 * w * t)], axis=1,
    )
    v = np.gradient(p, axis=0) if len(t) > 1 else np.array([[1.0, 0.0, 0.0]])
    yaw = np.arctan2(v[:, 1], v[:, 0])
    pitch = 0.05 * np.sin(1.3 * w * t)
    roll = 0.03 * np.sin(2.1 * w * t + 1.0)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    q = np.stack([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                  cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy], axis=1)
    return p, q


def make_pair(
    n_est: int = 2000,
    ref_rate_hz: float = 100.0,
    est_rate_hz: float = 20.0,
    *,
    time_offset_s: float = 0.004,
    noise_m: float = 0.01,
    noise_rad: float = 0.002,
    drift_m_per_m: float = 0.005,
    jump_m: float = 0.15,
    start_s: float = 1_700_000_000.0,
    seed: int = 0,
) -> tuple[Trajectory, Trajectory, SyntheticTruth]:
    """(ground truth, estimate, truth) with ``n_est`` estimate poses.

    The estimate is sampled at ``est_rate_hz`` and stamped ``time_offset_s`` late; its error
    grows by ``drift_m_per_m`` of the travelled distance, jumps by ``jump_m`` at a loop
    closure two thirds of the way, has white noise, and its world frame is rotated and
    shifted at random.
    """
    rng = np.random.default_rng(seed)
    duration = n_est / est_rate_hz
    ref, t_est_true_ns, t = _sampled(n_est, ref_rate_hz, est_rate_hz, start_s, "synthetic ground truth")
    p, q = _ground_truth_at(t)
    dist = Trajectory(p).distances()
    drift_dir = np.array([0.6, -0.8, 0.1]) / np.linalg.norm([0.6, -0.8, 0.1])
    jump_time = duration * 2 / 3
    jump = jump_m * np.array([0.0, 0.6, 0.8])
    p = p + drift_m_per_m * dist[:, None] * drift_dir + (t > jump_time)[:, None] * jump
    r_world, t_world, p, q = _observed(p, q, noise_m, noise_rad, rng)
    est = Trajectory(p, q, t_est_true_ns + int(round(time_offset_s * 1e9)), "synthetic estimate")
    return ref, est, SyntheticTruth(time_offset_s, r_world, t_world, jump_time, jump)


def _sampled(n_est: int, ref_rate_hz: float, est_rate_hz: float, start_s: float, ref_name: str
             ) -> tuple[Trajectory, np.ndarray, np.ndarray]:
    """(the ground truth at ``ref_rate_hz``, the estimate's true stamps (ns) at ``est_rate_hz``,
    the same in s from ``start_s``) over the ``n_est / est_rate_hz`` seconds from ``start_s``."""
    duration = n_est / est_rate_hz
    n_ref = int(round(duration * ref_rate_hz)) + 1
    start_ns = int(round(start_s * 1e9))
    ref_ns = start_ns + np.round(np.arange(n_ref) * (1e9 / ref_rate_hz)).astype(np.int64)
    p_ref, q_ref = _ground_truth_at((ref_ns - start_ns) / 1e9)
    true_ns = start_ns + np.round((1 + np.arange(n_est)) * (1e9 / est_rate_hz)).astype(np.int64)
    return Trajectory(p_ref, q_ref, ref_ns, ref_name), true_ns, (true_ns - start_ns) / 1e9


def _observed(p: np.ndarray, q: np.ndarray, noise_m: float, noise_rad: float, rng: np.random.Generator
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(rotation xyzw, translation, positions, orientations): the poses with white noise of
    ``noise_m`` per axis and ``noise_rad`` of rotation, in a world frame rotated about a random
    axis by up to 180 deg and shifted by up to 10 m per axis."""
    p = p + rng.normal(scale=noise_m, size=p.shape)
    dq = np.concatenate([rng.normal(scale=noise_rad / 2, size=(len(p), 3)), np.ones((len(p), 1))], axis=1)
    q = quat_normalize(quat_multiply(q, dq))
    axis = rng.normal(size=3)
    angle = rng.uniform(0, np.pi)
    r_world = np.concatenate([np.sin(angle / 2) * axis / np.linalg.norm(axis), [np.cos(angle / 2)]])
    t_world = rng.uniform(-10, 10, size=3)
    rb = np.broadcast_to(r_world, (len(p), 4))
    return r_world, t_world, quat_rotate(rb, p) + t_world, quat_normalize(quat_multiply(rb, q))


RUN_KINDS = ("drift", "jump", "jumps", "noise")


@dataclass(frozen=True)
class RunTruth:
    """What :func:`make_run` injected: the ``kind``; each jump's estimate stamp (s, the first pose
    that has it), its size (m); the drift (m per m travelled) and the white noise (m per axis);
    the world frame the estimate is expressed in."""

    kind: str
    jump_stamps_s: tuple[float, ...]
    jump_sizes_m: tuple[float, ...]
    drift_m_per_m: float
    noise_m: float
    world_rotation_xyzw: np.ndarray
    world_translation: np.ndarray


def make_run(
    kind: str,
    n: int = 2000,
    *,
    seed: int = 0,
    ref_rate_hz: float = 100.0,
    est_rate_hz: float = 20.0,
    time_offset_s: float = 0.004,
    noise_m: float | None = None,
    noise_rad: float = 0.002,
    drift_m_per_m: float = 0.01,
    jump_m: tuple[float, float] = (0.1, 0.3),
    start_s: float = 1_700_000_000.0,
) -> tuple[Trajectory, Trajectory, RunTruth]:
    """(ground truth, estimate, truth) of a run with one kind of error, on make_pair's path:

    - ``drift``: the error grows by ``drift_m_per_m`` of the distance travelled, in a fixed direction;
    - ``jump``: one jump of a random size in ``jump_m`` and direction, between 25 % and 75 % of the run;
    - ``jumps``: two such jumps, one in 15-45 % of the run, one in 55-85 %;
    - ``noise``: white noise only.

    Every kind has white position noise of ``noise_m`` per axis (default 3 mm; 2 cm for
    ``noise``) and orientation noise, is stamped ``time_offset_s`` late and expressed in a
    random world frame. ``n`` estimate poses at ``est_rate_hz``, the reference at ``ref_rate_hz``."""
    if kind not in RUN_KINDS:
        raise ValueError(f"kind must be one of {', '.join(RUN_KINDS)}, got {kind!r}")
    rng = np.random.default_rng(seed)
    sigma = (0.02 if kind == "noise" else 0.003) if noise_m is None else noise_m
    duration = n / est_rate_hz
    start_ns = int(round(start_s * 1e9))
    ref, true_ns, t = _sampled(n, ref_rate_hz, est_rate_hz, start_s, f"synthetic ground truth ({kind})")
    est_ns = true_ns + int(round(time_offset_s * 1e9))
    p, q = _ground_truth_at(t)
    drift = drift_m_per_m if kind == "drift" else 0.0
    if drift:
        direction = rng.normal(size=3)
        p = p + drift * Trajectory(p).distances()[:, None] * (direction / np.linalg.norm(direction))
    spans = {"jump": [(0.25, 0.75)], "jumps": [(0.15, 0.45), (0.55, 0.85)]}.get(kind, [])
    stamps: list[float] = []
    sizes: list[float] = []
    for lo, hi in spans:
        at = int(np.searchsorted(t, rng.uniform(lo, hi) * duration, side="right"))
        size = float(rng.uniform(*jump_m))
        direction = rng.normal(size=3)
        p[at:] += size * direction / np.linalg.norm(direction)
        stamps.append(float(est_ns[at] - start_ns) / 1e9 + start_s)
        sizes.append(size)
    r_world, t_world, p, q = _observed(p, q, sigma, noise_rad, rng)
    est = Trajectory(p, q, est_ns, f"synthetic estimate ({kind})")
    return ref, est, RunTruth(kind, tuple(stamps), tuple(sizes), drift, sigma, r_world, t_world)


# --------------------------------------------------------------------------- test fixtures
#
# write_fixtures() writes the small files under tests/data that the test suite runs on when the
# real reference data (../shared/data) is not there: one synthetic pair per input kind, in the
# spellings real files use (TUM ground truth at 4 decimals, ORB-SLAM's 9 decimals, KITTI's %e
# matrices, EuRoC's integer-nanosecond CSV, numpy's %.18e, a ROS 1 bag and an MCAP file).
# tests/data/make_fixtures.py calls it once and then runs evo on the files; the files are
# committed, so nothing needs to reproduce them bit for bit later.

FIXTURE_FILES = (
    "tum_groundtruth.txt", "tum_estimate.txt", "tum_estimate_drift.txt", "tum_keyframes_mono.txt",
    "kitti_groundtruth.txt", "kitti_estimate.txt", "kitti_times.txt",
    "euroc_groundtruth.csv", "euroc_estimate.txt",
    "poses.bag", "poses.mcap",
)
BAG_CAMERA = (0.1, -0.05, 0.2, -0.5, 0.5, -0.5, 0.5)  # the bag's static base_link -> camera: x y z qx qy qz qw


@dataclass(frozen=True)
class Poses:
    """Stamped poses with orientations, all three present (what the fixtures are made of)."""

    stamps_ns: np.ndarray
    positions: np.ndarray
    quats_xyzw: np.ndarray

    @classmethod
    def of(cls, t: Trajectory) -> Poses:
        if t.stamps_ns is None or t.orientations_xyzw is None:
            raise ValueError("a fixture needs stamps and orientations")
        return cls(t.stamps_ns, t.positions, t.orientations_xyzw)

    def take(self, index: np.ndarray) -> Poses:
        return Poses(self.stamps_ns[index], self.positions[index], self.quats_xyzw[index])

    def distances(self) -> np.ndarray:
        return Trajectory(self.positions).distances()


@dataclass(frozen=True)
class Fixtures:
    """Every fixture as values, before it is written (see :func:`write_fixtures`)."""

    tum_ref: Poses
    tum_est: Poses
    tum_drift: Poses
    tum_mono: Poses
    kitti_ref: np.ndarray  # (n, 4, 4)
    kitti_est: np.ndarray
    kitti_times: np.ndarray  # (n,) seconds
    euroc_ref: Poses
    euroc_est: Poses
    bag_ref: Poses
    bag_est: Poses
    mcap_ref: Poses
    mcap_est: Poses


def _yaw_only_world(est: Poses, truth: SyntheticTruth, yaw: float, shift: list[float]) -> Poses:
    """The estimate in a gravity-aligned world frame (rotated about z only), as a
    visual-inertial system reports it, instead of make_pair's random world frame."""
    n = len(est.stamps_ns)
    inv = np.broadcast_to(truth.world_rotation_xyzw * np.array([-1.0, -1.0, -1.0, 1.0]), (n, 4))
    p = quat_rotate(inv, est.positions - truth.world_translation)
    q = quat_multiply(inv, est.quats_xyzw)
    r = np.broadcast_to(np.array([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)]), (n, 4))
    return Poses(est.stamps_ns, quat_rotate(r, p) + np.asarray(shift), quat_normalize(quat_multiply(r, q)))


def _rows(stamps: list[str] | None, values: np.ndarray, fmt: str, sep: str = " ") -> str:
    lines = [sep.join(r) for r in np.char.mod(fmt, values).tolist()]
    if stamps is not None:
        lines = [s + sep + r for s, r in zip(stamps, lines)]
    return "\n".join(lines) + "\n"


def _seconds(stamps_ns: np.ndarray, decimals: int) -> list[str]:
    """The exact decimal seconds of integer nanoseconds, at ``decimals`` (they must be whole there)."""
    sec, frac = np.divmod(stamps_ns.astype(np.int64), 10**9)
    scale = 10 ** (9 - decimals)
    if np.any(frac % scale):
        raise ValueError(f"stamps are not whole at {decimals} decimals")
    return [f"{s}.{f // scale:0{decimals}d}" for s, f in zip(sec.tolist(), frac.tolist())]


def _tum(t: Poses, decimals: int, fmt: str, header: str = "") -> str:
    return header + _rows(_seconds(t.stamps_ns, decimals), np.hstack([t.positions, t.quats_xyzw]), fmt)


def _axis_rotations(axis: int, angle: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations by ``angle`` about the x (0), y (1) or z (2) axis."""
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.zeros((len(angle), 3, 3))
    m[:, axis, axis] = 1.0
    m[:, i, i], m[:, i, j], m[:, j, i], m[:, j, j] = c, -s, s, c
    return m


def _kitti_path(n: int, step_m: float, rng: np.random.Generator) -> np.ndarray:
    """(n, 4, 4) camera poses as the KITTI ground truth has them: x right, y down, z forward,
    the first the identity; a drive of straights and turns on gently rolling ground."""
    k = np.arange(n)
    yaw_rate = np.zeros(n)
    for start, turn in ((30, 90.0), (75, -60.0), (120, 120.0), (170, -90.0), (215, 45.0)):
        yaw_rate += np.radians(turn) / 12 * ((k >= start) & (k < start + 12))
    yaw = np.cumsum(yaw_rate) - yaw_rate[0]
    pitch = 0.02 * np.sin(2 * np.pi * k / 90.0)
    roll = 0.01 * np.sin(2 * np.pi * k / 50.0 + 1.0)
    speed = step_m * (1 + 0.15 * np.sin(2 * np.pi * k / 70.0)) + rng.normal(scale=0.02, size=n)
    forward = np.stack([np.sin(yaw) * np.cos(pitch), -np.sin(pitch), np.cos(yaw) * np.cos(pitch)], axis=1)
    m = np.tile(np.eye(4), (n, 1, 1))
    m[:, :3, :3] = _axis_rotations(1, yaw) @ _axis_rotations(0, pitch) @ _axis_rotations(2, roll)
    m[1:, :3, 3] = np.cumsum(speed[:-1, None] * forward[:-1], axis=0)
    m[0] = np.eye(4)
    return m


def _small_rotations(v: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations of rotation vectors ``v`` (n, 3) (Rodrigues)."""
    th = np.maximum(np.linalg.norm(v, axis=-1), 1e-300)[:, None, None]
    k = np.zeros((len(v), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    k = k - np.swapaxes(k, -1, -2)
    return np.eye(3) + np.sin(th) / th * k + (1 - np.cos(th)) / th**2 * (k @ k)


def make_kitti_pair(n: int = 260, step_m: float = 3.5, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(ground truth, estimate) as (n, 4, 4) pose matrices in KITTI's camera convention: a drive
    of about ``n * step_m`` metres, and a stereo-odometry estimate of it that chains the true
    frame-to-frame motions with a 0.4 % scale error, a small yaw bias and noise."""
    rng = np.random.default_rng(seed)
    gt = _kitti_path(n, step_m, rng)
    motion = np.linalg.inv(gt[:-1]) @ gt[1:]
    err = np.tile(np.eye(4), (n - 1, 1, 1))
    err[:, :3, :3] = _small_rotations(rng.normal(scale=2e-4, size=(n - 1, 3)) + np.array([0.0, 3e-4, 0.0]))
    est_motion = motion @ err
    est_motion[:, :3, 3] = motion[:, :3, 3] * 1.004 + rng.normal(scale=0.01, size=(n - 1, 3))
    est = np.tile(np.eye(4), (n, 1, 1))
    for i in range(1, n):
        est[i] = est[i - 1] @ est_motion[i - 1]
    return gt, est


def _euroc(t: Poses, rng: np.random.Generator) -> str:
    """EuRoC state ground truth: ns stamp, p, q (w x y z), velocity, gyro and accelerometer biases."""
    v = np.gradient(t.positions, axis=0) / np.median(np.diff(t.stamps_ns) / 1e9)
    bw = np.array([-0.0022, 0.0207, 0.0758]) + np.cumsum(rng.normal(scale=1e-5, size=(len(v), 3)), axis=0)
    ba = np.array([-0.0133, 0.1035, 0.0931]) + np.cumsum(rng.normal(scale=1e-5, size=(len(v), 3)), axis=0)
    values = np.hstack([t.positions, t.quats_xyzw[:, [3, 0, 1, 2]], v, bw, ba])
    header = ("#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], "
              "v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], "
              "b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], "
              "b_a_RS_S_z [m s^-2]\n")
    return header + _rows([str(s) for s in t.stamps_ns.tolist()], values, "%.6f", sep=",")


def fixture_poses() -> Fixtures:
    """The fixtures' poses (deterministic: fixed seeds)."""
    rng = np.random.default_rng(111)
    # TUM: 20 Hz motion capture with a 1 s dropout; a 10 Hz SLAM estimate stamped 4 ms late with
    # +-2 ms jitter; the same estimate with an added drift; monocular keyframes (scale 0.4)
    ref_t, est_t, _ = make_pair(200, ref_rate_hz=20.0, est_rate_hz=10.0, seed=11)
    ref = Poses.of(ref_t)
    t_ref = (ref.stamps_ns - ref.stamps_ns[0]) / 1e9
    ref = ref.take(np.flatnonzero(~((t_ref >= 8.0) & (t_ref < 9.0))))
    est = Poses.of(est_t)
    jitter_ns = 1000 * rng.integers(-2000, 2001, size=len(est.stamps_ns)).astype(np.int64)
    est = Poses(est.stamps_ns + jitter_ns, est.positions, est.quats_xyzw)
    drift_dir = np.array([0.3, 0.9, -0.3]) / np.linalg.norm([0.3, 0.9, -0.3])
    drift = Poses(est.stamps_ns, est.positions + 0.03 * est.distances()[:, None] * drift_dir, est.quats_xyzw)
    kf = est.take(np.arange(0, len(est.stamps_ns), 2))
    mono = Poses(kf.stamps_ns, 0.4 * kf.positions, kf.quats_xyzw)
    # KITTI: ~900 m of driving, matched by index, and a times file at about 10 Hz
    kitti_ref, kitti_est = make_kitti_pair(260, 3.5, seed=13)
    times = np.round((np.arange(260) * 0.1036 + rng.normal(scale=2e-4, size=260)) * 1e6) / 1e6
    times[0] = 0.0
    # EuRoC: 20 Hz state ground truth with irregular ns stamps; a gravity-aligned 10 Hz VIO
    # estimate (its world frame yawed and shifted) stamped 1 ms late
    eref_t, eest_t, etruth = make_pair(150, ref_rate_hz=20.0, est_rate_hz=10.0, time_offset_s=0.001, seed=12,
                                       start_s=1_403_715_524.0)
    eref = Poses.of(eref_t)
    eref = Poses(eref.stamps_ns + rng.integers(-5000, 5001, size=len(eref.stamps_ns)).astype(np.int64),
                 eref.positions, eref.quats_xyzw)
    eest = _yaw_only_world(Poses.of(eest_t), etruth, yaw=2.1, shift=[0.8, -0.4, 0.1])
    # ROS 1 bag: PoseStamped ground truth (10 Hz) and estimate (5 Hz); the estimate also as TF
    # odom -> base_link, beside a static base_link -> camera
    bref, best, _ = make_pair(60, ref_rate_hz=10.0, est_rate_hz=5.0, seed=14, start_s=1_600_000_000.0)
    # MCAP: nav_msgs/Odometry at 5 Hz and a PoseWithCovarianceStamped localisation at 2.5 Hz
    mref, mest, _ = make_pair(24, ref_rate_hz=5.0, est_rate_hz=2.5, time_offset_s=0.003, seed=15,
                              start_s=1_650_000_000.0)
    return Fixtures(ref, est, drift, mono, kitti_ref, kitti_est, times, eref, eest, Poses.of(bref),
                    Poses.of(best), Poses.of(mref), Poses.of(mest))


def write_fixtures(folder: str) -> list[str]:
    """Write the test fixtures (FIXTURE_FILES) into ``folder``; returns their paths. The bag
    and the MCAP file need the ``rosbags`` package."""
    fx = fixture_poses()
    os.makedirs(folder, exist_ok=True)
    paths: list[str] = []

    def put(name: str, text: str) -> None:
        path = os.path.join(folder, name)
        with open(path, "w", newline="\n") as f:
            f.write(text)
        paths.append(path)

    header = "# ground truth trajectory (slameval.synthetic)\n# timestamp tx ty tz qx qy qz qw\n"
    put("tum_groundtruth.txt", _tum(fx.tum_ref, 4, "%.4f", header))
    put("tum_estimate.txt", _tum(fx.tum_est, 6, "%.9f"))
    put("tum_estimate_drift.txt", _tum(fx.tum_drift, 6, "%.9f"))
    put("tum_keyframes_mono.txt", _tum(fx.tum_mono, 6, "%.7f"))
    put("kitti_groundtruth.txt", _rows(None, fx.kitti_ref[:, :3].reshape(-1, 12), "%e"))
    put("kitti_estimate.txt", _rows(None, fx.kitti_est[:, :3].reshape(-1, 12), "%.9f"))
    put("kitti_times.txt", _rows(None, fx.kitti_times[:, None], "%e"))
    put("euroc_groundtruth.csv", _euroc(fx.euroc_ref, np.random.default_rng(112)))
    e = fx.euroc_est
    put("euroc_estimate.txt", _rows(None, np.hstack([e.stamps_ns[:, None] / 1e9, e.positions, e.quats_xyzw]),
                                    "%.18e"))
    paths.append(_write_ros1_bag(os.path.join(folder, "poses.bag"), fx.bag_ref, fx.bag_est))
    paths.append(_write_mcap(os.path.join(folder, "poses.mcap"), fx.mcap_ref, fx.mcap_est))
    return paths


# rosbags' message classes are built at run time: the helpers below are untyped to mypy.


def _header(ts: Any, ns: int, frame: str) -> Any:
    cls = ts.types["std_msgs/msg/Header"]
    extra = {"seq": 0} if "seq" in cls.__dataclass_fields__ else {}
    sec, nsec = divmod(int(ns), 10**9)
    return cls(**extra, stamp=ts.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame)


def _pose(ts: Any, p: list[float], q: list[float]) -> Any:
    t = ts.types
    return t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
                                       orientation=t["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]))


def _transform(ts: Any, ns: int, parent: str, child: str, p: Sequence[float], q: Sequence[float]) -> Any:
    t = ts.types
    vec = t["geometry_msgs/msg/Vector3"](x=p[0], y=p[1], z=p[2])
    rot = t["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3])
    return t["geometry_msgs/msg/TransformStamped"](header=_header(ts, ns, parent), child_frame_id=child,
                                                   transform=t["geometry_msgs/msg/Transform"](translation=vec,
                                                                                              rotation=rot))


def _each(t: Poses) -> Iterator[tuple[int, list[float], list[float]]]:
    return zip(t.stamps_ns.tolist(), t.positions.tolist(), t.quats_xyzw.tolist())


def _write_ros1_bag(path: str, ref: Poses, est: Poses) -> str:
    """groundtruth and estimate (PoseStamped), /tf odom -> base_link (the estimate, recorded
    2 ms after its stamp) and /tf_static base_link -> camera."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts: Any = get_typestore(Stores.ROS1_NOETIC)
    ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    pose_type, tf_type = "geometry_msgs/msg/PoseStamped", "tf2_msgs/msg/TFMessage"
    msgs: list[tuple[int, str, bytes]] = []
    for topic, traj, frame in (("groundtruth", ref, "world"), ("estimate", est, "map")):
        for ns, p, q in _each(traj):
            m = ts.types[pose_type](header=_header(ts, ns, frame), pose=_pose(ts, p, q))
            msgs.append((ns, topic, ts.serialize_ros1(m, pose_type)))
    for ns, p, q in _each(est):
        m = ts.types[tf_type](transforms=[_transform(ts, ns, "odom", "base_link", p, q)])
        msgs.append((ns + 2_000_000, "/tf", ts.serialize_ros1(m, tf_type)))
    t0 = int(est.stamps_ns[0])
    static = ts.types[tf_type](transforms=[_transform(ts, t0, "base_link", "camera", BAG_CAMERA[:3], BAG_CAMERA[3:])])
    msgs.append((t0, "/tf_static", ts.serialize_ros1(static, tf_type)))
    if os.path.exists(path):
        os.unlink(path)
    with Writer(path) as w:
        conns = {topic: w.add_connection(topic, msgtype, typestore=ts) for topic, msgtype in (
            ("groundtruth", pose_type), ("estimate", pose_type), ("/tf", tf_type), ("/tf_static", tf_type))}
        for rec, topic, raw in sorted(msgs, key=lambda m: m[0]):
            w.write(conns[topic], rec, raw)
    return path


def _write_mcap(path: str, ref: Poses, est: Poses) -> str:
    """/odom (nav_msgs/Odometry, the reference) and /amcl_pose (PoseWithCovarianceStamped, the
    estimate, published 30 ms after its stamp) in a bare ROS 2 .mcap file."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts: Any = get_typestore(Stores.LATEST)
    t = ts.types
    odom, amcl = "nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseWithCovarianceStamped"
    cov = np.zeros(36)
    cov[[0, 7, 14, 21, 28, 35]] = [0.02, 0.02, 1e-6, 1e-6, 1e-6, 0.01]
    speed = np.linalg.norm(np.gradient(ref.positions, axis=0), axis=1) / np.median(np.diff(ref.stamps_ns) / 1e9)
    with tempfile.TemporaryDirectory() as tmp:
        bag = os.path.join(tmp, "poses")
        with Writer(bag, version=8, storage_plugin=StoragePlugin.MCAP) as w:
            c_odom = w.add_connection("/odom", odom, typestore=ts)
            c_amcl = w.add_connection("/amcl_pose", amcl, typestore=ts)
            msgs: list[tuple[int, Any, bytes]] = []
            for (ns, p, q), v in zip(_each(ref), speed.tolist()):
                twist = t["geometry_msgs/msg/Twist"](linear=t["geometry_msgs/msg/Vector3"](x=v, y=0.0, z=0.0),
                                                     angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0))
                m = t[odom](header=_header(ts, ns, "odom"), child_frame_id="base_link",
                            pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(ts, p, q), covariance=cov),
                            twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov))
                msgs.append((ns, c_odom, ts.serialize_cdr(m, odom)))
            for ns, p, q in _each(est):
                m = t[amcl](header=_header(ts, ns, "map"),
                            pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(ts, p, q), covariance=cov))
                msgs.append((ns + 30_000_000, c_amcl, ts.serialize_cdr(m, amcl)))
            for rec, conn, raw in sorted(msgs, key=lambda m: m[0]):
                w.write(conn, rec, raw)
        shutil.copyfile(os.path.join(bag, "poses.mcap"), path)
    return path
