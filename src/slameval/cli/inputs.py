"""The inputs of a command as parsed: the reading and sync options, the trajectories read per
role, the estimates a REF EST... command evaluates (with their labels), and the inputs a command
checks against its outputs."""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass
from typing import Any

from slameval.cli.options import options_from
from slameval.core.associate import SyncOptions
from slameval.core.errors import SlamevalError
from slameval.core.options import build_options, option_fields
from slameval.core.trajectory import Trajectory
from slameval.formats import default_label, detect_format, read_trajectory
from slameval.formats.options import PER_INPUT, ReadOptions
from slameval.formats.output_paths import safe_filename


def read_options(args: argparse.Namespace, role: str | None = None, **changes: Any) -> ReadOptions:
    """The reading options of the input ``role`` ('ref', 'est'; None for the one-input
    commands) as parsed by :func:`~slameval.cli.arguments.add_input_options` or
    :func:`~slameval.cli.arguments.add_single_input_options`,
    with ``changes`` (one --est-topic of several)."""
    prefix = "" if role is None else role + "."
    values = {o.name: getattr(args, (prefix if o.name in PER_INPUT else "") + o.name)
              for o in option_fields(ReadOptions)}
    return build_options(ReadOptions, {**values, **changes}, prefix)


def sync_options(args: argparse.Namespace) -> SyncOptions:
    return options_from(SyncOptions, args)


def load(path: str, role: str, args: argparse.Namespace, topic: str | None = None) -> tuple[Trajectory, dict]:
    """Read the input ``path`` as the ``role`` 'ref' or 'est' with that role's options (the
    bag ``topic`` given, else the role's --ref-topic / --est-topic); returns the trajectory
    and its description for the output."""
    reading = read_options(args, role, **({} if topic is None else {"topic": topic}))
    fmt = reading.format or detect_format(path)
    topic, frames = reading.topic, reading.frames
    traj = read_trajectory(path, reading, format=fmt)
    info = {"path": path, "format": fmt, "n": len(traj)}
    if topic or frames:
        info["topic"] = topic or "/tf:" + ".".join(frames or ())
    return traj, info


def metric_inputs(args: argparse.Namespace, pairs: list[tuple[str, str]]) -> list[tuple[str, str | None]]:
    """The inputs of a metric command, (name, path), for :func:`~slameval.cli.outputs.check_outputs`: each
    reference and estimate of ``pairs`` and the times files."""
    named: list[tuple[str, str | None]] = []
    for ref, est in pairs:
        named += [("REF", ref), ("EST", est)]
    return named + [("--ref-times", getattr(args, "ref.times")), ("--est-times", getattr(args, "est.times"))]


@dataclass(frozen=True)
class EstimateSpec:
    """One estimate of a REF EST [EST ...] command: its ``path``, bag ``topic`` (None: the
    --est-topic default of one topic or none), ``label`` and ``stem`` (its part of the
    per-estimate output file names)."""

    path: str
    topic: str | None
    label: str
    stem: str


def estimate_specs(args: argparse.Namespace) -> list[EstimateSpec]:
    """The estimates of a REF EST [EST ...] command, known before anything is read.

    Each --est-topic applies to every EST: EST-major order, ``EST1:T1, EST1:T2, EST2:T1...``
    (one topic, or none, is one estimate per EST). Labels: --label, once per estimate in that
    order; by default the EST's file name, ``FILE:TOPIC`` with a topic given, and the path as
    given where file names repeat. A --label count that is not the estimates' is an error."""
    refuse_repeats(args)
    topics: list[str | None] = list(getattr(args, "est.topic", None) or [None])
    pairs = [(path, topic) for path in args.est for topic in topics]
    labels = [default_label({"path": path, "topic": topic}) for path, topic in pairs]
    labels = [(f"{path}:{topic}" if topic else path) if labels.count(lab) > 1 else lab
              for (path, topic), lab in zip(pairs, labels)]
    given = getattr(args, "label", None)
    if given is not None:
        if len(given) != len(pairs):
            how = (f"{len(args.est)} EST x {len(topics)} --est-topic" if len(topics) > 1 else f"{len(args.est)} EST")
            raise SlamevalError(f"--label given {len(given)} time{'' if len(given) == 1 else 's'} for {len(pairs)} "
                                f"estimate{'' if len(pairs) == 1 else 's'} ({how}): give one per estimate, in order, "
                                "or none")
        labels = list(given)
    stems = [safe_filename(lab if given is not None else
                           os.path.splitext(os.path.basename(path.rstrip("/")))[0] + (f"_{topic}" if topic else ""))
             for (path, topic), lab in zip(pairs, labels)]
    return [EstimateSpec(path, topic, lab, stem) for (path, topic), lab, stem in zip(pairs, labels, stems)]


def refuse_repeats(args: argparse.Namespace) -> None:
    """Refuse a value given twice to a repeatable option of a REF EST [EST ...] command
    (--est-topic, --label, and the metric's repeatable options such as rpe's --delta): it would
    evaluate (or name) the same thing twice. The error names the option and the value."""
    names = ["est.topic", "label", *getattr(args, "_repeatable", ())]
    for name in names:
        values = getattr(args, name, None)
        if not isinstance(values, list):
            continue
        seen: set = set()
        for v in values:
            if v in seen:
                shown = f"{v:g}" if isinstance(v, float) else str(v)
                raise SlamevalError(f"--{name.replace('.', '-').replace('_', '-')} {shown} is given twice: give each "
                                    "value once")
            seen.add(v)
