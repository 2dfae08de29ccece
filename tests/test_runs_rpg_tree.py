"""``bench --rpg-tree`` reads rpg_trajectory_evaluation's estimate types as its --est_types
does: traj_est (stamped_traj_estimate*, the default), pose_graph (stamped_pose_graph_estimate*)
and ba_estimate (stamped_ba_estimate*), each an algorithm of its own."""

from __future__ import annotations

import csv
import io
import os

import pytest

from slameval import SyncOptions, ape, read_trajectory
from slameval.cli import main
from slameval.core.errors import SlamevalError
from slameval.runs import load_config, run_bench
from slameval.runs.rpg_tree import RPG_EST_TYPES

RPG_SYNC = SyncOptions(max_dt=0.02, one_to_one=True)  # rpg's association


def tree(root, files: dict[str, str], alg: str = "vio", dataset: str = "MH_04"):
    """An rpg results tree laptop/<alg>/laptop_<alg>_<dataset>/ holding ``files`` (name -> the source linked)."""
    d = root / "laptop" / alg / f"laptop_{alg}_{dataset}"
    d.mkdir(parents=True)
    for name, source in files.items():
        os.symlink(source, d / name)
    return d


@pytest.fixture
def mixed(tmp_path, synthetic):
    """traj_est trials 0 and 1, ba_estimate trials 0..2 (suffixed) and pose_graph as a single run."""
    gt, est, drift, mono = (synthetic(n) for n in ("tum_groundtruth.txt", "tum_estimate.txt",
                                                   "tum_estimate_drift.txt", "tum_keyframes_mono.txt"))
    d = tree(tmp_path, {"stamped_groundtruth.txt": gt, "stamped_traj_estimate0.txt": est,
                        "stamped_traj_estimate1.txt": drift, "stamped_ba_estimate0.txt": drift,
                        "stamped_ba_estimate1.txt": est, "stamped_ba_estimate2.txt": mono,
                        "stamped_pose_graph_estimate.txt": est, "stamped_ba_gt_matches0.txt": gt})
    return tmp_path, d


def test_rpg_types_and_file_names():
    assert RPG_EST_TYPES == {"traj_est": "stamped_traj_estimate", "pose_graph": "stamped_pose_graph_estimate",
                             "ba_estimate": "stamped_ba_estimate"}  # rpg's fn_constants.kNsToEstFnMapping


def test_default_is_rpgs_traj_est(mixed):
    root, d = mixed
    c = load_config(None, rpg_tree=str(root))
    assert [a.name for a in c.algorithms] == ["vio"]
    assert [(t.algorithm, t.trial, os.path.basename(t.est)) for t in c.tasks] == [
        ("vio", "0", "stamped_traj_estimate0.txt"), ("vio", "1", "stamped_traj_estimate1.txt")]


def test_chosen_types_are_algorithms_of_their_own(mixed):
    root, d = mixed
    c = load_config(None, rpg_tree=str(root), rpg_est_types=("traj_est", "ba_estimate", "pose_graph"))
    assert [a.name for a in c.algorithms] == ["vio", "vio_ba_estimate", "vio_pose_graph"]
    got = [(t.algorithm, t.trial, os.path.basename(t.est)) for t in c.tasks]
    assert got == [("vio", "0", "stamped_traj_estimate0.txt"), ("vio", "1", "stamped_traj_estimate1.txt"),
                   ("vio_ba_estimate", "0", "stamped_ba_estimate0.txt"),
                   ("vio_ba_estimate", "1", "stamped_ba_estimate1.txt"),
                   ("vio_ba_estimate", "2", "stamped_ba_estimate2.txt"),
                   ("vio_pose_graph", "0", "stamped_pose_graph_estimate.txt")]  # rpg's single run: no suffix
    assert all(t.ref == str(d / "stamped_groundtruth.txt") and t.error is None for t in c.tasks)
    only_ba = load_config(None, rpg_tree=str(root), rpg_est_types=("ba_estimate",))
    assert {t.algorithm for t in only_ba.tasks} == {"vio_ba_estimate"} and len(only_ba.tasks) == 3


