"""evo's ``--save_results`` zips read by ``slameval.load_result``, ``slameval table`` and
``slameval compare``: evo's numbers unchanged, against evo's own numbers of the same cases
(tests/data/expected_evo.json), on zips committed as evo wrote them (tests/data/evo_results/,
made by tests/data/make_evo_zips.py) and on zips that evo makes here when it is installed;
a bad zip is exit 2 with one line."""

from __future__ import annotations

import csv
import io
import json
import os
import pickle
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

import slameval
from slameval import SyncOptions, ape, read_trajectory, rpe
from slameval.cli import main
from slameval.core.alignment import AlignOptions
from slameval.core.options import options_dict
from slameval.core.timestamps import ns_to_float_seconds

DATA = Path(__file__).resolve().parent / "data"
ZIPS = DATA / "evo_results"
EVO = {c["id"]: c for c in json.loads((DATA / "expected_evo.json").read_text())["cases"]}
COMMITTED = sorted(p.stem for p in ZIPS.glob("*.zip"))

# what each committed case is, in slameval's words: kind, relation, unit, alignment, label, reference, rpe's delta
SAID = {
    "tum_mono_ape_sim3": ("ape", "trans", "m", "sim3", "tum_keyframes_mono.txt", "tum_groundtruth.txt", None),
    "tum_rpe_10deg": ("rpe", "rot", "deg", "none", "tum_estimate.txt", "tum_groundtruth.txt", (10.0, "deg", False)),
    "tum_rpe_5frames_full": ("rpe", "full", "", "none", "tum_estimate.txt", "tum_groundtruth.txt",
                             (5.0, "frames", False)),
    "tum_mono_rpe_1m_sim3": ("rpe", "trans", "m", "sim3", "tum_keyframes_mono.txt", "tum_groundtruth.txt",
                             (1.0, "m", False)),
    "kitti_ape_se3": ("ape", "trans", "m", "se3", "kitti_estimate.txt", "kitti_groundtruth.txt", None),
    "euroc_rpe_1m": ("rpe", "trans", "m", "none", "euroc_estimate.txt", "euroc_groundtruth.csv", (1.0, "m", False)),
    "bag_ape_se3": ("ape", "trans", "m", "se3", "estimate", "groundtruth", None),
}


def member(path: Path | str, name: str) -> bytes:
    with zipfile.ZipFile(path) as z:
        return z.read(name)


def npy(path: Path | str, name: str) -> np.ndarray:
    return np.load(io.BytesIO(member(path, f"{name}.npy")), allow_pickle=False)


def written(path: Path | str) -> dict:
    """The statistics evo wrote into the zip ``path`` (stats.json), with the number of errors."""
    return {**json.loads(member(path, "stats.json")), "n": len(npy(path, "error_array"))}


