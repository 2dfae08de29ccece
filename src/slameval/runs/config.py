"""Benchmark configurations: YAML or TOML files, and rpg_trajectory_evaluation result trees.

The whole configuration is validated, and every estimate pattern resolved to files, before
any work starts; every problem found is reported, one line each, with the config file and
line (YAML) or key path (TOML). See the README's "Benchmarks" section for the format::

    title: VIO on EuRoC                 # optional: table caption
    root: ../data                       # optional: base of relative paths (default: the config's folder)
    sync: {max_dt: 0.02}                # optional: association, for every pair
    sequences:
      MH_04: {groundtruth: gt/MH_04.csv, label: "MH 04"}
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
"""

from __future__ import annotations

import glob
import os
import re
from dataclasses import dataclass, field, replace

from slameval.core.errors import SlamevalError
from slameval.runs.gates import Gate, parse_gate
from slameval.runs.metrics import KINDS, NAME_RE, MetricSpec, available, check_option, option_schema

CONFIG_KEYS = ("title", "root", "sequences", "algorithms", "metrics", "sync", "gates", "labels")
SEQUENCE_KEYS = ("name", "groundtruth", "label", "format", "times", "sync", "drop_duplicates")
ALGORITHM_KEYS = ("name", "label", "estimate", "trials", "format", "times", "sync", "sequences", "drop_duplicates")
SYNC_KEYS = ("method", "max_dt", "offset", "one_to_one", "max_gap", "t_start", "t_end")
PLACEHOLDERS = ("sequence", "algorithm", "trial")
_PLACEHOLDER_RE = re.compile(r"\{([^{}:]*)(?::([^{}]*))?\}")


@dataclass(frozen=True)
class Sequence:
    name: str
    groundtruth: str
    label: str = ""
    format: str | None = None
    times: str | None = None
    sync: dict = field(default_factory=dict)
    drop_duplicates: bool = False


@dataclass(frozen=True)
class Algorithm:
    name: str
    estimate: str
    label: str = ""
    trials: object = "glob"
    format: str | None = None
    times: str | None = None
    sync: dict = field(default_factory=dict)
    sequences: tuple[str, ...] | None = None
    drop_duplicates: bool = False


@dataclass(frozen=True)
class Task:
    """One (algorithm, sequence, trial): its ``metrics`` run on one (reference, estimate)
    pair. ``error`` set: the run fails without reading anything (no file for this trial)."""

    algorithm: str
    sequence: str
    trial: str
    ref: str
    est: str | None
    metrics: tuple[MetricSpec, ...]
    sync: dict
    ref_format: str | None = None
    est_format: str | None = None
    ref_times: str | None = None
    est_times: str | None = None
    ref_drop_duplicates: bool = False
    est_drop_duplicates: bool = False
    error: str | None = None


@dataclass
class BenchConfig:
    path: str | None
    title: str
    sequences: list[Sequence]
    algorithms: list[Algorithm]
    metrics: list[MetricSpec]
    tasks: list[Task]
    sync: dict = field(default_factory=dict)
    gates: list[Gate] = field(default_factory=list)
    labels: dict = field(default_factory=dict)
    source: str = "config"

    @property
    def n_runs(self) -> int:
        return sum(len(t.metrics) for t in self.tasks)

    def sequence_label(self, name: str) -> str:
        for s in self.sequences:
            if s.name == name:
                return s.label or s.name
        return name


class ConfigErrors(SlamevalError):
    """Several configuration errors at once; ``str()`` gives one per line, each after the
    first led by ``slameval: error:`` as the command line prints the first."""

    def __init__(self, errors: list[SlamevalError]):
        errors = sorted(errors, key=lambda e: (e.path != errors[0].path, e.line is None, e.line or 0))
        super().__init__(errors[0].message, errors[0].path, errors[0].line)
        self.errors = errors

    def __str__(self) -> str:
        return "\nslameval: error: ".join(SlamevalError.__str__(e) for e in self.errors)


# --------------------------------------------------------------------------------------
# reading YAML / TOML with locations


class Doc:
    """A parsed config: plain ``data`` and where each key path was written."""

    def __init__(self, data, path: str, lines: dict | None = None):
        self.data = data
        self.path = path
        self.lines = lines if lines is not None else {}
        self.errors: list[SlamevalError] = []

    def line(self, keypath: tuple) -> int | None:
        kp = tuple(keypath)
        while kp:
            if kp in self.lines:
                return self.lines[kp]
            kp = kp[:-1]
        return None

    def error(self, keypath: tuple, message: str) -> None:
        where = dotted(keypath)
        self.errors.append(SlamevalError(f"{where}: {message}" if where else message, self.path, self.line(keypath)))


def dotted(keypath: tuple) -> str:
    out = ""
    for k in keypath:
        out += f"[{k}]" if isinstance(k, int) else (("." if out else "") + str(k))
    return out


