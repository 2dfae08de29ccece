#!/usr/bin/env python3
"""The slameval the speed benchmarks time: this checkout installed as a user installs it.

``$SLAMEVAL_BENCH_VENV`` (default ``perf/out/venv``, gitignored) is a virtual environment
holding this checkout, installed from its sources (not editable) with its core dependencies
only, from PyPI: the footing evo has in its own venv. The development venv is not used: it
holds the test extras (Dask, hypothesis, matplotlib, ...), and pyarrow imports cloudpickle
when it finds it (~10 ms that a plain ``pip install slameval`` does not pay). The checkout is
reinstalled on every call, so the timed code is the code in the tree.

    python perf/slameval_env.py       # create or refresh it, print its slameval
"""

from __future__ import annotations

import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
DEFAULT_VENV = os.path.join(HERE, "out", "venv")


def venv_path() -> str:
    return os.environ.get("SLAMEVAL_BENCH_VENV", DEFAULT_VENV)


def _bin(venv: str, name: str) -> str:
    if os.name == "nt":
        return os.path.join(venv, "Scripts", name + ".exe")
    return os.path.join(venv, "bin", name)


def ensure(venv: str | None = None, quiet: bool = False) -> str:
    """The path of the ``slameval`` command of ``venv`` with this checkout freshly installed."""
    venv = venv or venv_path()
    python = _bin(venv, "python")
    if not os.path.exists(python):
        if not quiet:
            print(f"creating {venv} (python -m venv; pip install of this checkout)...", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "venv", venv], check=True)
    pip = [python, "-m", "pip", "install", "--quiet", "--disable-pip-version-check"]
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # pip compiles the sources, as for any user
    subprocess.run(pip + [REPO], check=True, env=env)  # the core dependencies, when missing
    subprocess.run(pip + ["--force-reinstall", "--no-deps", REPO], check=True, env=env)  # the code as it is now
    return _bin(venv, "slameval")


if __name__ == "__main__":
    print(ensure())
