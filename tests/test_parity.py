"""Numbers against the reference tools' own outputs: evo 1.38.1, the TUM benchmark scripts,
rpg_trajectory_evaluation and the KITTI devkit (../shared/reference)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from slameval import SyncOptions, ape, read_trajectory
from slameval.metrics.kitti import kitti_odometry
from slameval.metrics.relative import rpe
from slameval.metrics.subtrajectory import rel

STATS = ("rmse", "mean", "median", "std", "min", "max")


def _close(a, b, rtol):
    return abs(a - b) <= rtol * max(abs(a), abs(b)) + 1e-12


def _assert_stats(got, ref, rtol, keys=STATS):
    bad = {k: (got[k], ref[k]) for k in keys if k in ref and not _close(got[k], ref[k], rtol)}
    assert not bad, bad


def _evo_case_kwargs(case):
    a = case["args"]
    kw = {"align": "none", "relation": "trans", "sync": SyncOptions()}
    if "--align_origin" in a:
        kw["align"] = "origin"
    if "-a" in a:
        kw["align"] = "sim3" if "-s" in a else "se3"
    for i, k in enumerate(a):
        if k == "-r":
            kw["relation"] = {"full": "full", "angle_deg": "rot", "trans_part": "trans"}[a[i + 1]]
        elif k == "--n_to_align":
            kw["align"] = {"method": kw["align"], "first": int(a[i + 1])}
        elif k == "--sync_method":
            kw["sync"] = SyncOptions(method="interpolate")
        elif k == "-d":
            kw["delta"] = float(a[i + 1])
        elif k == "-u":
            kw["delta_unit"] = {"f": "frames", "m": "m", "d": "deg", "r": "rad"}[a[i + 1]]
        elif k == "--all_pairs":
            kw["all_pairs"] = True
    return kw


def _evo_text_cases():
    path = Path(__file__).resolve().parents[2] / "shared" / "reference" / "evo_reference.json"
    path = Path(os.environ.get("SLAMEVAL_DATA", path.parents[1] / "data")).parent / "reference" / path.name
    if not path.exists():
        return [pytest.param(None, id="evo-reference-missing")]
    import json

    cases = json.loads(path.read_text())["cases"]
    return [pytest.param(c, id=c["id"]) for c in cases if c["fmt"] in ("tum", "kitti", "euroc")]


@pytest.mark.parametrize("case", _evo_text_cases())
def test_evo_cases_through_the_api(case, real, reference):
    if case is None:
        reference("evo")  # fails in CI, skips elsewhere
    fmt = "kitti" if case["fmt"] == "kitti" else None
    ref = read_trajectory(real(case["files"][0]), fmt)
    est = read_trajectory(real(case["files"][1]), fmt)
    kw = _evo_case_kwargs(case)
    res = ape(ref, est, **kw) if case["tool"] == "ape" else rpe(ref, est, **kw)
    got = res.stats.to_dict()
    _assert_stats(got, case["stats"], 1e-6, STATS + ("sse",))  # check_parity.py's tolerance
    assert got["n"] == case["n_values"]


def test_check_parity_script_all_ok(shared_data, shared):
    """The shared acceptance script, run against the installed command line."""
    script = shared("tools/check_parity.py")
    exe = Path(sys.executable).with_name("slameval")
    out = subprocess.run([sys.executable, str(script), "--cmd", str(exe), "--fmt", "tum,kitti,euroc"],
                         cwd=shared_data / "real", capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-3000:]
    last = out.stdout.strip().splitlines()[-1]
    assert last.endswith(" 0 failed") and int(last.split()[0]) >= 31


@pytest.mark.parametrize("case_name", ["shared_freiburg1_xyz_rgbdslam", "shared_fr2_desk_ORB"])
def test_tum_evaluate_ate(case_name, shared_data, reference):
    case = reference("tum")["cases"][case_name]
    ref = read_trajectory(str(shared_data.parent / case["groundtruth_file"]))
    est = read_trajectory(str(shared_data.parent / case["estimate_file"]))
    res = ape(ref, est, align="se3", sync=SyncOptions(max_dt=0.02, one_to_one=True))
    assert res.stats.n == case["ate"]["n_pairs"]
    _assert_stats(res.stats.to_dict(), case["ate"]["trans_m"], 1e-9)


def _rpg():
    return [("posyaw_-1", "posyaw", None), ("se3_-1", "se3", None), ("sim3_-1", "sim3", None),
            ("posyaw_50", "posyaw", 50)]


@pytest.mark.parametrize("key, method, first", _rpg())
def test_rpg_absolute_and_relative(key, method, first, real, reference):
    case = reference("rpg")["cases"]["rpg_vislam_rp_MH_04/trial0"]["alignments"][key]
    ref = read_trajectory(real("rpg_MH_04/stamped_groundtruth.txt"))
    est = read_trajectory(real("rpg_MH_04/stamped_traj_estimate0.txt"))
    sync = SyncOptions(max_dt=0.02, one_to_one=True)
    t = ape(ref, est, align={"method": method, "first": first}, sync=sync)
    r = ape(ref, est, relation="rot", align={"method": method, "first": first}, sync=sync)
    assert t.stats.n == r.stats.n == case["n_matches"]
    _assert_stats(t.stats.to_dict(), case["ate"]["trans_m"], 1e-9)
    _assert_stats(r.stats.to_dict(), case["ate"]["rot_deg"], 1e-9)
    assert _close(t.alignment.scale, case["alignment"]["scale"], 1e-12)
    for got_row, ref_row in zip(t.alignment.rotation.tolist(), case["alignment"]["R"]):
        assert all(abs(a - b) < 1e-9 for a, b in zip(got_row, ref_row))
    res = rel(ref, est, align={"method": method, "first": first}, sync=sync)
    assert [x.length for x in res.lengths] == [float(k) for k in case["relative"]]
    names = {"trans": "trans", "trans_pct": "trans_perc", "rot": "rot", "rot_per_m": "rot_deg_per_m",
             "yaw": "yaw", "gravity": "gravity"}
    for x in res.lengths:
        expect = case["relative"][f"{x.length:.2f}"]
        assert x.n == expect["n_samples"]
        for ours, theirs in names.items():
            # rot: rpg's arccos vs our identical formula on differently rounded matrices
            _assert_stats(x.stats[ours].to_dict(), expect[theirs], 1e-8)


def test_kitti_devkit(real, reference):
    case = reference("kitti_devkit")["cases"]["KITTI_00_gt__KITTI_00_ORB"]
    res = kitti_odometry(read_trajectory(real("KITTI_00_gt.txt")), read_trajectory(real("KITTI_00_ORB.txt")))
    assert res.n_segments == case["n_segments"]
    printed_t, printed_r = (float(x) for x in case["stats_txt_printed"].split())
    assert f"{res.t_err_pct / 100:f}" == f"{printed_t:f}"
    assert f"{res.r_err_deg_per_100m / (18000 / math.pi):f}" == f"{printed_r:f}"
    assert _close(res.t_err_pct, case["t_err_percent"], 1e-7)
    assert _close(res.r_err_deg_per_100m, case["r_err_deg_per_100m"], 1e-6)
    by_len = {g.key: g for g in res.lengths}
    for key, expect in case["per_length"].items():
        g = by_len[float(key)]
        assert g.n == expect["n_segments"]
        tl = expect["devkit_printed"]["avg_tl.txt"].split()[1]
        rl = expect["devkit_printed"]["avg_rl.txt"].split()[1]
        assert f"{g.t_err_pct / 100:f}" == tl
        assert f"{g.r_err_deg_per_100m / (18000 / math.pi):f}" == rl
        assert _close(g.t_err_pct, expect["t_err_percent"], 1e-7)
        assert _close(g.r_err_deg_per_100m, expect["r_err_deg_per_100m"], 2e-6)