def test_ba_estimate_numbers(mixed, synthetic):
    root, d = mixed
    res = run_bench(load_config(None, rpg_tree=str(root), rpg_est_types=("ba_estimate",)), jobs=1, progress=False)
    got = {o.trial: o.values["rmse"] for o in res.outcomes if o.metric == "ape"}
    gt = read_trajectory(str(d / "stamped_groundtruth.txt"))
    for trial in ("0", "1", "2"):
        est = read_trajectory(str(d / f"stamped_ba_estimate{trial}.txt"))
        assert got[trial] == ape(gt, est, align="sim3", sync=RPG_SYNC).stats.rmse  # rpg's default: sim3, all poses


def test_a_folder_without_the_type_is_a_failed_run(tmp_path, synthetic):
    tree(tmp_path, {"stamped_groundtruth.txt": synthetic("tum_groundtruth.txt"),
                    "stamped_traj_estimate0.txt": synthetic("tum_estimate.txt")})
    c = load_config(None, rpg_tree=str(tmp_path), rpg_est_types=("traj_est", "ba_estimate"))
    (failed,) = [t for t in c.tasks if t.algorithm == "vio_ba_estimate"]
    assert failed.est is None and failed.error.startswith("no stamped_ba_estimate*.txt (ba_estimate) in ")


@pytest.mark.parametrize(("types", "message"), [
    (("traj_est", "ba"), "rpg estimate type 'ba' is not one of rpg's: traj_est, pose_graph, ba_estimate"),
    (("ba_estimate", "ba_estimate"), "rpg estimate type ba_estimate is given twice: give each type once"),
    ((), "give at least one rpg estimate type"),
])
def test_bad_types(mixed, types, message):
    root, _ = mixed
    with pytest.raises(SlamevalError, match=message):
        load_config(None, rpg_tree=str(root), rpg_est_types=types)


def test_cli_rpg_est_type(mixed, capsys):
    root, _ = mixed
    argv = ["bench", "--rpg-tree", str(root), "--no-record", "-q", "--format", "csv"]
    assert main([*argv, "--rpg-est-type", "ba_estimate", "--rpg-est-type", "pose_graph"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert {(r["algorithm"], r["n_trials"]) for r in rows if r["metric"] == "ape"} == {
        ("vio_ba_estimate", "3"), ("vio_pose_graph", "1")}
    assert main(argv) == 0
    assert {r["algorithm"] for r in csv.DictReader(io.StringIO(capsys.readouterr().out))} == {"vio"}
    assert main(["bench", "--rpg-est-type", "ba_estimate", "x.yaml"]) == 2
    assert capsys.readouterr().err == ("slameval: error: --rpg-est-type chooses the estimates of an rpg tree: give "
                                       "--rpg-tree DIR too\n")
    assert main([*argv, "--rpg-est-type", "bundle"]) == 2
    assert "invalid choice: 'bundle'" in capsys.readouterr().err


def test_real_rpg_run_read_as_ba_estimate(tmp_path, real, reference):
    """rpg's own ATE of MH_04 (posyaw, trial 0) through the ba_estimate files of a tree."""
    case = reference("rpg")["cases"]["rpg_vislam_rp_MH_04/trial0"]["alignments"]["posyaw_-1"]
    d = tree(tmp_path, {"stamped_groundtruth.txt": real("rpg_MH_04/stamped_groundtruth.txt"),
                        "stamped_ba_estimate0.txt": real("rpg_MH_04/stamped_traj_estimate0.txt")}, alg="vislam")
    (d / "eval_cfg.yaml").write_text("align_type: posyaw\nalign_num_frames: -1\n")
    res = run_bench(load_config(None, rpg_tree=str(tmp_path), rpg_est_types=("ba_estimate",)), jobs=1, progress=False)
    (outcome,) = [o for o in res.outcomes if o.metric == "ape"]
    assert (outcome.algorithm, outcome.trial) == ("vislam_ba_estimate", "0")
    assert outcome.values["n"] == case["n_matches"]
    assert outcome.values["rmse"] == pytest.approx(case["ate"]["trans_m"]["rmse"], rel=1e-9)
