"""The command line: JSON contract, several estimates, saved errors, and one-line errors."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from slameval.cli import main

EXE = str(Path(sys.executable).with_name("slameval"))
EVO = {c["id"]: c for c in json.loads((Path(__file__).parent / "data" / "expected_evo.json").read_text())["cases"]}
REGRESSION = {c["id"]: c for c in
              json.loads((Path(__file__).parent / "data" / "expected_regression.json").read_text())["cases"]}


def run(*args, cwd=None):
    return subprocess.run([EXE, *args], capture_output=True, text=True, cwd=cwd, timeout=120)


def test_ape_json_contract(synthetic):
    p = run("ape", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), "--align", "se3", "--json", "-q")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["metric"] == "ape" and out["relation"] == "trans" and out["unit"] == "m"
    assert set(out["alignment"]) >= {"method", "rotation", "translation", "scale", "n_used"}
    assert out["alignment"]["method"] == "se3" and out["alignment"]["n_used"] == EVO["tum_ape_se3"]["n_values"] == 190
    assert set(out["sync"]) >= {"method", "max_dt", "offset", "n_matched"}
    assert set(out["stats"]) == {"rmse", "mean", "median", "std", "min", "max", "sse", "n"}
    assert out["stats"]["rmse"] == pytest.approx(EVO["tum_ape_se3"]["stats"]["rmse"], rel=1e-9)
    assert out["ref"]["n"] == 381 and out["est"]["format"] == "tum"
    assert abs(out["rmse_pct"] - 100 * out["stats"]["rmse"] / out["path_length"]) < 1e-12
    assert p.stderr == ""


def test_several_estimates_give_a_list(synthetic):
    gt, ests = synthetic("tum_groundtruth.txt"), [synthetic("tum_estimate.txt"), synthetic("tum_estimate_drift.txt")]
    p = run("ape", gt, *ests, "--align", "se3", "--json")
    res = json.loads(p.stdout)["results"]
    assert [r["stats"]["rmse"] for r in res] == pytest.approx(
        [EVO["tum_ape_se3"]["stats"]["rmse"], EVO["tum_drift_ape_se3"]["stats"]["rmse"]], rel=1e-9)
    assert [r["est"]["path"] for r in res] == ests
    table = run("ape", gt, *ests, "--align", "se3").stdout
    assert "SE(3) Umeyama alignment" in table
    assert table.count("tum_estimate.txt") == 2 and table.count("tum_estimate_drift.txt") == 2  # header and row


def test_text_output_states_the_alignment(synthetic):
    out = run("ape", synthetic("tum_groundtruth.txt"), synthetic("tum_keyframes_mono.txt"), "--align", "sim3",
              "-q").stdout
    assert "Sim(3) Umeyama alignment" in out and "from 95 poses" in out
    scale = float(re.search(r" s (\d+\.\d+)", out).group(1))
    assert scale == pytest.approx(EVO["tum_mono_ape_sim3"]["alignment"]["scale"], rel=1e-6)  # 1 / 0.4 with noise


def test_save_errors(tmp_path, synthetic):
    f = tmp_path / "e.csv"
    p = run("ape", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), "--align", "se3",
            "--save-errors", str(f), "--json")
    lines = f.read_text().splitlines()
    assert lines[0] == "stamp_s,ape_trans_m" and len(lines) == 1 + 190
    errs = [float(x.split(",")[1]) for x in lines[1:]]
    assert max(errs) == json.loads(p.stdout)["stats"]["max"]
    assert lines[1].split(",")[0] == "1700000000.103897000"  # the estimate's exact stamp


def test_rpe_kitti_rel_json(synthetic):
    rp = json.loads(run("rpe", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), "--delta", "1",
                        "--delta-unit", "m", "--json", "-q").stdout)
    assert rp["metric"] == "rpe" and rp["n_pairs"] == EVO["tum_rpe_1m"]["n_values"] == 10 and rp["delta_unit"] == "m"
    gt, est = synthetic("kitti_groundtruth.txt"), synthetic("kitti_estimate.txt")
    k = json.loads(run("kitti", gt, est, "--json").stdout)
    assert k["metric"] == "kitti" and k["n_segments"] == REGRESSION["kitti_default"]["n_segments"]
    assert k["protocol"] == "kitti"
    assert [x["length"] for x in k["lengths"]] == [100.0 * i for i in range(1, 9)]
    assert abs(k["r_err_deg_per_m"] * 100 - k["r_err_deg_per_100m"]) < 1e-12
    custom = json.loads(run("kitti", gt, est, "--lengths", "50", "--json").stdout)
    assert custom["protocol"].startswith("custom") and [x["length"] for x in custom["lengths"]] == [50.0]
    r = json.loads(run("rel", synthetic("euroc_groundtruth.csv"), synthetic("euroc_estimate.txt"),
                       "--max-dt", "0.02", "--one-to-one", "--json").stdout)
    want = REGRESSION["rel_euroc_rpg"]["lengths"]
    assert r["metric"] == "rel" and [x["n"] for x in r["lengths"]] == [x["n"] for x in want] and len(want) == 5
    assert set(r["lengths"][0]) == {"length", "n", "trans", "trans_pct", "rot", "rot_per_m", "yaw", "gravity"}


def test_kitti_pairs_pool_as_the_devkit(tmp_path, synthetic):
    """Pooling concatenates the segments: the overall error is their mean, not a mean of the
    sequences' means (which differs when the sequences have different segment counts)."""
    gt_a, est_a = synthetic("kitti_groundtruth.txt"), synthetic("kitti_estimate.txt")
    lines = open(gt_a).read().splitlines(keepends=True)
    est = open(est_a).read().splitlines(keepends=True)
    (tmp_path / "gt_b.txt").write_text("".join(lines[:150]))
    (tmp_path / "est_b.txt").write_text("".join(est[:150]))
    a = json.loads(run("kitti", gt_a, est_a, "--json").stdout)
    b = json.loads(run("kitti", str(tmp_path / "gt_b.txt"), str(tmp_path / "est_b.txt"), "--json").stdout)
    both = json.loads(run("kitti", "--pairs", gt_a, est_a,
                          str(tmp_path / "gt_b.txt"), str(tmp_path / "est_b.txt"), "--json").stdout)
    assert both["n_segments"] == a["n_segments"] + b["n_segments"] and a["n_segments"] != b["n_segments"]
    pooled = (a["t_err_pct"] * a["n_segments"] + b["t_err_pct"] * b["n_segments"]) / both["n_segments"]
    assert abs(both["t_err_pct"] - pooled) < 1e-5 * pooled
    assert abs(both["t_err_pct"] - (a["t_err_pct"] + b["t_err_pct"]) / 2) > 1e-3
    gt_dir, est_dir = tmp_path / "gt" / "poses", tmp_path / "res" / "data"
    gt_dir.mkdir(parents=True), est_dir.mkdir(parents=True)
    for name, src in (("00.txt", gt_a), ("01.txt", str(tmp_path / "gt_b.txt"))):
        (gt_dir / name).write_text(open(src).read())
    (est_dir / "00.txt").write_text(open(est_a).read())
    assert "no estimate for 01.txt" in _one_error_line(run("kitti", str(tmp_path / "gt"), str(tmp_path / "res")))
    (est_dir / "01.txt").write_text((tmp_path / "est_b.txt").read_text())
    layout = json.loads(run("kitti", str(tmp_path / "gt"), str(tmp_path / "res"), "--json").stdout)
    assert layout["t_err_pct"] == both["t_err_pct"] and layout["n_sequences"] == 2


