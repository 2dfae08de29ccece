"""ANEES over runs (metrics/consistency.py): N runs drawn from their own covariances are
consistent, with too small covariances overconfident, too large underconfident; the ANEES per
timestep is the mean of the runs' NEES at the common reference timesteps, against the bounds of
chi2(N d) / N; the command line and its figures."""

from __future__ import annotations

import json

import numpy as np
import pytest

from slameval import SlamevalError
from slameval.core.associate import SyncOptions
from slameval.core.nees import anees_bounds_95
from slameval.core.trajectory import Trajectory
from slameval.metrics.consistency import ConsistencyOptions, nees_consistency
from test_nees import draws, qexp, qmat, qmul, random_psd, random_quats, write_ov_eval

N_POSES = 400
PERIOD_NS = 50_000_000


def reference(seed: int = 0) -> Trajectory:
    rng = np.random.default_rng(seed)
    stamps = 10**12 + np.arange(N_POSES, dtype=np.int64) * PERIOD_NS
    return Trajectory(np.cumsum(rng.normal(size=(N_POSES, 3)) * 0.2, axis=0), random_quats(N_POSES, rng), stamps,
                      "ref")


def run_of(ref: Trajectory, seed: int, cov_scale: float = 1.0, drop: float = 0.0, world: bool = False):
    """One run: errors drawn from its own covariances (reported times ``cov_scale``), its stamps
    jittered by under 5 ms, a share ``drop`` of its poses missing; in a random world frame when
    ``world``. Returns (trajectory, stamps, positions, quaternions, pos_cov, rot_cov)."""
    rng = np.random.default_rng(1000 + seed)
    n = len(ref)
    joint = random_psd(n, 6, 1.0, rng) * np.outer([0.05] * 3 + [0.02] * 3, [0.05] * 3 + [0.02] * 3)
    joint[:, :3, 3:] = joint[:, 3:, :3] = 0.0  # no position-rotation cross terms (the readers keep none)
    e = draws(joint, rng)
    q_w = random_quats(1, rng) if world else np.array([[0.0, 0, 0, 1]])
    r_w, t_w = qmat(q_w)[0], (rng.normal(size=3) * 20 if world else np.zeros(3))
    p = ref.positions @ r_w.T + t_w + e[:, :3]
    q = qmul(qmul(np.repeat(q_w, n, axis=0), ref.orientations_xyzw), qexp(-e[:, 3:]))
    stamps = ref.stamps_ns + rng.integers(-4_000_000, 4_000_000, size=n)
    keep = np.sort(rng.permutation(n)[: n - int(drop * n)])
    pos_cov, rot_cov = joint[:, :3, :3] * cov_scale, joint[:, 3:, 3:] * cov_scale
    traj = Trajectory(p[keep], q[keep], stamps[keep], f"run{seed}", position_cov=pos_cov[keep],
                      orientation_cov=rot_cov[keep])
    return traj, stamps[keep], p[keep], q[keep], pos_cov[keep], rot_cov[keep]


SYNC = SyncOptions(max_dt=0.01)


@pytest.mark.parametrize("scale, verdict", [(1.0, "consistent"), (0.25, "overconfident"), (4.0, "underconfident")])
def test_ten_runs_drawn_from_their_covariances(scale, verdict):
    ref = reference()
    runs = [run_of(ref, i, scale)[0] for i in range(10)]
    got = nees_consistency(ref, runs, sync=SYNC)
    assert got.verdict == verdict and got.n_runs == 10
    assert set(got.parts) == {"position", "orientation"}  # regular covariances: no planar part
    lo, hi = anees_bounds_95(3, 10)
    for part in got.parts.values():
        assert part.verdict == verdict and part.bounds == (lo, hi) and part.anees.size == N_POSES
        assert part.mean == pytest.approx(3.0 / scale, rel=0.1)
        if scale == 1.0:
            assert part.frac_outside < 0.1
        else:  # every timestep on the wrong side
            assert (part.frac_above if scale < 1 else part.frac_below) > 0.9


def test_anees_is_the_mean_of_the_runs_nees_at_the_common_reference_stamps():
    ref = reference(1)
    runs = [run_of(ref, i, drop=0.1)[0] for i in range(5)]
    got = nees_consistency(ref, runs, sync=SYNC)
    position = got.parts["position"]
    # the reference stamps every run was matched to, and the mean of their NEES there
    matched = [dict(zip(r.ref.stamps_ns.tolist(), r.nees.position.values.tolist())) for r in got.runs]
    common = sorted(set.intersection(*(set(m) for m in matched)))
    assert position.stamps_ns.tolist() == common and len(common) < N_POSES
    np.testing.assert_allclose(position.anees, [np.mean([m[t] for m in matched]) for t in common], rtol=1e-12)
    assert {w.code for w in got.warnings} == {"anees_position_timesteps_left_out",
                                             "anees_orientation_timesteps_left_out"}
    above = (position.anees > position.bounds[1]).mean()
    assert position.frac_above == pytest.approx(above) and got.to_dict()["anees"]["position"]["n_timesteps"] == \
        len(common)


