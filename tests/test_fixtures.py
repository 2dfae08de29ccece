"""The committed synthetic fixtures (tests/data), through the command line:

* ``slameval ape`` / ``slameval rpe`` against evo 1.38.1's own numbers on them
  (expected_evo.json, made by tests/data/make_fixtures.py in evo's venv), with evo's options
  mapped to slameval's flags as ../shared/tools/check_parity.py maps them (the CLI contract);
* ``slameval kitti`` / ``slameval rel`` against the values slameval gave when it passed the
  KITTI devkit and rpg_trajectory_evaluation references on real data (expected_regression.json:
  regression values, not an external reference);
* the fixtures themselves: small, and what slameval.synthetic writes.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from slameval.cli import main

DATA = Path(__file__).resolve().parent / "data"
EVO = json.loads((DATA / "expected_evo.json").read_text())
REGRESSION = json.loads((DATA / "expected_regression.json").read_text())
RTOL = 1e-6  # check_parity.py's tolerance
UNIT = {"f": "frames", "m": "m", "d": "deg", "r": "rad"}

# cases where slameval does not give evo's number (reported, not hidden by a wider tolerance)
DISAGREES = {
    "euroc_ape_interp_se3": (
        "interpolation fractions: evo takes EuRoC's integer-ns stamps as float64(ns) / 1e9, slameval as the "
        "float64 nearest the exact seconds; 86 of the 301 stamps differ by one ulp (2.4e-7 s), which moves one "
        "interpolated pose by ~1e-7 m (min 0.0066678989 vs evo 0.0066679968; with the stamps shifted near 0 "
        "both give 0.0066679355)"),
}


def close(a: float, b: float, rtol: float = RTOL) -> bool:
    """As check_parity.py compares: relative, with 1e-9 absolute for values near zero."""
    return abs(a - b) <= rtol * max(abs(a), abs(b)) + 1e-9


def translate(case: dict) -> list[str]:
    """evo's options -> slameval's arguments (check_parity.py's mapping)."""
    a = case["args"]
    files = case["files"]
    out = [case["tool"]]
    if case["fmt"] in ("bag", "bag2", "mcap"):
        out += [files[0], files[0], "--ref-topic", files[1], "--est-topic", files[2]]
    else:
        out += files[:2]
    align = "none"
    if "--align_origin" in a:
        align = "origin"
    if "-a" in a:
        align = "sim3" if "-s" in a else "se3"
    out += ["--align", align]
    for i, k in enumerate(a):
        if k == "--n_to_align":
            out += ["--align-first", a[i + 1]]
        elif k == "-r":
            out += ["--relation", {"full": "full", "angle_deg": "rot", "trans_part": "trans"}[a[i + 1]]]
        elif k == "--sync_method":
            out += ["--sync", {"interpolation": "interpolate", "nearest_time": "nearest"}[a[i + 1]]]
        elif k == "-d":
            out += ["--delta", a[i + 1]]
        elif k == "-u":
            out += ["--delta-unit", UNIT[a[i + 1]]]
        elif k == "--all_pairs":
            out += ["--all-pairs"]
    return out + ["--json", "-q"]


def run_json(argv: list[str], capsys) -> dict:
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


@pytest.fixture
def in_data(monkeypatch):
    """Run in tests/data, where the recorded commands name the files."""
    monkeypatch.chdir(DATA)


def _evo_params():
    out = []
    for c in EVO["cases"]:
        marks = [pytest.mark.xfail(reason=DISAGREES[c["id"]], strict=True)] if c["id"] in DISAGREES else []
        out.append(pytest.param(c, id=c["id"], marks=marks))
    return out


@pytest.mark.parametrize("case", _evo_params())
def test_ape_rpe_equal_evo(case, in_data, capsys):
    got = run_json(translate(case), capsys)
    st = got["stats"]
    bad = {k: (st[k], v) for k, v in case["stats"].items() if not close(st[k], v)}
    assert not bad, f"{case['evo_command']}: {bad}"
    assert st["n"] == case["n_values"]
    if "alignment" in case:
        a, e = got["alignment"], case["alignment"]
        assert close(a["scale"], e["scale"]), (a["scale"], e["scale"])
        assert np.abs(np.array(a["rotation"]) - e["rotation"]).max() < 1e-6
        assert all(close(x, y) for x, y in zip(a["translation"], e["translation"])), (a["translation"], e)


def test_every_input_kind_and_option_is_covered():
    """The cases of the parity suite on real data, on the fixtures: every input kind, every
    alignment, relation, sync method and delta unit, and all pairs."""
    cases = EVO["cases"]
    assert {c["fmt"] for c in cases} == {"tum", "kitti", "euroc", "bag", "mcap"}
    args = [" ".join(c["args"]) for c in cases]
    for option in ("--align_origin", "-a -s", "--n_to_align", "-r full", "-r angle_deg", "-r trans_part",
                   "--sync_method interpolation", "-u f", "-u m", "-u d", "-u r", "--all_pairs"):
        assert any(option in a for a in args), option
    assert any(c["args"] == [] for c in cases if c["tool"] == "ape")
    assert all(c["evo_command"].split()[0] == f"evo_{c['tool']}" for c in cases)


def test_evo_titles_name_the_alignment_slameval_applies():
    """evo's own title of each case names the alignment that translate() asks slameval for."""
    words = {"none": "(not aligned)", "origin": "(with origin alignment)", "se3": "(with SE(3) Umeyama alignment)",
             "sim3": "(with Sim(3) Umeyama alignment)"}
    for c in EVO["cases"]:
        argv = translate(c)
        assert words[argv[argv.index("--align") + 1]] in c["title"], c["id"]


# ------------------------------------------------------------------------- kitti and rel


def _regression_params(command):
    return [pytest.param(c, id=c["id"]) for c in REGRESSION["cases"] if c["command"] == command]


def _same(got, want, where):
    if want is None:
        assert got is None, where
    else:
        assert close(got, want), (where, got, want)


@pytest.mark.parametrize("case", _regression_params("kitti"))
def test_kitti_regression(case, in_data, capsys):
    got = run_json([case["command"], *case["args"], "--json"], capsys)
    assert got["n_segments"] == case["n_segments"]
    _same(got["t_err_pct"], case["t_err_pct"], "t_err_pct")
    _same(got["r_err_deg_per_100m"], case["r_err_deg_per_100m"], "r_err_deg_per_100m")
    for kind, key in (("lengths", "length"), ("speeds", "speed")):
        assert [g[key] for g in got[kind]] == [g[key] for g in case[kind]]
        for g, want in zip(got[kind], case[kind]):
            assert g["n"] == want["n"], (kind, g[key])
            _same(g["t_err_pct"], want["t_err_pct"], (kind, g[key], "t"))
            _same(g["r_err_deg_per_100m"], want["r_err_deg_per_100m"], (kind, g[key], "r"))


@pytest.mark.parametrize("case", _regression_params("rel"))
def test_rel_regression(case, in_data, capsys):
    got = run_json([case["command"], *case["args"], "--json"], capsys)
    assert close(got["ref_path_length"], case["ref_path_length"])
    assert got["sync"]["n_matched"] == case["n_matched"]
    assert [(g["length"], g["n"]) for g in got["lengths"]] == [(g["length"], g["n"]) for g in case["lengths"]]
    for g, want in zip(got["lengths"], case["lengths"]):
        for kind in ("trans", "trans_pct", "rot", "rot_per_m", "yaw", "gravity"):
            bad = {k: (g[kind][k], v) for k, v in want[kind].items() if not close(g[kind][k], v)}
            assert not bad, (g["length"], kind, bad)


def test_kitti_times_change_nothing_when_both_share_them(in_data, capsys):
    """The same times file for both sides pairs the poses as the index does."""
    by_index = run_json(["kitti", "kitti_groundtruth.txt", "kitti_estimate.txt", "--json"], capsys)
    by_time = run_json(["kitti", "kitti_groundtruth.txt", "kitti_estimate.txt", "--ref-times", "kitti_times.txt",
                        "--est-times", "kitti_times.txt", "--json"], capsys)
    assert by_time["sync"][0]["method"] != by_index["sync"][0]["method"] == "index"
    keys = ("t_err_pct", "r_err_deg_per_100m", "n_segments", "lengths", "speeds")
    assert {k: by_time[k] for k in keys} == {k: by_index[k] for k in keys}


def test_regression_values_are_marked_as_such():
    assert REGRESSION["reference"] == "regression values, not an external reference"
    assert EVO["reference"] == "evo 1.38.1 (PyPI)"
    assert {c["command"] for c in REGRESSION["cases"]} == {"kitti", "rel"}


# ------------------------------------------------------------------------- the fixtures


def test_fixture_files_are_small():
    from slameval.synthetic import FIXTURE_FILES

    sizes = {name: (DATA / name).stat().st_size for name in FIXTURE_FILES}
    assert all(s < 80_000 for s in sizes.values()), sizes
    assert sum(sizes.values()) < 400_000, sum(sizes.values())
    named = {f for c in EVO["cases"] for f in c["files"] if (DATA / f).is_file()}
    assert named <= set(FIXTURE_FILES) and len(named) == len(FIXTURE_FILES) - 1  # all but the times file


def _last_digit(token: str) -> float:
    """The value of one unit in the last written digit of a decimal token."""
    mantissa, _, exponent = token.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


# another libm may round a sine or an exp differently in its last bit: each value may then differ
# by a few ulps of the largest value of its row (1e-13 relative: ~450 ulps, far below any change
# of what the generator computes)
ROW_RTOL = 1e-13


def _tokens(path: Path) -> list[list[str]]:
    return [re.split(r"[ ,]+", line.strip()) for line in path.read_text().splitlines() if not line.startswith("#")]


def test_the_generator_writes_the_committed_fixtures(tmp_path):
    """slameval.synthetic.write_fixtures still makes these files (to the last printed digit:
    a libm may round a sine differently), so make_fixtures.py regenerates what is tested."""
    pytest.importorskip("rosbags")
    from slameval.formats import read_trajectory
    from slameval.synthetic import FIXTURE_FILES, write_fixtures

    written = {Path(p).name for p in write_fixtures(str(tmp_path))}
    assert written == set(FIXTURE_FILES)
    for name in FIXTURE_FILES:
        new, old = tmp_path / name, DATA / name
        if name.endswith((".bag", ".mcap")):
            continue
        a, b = _tokens(new), _tokens(old)
        assert [len(r) for r in a] == [len(r) for r in b], name
        for i, (ra, rb) in enumerate(zip(a, b)):
            scale = max(abs(float(v)) for v in rb[1:]) if len(rb) > 1 else 0.0
            for x, y in zip(ra, rb):
                if x != y:
                    # the last printed digit, or a few hundred ulps of the row's largest value (a
                    # quaternion component near 0 comes from sums of products of size ~1)
                    allowed = max(1.01 * _last_digit(y), ROW_RTOL * scale)
                    assert abs(float(x) - float(y)) <= allowed, (name, i + 1, x, y)
    for name, topics in (("poses.bag", ("groundtruth", "estimate", "/tf:odom.camera")),
                         ("poses.mcap", ("/odom", "/amcl_pose"))):
        for topic in topics:
            a, b = read_trajectory(str(tmp_path / name), topic=topic), read_trajectory(str(DATA / name), topic=topic)
            assert np.array_equal(a.stamps_ns, b.stamps_ns), (name, topic)
            assert np.abs(a.positions - b.positions).max() < 1e-12
            assert np.abs(a.orientations_xyzw - b.orientations_xyzw).max() < 1e-12
