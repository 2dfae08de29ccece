"""The suite writes nothing outside its temporary folders (issue 20, 7): a slice of the tests
whose libraries write per-user files (matplotlib's caches, Chromium's crash reports and dconf,
Rerun's analytics, Hypothesis's example database) runs in a pytest of its own, as from a user's
shell: $HOME an empty folder, none of the per-user variables set, the working directory an empty
folder. Both folders stay empty."""

from __future__ import annotations

import os
import subprocess
import sys

from conftest import REPO, USER_FOLDER_VARIABLES

SLICE = [
    "tests/test_plot.py::test_coverage_and_warnings_beside_the_number",  # matplotlib
    "tests/test_rerun.py::test_cli_rerun_flag_writes_a_verified_recording",  # rerun-sdk and the rerun command
    "tests/test_report.py::test_best_ranks_comparable_coverage_and_warnings_sit_beside_the_number",  # Chromium
    "tests/test_fast_parse.py::test_repr_and_formats_of_any_float",  # Hypothesis
]


def test_a_slice_of_the_suite_writes_nothing_in_home_or_the_working_directory(tmp_path):
    home, cwd = tmp_path / "home", tmp_path / "cwd"
    home.mkdir()
    cwd.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in USER_FOLDER_VARIABLES}
    env["HOME"] = str(home)
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--rootdir", str(REPO),
                        "-c", str(REPO / "pyproject.toml"), "--basetemp", str(tmp_path / "basetemp"),
                        *(str(REPO / t) for t in SLICE)],
                       cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert "passed" in p.stdout.splitlines()[-1], p.stdout[-3000:]
    assert sorted(str(f.relative_to(home)) for f in home.rglob("*")) == []
    assert sorted(str(f.relative_to(cwd)) for f in cwd.rglob("*")) == []