def test_runs_in_their_own_world_frames_through_an_alignment():
    ref = reference(2)
    runs = [run_of(ref, i, world=True)[0] for i in range(8)]
    got = nees_consistency(ref, runs, align="se3", sync=SYNC)
    assert got.verdict == "consistent"
    assert all(abs(p.mean - 3.0) < 0.3 for p in got.parts.values())


def test_max_outside_decides_the_verdict():
    ref = reference()
    runs = [run_of(ref, i, 0.8)[0] for i in range(10)]  # slightly overconfident
    loose = nees_consistency(ref, runs, ConsistencyOptions(max_outside=1.0), sync=SYNC)
    strict = nees_consistency(ref, runs, ConsistencyOptions(max_outside=0.0), sync=SYNC)
    assert loose.verdict == "consistent" and strict.verdict == "overconfident"
    assert loose.parts["position"].frac_outside == strict.parts["position"].frac_outside > 0


def test_planar_runs_have_a_planar_anees():
    ref = reference(3)
    ref = Trajectory(ref.positions * [1, 1, 0], qexp(np.column_stack([np.zeros((N_POSES, 2)),
                                                                     np.linspace(0, 6, N_POSES)])), ref.stamps_ns)
    runs = []
    for i in range(6):
        rng = np.random.default_rng(50 + i)
        sd = rng.uniform(0.05, 0.2, size=(N_POSES, 3))  # x, y, yaw
        e = rng.normal(size=(N_POSES, 3)) * sd
        pos_cov = np.zeros((N_POSES, 3, 3))
        pos_cov[:, 0, 0], pos_cov[:, 1, 1] = sd[:, 0] ** 2, sd[:, 1] ** 2
        rot_cov = np.zeros((N_POSES, 3, 3))
        rot_cov[:, 2, 2] = sd[:, 2] ** 2
        q = qmul(ref.orientations_xyzw, qexp(np.column_stack([np.zeros((N_POSES, 2)), -e[:, 2]])))
        runs.append(Trajectory(ref.positions + np.column_stack([e[:, :2], np.zeros(N_POSES)]), q, ref.stamps_ns,
                               position_cov=pos_cov, orientation_cov=rot_cov))
    got = nees_consistency(ref, runs, sync=SYNC)
    assert set(got.parts) == {"planar"} and got.verdict == "consistent"
    assert abs(got.parts["planar"].mean - 3.0) < 0.25


def test_a_run_without_covariances_is_an_error():
    ref = reference()
    run = run_of(ref, 0)[0]
    with pytest.raises(SlamevalError, match="run 2 .* has no covariances"):
        nees_consistency(ref, [run, Trajectory(run.positions, run.orientations_xyzw, run.stamps_ns, "bare")],
                         sync=SYNC)
    with pytest.raises(SlamevalError, match="no runs"):
        nees_consistency(ref, [], sync=SYNC)


# ------------------------------------------------------------------------- the command line and figures


def cli(*args):
    from test_plot_command import run_cli

    return run_cli("nees", *args)


@pytest.fixture(scope="module")
def ov_eval_runs(tmp_path_factory):
    """A reference in TUM and 6 runs as ov_eval's 20-column files (some poses missing), with
    their own covariances and with them divided by 4."""
    d = tmp_path_factory.mktemp("runs")
    ref = reference(4)
    rows = np.column_stack([ref.stamps_ns / 1e9, ref.positions, ref.orientations_xyzw])
    (d / "ref.txt").write_text("".join(f"{r[0]:.9f} " + " ".join(f"{x:.17g}" for x in r[1:]) + "\n" for r in rows))
    honest, over = [], []
    for i in range(6):
        _, stamps, p, q, pos_cov, rot_cov = run_of(ref, i, drop=0.05)
        for scale, names in ((1.0, honest), (0.25, over)):
            f = d / f"run{i}_{scale:g}.txt"
            write_ov_eval(f, stamps, p, q, rot_cov * scale, pos_cov * scale)
            names.append(str(f))
    return str(d / "ref.txt"), honest, over


def test_command_line_verdicts_and_json(ov_eval_runs):
    ref, honest, over = ov_eval_runs
    got = cli(ref, *honest, "--json")
    assert got.returncode == 0, got.stderr
    obj = json.loads(got.stdout)
    assert obj["verdict"] == "consistent" and obj["n_runs"] == 6 and len(obj["runs"]) == 6
    lo, hi = anees_bounds_95(3, 6)
    assert obj["anees"]["position"]["bounds_95"] == pytest.approx([lo, hi])
    assert obj["runs"][2]["est"]["path"] == honest[2] and obj["ref"]["path"] == ref
    # the same numbers as the Python API on the files read
    from slameval import read_trajectory

    api = nees_consistency(read_trajectory(ref), [read_trajectory(f) for f in honest])
    assert obj["anees"]["orientation"]["mean"] == pytest.approx(api.parts["orientation"].mean, rel=1e-12)
    text = cli(ref, *over, "--max-outside", "0.5")
    assert text.returncode == 0 and "): overconfident" in text.stdout.splitlines()[0]
    assert "at most 50 % for consistent" in text.stdout


