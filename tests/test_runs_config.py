"""Benchmark configs: YAML/TOML parsing, validation before any work (file:line errors), trial
patterns, rpg_trajectory_evaluation result trees, gate expressions."""

from __future__ import annotations

import dataclasses
import os
import textwrap

import pytest

from slameval.cli import main
from slameval.core.errors import SlamevalError
from slameval.metrics.absolute import ApeOptions
from slameval.runs import ConfigErrors, load_config, parse_gate
from slameval.runs.gates import evaluate_gates


def write(path, text: str) -> str:
    path.write_text(textwrap.dedent(text).lstrip("\n"))
    return str(path)


@pytest.fixture
def fr2(synthetic):
    """A ground truth, an estimate and monocular keyframes (the TUM fixtures; the name is the
    sequence the configs call them)."""
    return {"gt": synthetic("tum_groundtruth.txt"), "orb": synthetic("tum_estimate.txt"),
            "kf": synthetic("tum_keyframes_mono.txt")}


@pytest.fixture
def trial_dir(tmp_path, fr2):
    """orb/fr2_desk/run_{0,1,2}.txt as symlinks to the fixture estimates (nothing copied)."""
    d = tmp_path / "orb" / "fr2_desk"
    d.mkdir(parents=True)
    for i, src in enumerate((fr2["orb"], fr2["kf"], fr2["orb"])):
        os.symlink(src, d / f"run_{i}.txt")
    return tmp_path


def test_yaml_config_resolves_sequences_algorithms_trials(tmp_path, trial_dir, fr2):
    cfg = write(tmp_path / "b.yaml", f"""
        title: T
        sequences:
          fr2_desk: {{groundtruth: {fr2['gt']}, label: "FR2 desk"}}
        algorithms:
          orb: {{estimate: "orb/{{sequence}}/run_{{trial}}.txt", label: ORB-SLAM2}}
          single: {{estimate: {fr2['orb']}}}
        metrics:
          ape: {{align: se3}}
          rpe: {{delta: [1, 2], delta_unit: m}}
        labels: {{robot: r2}}
        sync: {{max_dt: 0.02}}
    """)
    c = load_config(cfg)
    assert [m.name for m in c.metrics] == ["ape", "rpe_1m", "rpe_2m"]
    assert c.metrics[0].options == ApeOptions(align="se3")  # the typed options, every default filled in
    assert c.metrics[1].options.delta == 1.0 and c.metrics[2].options.delta == 2.0
    orb = [t for t in c.tasks if t.algorithm == "orb"]
    assert [t.trial for t in orb] == ["0", "1", "2"]
    assert orb[1].est.endswith("run_1.txt") and orb[0].ref == fr2["gt"]
    single = [t for t in c.tasks if t.algorithm == "single"]
    assert [t.trial for t in single] == ["0"] and single[0].est == fr2["orb"]
    assert c.n_runs == 4 * 3
    assert c.tasks[0].sync == {"max_dt": 0.02}
    assert c.labels == {"robot": "r2"} and c.sequence_label("fr2_desk") == "FR2 desk"


def test_natural_trial_order_and_explicit_trials(tmp_path, fr2):
    d = tmp_path / "est"
    d.mkdir()
    for i in (0, 2, 10):
        os.symlink(fr2["orb"], d / f"fr2_desk_{i}.txt")
    cfg = write(tmp_path / "b.yaml", f"""
        sequences: {{fr2_desk: {fr2['gt']}}}
        algorithms:
          globbed: {{estimate: "est/{{sequence}}_{{trial}}.txt"}}
          listed: {{estimate: "est/{{sequence}}_{{trial}}.txt", trials: 3}}
        metrics: [ape]
    """)
    c = load_config(cfg)
    assert [t.trial for t in c.tasks if t.algorithm == "globbed"] == ["0", "2", "10"]
    listed = [t for t in c.tasks if t.algorithm == "listed"]
    assert [t.trial for t in listed] == ["0", "1", "2"]
    assert listed[0].error is None and "missing file" in listed[1].error and listed[2].error is None


