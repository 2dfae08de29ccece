"""rpg_trajectory_evaluation result trees: ``<platform>/<algorithm>/<platform>_<algorithm>_<dataset>/``
folders holding ``stamped_groundtruth.txt`` and ``stamped_traj_estimate*.txt``, read as a
benchmark (with rpg's association and, per folder, its eval_cfg.yaml alignment)."""

from __future__ import annotations

import glob
import os
import re
from dataclasses import replace
from functools import partial
from typing import Any

from slameval.core.errors import SlamevalError
from slameval.runs.metrics import MetricSpec
from slameval.runs.patterns import natural_key
from slameval.runs.plan import Algorithm, Sequence, Task

RPG_GT = "stamped_groundtruth.txt"
RPG_EST_RE = re.compile(r"^stamped_traj_estimate(\d*)\.txt$")
# rpg's defaults: TUM-style greedy one-to-one association within 0.02 s; sim3 over all poses
RPG_SYNC = {"max_dt": 0.02, "one_to_one": True}
RPG_ALIGN = {"posyaw": "posyaw", "sim3": "sim3", "se3": "se3", "none": "none", "first_frame": "origin"}


def scan_rpg_tree(root: str) -> dict:
    """The folders ``<platform>/<alg>/<platform>_<alg>_<dataset>/`` under ``root`` (also
    accepted: ``root`` being a platform or an algorithm folder)."""
    root = os.path.abspath(root)
    if not os.path.isdir(root):
        raise SlamevalError("--rpg-tree: folder not found", root)
    folders = []
    for depth in (3, 2, 1):
        hits = sorted(glob.glob(os.path.join(glob.escape(root), *(["*"] * depth), RPG_GT)))
        if hits:
            folders = [os.path.dirname(h) for h in hits]
            break
    if not folders:
        raise SlamevalError(
            f"--rpg-tree: no {RPG_GT} under <platform>/<algorithm>/<platform>_<algorithm>_<dataset>/", root)
    entries = []
    for f in folders:
        rel = os.path.relpath(f, root).split(os.sep)
        alg_dir = os.path.dirname(f)
        platform = os.path.basename(os.path.dirname(alg_dir)) if len(rel) >= 2 else ""
        alg = os.path.basename(alg_dir)
        leaf = os.path.basename(f)
        prefix = f"{platform}_{alg}_"
        if platform and leaf.startswith(prefix) and len(leaf) > len(prefix):
            dataset = leaf[len(prefix):]
        elif leaf.startswith(alg + "_") and len(leaf) > len(alg) + 1:
            dataset = leaf[len(alg) + 1:]
        else:
            dataset = leaf
        entries.append((platform, alg, dataset, f))
    platforms = sorted({e[0] for e in entries})
    seq_of = {}
    for platform, _, dataset, _ in entries:
        seq_of[(platform, dataset)] = dataset if len(platforms) == 1 else f"{platform}_{dataset}"
    sequences, algorithms, seen_s, seen_a = [], [], set(), set()
    for platform, alg, dataset, f in entries:
        sname = seq_of[(platform, dataset)]
        if sname not in seen_s:
            seen_s.add(sname)
            sequences.append(Sequence(sname, os.path.join(f, RPG_GT), dataset))
        if alg not in seen_a:
            seen_a.add(alg)
            algorithms.append(Algorithm(alg, os.path.join(root, "**", "stamped_traj_estimate*.txt"), alg))
    sequences.sort(key=lambda s: natural_key(s.name))
    return {"root": root, "entries": entries, "seq_of": seq_of, "sequences": sequences, "algorithms": algorithms}


def _eval_cfg(folder: str) -> dict:
    """rpg's per-folder eval_cfg.yaml: {'align': ..., 'align_first': ...} or {}."""
    p = os.path.join(folder, "eval_cfg.yaml")
    if not os.path.exists(p):
        return {}
    try:
        import yaml

        with open(p, encoding="utf-8") as f:
            cfg = yaml.safe_load(f) or {}
    except Exception as e:  # a broken eval_cfg is that folder's failure, reported as such
        raise SlamevalError(f"cannot read rpg's eval_cfg.yaml: {e}", p) from None
    out: dict[str, Any] = {}
    if "align_type" in cfg:
        if cfg["align_type"] not in RPG_ALIGN:
            raise SlamevalError(f"unknown align_type {cfg['align_type']!r}", p)
        out["align"] = RPG_ALIGN[cfg["align_type"]]
    n = cfg.get("align_num_frames", -1)
    if isinstance(n, int) and n > 0:
        out["align_first"] = n
    return out


def rpg_tasks(rpg: dict, metrics: list[MetricSpec], sync: dict, use_eval_cfg: bool) -> list[Task]:
    tasks = []
    for platform, alg, dataset, folder in rpg["entries"]:
        sname = rpg["seq_of"][(platform, dataset)]
        mets = tuple(metrics)
        err = None
        if use_eval_cfg:
            try:
                over = _eval_cfg(folder)
            except SlamevalError as e:
                over, err = {}, str(e)
            mets = tuple(replace(m, options={**m.options, **over}) if "align" in m.options else m for m in metrics)
        ests = []
        for name in os.listdir(folder):
            m = RPG_EST_RE.match(name)
            if m:
                ests.append((m.group(1) or "0", os.path.join(folder, name)))
        ests.sort(key=lambda e: natural_key(e[0]))
        gt = os.path.join(folder, RPG_GT)
        task = partial(Task, metrics=mets, sync=sync, ref_format="tum", est_format="tum")
        if not ests:
            tasks.append(task(alg, sname, "-", gt, None, error=f"no stamped_traj_estimate*.txt in {folder}"))
        for trial, path in ests:
            tasks.append(task(alg, sname, trial, gt, path, error=err))
    return tasks
