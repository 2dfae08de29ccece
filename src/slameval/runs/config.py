"""Benchmark configurations: YAML or TOML files, and rpg_trajectory_evaluation result trees.

The whole configuration is validated, and every estimate pattern resolved to files, before
any work starts; every problem found is reported, one line each, with the config file and
line (YAML) or key path (TOML). See docs/bench.md for the format::

    title: VIO on EuRoC                 # optional: table caption
    root: ../data                       # optional: base of relative paths (default: the config's folder)
    sync: {max_dt: 0.02}                # optional: association, for every pair
    sequences:
      MH_04: {groundtruth: gt/MH_04.csv, label: "MH 04", duplicates: last}  # reading: duplicates
                                        # (keep, first, last), ignore_covariances; algorithms too
      V1_02: gt/V1_02.csv               # shorthand: just the ground truth
    algorithms:
      okvis:
        estimate: okvis/{sequence}/run_{trial}.txt   # {trial}: every file the glob finds
      vins:
        estimate: vins/{sequence}_{trial}.txt
        trials: 5                                      # or [0, 1, 2]: exactly these
    metrics:
      ape: {align: se3}
      rpe: {delta: [1, 5], delta_unit: m}              # a list of deltas: rpe_1m, rpe_5m
      kitti: {}
      rel: {align: posyaw}
    gates: ["ape.rmse > 0.2"]
    labels: {robot: r2}
    robustness: {success_ate: [0.1, 0.5], auc_limit: 0.5}  # optional: success rates, AUC, points
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import fields, replace
from functools import partial
from typing import Any

from slameval.core.associate import SyncOptions
from slameval.core.errors import SlamevalError
from slameval.core.options import OptionError, check_value, flat_names, nested_fields, option_fields
from slameval.formats import FORMATS
from slameval.formats.options import ReadOptions, duplicates_mode
from slameval.metrics.registry import METRICS
from slameval.runs.document import ConfigErrors, Doc, dotted, read_doc
from slameval.runs.gates import parse_gate
from slameval.runs.metric_specs import KINDS, NAME_RE, MetricSpec
from slameval.runs.patterns import PLACEHOLDER_RE, PLACEHOLDERS, find_trials, substitute
from slameval.runs.plan import Algorithm, BenchConfig, Sequence, Task
from slameval.runs.robustness import RobustnessOptions, is_ate_metric
from slameval.runs.rpg_tree import RPG_DEFAULT_EST_TYPES, RPG_SYNC, rpg_tasks, scan_rpg_tree

__all__ = ["MAX_RUNS", "BenchConfig", "ConfigErrors", "load_config"]

MAX_RUNS = 100_000
MAX_TRIALS = 10**9  # a count of trials beyond this is not one (the runs' limit refuses far fewer)
"""Most runs (trials x sequences x metrics, over the algorithms) a benchmark may make unless
``load_config(max_runs=...)`` (``slameval bench --max-runs N``) allows more."""

CONFIG_KEYS = ("title", "root", "sequences", "algorithms", "metrics", "sync", "gates", "labels", "robustness")
# the reading options of a sequence's ground truth or an algorithm's estimates: the ReadOptions
# fields and drop_duplicates, the older name of duplicates first
READ_KEYS = (*(o.name for o in option_fields(ReadOptions) if o.name not in ("format", "times")), "drop_duplicates")
SEQUENCE_KEYS = ("name", "groundtruth", "label", "format", "times", "sync", *READ_KEYS)
ALGORITHM_KEYS = ("name", "label", "estimate", "trials", "format", "times", "sync", "sequences", *READ_KEYS)


# --------------------------------------------------------------------------------------
# validation


def load_config(path: str | None, rpg_tree: str | None = None, extra_gates: Iterable[str] = (),
                max_runs: int = MAX_RUNS, rpg_est_types: tuple[str, ...] = RPG_DEFAULT_EST_TYPES) -> BenchConfig:
    """Read, validate and resolve the benchmark config at ``path`` (or the rpg results tree
    ``rpg_tree`` with its estimates of ``rpg_est_types``, rpg's ``--est_types``: see
    :mod:`slameval.runs.rpg_tree`; or both: the tree's runs with the config's metrics, sync and
    gates).
    Raises :class:`ConfigErrors` listing every problem. A benchmark of more than
    ``max_runs`` runs is refused, before any file is looked for when the config says how
    many trials there are."""
    if path is None and rpg_tree is None:
        raise SlamevalError("give a config file or --rpg-tree DIR")
    if isinstance(max_runs, bool) or not isinstance(max_runs, int) or max_runs < 1:
        raise SlamevalError(f"max_runs must be a whole number >= 1, got {max_runs!r}")
    doc = read_doc(path) if path is not None else Doc({}, "<command line>")
    data = doc.data
    if not isinstance(data, dict):
        raise SlamevalError("the config must be a mapping of keys (title, sequences, algorithms, metrics, ...)",
                            doc.path, 1)
    for key in data:
        if key not in CONFIG_KEYS:
            doc.error((str(key),), f"unknown key {key!r}; known keys: {', '.join(CONFIG_KEYS)}")
    base = os.path.dirname(os.path.abspath(path)) if path else os.getcwd()
    if "root" in data:
        if isinstance(data["root"], str):
            base = os.path.join(base, _expand(data["root"]))
            if not os.path.isdir(base):
                doc.error(("root",), f"folder not found: {base}")
        else:
            doc.error(("root",), "must be a folder path")
    title = data.get("title", "")
    if not isinstance(title, str):
        doc.error(("title",), "must be a string")
        title = ""
    sync = _sync(doc, ("sync",), data.get("sync"))
    labels = _labels(doc, data.get("labels"))
    rpg = None
    if rpg_tree is not None:
        for key in ("sequences", "algorithms"):
            if key in data:
                doc.error((key,), f"with --rpg-tree the {key} come from the results tree; remove this key")
        rpg = scan_rpg_tree(rpg_tree, rpg_est_types)
        sync = {**RPG_SYNC, **sync}
        sequences, algorithms = rpg["sequences"], rpg["algorithms"]
    else:
        sequences = _sequences(doc, data, base)
        algorithms = _algorithms(doc, data, base, {s.name for s in sequences})
    if "metrics" in data:
        metrics = _metrics(doc, data["metrics"])
    elif rpg is not None:
        metrics = [MetricSpec("ape", "ape", _defaults("ape", align="sim3")),
                   MetricSpec("rel", "rel", _defaults("rel", align="sim3"))]
    else:
        doc.error(("metrics",), "missing: say which metrics to run, e.g. metrics: {ape: {align: se3}}")
        metrics = []
    gates = []
    raw_gates = data.get("gates", [])
    if not isinstance(raw_gates, list) or not all(isinstance(g, str) for g in raw_gates):
        doc.error(("gates",), "must be a list of expressions such as 'ape.rmse > 0.05'")
        raw_gates = []
    for i, g in enumerate(raw_gates):
        try:
            gates.append(parse_gate(g, metrics) if metrics else parse_gate(g))
        except SlamevalError as e:
            doc.error(("gates", i), e.message)
    for g in extra_gates:
        try:
            gates.append(parse_gate(g, metrics) if metrics else parse_gate(g))
        except SlamevalError as e:
            doc.errors.append(SlamevalError(f"--fail-if: {e.message}"))
    robustness = _robustness(doc, data.get("robustness"), metrics) if "robustness" in data else None
    if rpg is not None:
        tasks = rpg_tasks(rpg, metrics, sync, use_eval_cfg="metrics" not in data)
    else:
        _check_planned_runs(doc, sequences, algorithms, metrics, max_runs)  # before any file is looked for
        tasks = _resolve(doc, sequences, algorithms, metrics, sync)
    n_runs = sum(len(t.metrics) for t in tasks)
    if n_runs > max_runs:
        doc.errors.append(SlamevalError(f"the benchmark has {n_runs} runs, more than the limit of {max_runs}"
                                        f"{_RAISE_LIMIT}", doc.path))
    if doc.errors:
        raise ConfigErrors(doc.errors)
    if not tasks:
        raise SlamevalError("the benchmark has no runs: no algorithm has a sequence", doc.path)
    return BenchConfig(path, title, sequences, algorithms, metrics, tasks, sync, gates, labels,
                       "rpg" if rpg is not None else "config", robustness)


def _expand(p: str) -> str:
    return os.path.expandvars(os.path.expanduser(p))


def _labels(doc: Doc, raw) -> dict:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        doc.error(("labels",), "must be a mapping of label names to values")
        return {}
    out = {}
    for k, v in raw.items():
        if isinstance(v, (dict, list)) or v is None:
            doc.error(("labels", str(k)), "must be a single value")
        else:
            out[str(k)] = str(v).lower() if isinstance(v, bool) else str(v)
    return out


def _robustness(doc: Doc, raw, metrics: list[MetricSpec]) -> RobustnessOptions | None:
    """The ``robustness:`` thresholds (``{}`` or null: the defaults), each checked by its
    :class:`~slameval.runs.robustness.RobustnessOptions` field, then together (increasing
    thresholds, one point per band); the benchmark needs an ape metric of relation trans."""
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        doc.error(("robustness",), "must be a mapping of thresholds ({} for the defaults): "
                                   + ", ".join(o.name for o in option_fields(RobustnessOptions)))
        return None
    checked = _options(doc, ("robustness",), raw, RobustnessOptions)
    if checked is None:
        return None
    try:
        options = RobustnessOptions(**checked)
    except OptionError as e:
        doc.error(("robustness", e.field), e.reason)
        return None
    if metrics and not any(is_ate_metric(m) for m in metrics):
        doc.error(("robustness",), "the scores need the ATE: add an ape metric of relation trans")
        return None
    return options


def _options(doc: Doc, keypath: tuple, raw: dict, cls: type, kind: str | None = None,
             skip: tuple[str, ...] = ()) -> dict | None:
    """The options ``raw`` (a config mapping) of the options class ``cls`` (of the metric
    ``kind``), each checked by its own field, as keyword arguments of ``cls``; None when any
    is wrong (each error is in ``doc``). Keys in ``skip`` are the caller's.

    A nested field (``align``) is a mapping of its class's options, or its shorthand alone
    (``align: se3``); one of its options may also be written flat as the command line spells
    it, with underscores (``align_first: 50`` for ``align: {first: 50}``, ``robust``,
    ``estimate_offset``)."""
    known = {o.name: o for o in option_fields(cls)}
    held = {n.name: n for n in nested_fields(cls)}
    flat = flat_names(cls)
    out: dict[str, Any] = {}
    ok = True
    for k, v in raw.items():
        if k in skip:
            continue
        kp = keypath + (str(k),)
        if k in held:
            n = held[k]
            shorthand = getattr(n.cls, "SHORTHAND", None)
            if isinstance(v, str) and shorthand is not None:  # align: se3, its error said at align
                try:  # merged with the same field's flat spellings, in whatever order they come (as below)
                    out[k] = {**out.get(k, {}),
                              shorthand: check_value(next(o for o in option_fields(n.cls) if o.name == shorthand), v)}
                except OptionError as e:
                    doc.error(kp, e.reason)
                    ok = False
                continue
            if not isinstance(v, dict):
                alone = f", or its {shorthand} alone" if shorthand else ""
                doc.error(kp, f"must be a mapping of the {k} options "
                              f"({', '.join(o.name for o in option_fields(n.cls))}){alone}")
                ok = False
                continue
            sub = _options(doc, kp, v, n.cls, kind)
            if sub is None:
                ok = False
            else:
                out[k] = {**out.get(k, {}), **sub}
            continue
        if k in flat:
            name, leaf = flat[k]
            opt = next(o for o in option_fields(held[name].cls) if o.name == leaf)
        elif k in known:
            name, leaf, opt = k, None, known[k]
        else:
            known_text = ", ".join(f.name for f in fields(cls))  # the flat spellings work, but are not offered
            doc.error(kp, f"unknown {kind} option {k!r}; known: {known_text}" if kind
                      else f"unknown key {k!r}; known keys: {known_text}")
            ok = False
            continue
        try:
            value = check_value(opt, v)
        except OptionError as e:
            doc.error(kp, e.reason)
            ok = False
            continue
        value = list(value) if isinstance(value, tuple) else value
        if leaf is None:
            out[k] = value
        else:
            out.setdefault(name, {})[leaf] = value
    return out if ok else None


def _sync(doc: Doc, keypath: tuple, raw) -> dict:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        doc.error(keypath, f"must be a mapping with keys {', '.join(o.name for o in option_fields(SyncOptions))}")
        return {}
    return _options(doc, keypath, raw, SyncOptions) or {}


def _entries(doc: Doc, data: dict, key: str) -> list[tuple[str, object, tuple]]:
    """(name, body, keypath) of a mapping {name: body} or a list [{name: ..., ...}]."""
    raw = data.get(key)
    out: list[tuple[str, object, tuple]] = []
    if isinstance(raw, dict):
        for name, body in raw.items():
            out.append((str(name), body, (key, str(name))))
    elif isinstance(raw, list):
        for i, body in enumerate(raw):
            if isinstance(body, dict) and isinstance(body.get("name"), (str, int)):
                out.append((str(body["name"]), body, (key, i)))
            else:
                doc.error((key, i), "each entry of a list needs a name: key")
    elif raw is not None:
        doc.error((key,), "must be a mapping of names to entries, or a list of entries with a name")
    seen = set()
    for name, _, kp in out:
        if name in seen:
            doc.error(kp, f"the name {name!r} appears twice")
        if not name.strip():
            doc.error(kp, "an empty name")
        seen.add(name)
    return out


def _check_keys(doc: Doc, kp: tuple, body: dict, known: tuple) -> None:
    for k in body:
        if k not in known:
            doc.error(kp + (str(k),), f"unknown key {k!r}; known keys: {', '.join(known)}")


def _format(doc: Doc, kp: tuple, value) -> str | None:
    if value is None:
        return None
    if value not in FORMATS:
        doc.error(kp, f"unknown format {value!r}; choose one of {', '.join(FORMATS)}")
        return None
    return value


def _file(doc: Doc, kp: tuple, value, base: str, what: str) -> str | None:
    if value is None:
        return None
    if not isinstance(value, str) or not value.strip():
        doc.error(kp, f"must be a path to the {what}")
        return None
    p = os.path.normpath(os.path.join(base, _expand(value)))
    if not os.path.exists(p):
        doc.error(kp, f"{what} not found: {p}")
        return None
    return p


def _bool(doc: Doc, kp: tuple, value) -> bool:
    if value is None:
        return False
    if not isinstance(value, bool):
        doc.error(kp, f"must be true or false, got {value!r}")
        return False
    return value


def _reading(doc: Doc, kp: tuple, body: dict, fmt: str | None, times: str | None = None) -> ReadOptions:
    """The reading options of a sequence or algorithm ``body`` (its format ``fmt`` and times
    file ``times`` already checked; ``duplicates``, ``ignore_covariances``, ``topic``,
    ``frames``, ``use_record_time``), each checked by its ReadOptions field;
    ``drop_duplicates`` is resolved into ``duplicates``
    (:func:`~slameval.formats.options.duplicates_mode`)."""
    raw = {k: body[k] for k in READ_KEYS if k in body and k != "drop_duplicates"}
    checked = _options(doc, kp, raw, ReadOptions) or {}
    drop = _bool(doc, kp + ("drop_duplicates",), body.get("drop_duplicates"))
    try:
        checked["duplicates"] = duplicates_mode(checked.get("duplicates"), drop)
    except SlamevalError as e:
        doc.error(kp + ("duplicates",), str(e))
        checked["duplicates"] = "keep"
    try:
        return ReadOptions(**{**checked, "format": fmt, "times": times})
    except SlamevalError as e:
        doc.error(kp, str(e))
        return ReadOptions(format=fmt, times=times)


def _sequences(doc: Doc, data: dict, base: str) -> list[Sequence]:
    if "sequences" not in data:
        doc.error(("sequences",), "missing: list the sequences with their ground truth")
        return []
    out = []
    for name, body, kp in _entries(doc, data, "sequences"):
        if isinstance(body, str):
            body = {"groundtruth": body}
        if not isinstance(body, dict):
            doc.error(kp, "must be a ground-truth path or a mapping with groundtruth:")
            continue
        _check_keys(doc, kp, body, SEQUENCE_KEYS)
        if body.get("groundtruth") is None:
            doc.error(kp, f"sequence {name!r} has no ground truth: add groundtruth: PATH")
            gt = None
        else:
            gt = _file(doc, kp + ("groundtruth",), body["groundtruth"], base, "ground truth file")
        label = body.get("label", "")
        if not isinstance(label, (str, int, float)):
            doc.error(kp + ("label",), "must be a string")
            label = ""
        read = _reading(doc, kp, body, _format(doc, kp + ("format",), body.get("format")),
                        _file(doc, kp + ("times",), body.get("times"), base, "times file"))
        out.append(Sequence(name, gt or "", str(label), read, _sync(doc, kp + ("sync",), body.get("sync"))))
    if "sequences" in data and not out and not doc.errors:
        doc.error(("sequences",), "no sequence given")
    return out


def _algorithms(doc: Doc, data: dict, base: str, seq_names: set) -> list[Algorithm]:
    if "algorithms" not in data:
        doc.error(("algorithms",), "missing: list the algorithms with a path pattern to their estimates")
        return []
    out = []
    for name, body, kp in _entries(doc, data, "algorithms"):
        if isinstance(body, str):
            body = {"estimate": body}
        if not isinstance(body, dict):
            doc.error(kp, "must be an estimate path pattern or a mapping with estimate:")
            continue
        _check_keys(doc, kp, body, ALGORITHM_KEYS)
        pattern = body.get("estimate")
        if not isinstance(pattern, str) or not pattern.strip():
            doc.error(kp + ("estimate",) if "estimate" in body else kp,
                      f"algorithm {name!r} needs estimate: a path pattern such as {name}/{{sequence}}_{{trial}}.txt")
            continue
        bad = [m.group(1) for m in PLACEHOLDER_RE.finditer(pattern) if m.group(1) not in PLACEHOLDERS]
        if bad:
            doc.error(kp + ("estimate",), f"unknown placeholder {{{bad[0]}}}; use {{sequence}}, {{algorithm}}, "
                                          "{trial}")
            continue
        trials = body.get("trials", "glob")
        if trials != "glob":
            if isinstance(trials, bool) or not (
                (isinstance(trials, int) and trials >= 1)
                or (isinstance(trials, list) and trials and all(isinstance(t, (int, str)) and not isinstance(t, bool)
                                                                for t in trials))
            ):
                doc.error(kp + ("trials",), f"must be 'glob', a count N (trials 0..N-1) or a list of trial ids, "
                                            f"got {trials!r}")
                trials = "glob"
            elif "{trial" not in pattern:
                doc.error(kp + ("trials",), "trials are given but the estimate pattern has no {trial} placeholder")
                trials = "glob"
            elif isinstance(trials, int):
                if trials > MAX_TRIALS:  # len(range(N)) fails above 2**63 - 1
                    doc.error(kp + ("trials",), f"{trials} trials: at most {MAX_TRIALS} trials can be counted")
                    trials = "glob"
                else:
                    trials = range(trials)  # not a list: counted against max_runs before it is walked
            else:  # a list: each id once (0 and "0" name the same files)
                first: dict[str, int] = {}
                for i, t in enumerate(trials):
                    if str(t) in first:
                        doc.error(kp + ("trials", i), f"repeats trial {t!r} (item {first[str(t)]} of the list): "
                                                      "each trial is run once; remove the repeat")
                    first.setdefault(str(t), i)
        seqs = body.get("sequences")
        if seqs is not None:
            if not isinstance(seqs, list) or not all(isinstance(s, str) for s in seqs):
                doc.error(kp + ("sequences",), "must be a list of sequence names")
                seqs = None
            else:
                for i, s in enumerate(seqs):
                    if s not in seq_names:
                        doc.error(kp + ("sequences", i), f"unknown sequence {s!r}; the config has "
                                                         f"{', '.join(sorted(seq_names)) or 'none'}")
                seqs = tuple(seqs)
        label = body.get("label", "")
        times = body.get("times")
        if times is not None and not isinstance(times, str):
            doc.error(kp + ("times",), "must be a path pattern to the KITTI times file")
            times = None
        out.append(Algorithm(
            name, os.path.join(base, _expand(pattern)), str(label), trials,
            _reading(doc, kp, body, _format(doc, kp + ("format",), body.get("format"))),
            os.path.join(base, _expand(times)) if times else None,
            _sync(doc, kp + ("sync",), body.get("sync")), seqs,
        ))
    if "algorithms" in data and not out and not doc.errors:
        doc.error(("algorithms",), "no algorithm given")
    return out


def _defaults(kind: str, **overrides: Any) -> Any:
    """The options of the metric ``kind`` (its options class) with ``overrides``."""
    return METRICS[kind].options(**overrides)


def _metrics(doc: Doc, raw) -> list[MetricSpec]:
    items: list[tuple[str | None, dict, tuple]] = []
    if isinstance(raw, dict):
        for name, body in raw.items():
            kp: tuple[str | int, ...] = ("metrics", str(name))
            if body is None:
                body = {}
            if not isinstance(body, dict):
                doc.error(kp, "must be a mapping of options (or {} for the defaults)")
                continue
            items.append((str(name), body, kp))
    elif isinstance(raw, list):
        for i, body in enumerate(raw):
            kp = ("metrics", i)
            if isinstance(body, str):
                body = {"type": body}
            if not isinstance(body, dict) or "type" not in body:
                doc.error(kp, "each entry of a list needs type: ape, rpe, kitti or rel")
                continue
            items.append((body.get("name"), {k: v for k, v in body.items() if k != "name"}, kp))
    else:
        doc.error(("metrics",), "must be a mapping {ape: {...}, rpe: {...}} or a list of {type: ...}")
        return []
    out: list[MetricSpec] = []
    written: list[tuple] = []  # the key path each metric of out was written at
    for name, body, kp in items:
        kind = body.get("type", name)
        if kind not in KINDS:
            where = kp + ("type",) if "type" in body else kp
            doc.error(where, f"unknown metric {kind!r}; choose one of {', '.join(KINDS)} (or give type:)")
            continue
        name = str(name or kind)
        if not NAME_RE.match(name):
            doc.error(kp, f"metric name {name!r}: use letters, digits, _ and -")
            continue
        cls = METRICS[kind].options
        deltas = body.get("delta") if kind == "rpe" else None
        if not isinstance(deltas, list):
            checked = _options(doc, kp, body, cls, kind, skip=("type",))
            if checked is not None:
                out.append(MetricSpec(name, kind, _defaults(kind, **checked)))
                written.append(kp)
            continue
        # several deltas: one rpe metric each, named rpe_1m, rpe_5m, ...
        checked = _options(doc, kp, {k: v for k, v in body.items() if k != "delta"}, cls, kind, skip=("type",))
        if not deltas:
            doc.error(kp + ("delta",), "must be a number or a non-empty list of numbers")
        delta_field = next(o for o in option_fields(cls) if o.name == "delta")
        for i, d in enumerate(deltas):
            try:
                delta = check_value(delta_field, d)
            except OptionError as e:
                doc.error(kp + ("delta", i), e.reason)
                continue
            if checked is not None:
                opts = _defaults(kind, **checked, delta=delta)
                out.append(MetricSpec(f"{name}_{delta:g}{opts.delta_unit}".replace(".", "_"), kind, opts))
                written.append(kp + ("delta", i))
    first: dict[str, tuple] = {}
    for spec, kp in zip(out, written):
        if spec.name not in first:
            first[spec.name] = kp
            continue
        line = doc.line(first[spec.name])
        doc.error(kp, f"a second metric named {spec.name!r} (the first is {dotted(first[spec.name])}"
                      + (f", line {line}" if line is not None else "") + "): give each metric its own name, "
                      "as gates and the history know metrics by name")
    if not out and not doc.errors:
        doc.error(("metrics",), "no metric given")
    return out


_RAISE_LIMIT = " (slameval bench --max-runs N, or load_config(max_runs=N), allows more)"


def _check_planned_runs(doc: Doc, sequences: list[Sequence], algorithms: list[Algorithm],
                        metrics: list[MetricSpec], max_runs: int) -> None:
    """Refuse at once (raise :class:`ConfigErrors` with what was found so far) a benchmark
    whose trials x sequences x metrics exceed ``max_runs``, counting one trial for a globbed
    pattern: nothing has been looked for on disk yet."""
    planned = []
    for ai, alg in enumerate(algorithms):
        n_seqs = len(alg.sequences) if alg.sequences else len(sequences)
        n_trials = 1 if alg.trials == "glob" else len(alg.trials)
        planned.append((n_trials * n_seqs * max(len(metrics), 1), ai, alg))
    total = sum(n for n, _, _ in planned)
    if total <= max_runs:
        return
    n, ai, alg = max(planned, key=lambda p: p[0])
    kp = _algo_keypath(doc, alg.name, ai)[:-1]
    raw = doc.data.get("algorithms")
    body = raw[ai] if isinstance(raw, list) else raw.get(alg.name) if isinstance(raw, dict) else None
    if isinstance(body, dict) and "trials" in body:
        kp += ("trials",)
    here = f"; {n} of them here" if len(planned) > 1 else ""
    doc.error(kp, f"the benchmark would make {total} runs (trials x sequences x metrics{here}), more than the "
                  f"limit of {max_runs}{_RAISE_LIMIT}")
    raise ConfigErrors(doc.errors)


def _resolve(doc: Doc, sequences: list[Sequence], algorithms: list[Algorithm], metrics: list[MetricSpec],
             sync: dict) -> list[Task]:
    tasks: list[Task] = []
    by_name = {s.name: s for s in sequences}
    for ai, alg in enumerate(algorithms):
        kp = _algo_keypath(doc, alg.name, ai)
        seqs = [by_name[n] for n in alg.sequences] if alg.sequences else sequences
        mine: list[Task] = []
        tried = []
        for seq in seqs:
            merged = {**sync, **seq.sync, **alg.sync}
            task = partial(Task, metrics=tuple(metrics), sync=merged, ref_read=seq.read)
            if alg.trials == "glob":
                found, pat = find_trials(alg.estimate, {"sequence": seq.name, "algorithm": alg.name})
                tried.append(pat)
                if not found:
                    mine.append(task(alg.name, seq.name, "-", seq.groundtruth, None,
                                     error=f"no estimate file matches {pat}"))
                for trial, path in found:
                    mine.append(task(alg.name, seq.name, trial, seq.groundtruth, path,
                                     est_read=replace(alg.read, times=_times(alg, seq, trial))))
            else:
                for t in alg.trials:
                    path = substitute(alg.estimate, {"sequence": seq.name, "algorithm": alg.name, "trial": t},
                                      glob_escape=False)
                    tried.append(path)
                    err = None if os.path.exists(path) else f"missing file {path}"
                    mine.append(task(alg.name, seq.name, str(t), seq.groundtruth, path,
                                     est_read=replace(alg.read, times=_times(alg, seq, t)), error=err))
        if seqs and all(t.error for t in mine):
            shown = "; ".join(tried[:3]) + (f"; ... ({len(tried)} tried)" if len(tried) > 3 else "")
            doc.error(kp, f"the pattern matches no file for any sequence (tried {shown})")
        tasks.extend(mine)
    return tasks


def _algo_keypath(doc: Doc, name: str, index: int) -> tuple:
    raw = doc.data.get("algorithms")
    if isinstance(raw, list):
        return ("algorithms", index, "estimate")
    return ("algorithms", name, "estimate")


def _times(alg: Algorithm, seq: Sequence, trial) -> str | None:
    if not alg.times:
        return None
    return substitute(alg.times, {"sequence": seq.name, "algorithm": alg.name, "trial": trial}, glob_escape=False)


