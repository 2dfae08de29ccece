#!/usr/bin/env python3
"""The evo 1.38.1 installation the benchmarks compare against.

``$EVO_VENV`` (default ``/work/evo-venv``) must be a virtual environment with evo 1.38.1; when
it is missing, or holds another version, it is created with ``python -m venv`` and
``pip install evo==1.38.1`` from PyPI, so the scripts also work on a fresh machine.

    python perf/evo_env.py            # make sure it exists, print its evo_ape / evo_rpe
    python perf/evo_env.py --check    # only report, exit 1 when missing

evo is GPL-licensed: it is only run as a separate program here, never imported into slameval.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

EVO_VERSION = "1.38.1"
DEFAULT_VENV = "/work/evo-venv"


def venv_path() -> str:
    return os.environ.get("EVO_VENV", DEFAULT_VENV)


def _bin(venv: str, name: str) -> str:
    return os.path.join(venv, "Scripts" if os.name == "nt" else "bin", name)


def installed_version(venv: str | None = None) -> str | None:
    """The evo version in ``venv``, or None when there is none."""
    venv = venv or venv_path()
    python = _bin(venv, "python")
    if not os.path.exists(python) or not os.path.exists(_bin(venv, "evo_ape")):
        return None
    try:
        out = subprocess.run(
            [python, "-c", "import evo; print(evo.__version__)"],
            capture_output=True,
            text=True,
            timeout=120,
            check=True,
        ).stdout.strip()
    except (subprocess.SubprocessError, OSError):
        return None
    return out.lstrip("v") or None


def ensure(venv: str | None = None, quiet: bool = False) -> dict[str, str]:
    """Paths of evo_ape and evo_rpe of evo 1.38.1, installing it into ``venv`` when needed."""
    venv = venv or venv_path()
    if installed_version(venv) != EVO_VERSION:
        if not quiet:
            print(f"evo {EVO_VERSION} not found in {venv}: creating it (pip, PyPI)...", file=sys.stderr)
        if not os.path.exists(_bin(venv, "python")):
            subprocess.run([sys.executable, "-m", "venv", venv], check=True)
        subprocess.run(
            [_bin(venv, "python"), "-m", "pip", "install", "--quiet", f"evo=={EVO_VERSION}"],
            check=True,
        )
        got = installed_version(venv)
        if got != EVO_VERSION:
            raise RuntimeError(f"{venv} has evo {got!r} after installing, expected {EVO_VERSION}")
    return {"evo_ape": _bin(venv, "evo_ape"), "evo_rpe": _bin(venv, "evo_rpe"), "venv": venv}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--venv", default=venv_path(), help=f"the venv (default $EVO_VENV or {DEFAULT_VENV})")
    ap.add_argument("--check", action="store_true", help="only report whether it is there")
    args = ap.parse_args()
    if args.check:
        v = installed_version(args.venv)
        print(f"{args.venv}: evo {v}" if v else f"{args.venv}: no evo")
        return 0 if v == EVO_VERSION else 1
    paths = ensure(args.venv)
    print(f"evo {EVO_VERSION}: {paths['evo_ape']} {paths['evo_rpe']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
