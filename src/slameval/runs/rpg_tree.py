"""rpg_trajectory_evaluation result trees: ``<platform>/<algorithm>/<platform>_<algorithm>_<dataset>/``
folders holding ``stamped_groundtruth.txt`` and the estimates, read as a benchmark (with rpg's
association and, per folder, its eval_cfg.yaml alignment).

The estimates are of rpg's estimate types (its ``--est_types``): ``traj_est``
(``stamped_traj_estimate*.txt``, rpg's default), ``pose_graph``
(``stamped_pose_graph_estimate*.txt``) and ``ba_estimate`` (``stamped_ba_estimate*.txt``);
trial k of a type is ``<stem><k>.txt``, a single run ``<stem>.txt`` (trial 0). Each type read is
an algorithm of its own: the folder's name for ``traj_est``, ``<folder>_<type>`` for the
others (``okvis_ba_estimate``)."""

from __future__ import annotations

import glob
import os
import re
from dataclasses import replace
from functools import partial
from typing import Any

from slameval.core.errors import SlamevalError
from slameval.core.options import with_fields
from slameval.formats.options import ReadOptions
from slameval.runs.metric_specs import MetricSpec
from slameval.runs.patterns import natural_key
from slameval.runs.plan import Algorithm, Sequence, Task

RPG_GT = "stamped_groundtruth.txt"
# rpg's estimate types -> the stem of their files (rpg's fn_constants.kNsToEstFnMapping)
RPG_EST_TYPES = {"traj_est": "stamped_traj_estimate", "pose_graph": "stamped_pose_graph_estimate",
                 "ba_estimate": "stamped_ba_estimate"}
RPG_DEFAULT_EST_TYPES = ("traj_est",)  # rpg's default --est_types
# rpg's defaults: TUM-style greedy one-to-one association within 0.02 s; sim3 over all poses
RPG_SYNC = {"max_dt": 0.02, "one_to_one": True}
RPG_ALIGN = {"posyaw": "posyaw", "sim3": "sim3", "se3": "se3", "none": "none", "first_frame": "origin"}


def rpg_algorithm(folder_name: str, est_type: str) -> str:
    """The algorithm name of the estimates of ``est_type`` in an algorithm folder (see the module)."""
    return folder_name if est_type == "traj_est" else f"{folder_name}_{est_type}"


def _est_file_re(est_type: str) -> re.Pattern[str]:
    """The file names of ``est_type``'s estimates; group 1: the trial number (empty for a single run)."""
    return re.compile(rf"^{RPG_EST_TYPES[est_type]}(\d*)\.txt$")


def scan_rpg_tree(root: str, est_types: tuple[str, ...] = RPG_DEFAULT_EST_TYPES) -> dict:
    """The folders ``<platform>/<alg>/<platform>_<alg>_<dataset>/`` under ``root`` (also
    accepted: ``root`` being a platform or an algorithm folder), with the estimates of rpg's
    ``est_types`` (see the module; each once)."""
    unknown = [t for t in est_types if t not in RPG_EST_TYPES]
    if unknown or not est_types:
        raise SlamevalError(f"rpg estimate type {unknown[0]!r} is not one of rpg's: {', '.join(RPG_EST_TYPES)}"
                            if unknown else "give at least one rpg estimate type")
    repeated = next((t for i, t in enumerate(est_types) if t in est_types[:i]), None)
    if repeated is not None:
        raise SlamevalError(f"rpg estimate type {repeated} is given twice: give each type once")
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
        for est_type in est_types:
            name = rpg_algorithm(alg, est_type)
            if name not in seen_a:
                seen_a.add(name)
                algorithms.append(Algorithm(name, os.path.join(root, "**", f"{RPG_EST_TYPES[est_type]}*.txt"), name))
    sequences.sort(key=lambda s: natural_key(s.name))
    return {"root": root, "entries": entries, "seq_of": seq_of, "sequences": sequences, "algorithms": algorithms,
            "est_types": est_types}


def _eval_cfg(folder: str) -> dict:
    """rpg's per-folder eval_cfg.yaml as alignment options: {'method': ..., 'first': ...} or {}."""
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
        out["method"] = RPG_ALIGN[cfg["align_type"]]
    n = cfg.get("align_num_frames", -1)
    if isinstance(n, int) and n > 0:
        out["first"] = n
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
            mets = tuple(replace(m, options=with_fields(m.options, {"align": over}, m.kind))
                         if over and hasattr(m.options, "align") else m for m in metrics)
        gt = os.path.join(folder, RPG_GT)
        task = partial(Task, metrics=mets, sync=sync, ref_read=ReadOptions("tum"), est_read=ReadOptions("tum"))
        names = os.listdir(folder)
        for est_type in rpg["est_types"]:
            pattern = _est_file_re(est_type)
            ests = [(m.group(1) or "0", os.path.join(folder, name)) for name in names if (m := pattern.match(name))]
            ests.sort(key=lambda e: natural_key(e[0]))
            name = rpg_algorithm(alg, est_type)
            if not ests:
                tasks.append(task(name, sname, "-", gt, None,
                                  error=f"no {RPG_EST_TYPES[est_type]}*.txt ({est_type}) in {folder}"))
            for trial, path in ests:
                tasks.append(task(name, sname, trial, gt, path, error=err))
    return tasks