def read_doc(path: str) -> Doc:
    """Parse a YAML (.yaml, .yml) or TOML (.toml) config, keeping YAML line numbers."""
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except FileNotFoundError:
        raise SlamevalError("config file not found", path) from None
    except OSError as e:
        raise SlamevalError(f"cannot read the config: {e.strerror}", path) from None
    ext = os.path.splitext(path)[1].lower()
    if ext == ".toml":
        return _read_toml(raw, path)
    if ext not in (".yaml", ".yml"):
        text = raw.decode("utf-8", "replace").lstrip()
        if text.startswith("[") and "=" in text.splitlines()[0] + text:
            try:
                return _read_toml(raw, path)
            except SlamevalError:
                pass
    return _read_yaml(raw, path)


def _read_toml(raw: bytes, path: str) -> Doc:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        try:
            import tomli as tomllib
        except ModuleNotFoundError:
            raise SlamevalError("reading TOML on Python 3.10 needs tomli: pip install 'slameval[runs]'", path) from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise SlamevalError("the config is not UTF-8 text", path) from None
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"\(at line (\d+), column \d+\)", str(e))
        msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(e))
        raise SlamevalError(f"invalid TOML: {msg}", path, int(m.group(1)) if m else None) from None
    return Doc(data, path)


def _read_yaml(raw: bytes, path: str) -> Doc:
    try:
        import yaml
    except ModuleNotFoundError:
        raise SlamevalError("reading YAML configs needs PyYAML: pip install 'slameval[runs]'", path) from None
    try:
        text = raw.decode("utf-8")
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except UnicodeDecodeError:
        raise SlamevalError("the config is not UTF-8 text", path) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise SlamevalError(f"invalid YAML: {problem}", path, mark.line + 1 if mark else None) from None
    if node is None:
        return Doc({}, path)
    lines: dict = {}
    doc = Doc(None, path, lines)
    loader = yaml.SafeLoader("")
    doc.data = _construct(node, (), lines, loader, doc)  # duplicate keys: in doc.errors, reported with the rest
    return doc


def _construct(node, keypath: tuple, lines: dict, loader, doc: Doc):
    import yaml

    if isinstance(node, yaml.MappingNode):
        out = {}
        for k, v in node.value:
            key = loader.construct_object(k, deep=True) if isinstance(k, yaml.ScalarNode) else str(k.value)
            key = key if isinstance(key, (str, int, float, bool)) else str(key)
            kp = keypath + (str(key),)
            lines[kp] = k.start_mark.line + 1
            if key in out:
                doc.error(kp, f"duplicate key {key!r}")
            out[key] = _construct(v, kp, lines, loader, doc)
        return out
    if isinstance(node, yaml.SequenceNode):
        out = []
        for i, item in enumerate(node.value):
            lines[keypath + (i,)] = item.start_mark.line + 1
            out.append(_construct(item, keypath + (i,), lines, loader, doc))
        return out
    return loader.construct_object(node, deep=True)


# --------------------------------------------------------------------------------------
# validation


def load_config(path: str | None, rpg_tree: str | None = None, extra_gates: list[str] = ()) -> BenchConfig:
    """Read, validate and resolve the benchmark config at ``path`` (or the rpg results tree
    ``rpg_tree``, or both: the tree's runs with the config's metrics, sync and gates).
    Raises :class:`ConfigErrors` listing every problem."""
    if path is None and rpg_tree is None:
        raise SlamevalError("give a config file or --rpg-tree DIR")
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
        rpg = _scan_rpg_tree(rpg_tree)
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
    if rpg is not None:
        tasks = _rpg_tasks(rpg, metrics, sync, use_eval_cfg="metrics" not in data)
    else:
        tasks = _resolve(doc, sequences, algorithms, metrics, sync)
    if doc.errors:
        raise ConfigErrors(doc.errors)
    if not tasks:
        raise SlamevalError("the benchmark has no runs: no algorithm has a sequence", doc.path)
    return BenchConfig(path, title, sequences, algorithms, metrics, tasks, sync, gates, labels,
                       "rpg" if rpg is not None else "config")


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


def _sync(doc: Doc, keypath: tuple, raw) -> dict:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        doc.error(keypath, f"must be a mapping with keys {', '.join(SYNC_KEYS)}")
        return {}
    out = {}
    for k, v in raw.items():
        kp = keypath + (str(k),)
        if k not in SYNC_KEYS:
            doc.error(kp, f"unknown key {k!r}; known keys: {', '.join(SYNC_KEYS)}")
        elif k == "method":
            if v not in ("nearest", "interpolate"):
                doc.error(kp, f"must be nearest or interpolate, got {v!r}")
            else:
                out[k] = v
        elif k == "one_to_one":
            if not isinstance(v, bool):
                doc.error(kp, f"must be true or false, got {v!r}")
            else:
                out[k] = v
        elif v is None and k in ("max_gap", "t_start", "t_end"):
            out[k] = None
        elif isinstance(v, bool) or not isinstance(v, (int, float)):
            doc.error(kp, f"must be a number (seconds), got {v!r}")
        elif k in ("max_dt", "max_gap") and v < 0:
            doc.error(kp, f"must be >= 0, got {v!r}")
        else:
            out[k] = float(v)
    return out


