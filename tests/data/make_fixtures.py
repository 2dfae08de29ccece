#!/usr/bin/env python3
"""Regenerate the synthetic test fixtures of tests/data and their expected numbers.

    python tests/data/make_fixtures.py                   # fixtures + expected_evo.json
    python tests/data/make_fixtures.py --no-evo          # fixtures only
    python tests/data/make_fixtures.py --regression      # also rewrite expected_regression.json

1. The fixture files (FIXTURE_FILES) are written by ``slameval.synthetic.write_fixtures``
   (run this with the slameval venv: the bag and the MCAP file need ``rosbags``).
2. ``expected_evo.json``: evo 1.38.1 is run, as a separate program from its own venv
   ($EVO_VENV, default /work/evo-venv; ``python perf/evo_env.py`` creates it), on every case
   of CASES. Each case keeps evo's own options (``args``), the exact command line
   (``evo_command``, run in this folder), and what evo saved with ``--save_results``: the
   statistics at full precision (stats.json), the number of error values (error_array.npy)
   and, when it aligned, its alignment (alignment_transformation_sim3.npy). evo is GPL-3: it is
   only run, never imported or copied.
3. ``expected_regression.json`` (only with --regression): what slameval's own ``kitti`` and
   ``rel`` commands give on the fixtures. These are regression values, not an external
   reference; they are rewritten only after the real-data reference tests of slameval against
   the KITTI devkit and rpg_trajectory_evaluation pass (tests/test_parity.py, CI=true, so
   missing reference data fails instead of skipping).

The fixtures are committed; numpy or libm changes may alter their last digits when they are
regenerated, which is why the expected numbers are always rewritten with them.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
EVO_VERSION = "1.38.1"

GT, EST, DRIFT, MONO = "tum_groundtruth.txt", "tum_estimate.txt", "tum_estimate_drift.txt", "tum_keyframes_mono.txt"
KGT, KEST = "kitti_groundtruth.txt", "kitti_estimate.txt"
EGT, EEST = "euroc_groundtruth.csv", "euroc_estimate.txt"

# (id, tool, evo's input kind, files (bag: file, reference topic, estimate topic), evo options, meaning)
CASES = [
    ("tum_ape_none", "ape", "tum", [GT, EST], [], "ATE translation (m), no alignment"),
    ("tum_ape_origin", "ape", "tum", [GT, EST], ["--align_origin"],
     "ATE translation (m), first matched estimate pose moved onto its reference pose"),
    ("tum_ape_se3", "ape", "tum", [GT, EST], ["-a"],
     "ATE translation (m), SE(3) Umeyama alignment, nearest stamps within 0.01 s (a 1 s dropout in the reference)"),
    ("tum_ape_sim3", "ape", "tum", [GT, EST], ["-a", "-s"], "ATE translation (m), Sim(3) Umeyama alignment"),
    ("tum_ape_se3_first50", "ape", "tum", [GT, EST], ["-a", "--n_to_align", "50"],
     "ATE translation (m), SE(3) alignment from the first 50 matched poses, error over all"),
    ("tum_ape_sim3_first30", "ape", "tum", [GT, EST], ["-a", "-s", "--n_to_align", "30"],
     "ATE translation (m), Sim(3) alignment from the first 30 matched poses"),
    ("tum_ape_full_se3", "ape", "tum", [GT, EST], ["-a", "-r", "full"],
     "ATE of the full pose (unitless), SE(3) alignment"),
    ("tum_ape_rot_deg_se3", "ape", "tum", [GT, EST], ["-a", "-r", "angle_deg"], "ATE rotation angle (deg), SE(3)"),
    ("tum_ape_rot_deg_none", "ape", "tum", [GT, EST], ["-r", "angle_deg"], "ATE rotation angle (deg), no alignment"),
    ("tum_ape_trans_origin", "ape", "tum", [GT, EST], ["--align_origin", "-r", "trans_part"],
     "ATE translation (m), origin alignment, relation named"),
    ("tum_ape_interp_se3", "ape", "tum", [GT, EST], ["-a", "--sync_method", "interpolation"],
     "ATE translation (m), SE(3), the denser reference interpolated at the estimate's stamps"),
    ("tum_ape_interp_rot_deg", "ape", "tum", [GT, EST], ["-a", "-r", "angle_deg", "--sync_method", "interpolation"],
     "ATE rotation (deg), SE(3), interpolated reference"),
    ("tum_drift_ape_se3", "ape", "tum", [GT, DRIFT], ["-a"], "ATE translation (m), SE(3), the drifting estimate"),
    ("tum_mono_ape_sim3", "ape", "tum", [GT, MONO], ["-a", "-s"],
     "ATE translation (m), monocular keyframes (scale 0.4), Sim(3)"),
    ("tum_mono_ape_se3", "ape", "tum", [GT, MONO], ["-a"], "ATE translation (m), monocular keyframes, SE(3) only"),
    ("tum_rpe_1frame", "rpe", "tum", [GT, EST], ["-d", "1", "-u", "f"],
     "RPE translation (m) between consecutive matched poses"),
    ("tum_rpe_1frame_deg", "rpe", "tum", [GT, EST], ["-d", "1", "-u", "f", "-r", "angle_deg"],
     "RPE rotation (deg) between consecutive matched poses"),
    ("tum_rpe_1frame_trans_part", "rpe", "tum", [GT, EST], ["-d", "1", "-u", "f", "-r", "trans_part"],
     "RPE translation (m), relation named"),
    ("tum_rpe_5frames_full", "rpe", "tum", [GT, EST], ["-d", "5", "-u", "f", "-r", "full"],
     "RPE of the full relative pose (unitless), 5 matched poses apart"),
    ("tum_rpe_5frames_allpairs", "rpe", "tum", [GT, EST], ["-d", "5", "-u", "f", "--all_pairs"],
     "RPE translation (m), every pair 5 matched poses apart"),
    ("tum_rpe_1m", "rpe", "tum", [GT, EST], ["-d", "1", "-u", "m"],
     "RPE translation (m), pose pairs about 1 m of travelled path apart"),
    ("tum_rpe_1m_allpairs", "rpe", "tum", [GT, EST], ["-d", "1", "-u", "m", "--all_pairs"],
     "RPE translation (m), all pairs 1 m apart within relative tolerance 0.1"),
    ("tum_rpe_1m_deg", "rpe", "tum", [GT, EST], ["-d", "1", "-u", "m", "-r", "angle_deg"],
     "RPE rotation (deg), 1 m pairs"),
    ("tum_rpe_10deg", "rpe", "tum", [GT, EST], ["-d", "10", "-u", "d", "-r", "angle_deg"],
     "RPE rotation (deg), pairs about 10 deg of accumulated rotation apart"),
    ("tum_rpe_10deg_allpairs", "rpe", "tum", [GT, EST], ["-d", "10", "-u", "d", "--all_pairs"],
     "RPE translation (m), all pairs 10 deg of rotation apart"),
    ("tum_rpe_02rad", "rpe", "tum", [GT, EST], ["-d", "0.2", "-u", "r", "-r", "angle_deg"],
     "RPE rotation (deg), pairs 0.2 rad of accumulated rotation apart"),
    ("tum_rpe_1m_interp", "rpe", "tum", [GT, EST], ["-d", "1", "-u", "m", "--sync_method", "interpolation"],
     "RPE translation (m), 1 m pairs, interpolated reference"),
    ("tum_mono_rpe_1m_sim3", "rpe", "tum", [GT, MONO], ["-d", "1", "-u", "m", "-a", "-s"],
     "RPE translation (m), 1 m pairs of the Sim(3)-aligned monocular keyframes"),
    ("kitti_ape_none", "ape", "kitti", [KGT, KEST], [], "ATE translation (m), KITTI poses matched by index"),
    ("kitti_ape_se3", "ape", "kitti", [KGT, KEST], ["-a"], "ATE translation (m), KITTI, SE(3)"),
    ("kitti_ape_sim3", "ape", "kitti", [KGT, KEST], ["-a", "-s"], "ATE translation (m), KITTI, Sim(3)"),
    ("kitti_ape_rot_deg", "ape", "kitti", [KGT, KEST], ["-a", "-r", "angle_deg"], "ATE rotation (deg), KITTI, SE(3)"),
    ("kitti_ape_full_origin", "ape", "kitti", [KGT, KEST], ["--align_origin", "-r", "full"],
     "ATE of the full pose (unitless), KITTI, origin alignment"),
    ("kitti_rpe_100m", "rpe", "kitti", [KGT, KEST], ["-d", "100", "-u", "m"],
     "RPE translation (m), pairs about 100 m of travelled path apart"),
    ("kitti_rpe_100m_allpairs_deg", "rpe", "kitti", [KGT, KEST], ["-d", "100", "-u", "m", "--all_pairs", "-r",
                                                                   "angle_deg"],
     "RPE rotation (deg), all pairs 100 m apart"),
    ("kitti_rpe_1frame_deg", "rpe", "kitti", [KGT, KEST], ["-d", "1", "-u", "f", "-r", "angle_deg"],
     "RPE rotation (deg), consecutive poses"),
    ("euroc_ape_se3", "ape", "euroc", [EGT, EEST], ["-a"],
     "ATE translation (m), EuRoC ground-truth CSV (ns stamps) against a TUM estimate (%.18e), SE(3)"),
    ("euroc_ape_sim3", "ape", "euroc", [EGT, EEST], ["-a", "-s"], "ATE translation (m), EuRoC, Sim(3)"),
    ("euroc_ape_interp_se3", "ape", "euroc", [EGT, EEST], ["-a", "--sync_method", "interpolation"],
     "ATE translation (m), EuRoC, ground truth interpolated at the estimate's stamps"),
    ("euroc_rpe_1m", "rpe", "euroc", [EGT, EEST], ["-d", "1", "-u", "m"], "RPE translation (m), 1 m pairs, EuRoC"),
    ("bag_ape_se3", "ape", "bag", ["poses.bag", "groundtruth", "estimate"], ["-a"],
     "ATE translation (m) from ROS 1 bag topics (geometry_msgs/PoseStamped), SE(3)"),
    ("bag_ape_sim3", "ape", "bag", ["poses.bag", "groundtruth", "estimate"], ["-a", "-s"],
     "ATE translation (m) from ROS 1 bag topics, Sim(3)"),
    ("bag_rpe_1frame_deg", "rpe", "bag", ["poses.bag", "groundtruth", "estimate"], ["-d", "1", "-u", "f", "-r",
                                                                                     "angle_deg"],
     "RPE rotation (deg) from ROS 1 bag topics, consecutive poses"),
    ("mcap_ape_se3", "ape", "mcap", ["poses.mcap", "/odom", "/amcl_pose"], ["-a"],
     "ATE translation (m) of /amcl_pose (PoseWithCovarianceStamped) against /odom (nav_msgs/Odometry), MCAP, SE(3)"),
]

# slameval's own kitti and rel numbers: (id, slameval arguments after the command, meaning)
REGRESSION_CASES = [
    ("kitti_default", "kitti", [KGT, KEST], "KITTI devkit protocol: 100..800 m segments every 10 frames"),
    ("kitti_short_lengths", "kitti", [KGT, KEST, "--lengths", "50", "150", "--step", "5"],
     "custom protocol: 50 and 150 m segments every 5 frames"),
    ("kitti_with_times", "kitti", [KGT, KEST, "--ref-times", "kitti_times.txt", "--est-times", "kitti_times.txt"],
     "KITTI protocol with a times file for both (sync by stamps instead of index)"),
    ("rel_tum_se3", "rel", [GT, EST, "--align", "se3"],
     "rpg sub-trajectory errors, default lengths (10..50 % of the reference path), SE(3)"),
    ("rel_euroc_rpg", "rel", [EGT, EEST, "--max-dt", "0.02", "--one-to-one"],
     "rpg sub-trajectory errors as rpg_trajectory_evaluation associates (one-to-one, 0.02 s), posyaw"),
    ("rel_euroc_sim3_lengths", "rel", [EGT, EEST, "--align", "sim3", "--lengths", "1", "2", "4"],
     "rpg sub-trajectory errors at 1, 2 and 4 m, Sim(3)"),
    ("rel_kitti_se3", "rel", [KGT, KEST, "--align", "se3", "--lengths", "100", "200"],
     "rpg sub-trajectory errors on KITTI poses (matched by index), SE(3)"),
]


def evo_command(case) -> list[str]:
    _, tool, fmt, files, args, _ = case
    return [f"evo_{tool}", fmt, *files, *args]


def run_evo(venv: Path, case, folder: Path, home: str) -> dict:
    cid, tool, fmt, files, args, meaning = case
    cmd = evo_command(case)
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "result.zip")
        argv = [str(venv / "bin" / cmd[0]), *cmd[1:], "--save_results", out, "--no_warnings"]
        env = dict(os.environ, HOME=home, MPLBACKEND="Agg")
        p = subprocess.run(argv, cwd=folder, env=env, capture_output=True, text=True, timeout=300)
        if p.returncode != 0 or not os.path.exists(out):
            raise RuntimeError(f"{cid}: {' '.join(cmd)} failed:\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}")
        with zipfile.ZipFile(out) as z:
            stats = json.loads(z.read("stats.json"))
            info = json.loads(z.read("info.json"))
            errors = np.load(io.BytesIO(z.read("error_array.npy")))
            names = z.namelist()
            align = (np.load(io.BytesIO(z.read("alignment_transformation_sim3.npy")))
                     if "alignment_transformation_sim3.npy" in names else None)
    case_out = {"id": cid, "tool": tool, "fmt": fmt, "files": files, "args": args, "meaning": meaning,
                "evo_command": " ".join(cmd), "title": info.get("title"), "n_values": int(errors.size),
                "stats": {k: float(v) for k, v in stats.items()}}
    if align is not None:
        scale = float(np.cbrt(np.linalg.det(align[:3, :3])))
        case_out["alignment"] = {"rotation": (align[:3, :3] / scale).tolist(), "translation": align[:3, 3].tolist(),
                                 "scale": scale}
    return case_out


def dump(doc: dict) -> str:
    """JSON with one case per line: small, and a changed case is a one-line diff."""
    head = json.dumps({k: v for k, v in doc.items() if k != "cases"}, indent=1)[:-2]
    cases = ",\n".join("  " + json.dumps(c) for c in doc["cases"])
    return f'{head},\n "cases": [\n{cases}\n ]\n}}\n'


def write_evo(folder: Path, venv: Path) -> Path:
    version = subprocess.run([str(venv / "bin" / "python"), "-c", "import evo; print(evo.__version__)"],
                             capture_output=True, text=True, check=True).stdout.strip().lstrip("v")
    if version != EVO_VERSION:
        raise SystemExit(f"{venv} has evo {version}, expected {EVO_VERSION} (python perf/evo_env.py makes it)")
    with tempfile.TemporaryDirectory() as home:  # evo's settings: its defaults, nothing of the user's
        cases = []
        for case in CASES:
            cases.append(run_evo(venv, case, folder, home))
            print(f"evo  {case[0]}: rmse {cases[-1]['stats']['rmse']:.9g} (n {cases[-1]['n_values']})")
    doc = {
        "reference": f"evo {EVO_VERSION} (PyPI)",
        "note": "evo's own numbers on the synthetic fixtures of this folder, made by make_fixtures.py: each case "
                "ran `evo_command` here with `--save_results FILE.zip --no_warnings` (HOME a fresh folder, so "
                "evo's default settings); stats are stats.json of the zip (full precision), n_values the length "
                "of error_array.npy, alignment the saved alignment_transformation_sim3.npy.",
        "cases": cases,
    }
    path = folder / "expected_evo.json"
    path.write_text(dump(doc))
    return path


def slameval_json(folder: Path, args: list[str]) -> dict:
    p = subprocess.run([sys.executable, "-c", "import sys; from slameval.cli import main; sys.exit(main())",
                        *args, "--json", "-q"], cwd=folder, capture_output=True, text=True, timeout=300)
    if p.returncode != 0:
        raise RuntimeError(f"slameval {' '.join(args)} failed: {p.stderr}")
    return json.loads(p.stdout)


def _kitti_numbers(d: dict) -> dict:
    return {"t_err_pct": d["t_err_pct"], "r_err_deg_per_100m": d["r_err_deg_per_100m"],
            "n_segments": d["n_segments"],
            "lengths": [{k: g[k] for k in ("length", "t_err_pct", "r_err_deg_per_100m", "n")} for g in d["lengths"]],
            "speeds": [{k: g[k] for k in ("speed", "t_err_pct", "r_err_deg_per_100m", "n")} for g in d["speeds"]]}


def _rel_numbers(d: dict) -> dict:
    keep = ("trans", "trans_pct", "rot", "rot_per_m", "yaw", "gravity")
    return {"ref_path_length": d["ref_path_length"], "n_matched": d["sync"]["n_matched"],
            "lengths": [{"length": g["length"], "n": g["n"], **{k: g[k] for k in keep}} for g in d["lengths"]]}


def write_regression(folder: Path) -> Path:
    env = dict(os.environ, CI="true")  # missing reference data fails the check instead of skipping it
    check = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                            str(REPO / "tests" / "test_parity.py"), "-k", "kitti_devkit or rpg"],
                           cwd=REPO, env=env, capture_output=True, text=True)
    if check.returncode != 0:
        raise SystemExit("the real-data KITTI devkit / rpg reference tests do not pass; regression values are not "
                         "rewritten:\n" + check.stdout[-3000:])
    from slameval import __version__

    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip()
    cases = []
    for cid, command, args, meaning in REGRESSION_CASES:
        d = slameval_json(folder, [command, *args])
        numbers = _kitti_numbers(d) if command == "kitti" else _rel_numbers(d)
        cases.append({"id": cid, "command": command, "args": args, "meaning": meaning,
                      "slameval_command": " ".join(["slameval", command, *args, "--json"]), **numbers})
        print(f"slameval {cid}: done")
    doc = {
        "reference": "regression values, not an external reference",
        "note": f"what slameval {__version__} (commit {commit[:12]}) printed with --json on the fixtures of this "
                "folder, at a time when it passed the real-data references of the KITTI devkit and "
                "rpg_trajectory_evaluation (tests/test_parity.py). A change of these numbers is a change of "
                "slameval's behaviour: check it against those references before rewriting them "
                "(make_fixtures.py --regression).",
        "cases": cases,
    }
    path = folder / "expected_regression.json"
    path.write_text(dump(doc))
    return path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(HERE), help="the folder (default: this one)")
    ap.add_argument("--evo-venv", default=os.environ.get("EVO_VENV", "/work/evo-venv"),
                    help="evo 1.38.1's venv (default $EVO_VENV or /work/evo-venv)")
    ap.add_argument("--no-evo", action="store_true", help="write the fixtures only")
    ap.add_argument("--regression", action="store_true", help="also rewrite expected_regression.json")
    o = ap.parse_args()
    sys.path.insert(0, str(REPO / "src"))
    from slameval.synthetic import write_fixtures

    folder = Path(o.out).resolve()
    for p in write_fixtures(str(folder)):
        print(f"wrote {os.path.relpath(p)} ({os.path.getsize(p)} bytes)")
    if not o.no_evo:
        venv = Path(o.evo_venv)
        if not (venv / "bin" / "evo_ape").exists():
            raise SystemExit(f"no evo in {venv}: run `python perf/evo_env.py` (or pass --no-evo)")
        print(f"wrote {write_evo(folder, venv)}")
    if o.regression:
        print(f"wrote {write_regression(folder)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
