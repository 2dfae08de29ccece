"""Shared fixtures.

Two kinds of input data:

* the synthetic fixtures committed in tests/data (``synthetic``), made once by
  tests/data/make_fixtures.py (slameval.synthetic) with evo 1.38.1's numbers beside them: the
  suite runs on them everywhere;
* the real reference data, read in place from $SLAMEVAL_DATA (default ../shared/data beside
  the checkout) through ``shared_data``, ``real``, ``reference`` and ``shared``, for the tests of
  slameval's numbers against the reference tools on real recordings. Outside CI a missing
  data folder skips those tests (the run ends with one line saying how many and why); with
  CI=true it fails them.

The suite writes nothing outside its temporary folders: the per-user folders that matplotlib,
Chromium (and the dconf it loads), Rerun and Hypothesis write to are pointed into one temporary
folder for the session, for the tests and every process they start (``USER_FOLDERS``).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import pytest

# where each writer puts its per-user files unless told otherwise: matplotlib's font cache and
# config under ~/.config and ~/.cache, Chromium's crash reports under ~/.config/chromium and
# dconf's under ~/.cache, Rerun's analytics under ~/.config/rerun and ~/.local/share/rerun
USER_FOLDER_VARIABLES = ("MPLCONFIGDIR", "XDG_CONFIG_HOME", "XDG_CACHE_HOME", "XDG_DATA_HOME", "XDG_STATE_HOME")


def _user_folders() -> Path:
    """A fresh temporary folder holding one folder per variable of USER_FOLDER_VARIABLES, set in
    this process's environment (so inherited by every process a test starts), and Hypothesis's
    example database (else ./.hypothesis in the checkout)."""
    root = Path(tempfile.mkdtemp(prefix="slameval-tests-user-"))
    for name in USER_FOLDER_VARIABLES:
        folder = root / name.lower()
        folder.mkdir()
        os.environ[name] = str(folder)
    from hypothesis import configuration

    configuration.set_hypothesis_home_dir(root / "hypothesis")
    return root


USER_FOLDERS = _user_folders()
REPO = Path(__file__).resolve().parents[1]
FIXTURES = Path(__file__).resolve().parent / "data"
MISSING = "reference data not found"
MISSING_IN_CI = "reference data missing in CI"
_missing_paths: set[str] = set()


def _data_dir() -> Path:
    return Path(os.environ.get("SLAMEVAL_DATA", REPO.parent / "shared" / "data")).resolve()


def _require(path: Path) -> Path:
    if not path.exists():
        _missing_paths.add(str(path))
        if os.environ.get("CI") == "true":
            pytest.fail(f"{MISSING_IN_CI}: {path}")
        pytest.skip(f"{MISSING}: {path} (set SLAMEVAL_DATA)")
    return path


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The shared data folder (``real/`` holds the trajectories)."""
    return _require(_data_dir())


@pytest.fixture(scope="session")
def real(shared_data: Path):
    """real('file.txt') -> the path of a real trajectory, failing in CI when missing."""
    return lambda name: str(_require(shared_data / "real" / name))


@pytest.fixture(scope="session")
def reference(shared_data: Path):
    """reference('evo') -> the parsed ../shared/reference/evo_reference.json (etc.)."""
    return lambda tool: json.loads(_require(shared_data.parent / "reference" / f"{tool}_reference.json").read_text())


@pytest.fixture(scope="session")
def shared(shared_data: Path):
    """shared('tools/check_parity.py') -> a path under ../shared, failing in CI when missing."""
    return lambda relative: str(_require(shared_data.parent / relative))


@pytest.fixture(scope="session")
def synthetic():
    """synthetic('tum_groundtruth.txt') -> the path of a committed fixture in tests/data."""

    def path(name: str) -> str:
        p = FIXTURES / name
        assert p.exists(), f"{p} is missing: python tests/data/make_fixtures.py writes it"
        return str(p)

    return path


def _reason(report) -> str:
    longrepr = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2])
    return str(longrepr or "")


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_terminal_summary(terminalreporter, exitstatus, config):
    """One line after the other summaries (the short summary of -rs included), just before the
    final counts: how many tests the missing reference data skipped (in CI: failed), and why."""
    yield
    skipped = [r for r in terminalreporter.stats.get("skipped", []) if MISSING in _reason(r)]
    failed = [r for r in terminalreporter.stats.get("failed", []) + terminalreporter.stats.get("error", [])
              if MISSING_IN_CI in _reason(r)]
    data = _data_dir()
    if not skipped and not failed:
        state = "found" if data.exists() else "not found, but no test that ran needs it,"
        terminalreporter.write_line(f"reference data {state} at {data}; no test skipped for missing data")
        return
    where = str(data) if not data.exists() else ", ".join(sorted(_missing_paths)[:3]) + (
        f" and {len(_missing_paths) - 3} more" if len(_missing_paths) > 3 else "")
    if failed:
        terminalreporter.write_line(f"{len(failed)} tests did not run: {MISSING_IN_CI} (CI=true) at {where}",
                                    red=True)
    else:
        terminalreporter.write_line(
            f"{len(skipped)} tests skipped: {MISSING} at {where} (set SLAMEVAL_DATA; CI=true makes them fail)",
            yellow=True)


def pytest_unconfigure(config):
    shutil.rmtree(USER_FOLDERS, ignore_errors=True)


@pytest.fixture
def repeated_stamps(tmp_path):
    """(ground truth, estimate) TUM files: the ground truth repeats stamps 0.1 and 0.3 (x = its
    file row), the estimate has one pose at every stamp."""
    gt = tmp_path / "gt.txt"
    rows = [(0.0, 0), (0.1, 1), (0.1, 2), (0.2, 3), (0.3, 4), (0.3, 5), (0.4, 6)]
    gt.write_text("".join(f"{t:.1f} {x} 0 0 0 0 0 1\n" for t, x in rows))
    est = tmp_path / "est.txt"
    est.write_text("".join(f"{t:.1f} {x} 0 0 0 0 0 1\n" for t, x in [(0.0, 0), (0.1, 1.5), (0.2, 3), (0.3, 4.5),
                                                                       (0.4, 6)]))
    return str(gt), str(est)