def test_command_line_figures(ov_eval_runs, tmp_path):
    pytest.importorskip("matplotlib")
    from slameval import read_trajectory
    from slameval.core.nees import axis_errors
    from slameval.output.consistency_figures import anees_figure, envelope_figure

    ref, honest, _ = ov_eval_runs
    a, e = tmp_path / "anees.png", tmp_path / "env.svg"
    got = cli(ref, *honest, "--plot", a, "--plot-envelope", e, "--envelope-run", "2", "-q")
    assert got.returncode == 0, got.stderr
    assert a.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and b"<svg" in e.read_bytes()[:400]
    result = nees_consistency(read_trajectory(ref), [read_trajectory(f) for f in honest])
    fig = anees_figure(result)
    assert len(fig.axes) == 2  # position, orientation
    ax = fig.axes[0]
    np.testing.assert_allclose(ax.lines[0].get_ydata(), result.parts["position"].anees)
    assert {round(float(line.get_ydata()[0]), 9) for line in ax.lines[2:]} == \
        {round(x, 9) for x in (*result.parts["position"].bounds, 3.0)}
    run = result.runs[1]
    env = envelope_figure(run, "run 2")
    assert [x.get_ylabel() for x in env.axes] == ["x (m)", "y (m)", "z (m)", "roll (deg)", "pitch (deg)", "yaw (deg)"]
    error, sigma = axis_errors(run.ref, run.est_aligned, run.alignment.rotation, run.alignment.scale)["yaw"]
    np.testing.assert_allclose(env.axes[5].lines[0].get_ydata(), np.degrees(error))
    assert (np.abs(error) <= 3 * sigma).mean() > 0.98


def test_command_line_errors(ov_eval_runs, tmp_path):
    ref, honest, _ = ov_eval_runs
    bare = tmp_path / "bare.txt"
    bare.write_text("".join(" ".join(line.split()[:8]) + "\n" for line in open(honest[0]) if not line.startswith("#")))
    for args, why in (([ref, honest[0], str(bare)], f"{bare}: run 2 has no covariances"),
                      ([ref, *honest[:2], "--envelope-run", "3"], "--envelope-run 3: there are 2 runs"),
                      ([ref, *honest[:2], "--max-outside", "2"], "--max-outside"),
                      ([ref, honest[0], "--plot", str(tmp_path / "f.jpg")], "name it .png")):
        got = cli(*args)
        assert got.returncode == 2 and got.stdout == "", got.stderr
        lines = got.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("slameval: error:") and why in lines[0], lines
    assert not (tmp_path / "f.jpg").exists()


def test_amcl_planar_run_of_the_real_recording(real):
    pytest.importorskip("rosbags")
    path = real("nav2_turtlebot.mcap")
    got = cli(path, path, "--ref-topic", "/odom", "--est-topic", "/amcl_pose", "--align", "se3", "--max-dt", "0.05",
              "--json")
    assert got.returncode == 0, got.stderr
    obj = json.loads(got.stdout)
    planar = obj["anees"]["planar"]
    assert set(obj["anees"]) == {"planar"} and planar["n_runs"] == 1 and planar["n_timesteps"] == 134
    assert planar["mean"] == pytest.approx(obj["runs"][0]["nees"]["planar"]["mean"], rel=1e-12)  # one run: its NEES
    assert planar["bounds_95"] == pytest.approx(list(anees_bounds_95(3)))


def test_bench_gives_the_anees_over_trials(ov_eval_runs, tmp_path):
    """bench over 6 trials with covariances: the summary's consistency is the nees command's."""
    from slameval import read_trajectory
    from slameval.runs import load_config, run_bench

    ref, honest, _ = ov_eval_runs
    pattern = honest[0].replace("run0_", "run{trial}_")
    config = tmp_path / "bench.yaml"
    config.write_text(f"sequences: {{s: {ref}}}\nalgorithms:\n  a: {{estimate: \"{pattern}\", trials: 6}}\n"
                      "metrics:\n  ape: {align: se3}\n")
    results = run_bench(load_config(str(config)), jobs=1, progress=False)
    (summary,) = results.summaries
    got = summary.to_dict()["consistency"]
    direct = nees_consistency(read_trajectory(ref), [read_trajectory(f) for f in honest],
                              align="se3")
    assert got["verdict"] == direct.verdict == "consistent" and got["n_runs"] == 6
    for name, part in direct.parts.items():
        assert got["anees"][name]["mean"] == pytest.approx(part.mean, rel=1e-12)
        assert got["anees"][name]["frac_outside_95"] == part.frac_outside
    assert json.loads(results.dumps())["summary"][0]["consistency"]["verdict"] == "consistent"