def test_toml_config(tmp_path, fr2):
    cfg = write(tmp_path / "b.toml", f"""
        title = "T"
        [sequences.fr2_desk]
        groundtruth = "{fr2['gt']}"
        [algorithms.orb]
        estimate = "{fr2['orb']}"
        [metrics.ape]
        align = "sim3"
        [metrics.rpe_frames]
        type = "rpe"
        delta = 10
    """)
    c = load_config(cfg)
    assert [(m.name, m.kind) for m in c.metrics] == [("ape", "ape"), ("rpe_frames", "rpe")]
    assert c.metrics[1].options.delta == 10.0 and c.metrics[1].options.delta_unit == "frames"


def test_all_errors_reported_with_lines_before_any_work(tmp_path, fr2):
    cfg = write(tmp_path / "bad.yaml", f"""
        sequences:
          fr2_desk: {{groundtruth: {fr2['gt']}}}
          nogt: {{label: no ground truth here}}
          gone: {tmp_path}/does_not_exist.txt
        algorithms:
          orb:
            estimate: "{tmp_path}/nothing_{{sequence}}_*.txt"
            colour: red
        metrics:
          ape: {{align: se4}}
        bogus: 1
    """)
    with pytest.raises(ConfigErrors) as e:
        load_config(cfg)
    got = [(err.line, err.message.split(":")[0]) for err in e.value.errors]
    assert got == [
        (3, "sequences.nogt"),
        (4, "sequences.gone.groundtruth"),
        (7, "algorithms.orb.estimate"),
        (8, "algorithms.orb.colour"),
        (10, "metrics.ape.align"),
        (11, "bogus"),
    ]
    assert all(err.path == cfg for err in e.value.errors)
    msgs = " | ".join(err.message for err in e.value.errors)
    assert "has no ground truth" in msgs and "matches no file" in msgs and "unknown key 'colour'" in msgs