def assert_evos_case(stats: dict, cid: str) -> None:
    """``stats`` are evo's numbers of case ``cid`` as expected_evo.json recorded them from
    another run of evo: equal to within evo's own run-to-run rounding (BLAS sums)."""
    assert stats["n"] == EVO[cid]["n_values"]
    assert set(stats) == {*EVO[cid]["stats"], "n"}
    for key, value in EVO[cid]["stats"].items():
        assert stats[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key


def test_every_committed_zip_is_known():
    assert COMMITTED == sorted(SAID)


@pytest.mark.parametrize("cid", COMMITTED)
def test_committed_zip_gives_evos_numbers(cid):
    path = ZIPS / f"{cid}.zip"
    s = slameval.load_result(str(path))
    kind, relation, unit, align, label, ref, delta = SAID[cid]
    assert s.stats == written(path)  # exactly the numbers evo wrote
    assert_evos_case(s.stats, cid)
    e = s.errors
    assert s.stats["rmse"] == pytest.approx(float(np.sqrt(np.mean(e * e))), rel=1e-13)
    assert (s.stats["min"], s.stats["max"]) == (e.min(), e.max())
    assert s.values == s.stats
    assert (s.kind, s.unit, s.label, s.path, s.argv) == (kind, unit, label, str(path), [])
    assert s.ref_path == ref and s.warnings == [] and s.coverage_pct is None and s.rmse_ci is None
    assert s.raw["format"] == "evo-result-zip" and s.raw["info"]["title"] == EVO[cid]["title"]
    assert s.errors.dtype == np.float64 and np.array_equal(s.errors, npy(path, "error_array"))
    assert len(s.errors) == EVO[cid]["n_values"]
    o = s.options
    assert (o["relation"], o["align"]["method"]) == (relation, align)
    if delta is not None:
        assert (o["delta"], o["delta_unit"], o["all_pairs"]) == delta
    if cid.startswith("kitti"):
        assert s.stamps_ns is None and s.stamps_s is None  # KITTI poses have no stamps
    else:
        evo_stamps = npy(path, "timestamps")
        assert s.stamps_ns is not None and s.stamps_ns.dtype == np.int64
        assert np.array_equal(s.stamps_s, evo_stamps)  # the int64 ns give evo's float seconds back
        assert np.array_equal(s.raw["errors"]["columns"]["seconds_from_start"], npy(path, "seconds_from_start"))
    if align != "none":
        assert np.array_equal(np.array(s.result["alignment"]["sim3"]), npy(path, "alignment_transformation_sim3"))


def test_committed_zip_errors_are_slamevals(synthetic):
    """The same errors as slameval computes on the same files (parity), at the same poses."""
    s = slameval.load_result(str(ZIPS / "tum_mono_ape_sim3.zip"))
    res = ape(read_trajectory(synthetic("tum_groundtruth.txt")), read_trajectory(synthetic("tum_keyframes_mono.txt")),
              align="sim3")
    assert np.allclose(s.errors, res.errors, rtol=1e-9, atol=1e-12)
    assert s.stats["rmse"] == pytest.approx(res.stats.rmse, rel=1e-9)
    assert np.array_equal(s.stamps_s, ns_to_float_seconds(res.stamps_ns))  # the float a text parser reads
    assert np.max(np.abs(s.stamps_ns - res.stamps_ns)) < 1000  # within 1 us of the exact decimal stamps
    r = slameval.load_result(str(ZIPS / "euroc_rpe_1m.zip"))
    res_r = rpe(read_trajectory(synthetic("euroc_groundtruth.csv")), read_trajectory(synthetic("euroc_estimate.txt")),
                delta=1, delta_unit="m")
    assert np.allclose(r.errors, res_r.errors, rtol=1e-9, atol=1e-12)
    # evo stamps an rpe error at its pair's end, slameval at its start
    assert np.max(np.abs(r.stamps_ns - res_r.est_aligned.stamps_ns[res_r.second])) < 1000


def test_table_mixes_evo_zips_and_slameval_results(tmp_path, synthetic, capsys):
    mine = str(tmp_path / "mine.json")
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_keyframes_mono.txt")
    assert main(["ape", gt, est, "--align", "sim3", "--save-results", mine, "-q"]) == 0
    capsys.readouterr()
    zips = [str(ZIPS / f"{cid}.zip") for cid in ("tum_mono_ape_sim3", "tum_rpe_10deg", "kitti_ape_se3")]
    assert main(["table", zips[0], mine, *zips[1:], "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)["results"]
    assert [(r["metric"], r["errors"], r["unit"]) for r in rows] == [
        ("ape", "APE trans, align sim3", "m"), ("ape", "APE trans, align sim3", "m"),
        ("rpe", "RPE rot, delta 10 deg", "deg"), ("ape", "APE trans, align se3", "m")]
    for row, path in ((rows[0], zips[0]), (rows[2], zips[1]), (rows[3], zips[2])):
        assert {k: row[k] for k in ("rmse", "mean", "median", "std", "min", "max", "n")} == {
            k: written(path)[k] for k in ("rmse", "mean", "median", "std", "min", "max", "n")}
    assert rows[1]["rmse"] == pytest.approx(rows[0]["rmse"], rel=1e-9)  # slameval's own: the same number
    assert [r["label"] for r in rows[:2]] == ["tum_keyframes_mono.txt (tum_mono_ape_sim3.zip)",
                                              "tum_keyframes_mono.txt (mine.json)"]
    assert main(["table", *zips, mine, "--format", "csv"]) == 0
    table = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert [row["rmse"] for row in table] == [repr(written(p)["rmse"]) for p in zips] + [repr(rows[1]["rmse"])]


def test_table_figure_of_evo_zips(tmp_path):
    out = tmp_path / "t.png"
    assert main(["table", *(str(ZIPS / f"{cid}.zip") for cid in COMMITTED), "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_compare_evo_zip_with_slameval_result(tmp_path, synthetic, capsys):
    mine = str(tmp_path / "mine.json")
    assert main(["ape", synthetic("tum_groundtruth.txt"), synthetic("tum_keyframes_mono.txt"), "--align", "sim3",
                 "--save-results", mine, "-q"]) == 0
    capsys.readouterr()
    zipped = str(ZIPS / "tum_mono_ape_sim3.zip")
    assert main(["compare", zipped, mine, "--json", "--fail-on-worse"]) == 0
    out = json.loads(capsys.readouterr().out)
    (change,) = out["changes"]
    assert (change["value"], change["baseline"], change["status"]) == ("rmse", written(zipped)["rmse"], "same")
    assert out["baseline"].startswith(f"{zipped} (ape of tum_keyframes_mono.txt on tum_groundtruth.txt)")
    assert main(["compare", zipped, str(ZIPS / "kitti_ape_se3.zip"), "--json"]) == 0
    (change,) = json.loads(capsys.readouterr().out)["changes"]
    assert (change["baseline"], change["current"], change["status"]) == (
        written(zipped)["rmse"], written(ZIPS / "kitti_ape_se3.zip")["rmse"], "worse")
    assert main(["compare", zipped, str(ZIPS / "tum_rpe_10deg.zip")]) == 2  # ape against rpe
    assert "compare results of one metric" in capsys.readouterr().err


# --------------------------------------------------------------------------- bad zips


def rewritten(tmp_path: Path, name: str, change: dict[str, bytes | None], source: str = "tum_mono_ape_sim3") -> str:
    """A copy of a committed zip with the members of ``change`` replaced (None: left out)."""
    out = tmp_path / name
    with zipfile.ZipFile(ZIPS / f"{source}.zip") as src, zipfile.ZipFile(out, "w") as dst:
        for n in src.namelist():
            data = change[n] if n in change else src.read(n)
            if data is not None:
                dst.writestr(n, data)
        for n, data in change.items():
            if n not in src.namelist() and data is not None:
                dst.writestr(n, data)
    return str(out)


def npy_bytes(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array, allow_pickle=True)
    return buf.getvalue()


BAD = {
    "truncated": (None, "a broken zip archive"),
    "no_info": ({"info.json": None}, "not an evo result zip: it has no info.json: give a zip written by evo_ape or "
                                     "evo_rpe --save_results"),
    "no_errors": ({"error_array.npy": None}, "it has no error_array.npy"),
    "pickled": ({"error_array.npy": npy_bytes(np.array([1.0, "x", None], dtype=object))},
                "error_array.npy holds pickled Python objects, which slameval does not load (unpickling can run any "
                "code): save the result again with evo_ape or evo_rpe --save_results FILE.zip"),
    "raw_pickle": ({"error_array.npy": pickle.dumps([0.1, 0.2])}, "error_array.npy holds pickled Python objects"),
    "text_array": ({"error_array.npy": b"0.1\n0.2\n"}, "error_array.npy is not a numpy array file"),
    "strings": ({"error_array.npy": npy_bytes(np.array(["a", "b"]))}, "error_array.npy holds <U1 values, not numbers"),
    "nan_error": ({"error_array.npy": npy_bytes(np.full(95, np.nan))}, "error_array.npy holds a value that is not "
                                                                        "finite"),
    "matrix": ({"error_array.npy": npy_bytes(np.zeros((95, 2)))}, "error_array holds an array of shape (95, 2)"),
    "short_stamps": ({"timestamps.npy": npy_bytes(np.zeros(3))}, "timestamps holds 3 values for 95 errors"),
    "huge_stamps": ({"timestamps.npy": npy_bytes(np.full(95, 1e10))}, "timestamps holds a stamp beyond int64"),
    "nan_stats": ({"stats.json": b'{"rmse": NaN}'}, "stats.json's rmse is nan, not a finite number"),
    "no_rmse": ({"stats.json": b'{"mean": 1.0}'}, "stats.json has no rmse"),
    "stats_list": ({"stats.json": b"[1, 2]"}, "stats.json is not a JSON object"),
    "info_binary": ({"info.json": b"\xff\xfe"}, "info.json is not JSON"),
    "no_title": ({"info.json": b'{"label": "APE (m)"}'}, "info.json has no title"),
    "traj_title": ({"info.json": b'{"title": "trajectory statistics"}'},
                   "info.json's title 'trajectory statistics' is not that of an APE or RPE result: slameval reads the "
                   "zips of evo_ape and evo_rpe --save_results"),
    "rpe_no_delta": ({"info.json": b'{"title": "RPE w.r.t. translation part (m)\\n(not aligned)"}'},
                     "info.json's RPE title has no delta line"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_zip_is_one_line(tmp_path, capsys, case):
    change, message = BAD[case]
    if change is None:
        path = str(tmp_path / "truncated.zip")
        Path(path).write_bytes((ZIPS / "tum_mono_ape_sim3.zip").read_bytes()[:2000])
    else:
        path = rewritten(tmp_path, f"{case}.zip", change)
    for argv in (["table", path], ["compare", path, str(ZIPS / "kitti_ape_se3.zip")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith(f"slameval: error: {path}: ") and message in err, err
    with pytest.raises(slameval.SlamevalError, match="zip|json|array|stats|title|timestamps"):
        slameval.load_result(path)


def test_an_empty_file_named_zip_is_read_as_json(tmp_path, capsys):
    path = tmp_path / "empty.zip"
    path.write_bytes(b"")
    assert main(["table", str(path)]) == 2
    assert "not a JSON results file" in capsys.readouterr().err


def test_zip_of_other_files_is_refused(tmp_path, capsys):
    path = tmp_path / "other.zip"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("results/info.json", member(ZIPS / "kitti_ape_se3.zip", "info.json"))
    assert main(["table", str(path)]) == 2
    assert capsys.readouterr().err == (f"slameval: error: {path}: not an evo result zip: it has no info.json and no "
                                       "stats.json and no error_array.npy: give a zip written by evo_ape or evo_rpe "
                                       "--save_results\n")


# --------------------------------------------------------------------------- zips made by evo here


def evo_bin() -> Path | None:
    """The folder of evo's commands: $EVO_VENV/bin (default /work/evo-venv), else evo_ape on PATH."""
    venv_bin = Path(os.environ.get("EVO_VENV", "/work/evo-venv")) / "bin"
    if (venv_bin / "evo_ape").exists():
        return venv_bin
    found = shutil.which("evo_ape")
    return Path(found).parent if found else None


# cases of expected_evo.json that evo runs here; then, beyond them, what the title says
MADE = ("tum_ape_sim3_first30", "tum_ape_rot_deg_se3", "tum_ape_origin", "tum_rpe_1m_allpairs", "kitti_rpe_100m",
        "bag_rpe_1frame_deg")


@pytest.fixture(scope="module")
def evo_made(tmp_path_factory):
    """zips written by evo itself in this run: {case id: path}, the cases of MADE plus
    ``planar`` (ape --project_to_plane xy) and ``mm`` (ape --change_unit mm)."""
    where = evo_bin()
    if where is None:
        pytest.skip("evo is not installed (no $EVO_VENV/bin/evo_ape, default /work/evo-venv, and no evo_ape on PATH)")
    out = tmp_path_factory.mktemp("evo_zips")
    home = tmp_path_factory.mktemp("evo_home")  # evo's default settings
    commands = {cid: EVO[cid]["evo_command"].split() for cid in MADE}
    commands["planar"] = "evo_ape tum tum_groundtruth.txt tum_estimate.txt -a --project_to_plane xy".split()
    commands["mm"] = "evo_ape tum tum_groundtruth.txt tum_estimate.txt -a --change_unit mm".split()
    made = {}
    for cid, command in commands.items():
        target = out / f"{cid}.zip"
        subprocess.run([str(where / command[0]), *command[1:], "--save_results", str(target), "--no_warnings"],
                       cwd=DATA, env=dict(os.environ, HOME=str(home), MPLBACKEND="Agg"), check=True,
                       capture_output=True, timeout=300)
        made[cid] = str(target)
    return made


@pytest.mark.parametrize("cid", MADE)
def test_zip_made_by_evo_gives_evos_numbers(evo_made, cid):
    path = evo_made[cid]
    s = slameval.load_result(path)
    assert s.stats == written(path)
    assert_evos_case(s.stats, cid)
    assert np.array_equal(s.errors, npy(path, "error_array"))
    if cid.startswith("kitti"):
        assert s.stamps_ns is None
    else:
        assert np.array_equal(s.stamps_s, npy(path, "timestamps"))
    assert s.raw["info"]["title"] == EVO[cid]["title"]


def test_what_evos_titles_say(evo_made):
    o = {cid: slameval.load_result(evo_made[cid]).options for cid in MADE}
    assert o["tum_ape_sim3_first30"]["align"] == {**options_dict(AlignOptions()), "method": "sim3", "first": 30}
    assert (o["tum_ape_rot_deg_se3"]["relation"], o["tum_ape_rot_deg_se3"]["align"]["method"]) == ("rot", "se3")
    assert o["tum_ape_origin"]["align"]["method"] == "origin"
    assert (o["tum_rpe_1m_allpairs"]["delta"], o["tum_rpe_1m_allpairs"]["delta_unit"],
            o["tum_rpe_1m_allpairs"]["all_pairs"]) == (1.0, "m", True)
    assert (o["kitti_rpe_100m"]["delta"], o["kitti_rpe_100m"]["align"]["method"]) == (100.0, "none")
    bag = slameval.load_result(evo_made["bag_rpe_1frame_deg"])
    assert (bag.label, bag.ref_path, bag.unit) == ("estimate", "groundtruth", "deg")
    assert bag.options["delta_unit"] == "frames"
    planar = slameval.load_result(evo_made["planar"])
    assert planar.options["project_to_plane"] == "xy" and planar.options["align"]["method"] == "se3"
    mm = slameval.load_result(evo_made["mm"])
    metres = slameval.load_result(str(ZIPS / "tum_mono_ape_sim3.zip"))
    assert mm.unit == "mm" and metres.unit == "m"
    assert mm.stats["rmse"] == pytest.approx(1000 * EVO["tum_ape_se3"]["stats"]["rmse"], rel=1e-12)


def test_zip_made_by_evo_against_slameval_in_one_table(evo_made, tmp_path, synthetic, capsys):
    mine = str(tmp_path / "mine.json")
    assert main(["rpe", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), "--delta", "1",
                 "--delta-unit", "m", "--all-pairs", "--save-results", mine, "-q"]) == 0
    capsys.readouterr()
    assert main(["table", evo_made["tum_rpe_1m_allpairs"], mine, "--format", "json"]) == 0
    evo_row, mine_row = json.loads(capsys.readouterr().out)["results"]
    assert evo_row["errors"] == mine_row["errors"] == "RPE trans, delta 1 m, all pairs"
    assert evo_row["rmse"] == written(evo_made["tum_rpe_1m_allpairs"])["rmse"]
    assert (mine_row["rmse"], mine_row["n"]) == (pytest.approx(evo_row["rmse"], rel=1e-9), evo_row["n"])
    res = rpe(read_trajectory(synthetic("tum_groundtruth.txt")), read_trajectory(synthetic("tum_estimate.txt")),
              delta=1, delta_unit="m", all_pairs=True, sync=SyncOptions())
    assert np.allclose(slameval.load_result(evo_made["tum_rpe_1m_allpairs"]).errors, res.errors, rtol=1e-9)
