#!/usr/bin/env python3
"""Write ``evo_results/<id>.zip``: evo's own ``--save_results`` zips of a few cases of
``expected_evo.json``, the small ones (a few KB each), for the tests of reading evo's results
(tests/test_evo_results.py) on a machine without evo.

    .venv/bin/python tests/data/make_evo_zips.py

Each case's ``evo_command`` is run here (in tests/data) by evo 1.38.1 as a separate program from
its own venv ($EVO_VENV, default /work/evo-venv; ``python perf/evo_env.py`` makes it), with
``--save_results evo_results/<id>.zip --no_warnings`` and HOME a fresh folder (evo's default
settings). The zips are committed as evo wrote them. evo is GPL-3: it is only run, never
imported or copied.
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
from pathlib import Path

EVO_VERSION = "1.38.1"
# ape and rpe; tum, kitti (no stamps), euroc and a ROS 1 bag (topics as names); sim3, se3 and
# no alignment; the trans, rot and full relations; deltas in m, deg and frames
ZIPPED = ("tum_mono_ape_sim3", "tum_rpe_10deg", "tum_rpe_5frames_full", "tum_mono_rpe_1m_sim3", "kitti_ape_se3",
          "euroc_rpe_1m", "bag_ape_se3")


def main() -> None:
    here = Path(__file__).resolve().parent
    venv = Path(os.environ.get("EVO_VENV", "/work/evo-venv"))
    version = subprocess.run([str(venv / "bin" / "python"), "-c", "import evo; print(evo.__version__)"],
                             capture_output=True, text=True, check=True).stdout.strip().lstrip("v")
    if version != EVO_VERSION:
        raise SystemExit(f"{venv} has evo {version}, expected {EVO_VERSION} (python perf/evo_env.py makes it)")
    cases = {c["id"]: c for c in json.loads((here / "expected_evo.json").read_text())["cases"]}
    out = here / "evo_results"
    out.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as home:
        for cid in ZIPPED:
            command = cases[cid]["evo_command"].split()
            target = out / f"{cid}.zip"
            target.unlink(missing_ok=True)
            argv = [str(venv / "bin" / command[0]), *command[1:], "--save_results", str(target.relative_to(here)),
                    "--no_warnings"]
            subprocess.run(argv, cwd=here, env=dict(os.environ, HOME=home, MPLBACKEND="Agg"), check=True,
                           capture_output=True, timeout=300)
            print(f"{target.relative_to(here)}: {target.stat().st_size} bytes ({cases[cid]['evo_command']})")


if __name__ == "__main__":
    main()