def test_cli_prints_one_line_per_error_exit_2(tmp_path, fr2, capsys):
    cfg = write(tmp_path / "bad.yaml", f"""
        sequences: {{fr2_desk: {fr2['gt']}}}
        algorithms: {{orb: {{estimate: {fr2['orb']}, trails: 3}}}}
        metrics: {{ape: {{}}, rpe: {{delta: -1}}}}
    """)
    assert main(["bench", cfg, "--no-record"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"slameval: error: {cfg}:2: algorithms.orb.trails: unknown key 'trails'; known keys: name, label, "
        "estimate, trials, format, times, sync, sequences, topic, frames, use_record_time, duplicates, "
        "ignore_covariances, drop_duplicates",
        f"slameval: error: {cfg}:3: metrics.rpe.delta: must be positive, got -1",
    ]


def test_toml_errors_name_the_key_path(tmp_path, fr2, capsys):
    cfg = write(tmp_path / "bad.toml", f"""
        [sequences.fr2_desk]
        groundtruth = "{fr2['gt']}"
        [algorithms.orb]
        estimate = "{fr2['orb']}"
        [metrics.ape]
        aling = "se3"
    """)
    assert main(["bench", cfg, "--no-record"]) == 2
    assert capsys.readouterr().err.strip() == (
        f"slameval: error: {cfg}: metrics.ape.aling: unknown ape option 'aling'; known: "
        + ", ".join(f.name for f in dataclasses.fields(ApeOptions)))
    bad = write(tmp_path / "broken.toml", "[sequences\n")
    with pytest.raises(SlamevalError) as e:
        load_config(bad)
    assert e.value.line == 1 and "invalid TOML" in e.value.message


def test_yaml_syntax_error_and_duplicate_key(tmp_path):
    with pytest.raises(SlamevalError) as e:
        load_config(write(tmp_path / "a.yaml", "sequences:\n  a: [1, 2\n"))
    assert "invalid YAML" in e.value.message and e.value.line == 3
    with pytest.raises(ConfigErrors) as e:
        load_config(write(tmp_path / "b.yaml", "sequences:\n  a: x\n  a: y\n"))
    assert (e.value.errors[0].line, e.value.errors[0].message) == (3, "sequences.a: duplicate key 'a'")


def test_gate_validation_against_metrics(tmp_path, fr2):
    base = f"""
        sequences: {{fr2_desk: {fr2['gt']}}}
        algorithms: {{orb: {fr2['orb']}}}
        metrics: {{ape: {{align: se3}}}}
    """
    with pytest.raises(ConfigErrors) as e:
        load_config(write(tmp_path / "g.yaml", base + '    gates: ["ape.rmsee > 1", "kitti.t_err_pct > 1"]\n'))
    assert [x.line for x in e.value.errors] == [4, 4]
    assert "ape has no value 'rmsee'" in e.value.errors[0].message
    assert "names no metric" in e.value.errors[1].message
    with pytest.raises(ConfigErrors) as e:
        load_config(write(tmp_path / "g2.yaml", base), extra_gates=["ape.rmse >> 1"])
    assert str(e.value).startswith("--fail-if: cannot read the gate")


def test_gate_parsing_and_scopes():
    g = parse_gate("fr2_*: mean(ape.rmse_pct) >= 0.5")
    assert (g.sequence, g.algorithm, g.agg, g.metric, g.key, g.op, g.threshold) == \
        ("fr2_*", "*", "mean", "ape", "rmse_pct", ">=", 0.5)
    g = parse_gate("orb/MH_04 : rel.8m.trans.median<1e-1")
    assert (g.algorithm, g.sequence, g.key, g.op, g.threshold) == ("orb", "MH_04", "8m.trans.median", "<", 0.1)
    runs = [{"algorithm": "orb", "sequence": s, "trial": t, "metric": "ape", "kind": "ape", "status": "ok",
             "error": None, "values": {"rmse": v}} for s, t, v in
            (("fr2", "0", 0.01), ("fr2", "1", 0.07), ("fr1", "0", 0.2))]
    checks = evaluate_gates([parse_gate("fr2: ape.rmse > 0.05")], runs)
    assert [(c.trial, c.passed) for c in checks] == [("0", True), ("1", False)]
    checks = evaluate_gates([parse_gate("max(ape.rmse) > 0.1")], runs)
    assert [(c.sequence, c.value, c.passed) for c in checks] == [("fr2", 0.07, True), ("fr1", 0.2, False)]
    runs.append({**runs[0], "trial": "2", "status": "failed", "error": "boom", "values": None})
    checks = evaluate_gates([parse_gate("fr2: ape.rmse > 1")], runs)
    assert [c.passed for c in checks] == [True, True, False] and "boom" in checks[2].message


def test_rpg_tree_is_read_as_it_is(tmp_path, synthetic):
    for alg, n_est in (("vio", 2), ("okvis", 0)):
        d = tmp_path / "laptop" / alg / f"laptop_{alg}_MH_04"
        d.mkdir(parents=True)
        os.symlink(synthetic("tum_groundtruth.txt"), d / "stamped_groundtruth.txt")
        for k in range(n_est):
            os.symlink(synthetic("tum_estimate.txt"), d / f"stamped_traj_estimate{k}.txt")
    (tmp_path / "laptop" / "vio" / "laptop_vio_MH_04" / "eval_cfg.yaml").write_text(
        "align_type: posyaw\nalign_num_frames: -1\n")
    c = load_config(None, rpg_tree=str(tmp_path))
    assert [s.name for s in c.sequences] == ["MH_04"]
    assert sorted(a.name for a in c.algorithms) == ["okvis", "vio"]
    assert [m.name for m in c.metrics] == ["ape", "rel"]
    vio = [t for t in c.tasks if t.algorithm == "vio"]
    assert [t.trial for t in vio] == ["0", "1"]
    assert {m.options.align.method for t in vio for m in t.metrics} == {"posyaw"}
    assert vio[0].sync == {"max_dt": 0.02, "one_to_one": True}
    okvis = [t for t in c.tasks if t.algorithm == "okvis"]
    assert len(okvis) == 1 and "no stamped_traj_estimate" in okvis[0].error
    assert {m.options.align.method for m in okvis[0].metrics} == {"sim3"}  # rpg's default without eval_cfg.yaml


def test_rpg_tree_bench_numbers(tmp_path, synthetic, capsys):
    d = tmp_path / "laptop" / "vio" / "laptop_vio_MH_04"
    d.mkdir(parents=True)
    for name, src in (("stamped_groundtruth.txt", "tum_groundtruth.txt"), ("stamped_traj_estimate0.txt",
                                                                         "tum_estimate.txt")):
        os.symlink(synthetic(src), d / name)
    (d / "eval_cfg.yaml").write_text("align_type: posyaw\nalign_num_frames: -1\n")
    from slameval import SyncOptions, ape, read_trajectory
    from slameval.metrics.subtrajectory import rel
    from slameval.runs import run_bench

    res = run_bench(load_config(None, rpg_tree=str(tmp_path)), jobs=1, progress=False)
    got = {o.metric: o.values for o in res.outcomes}
    g, e = read_trajectory(str(d / "stamped_groundtruth.txt")), read_trajectory(str(d / "stamped_traj_estimate0.txt"))
    sync = SyncOptions(max_dt=0.02, one_to_one=True)
    assert got["ape"]["rmse"] == ape(g, e, align="posyaw", sync=sync).stats.rmse
    r = rel(g, e, align="posyaw", sync=sync)
    assert got["rel"][f"{r.lengths[-1].length:g}m.trans_pct.mean"] == r.lengths[-1].stats["trans_pct"].mean
    assert main(["bench", "--rpg-tree", str(tmp_path), "--no-record", "-q", "--format", "csv"]) == 0
    assert "ape,ape,vio,MH_04,rmse,1,1," in capsys.readouterr().out


@pytest.mark.parametrize(("where", "reading", "mode"), [
    ("sequence", "duplicates: last", "last"),
    ("sequence", "duplicates: first", "first"),
    ("sequence", "drop_duplicates: true", "first"),
    ("algorithm", "duplicates: last", None),  # the estimate repeats no stamp: the ground truth is read as kept
])
def test_config_duplicates_read_as_the_api(tmp_path, repeated_stamps, where, reading, mode, capsys):
    import json

    from slameval import ape, read_trajectory

    gt, est = repeated_stamps
    seq = f"{{groundtruth: {gt}, {reading}}}" if where == "sequence" else gt
    alg = f"{{estimate: {est}, {reading}}}" if where == "algorithm" else est
    cfg = write(tmp_path / "b.yaml", f"""
        sequences: {{s: {seq}}}
        algorithms: {{a: {alg}}}
        metrics: {{ape: {{align: none}}}}
    """)
    config = load_config(cfg)
    task = config.tasks[0]
    assert (task.ref_read.duplicates, task.est_read.duplicates) == ((mode, "keep") if where == "sequence" else
                                                          ("keep", "last"))
    out = tmp_path / "r.json"
    assert main(["bench", cfg, "--no-record", "-q", "-o", str(out)]) == 0
    got = json.loads(out.read_text())["runs"][0]["values"]
    want = ape(read_trajectory(gt, duplicates=mode or "keep"), read_trajectory(est), align="none").values()
    assert got["rmse"] == want["rmse"] and got["n"] == want["n"]


@pytest.mark.parametrize(("reading", "message"), [
    ("duplicates: middle", "sequences.s.duplicates: must be one of keep, first, last, got 'middle'"),
    ("ignore_covariances: 1", "sequences.s.ignore_covariances: must be true or false, got 1"),
    ("drop_duplicates: true, duplicates: last",
     "sequences.s.duplicates: `drop_duplicates` keeps the first pose of a repeated stamp, `duplicates` last another: "
     "give one of them"),
])
def test_config_reading_options_are_checked_by_their_fields(tmp_path, repeated_stamps, reading, message):
    gt, est = repeated_stamps
    cfg = write(tmp_path / "b.yaml", f"""
        sequences: {{s: {{groundtruth: {gt}, {reading}}}}}
        algorithms: {{a: {est}}}
        metrics: {{ape: {{}}}}
    """)
    with pytest.raises(ConfigErrors) as e:
        load_config(cfg)
    assert [err.message for err in e.value.errors] == [message]


@pytest.mark.parametrize("body", ["{align_first: 2, align: se3}", "{align: se3, align_first: 2}"])
def test_a_nested_shorthand_and_its_flat_spelling_merge_in_either_order(tmp_path, fr2, body):
    # `align: se3` (the shorthand) and `align_first: 2` (a flat spelling) both set fields of
    # align: neither replaces the other, whichever the config writes first
    cfg = write(tmp_path / "b.yaml", f"""
        sequences: {{s: {{groundtruth: {fr2['gt']}}}}}
        algorithms: {{a: {{estimate: {fr2['orb']}}}}}
        metrics: {{ape: {body}}}
    """)
    assert load_config(cfg).metrics[0].options.align == ApeOptions(align={"method": "se3", "first": 2}).align