def _one_error_line(p):
    assert p.returncode == 2, (p.stdout, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("slameval: error: "), p.stderr
    assert "Traceback" not in p.stderr
    return lines[0]


@pytest.mark.parametrize(
    "content, expect",
    [
        ("1 2 3 4 5 6 7 8\n1 2 3\n", "bad.txt:2: 3 columns"),
        ("1 2 3 4 5 6 7 8\n2 2 zz 4 5 6 7 8\n", "bad.txt:2: column 3: 'zz' is not a number"),
        ("1 2 3 4 5 6 7 nan\n", "bad.txt:1: column 8 is not a finite number"),
        ("1 2 3 4 0 0 0 0\n", "bad.txt:1: quaternion has zero norm"),
        ("", "bad.txt: no data rows"),
        ("# nothing\n", "bad.txt: no data rows"),
    ],
)
def test_bad_files_end_with_one_line_and_status_2(tmp_path, synthetic, content, expect):
    bad = tmp_path / "bad.txt"
    bad.write_text(content)
    line = _one_error_line(run("ape", synthetic("tum_groundtruth.txt"), str(bad)))
    assert expect in line


def test_user_mistakes_end_with_one_line(tmp_path, synthetic):
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    assert "no such file" in _one_error_line(run("ape", gt, str(tmp_path / "nope.txt")))
    assert "is a directory" in _one_error_line(run("ape", gt, str(tmp_path)))
    (tmp_path / "junk.bin").write_bytes(bytes(range(256)) * 8)
    assert "binary data" in _one_error_line(run("ape", gt, str(tmp_path / "junk.bin"), "--est-format", "tum"))
    shifted = tmp_path / "late.txt"
    shifted.write_text("".join(f"{2e9 + i} 0 0 0 0 0 0 1\n" for i in range(5)))
    line = _one_error_line(run("ape", gt, str(shifted)))
    assert "no pose pairs" in line and "reference 1700000000" in line
    kgt, kest = synthetic("kitti_groundtruth.txt"), synthetic("kitti_estimate.txt")
    short = tmp_path / "short.txt"
    short.write_text(open(kest).read().split("\n", 1)[1])
    assert "260 (reference) and 259 (estimate)" in _one_error_line(run("ape", kgt, str(short)))
    assert "no KITTI segment" in _one_error_line(run("kitti", kgt, kest, "--lengths", "1e6"))
    assert "no pose pair is 1000" in _one_error_line(run("rpe", gt, est, "--delta", "1000",
                                                         "--delta-unit", "m", "-q"))
    assert "--relation" in _one_error_line(run("ape", gt, est, "--relation", "bogus"))
    pos_only = tmp_path / "gnss.txt"
    pos_only.write_text("".join(f"{1700000000.4 + 0.1 * i:.1f} {i} 0 0\n" for i in range(20)))
    assert "positions only" in _one_error_line(run("ape", gt, str(pos_only), "--relation", "rot"))


@pytest.mark.parametrize("option", [["--max-dt", "nan"], ["--offset", "1e300"], ["--t-start", "inf"],
                                    ["--max-gap", "-1", "--sync", "interpolate"], ["--align-first", "-5"]])
def test_bad_numeric_options(synthetic, option):
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    line = _one_error_line(run("ape", gt, est, *option))
    assert option[0] in line


def test_bad_deltas_and_lengths(synthetic):
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    assert "--delta must be" in _one_error_line(run("rpe", gt, est, "--delta", "inf"))
    assert "--delta-tol" in _one_error_line(run("rpe", gt, est, "--delta", "1", "--delta-unit", "m", "--all-pairs",
                                               "--delta-tol", "nan"))
    assert "finite" in _one_error_line(run("rel", gt, est, "--lengths", "nan"))
    assert "--poses" in _one_error_line(run("demo", "/tmp", "--poses", "0"))


def test_unwritable_output_stops_before_any_file(tmp_path, synthetic):
    left = tmp_path / "left.csv"
    line = _one_error_line(run("ape", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"),
                               "--save-errors", str(left), "--report", str(tmp_path / "nodir" / "r.html")))
    assert "--report" in line and not left.exists()


def test_failed_run_leaves_no_output_file(tmp_path, synthetic):
    out = tmp_path / "errors.csv"
    _one_error_line(run("ape", synthetic("tum_groundtruth.txt"), str(tmp_path / "missing.txt"),
                        "--save-errors", str(out)))
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_demo_writes_and_evaluates(tmp_path, capsys):
    assert main(["demo", str(tmp_path / "d")]) == 0
    out = capsys.readouterr().out
    assert "SE(3) Umeyama alignment" in out and (tmp_path / "d" / "estimate.txt").exists()
    again = run("ape", str(tmp_path / "d" / "groundtruth.txt"), str(tmp_path / "d" / "estimate.txt"),
                "--align", "se3", "--json")
    rmse = json.loads(again.stdout)["stats"]["rmse"]
    assert f"{rmse:.6g}" in out


def test_import_is_lazy_and_api_names_stay_functions():
    # the command line settles its process (OpenBLAS threads) before numpy is imported; the
    # the API functions stay functions when their modules are imported first
    code = (
        "import sys, slameval.cli; assert 'numpy' not in sys.modules, 'numpy imported'\n"
        "from slameval.metrics.absolute import ApeResult; import slameval.core.alignment, slameval\n"
        "assert slameval.ape.__module__ == 'slameval.metrics.absolute' and callable(slameval.ape)\n"
        "assert slameval.align.__name__ == 'align' and callable(slameval.align)\n"
        "assert slameval.rpe.__name__ == 'rpe' and slameval.metrics.relative.rpe is slameval.rpe\n"
        "assert slameval.formats.read_trajectory is slameval.read_trajectory\n"
        "assert not hasattr(slameval, 'no_such_name') and not hasattr(slameval, '__wrapped__')\n"
        "from slameval import *\n"
        "assert set(dir(slameval)) >= set(slameval.__all__)\n"
        "print(Trajectory.__name__, read_trajectory.__name__)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["Trajectory", "read_trajectory"]


@pytest.mark.parametrize("command, collector", [("--version", ["False", "700"]), ("bench", ["True", "100000"])])
def test_console_script_settles_its_process(tmp_path, command, collector):
    # one OpenBLAS thread, set before numpy is imported; the cyclic garbage collector off for a
    # one-shot command, on for bench (after 100,000 new objects)
    code = (f"import os, sys; sys.argv = ['slameval', '{command}']\n"
            "os.environ.pop('OPENBLAS_NUM_THREADS', None)\n"
            "from slameval import cli\n"
            "import gc; cli.main = lambda: print(os.environ['OPENBLAS_NUM_THREADS'], 'numpy' in sys.modules, "
            "gc.isenabled(), gc.get_threshold()[0]) or 0\n"
            "cli.entry()")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.stdout.split() == ["1", "False", *collector], r.stderr


# the modules of features that an ape run imports only when it uses them (the diagnosis is on by default)
FEATURE_MODULES = ("slameval.core.time_offset", "slameval.core.robust_fit", "slameval.core.extrinsic",
                   "slameval.core.nees", "slameval.metrics.diagnosis")
DIAGNOSIS = "slameval.metrics.diagnosis"


@pytest.mark.parametrize("extra, covariances, brought", [
    ((), False, {DIAGNOSIS}),
    (("--no-diagnosis",), False, set()),
    (("--estimate-offset",), False, {"slameval.core.time_offset", DIAGNOSIS}),
    (("--robust", "huber"), False, {"slameval.core.robust_fit", DIAGNOSIS}),
    (("--estimate-extrinsic",), False, {"slameval.core.extrinsic", "slameval.core.time_offset", DIAGNOSIS}),
    ((), True, {"slameval.core.nees", DIAGNOSIS}),
], ids=["plain", "no-diagnosis", "estimate-offset", "robust", "estimate-extrinsic", "covariances"])
def test_a_run_imports_only_the_features_it_uses(tmp_path, synthetic, extra, covariances, brought):
    # an ape run imports no feature module it does not use (nor pyarrow, matplotlib or the bench
    # machinery); a run that uses one imports it
    est = synthetic("tum_estimate.txt")
    if covariances:  # ov_eval's 20 columns: the orientation, then the position covariance (upper triangles)
        rows = [line for line in Path(est).read_text().splitlines() if line and not line.startswith("#")]
        est = str(tmp_path / "with_covariances.txt")
        Path(est).write_text("".join(f"{line} 1e-4 0 0 1e-4 0 1e-4 1e-4 0 0 1e-4 0 1e-4\n" for line in rows))
    argv = ["ape", synthetic("tum_groundtruth.txt"), est, "--align", "se3", "--json", "-q", *extra]
    code = (f"import sys; from slameval.cli import main; status = main({argv!r})\n"
            "print(status, *sorted(m for m in sys.modules if m.startswith(('slameval.core.', 'slameval.metrics.', "
            "'slameval.runs', 'pyarrow', 'matplotlib'))))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.count("\n") >= 2, r.stderr
    out, last = r.stdout.rsplit("\n", 2)[0], r.stdout.split("\n")[-2].split()
    assert last[0] == "0", r.stderr
    assert not any(m.startswith(("slameval.runs", "pyarrow", "matplotlib")) for m in last[1:])
    assert {m for m in FEATURE_MODULES if m in last[1:]} == brought
    result = json.loads(out)
    assert ("nees" in result) == covariances and ("diagnosis" in result) == (DIAGNOSIS in brought)


@pytest.mark.parametrize("argv", [["history", "--help"], ["history", "--limit", "x"], ["compare"]], ids=" ".join)
def test_commands_that_need_no_numpy_do_not_import_it(argv):
    # the history and compare commands, their errors included (an error names its options through
    # cli.options), read JSON and SQLite only: numpy's import would be most of their time
    code = (f"import sys, contextlib, io; from slameval.cli import main\n"
            f"with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):\n"
            f"    try: status = main({argv!r})\n"
            f"    except SystemExit as e: status = e.code\n"
            "print(status, 'numpy' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.stdout.split() == ["0" if "--help" in argv else "2", "False"], r.stderr


def test_lazy_exports_are_the_public_names():
    import slameval

    assert sorted(slameval.__all__) == sorted(slameval._EXPORTS)


def test_overall_help_before_a_command_lists_every_command(capsys):
    with pytest.raises(SystemExit):
        main(["-h", "ape"])
    out = capsys.readouterr().out
    assert all(f"    {name}" in out for name in ("ape", "rpe", "kitti", "bench", "history"))