def _entries(doc: Doc, data: dict, key: str) -> list[tuple[str, object, tuple]]:
    """(name, body, keypath) of a mapping {name: body} or a list [{name: ..., ...}]."""
    raw = data.get(key)
    out = []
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
    from slameval.formats import FORMATS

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
        out.append(Sequence(
            name, gt or "", str(label), _format(doc, kp + ("format",), body.get("format")),
            _file(doc, kp + ("times",), body.get("times"), base, "times file"),
            _sync(doc, kp + ("sync",), body.get("sync")), _bool(doc, kp + ("drop_duplicates",),
                                                                 body.get("drop_duplicates")),
        ))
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
        bad = [m.group(1) for m in _PLACEHOLDER_RE.finditer(pattern) if m.group(1) not in PLACEHOLDERS]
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
            elif isinstance(trials, int):
                trials = list(range(trials))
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
            _format(doc, kp + ("format",), body.get("format")),
            os.path.join(base, _expand(times)) if times else None,
            _sync(doc, kp + ("sync",), body.get("sync")), seqs,
            _bool(doc, kp + ("drop_duplicates",), body.get("drop_duplicates")),
        ))
    if "algorithms" in data and not out and not doc.errors:
        doc.error(("algorithms",), "no algorithm given")
    return out


def _defaults(kind: str, **overrides) -> dict:
    opts = {k: v[1] for k, v in option_schema(kind).items()}
    opts.update(overrides)
    return opts


def _metrics(doc: Doc, raw) -> list[MetricSpec]:
    items: list[tuple[str | None, dict, tuple]] = []
    if isinstance(raw, dict):
        for name, body in raw.items():
            kp = ("metrics", str(name))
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
    for name, body, kp in items:
        kind = body.get("type", name)
        if kind not in KINDS:
            where = kp + ("type",) if "type" in body else kp
            doc.error(where, f"unknown metric {kind!r}; choose one of {', '.join(KINDS)} (or give type:)")
            continue
        if not available(kind):
            doc.error(kp, f"this slameval has no {kind} metric")
            continue
        name = str(name or kind)
        if not NAME_RE.match(name):
            doc.error(kp, f"metric name {name!r}: use letters, digits, _ and -")
            continue
        schema = option_schema(kind)
        opts = _defaults(kind)
        ok = True
        for k, v in body.items():
            if k == "type":
                continue
            if k not in schema:
                doc.error(kp + (str(k),), f"unknown {kind} option {k!r}; known: {', '.join(schema)}")
                ok = False
                continue
            value, why = check_option(kind, k, v)
            if why:
                doc.error(kp + (str(k),), why)
                ok = False
            else:
                opts[k] = value
        if not ok:
            continue
        if kind == "rpe" and isinstance(opts["delta"], list):
            unit = opts["delta_unit"]
            for d in opts["delta"]:
                out.append(MetricSpec(f"{name}_{d:g}{unit}".replace(".", "_"), kind, {**opts, "delta": d}))
        else:
            out.append(MetricSpec(name, kind, opts))
    names = [m.name for m in out]
    for n in sorted({n for n in names if names.count(n) > 1}):
        doc.error(("metrics",), f"two metrics are named {n!r}: give them distinct names")
    if not out and not doc.errors:
        doc.error(("metrics",), "no metric given")
    return out


# --------------------------------------------------------------------------------------
# estimate patterns


def substitute(pattern: str, values: dict, glob_escape: bool = True) -> str:
    """``pattern`` with {sequence}/{algorithm}/{trial} (format specs allowed) replaced; a
    value None leaves a ``*`` (glob)."""

    def repl(m):
        v = values.get(m.group(1))
        if v is None:
            return "*"
        spec = m.group(2) or ""
        try:
            text = format(v, spec)
        except (ValueError, TypeError):
            text = str(v)
        return glob.escape(text) if glob_escape else text

    return _PLACEHOLDER_RE.sub(repl, pattern)


def _trial_regex(pattern: str, values: dict) -> re.Pattern:
    """A regex matching files of ``pattern`` with a named group for the {trial} text."""
    out, pos, named = "", 0, False
    for m in _PLACEHOLDER_RE.finditer(pattern):
        out += _glob_to_regex(pattern[pos:m.start()])
        if m.group(1) == "trial":
            out += "(?P=trial)" if named else "(?P<trial>[^/]*?)"
            named = True
        else:
            out += re.escape(str(values[m.group(1)]))
        pos = m.end()
    out += _glob_to_regex(pattern[pos:])
    return re.compile(out + r"\Z")


