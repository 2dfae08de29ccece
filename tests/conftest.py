"""Shared fixtures: the reference data is read in place from $SLAMEVAL_DATA (default
../shared/data beside the checkout). Outside CI a missing data folder skips the tests that
need it; with CI=true it fails them."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _data_dir() -> Path:
    return Path(os.environ.get("SLAMEVAL_DATA", REPO.parent / "shared" / "data")).resolve()


def _require(path: Path) -> Path:
    if not path.exists():
        if os.environ.get("CI") == "true":
            pytest.fail(f"reference data missing in CI: {path}")
        pytest.skip(f"reference data not found: {path} (set SLAMEVAL_DATA)")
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
