"""Bags and MCAP files from a pipe or standard input: told by their first bytes, read from the
temporary file the stream was read into, and that file removed when the command ends."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rosbags")

SLAMEVAL = str(Path(sys.executable).with_name("slameval"))  # the console script, as users run it


def slameval(args: list[str], stdin_path: str, tmp_path) -> subprocess.CompletedProcess:
    env = dict(os.environ, TMPDIR=str(tmp_path))
    with open(stdin_path, "rb") as f:
        return subprocess.run([SLAMEVAL, *args], stdin=f, capture_output=True,
                              text=True, env=env, timeout=120)


TOPIC = {"poses.bag": "estimate", "poses.mcap": "/odom"}


@pytest.mark.parametrize(("name", "kind"), [("poses.bag", "ROS 1 bag"), ("poses.mcap", "MCAP")])
def test_a_bag_on_standard_input_reads_as_the_file_does(synthetic, tmp_path, name: str, kind: str) -> None:
    piped = slameval(["info", "-", "--topic", TOPIC[name], "--json"], synthetic(name), tmp_path)
    assert piped.returncode == 0, piped.stderr
    direct = subprocess.run([SLAMEVAL, "info", synthetic(name), "--topic", TOPIC[name],
                             "--json"], capture_output=True, text=True, timeout=120)
    a, b = (json.loads(r.stdout)["trajectories"][0]["info"] for r in (piped, direct))
    assert a["n_poses"] > 0 and a["start_ns"] > 0
    assert {k: v for k, v in a.items() if k != "name"} == {k: v for k, v in b.items() if k != "name"}
    topics = slameval(["info", "-"], synthetic(name), tmp_path)
    assert topics.returncode == 0 and f"- ({kind})" in topics.stdout
    assert not [p for p in os.listdir(tmp_path) if p.startswith("slameval-")]  # no temporary file left


def test_other_binary_data_on_standard_input_is_refused(tmp_path) -> None:
    junk = tmp_path / "junk"
    junk.write_bytes(bytes(range(256)) * 64)
    got = slameval(["info", "-"], str(junk), tmp_path)
    assert got.returncode == 2
    assert got.stderr.strip() == "slameval: error: -: binary data, not a text trajectory file (wrong file or format?)"