def _glob_to_regex(text: str) -> str:
    out = ""
    i = 0
    while i < len(text):
        c = text[i]
        if c == "*":
            out += "[^/]*"
        elif c == "?":
            out += "[^/]"
        elif c == "[":
            j = text.find("]", i + 1)
            if j < 0:
                out += re.escape(c)
            else:
                out += "[" + text[i + 1:j].replace("\\", "\\\\") + "]"
                i = j
        else:
            out += re.escape(c)
        i += 1
    return out


def natural_key(s: str):
    return [(0, int(t), "") if t.isdigit() else (1, 0, t) for t in re.split(r"(\d+)", s) if t]


def _find_trials(alg: Algorithm, seq: Sequence) -> tuple[list[tuple[str, str]], str]:
    """[(trial id, path)] of ``alg`` on ``seq`` found by glob, and the glob used."""
    values = {"sequence": seq.name, "algorithm": alg.name}
    pat = substitute(alg.estimate, {**values, "trial": None})
    matches = sorted(p for p in glob.glob(pat) if os.path.isfile(p) or os.path.isdir(p))
    if "{trial" in alg.estimate:
        rx = _trial_regex(os.path.normpath(alg.estimate), values)
        found = []
        for p in matches:
            m = rx.match(os.path.normpath(p))
            found.append((m.group("trial") if m else os.path.basename(p), p))
    elif len(matches) == 1 and not glob.has_magic(substitute(alg.estimate, values)):
        found = [("0", matches[0])]
    else:
        stems = [os.path.splitext(os.path.basename(p))[0] for p in matches]
        if len(set(stems)) == len(stems):
            found = list(zip(stems, matches))
        else:
            common = os.path.commonpath(matches) if matches else ""
            found = [(os.path.relpath(p, common), p) for p in matches]
    found.sort(key=lambda tp: natural_key(tp[0]))
    return found, pat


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
            common = dict(metrics=tuple(metrics), sync=merged, ref_format=seq.format, est_format=alg.format,
                          ref_times=seq.times, ref_drop_duplicates=seq.drop_duplicates,
                          est_drop_duplicates=alg.drop_duplicates)
            if alg.trials == "glob":
                found, pat = _find_trials(alg, seq)
                tried.append(pat)
                if not found:
                    mine.append(Task(alg.name, seq.name, "-", seq.groundtruth, None,
                                     error=f"no estimate file matches {pat}", **common))
                for trial, path in found:
                    mine.append(Task(alg.name, seq.name, trial, seq.groundtruth, path,
                                     est_times=_times(alg, seq, trial), **common))
            else:
                for t in alg.trials:
                    path = substitute(alg.estimate, {"sequence": seq.name, "algorithm": alg.name, "trial": t},
                                      glob_escape=False)
                    tried.append(path)
                    err = None if os.path.exists(path) else f"missing file {path}"
                    mine.append(Task(alg.name, seq.name, str(t), seq.groundtruth, path,
                                     est_times=_times(alg, seq, t), error=err, **common))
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


# --------------------------------------------------------------------------------------
# rpg_trajectory_evaluation result trees

RPG_GT = "stamped_groundtruth.txt"
RPG_EST_RE = re.compile(r"^stamped_traj_estimate(\d*)\.txt$")
# rpg's defaults: TUM-style greedy one-to-one association within 0.02 s; sim3 over all poses
RPG_SYNC = {"max_dt": 0.02, "one_to_one": True}
RPG_ALIGN = {"posyaw": "posyaw", "sim3": "sim3", "se3": "se3", "none": "none", "first_frame": "origin"}


def _scan_rpg_tree(root: str) -> dict:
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
    out = {}
    if "align_type" in cfg:
        if cfg["align_type"] not in RPG_ALIGN:
            raise SlamevalError(f"unknown align_type {cfg['align_type']!r}", p)
        out["align"] = RPG_ALIGN[cfg["align_type"]]
    n = cfg.get("align_num_frames", -1)
    if isinstance(n, int) and n > 0:
        out["align_first"] = n
    return out


def _rpg_tasks(rpg: dict, metrics: list[MetricSpec], sync: dict, use_eval_cfg: bool) -> list[Task]:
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
        common = dict(metrics=mets, sync=sync, ref_format="tum", est_format="tum")
        if not ests:
            tasks.append(Task(alg, sname, "-", gt, None, error=f"no stamped_traj_estimate*.txt in {folder}",
                              **common))
        for trial, path in ests:
            tasks.append(Task(alg, sname, trial, gt, path, error=err, **common))
    return tasks
