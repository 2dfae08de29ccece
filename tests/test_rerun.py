"""``--rerun FILE.rrd`` (slameval.output.rerun.write_rrd): the recording passes ``rerun rrd
verify`` and holds the reference, the aligned estimate, the error vectors and the error over
time. Skipped when the optional extra (rerun-sdk) is not installed."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from slameval import ape
from slameval.core.errors import SlamevalError
from slameval.core.trajectory import Trajectory
from slameval.metrics.relative import rpe
from slameval.synthetic import make_pair

pytest.importorskip("rerun", reason="rerun-sdk is not installed (pip install 'slameval[rerun]')")

from slameval.output.rerun import MAX_ARROWS, write_rrd  # noqa: E402


def rerun_cli() -> str:
    for c in (Path(sys.executable).parent / "rerun", shutil.which("rerun")):
        if c and os.path.exists(c):
            return str(c)
    pytest.skip("the rerun command (from rerun-sdk) is not on PATH")


def rrd(*args) -> subprocess.CompletedProcess:
    env = dict(os.environ, RERUN_ANALYTICS="0")
    return subprocess.run([rerun_cli(), "rrd", *map(str, args)], capture_output=True, text=True, env=env, timeout=120)


def chunks(path) -> dict[str, tuple[int, str]]:
    """entity path -> (rows, data columns) from ``rerun rrd print``."""
    out = {}
    for m in re.finditer(r"with (\d+) rows .*? - (/\S+) - data columns: \[(.*?)\]", rrd("print", path).stdout):
        out[m.group(2)] = (int(m.group(1)), m.group(3))
    return out


@pytest.fixture(scope="module")
def pair():
    return make_pair(3000, seed=5)


def test_ape_recording_verifies_and_holds_what_was_measured(pair, tmp_path):
    ref, est, _ = pair
    res = ape(ref, est, align="se3")
    out = tmp_path / "ape.rrd"
    write_rrd(str(out), [(res, {"path": "runs/est.txt"})], {"path": "gt.txt"})
    r = rrd("verify", out)
    assert r.returncode == 0 and "verified without error" in r.stderr + r.stdout, r.stderr
    found = chunks(out)
    assert found["/world/reference"][1].startswith("LineStrips3D")
    assert found["/world/est.txt/estimate"][1] == "LineStrips3D:strips"
    assert found["/world/est.txt/error_vectors"] == (1, "Arrows3D:colors Arrows3D:origins Arrows3D:vectors")
    assert found["/errors/est.txt"] == (len(res.errors), "Scalars:scalars"), "one error per matched pose"
    assert found["/world/est.txt/pose"] == (len(res.errors), "Points3D:positions")
    assert "/description" in found
    assert len(res.errors) > MAX_ARROWS / 2


def test_rpe_and_several_estimates(pair, tmp_path):
    ref, est, _ = pair
    _, est2, _ = make_pair(3000, seed=6)
    results = [(rpe(ref, est, delta=1, delta_unit="m"), {"path": "a/est.txt"}),
               (rpe(ref, est2, delta=1, delta_unit="m"), {"path": "b/est.txt"})]
    out = tmp_path / "rpe.rrd"
    write_rrd(str(out), results)
    assert rrd("verify", out).returncode == 0
    found = chunks(out)
    for i, (res, _) in enumerate(results):
        name = f"{i}_a_est.txt" if i == 0 else f"{i}_b_est.txt"
        assert found[f"/errors/{name}"][0] == len(res.errors), "one value per pair, at its start"
        assert f"/world/{name}/estimate" not in found, "rpe's estimate is not in the reference's frame"
        assert f"/world/{name}/error_vectors" not in found


def test_utm_coordinates_and_gaps(pair, tmp_path):
    ref, est, _ = pair
    shift = np.array([458_073.4, 5_429_380.2, 162.9])
    keep = np.ones(len(est), dtype=bool)
    keep[1000:1200] = False  # a 10 s hole
    moved = [Trajectory(t.positions + shift, t.orientations_xyzw, t.stamps_ns) for t in (ref, est.subset(keep))]
    res = ape(*moved, align="se3")
    out = tmp_path / "utm.rrd"
    write_rrd(str(out), [(res, {"path": "geo.tum"})])
    assert rrd("verify", out).returncode == 0
    text = rrd("print", "-vvv", out).stdout
    assert "coordinates relative to the origin (458070, 542938" in text  # (the table cuts the line there)
    assert chunks(out)["/errors/geo.tum"][0] == len(res.errors)
    from slameval.output.rerun import _strips
    from slameval.output.view import views_of

    (view,) = views_of([(res, {"path": "geo.tum"})]).views
    strips = _strips(view.est - [458_070.0, 5_429_380.0, 160.0], view.runs)
    assert [len(s) for s in strips] == [1000, len(res.errors) - 1000], "the line breaks at the hole"
    assert all(s.dtype == np.float32 and np.abs(s).max() < 1e3 for s in strips), "small numbers in float32"


def test_bad_paths_are_errors(pair, tmp_path):
    ref, est, _ = pair
    res = ape(ref, est)
    with pytest.raises(SlamevalError, match=r"name the recording \.rrd"):
        write_rrd(str(tmp_path / "x.txt"), [(res, {"path": "e"})])
    with pytest.raises(SlamevalError, match="folder does not exist"):
        write_rrd(str(tmp_path / "no" / "x.rrd"), [(res, {"path": "e"})])
    assert not (tmp_path / "x.txt").exists()


def test_kitti_without_stamps_uses_the_pose_index(synthetic, tmp_path):
    from slameval.formats import read_trajectory
    from slameval.metrics.kitti import kitti_odometry

    gt, est = read_trajectory(synthetic("kitti_groundtruth.txt")), read_trajectory(synthetic("kitti_estimate.txt"))
    res = kitti_odometry(gt, est)
    out = tmp_path / "kitti.rrd"
    write_rrd(str(out), [(res, {"path": "kitti_estimate.txt"})])
    assert rrd("verify", out).returncode == 0
    found = chunks(out)
    assert found["/world/kitti_estimate.txt/pose"][0] == len(gt)
    from slameval.output.view import views_of

    (view,) = views_of([(res, {"path": "kitti_estimate.txt"})]).views
    assert found["/errors/kitti_estimate.txt"][0] == len(view.errors) == len(res.segments.t_err) > 0
    assert "pose" in rrd("print", "-vv", out).stdout


def test_cli_rerun_flag_writes_a_verified_recording(synthetic, tmp_path, capsys):
    from slameval.cli import main

    out = tmp_path / "ape.rrd"
    args = ["ape", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), "--align", "se3", "-q"]
    assert main(args + ["--rerun", str(out)]) == 0
    assert rrd("verify", out).returncode == 0
    assert "/world/reference" in chunks(out)
    assert main(args + ["--rerun", str(tmp_path / "ape.txt")]) == 2
    assert ".rrd" in capsys.readouterr().err
    assert not (tmp_path / "ape.txt").exists()


def test_cli_rerun_without_rerun_sdk_is_refused_before_reading(synthetic, tmp_path, capsys, monkeypatch):
    import importlib.util

    from slameval.cli import main

    real_find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "rerun" else real_find_spec(name, *a))
    out = tmp_path / "ape.rrd"
    assert main(["ape", synthetic("tum_groundtruth.txt"), "missing.txt", "--rerun", str(out)]) == 2
    err = capsys.readouterr().err
    assert "pip install 'slameval[rerun]'" in err and "missing.txt" not in err
    assert not out.exists()
