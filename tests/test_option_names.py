"""One name everywhere: an option's command-line flag is its path with dashes (``align.t_start``
is ``--align-t-start``), its bench config key its field name (``align: {t_start: 2}``), and the
Python API takes the same names; the few flags that keep an older, shorter spelling are the
documented list below (docs/options.md says it too)."""

from __future__ import annotations

import json
import warnings

import pytest

import slameval
from slameval.cli import build_parser
from slameval.cli.options import command_flag
from slameval.core.options import option_paths
from slameval.metrics.registry import METRICS
from slameval.runs import load_config

# the flags that are not the path with dashes, each for a reason of its own
FLAG_EXCEPTIONS = {
    "align.method": "--align",  # evo's -a / --align; the method is what one says first
    "align.robust": "--robust",
    "align.robust_scale": "--robust-scale",
    "offset.estimate": "--estimate-offset",  # a verb, as evo's --correct_scale
    "sync.method": "--sync",  # --sync nearest / interpolate
}


def _classes() -> dict[str, type]:
    from slameval.cli.result_checks import ResultChecks
    from slameval.core.associate import SyncOptions
    from slameval.formats.options import ReadOptions
    from slameval.metrics.consistency import ConsistencyOptions
    from slameval.output.plot_options import TrajectoryPlotOptions
    from slameval.runs.robustness import RobustnessOptions

    return {**{kind: m.options for kind, m in METRICS.items()}, "sync": SyncOptions, "read": ReadOptions,
            "checks": ResultChecks, "nees": ConsistencyOptions, "plot": TrajectoryPlotOptions,
            "robustness": RobustnessOptions}


def _rule(path: str, default: object) -> str:
    flag = "--" + path.replace(".", "-").replace("_", "-")
    return "--no-" + flag[2:] if default is True else flag


@pytest.mark.parametrize("name", list(_classes()))
def test_every_flag_is_its_path_with_dashes_but_the_documented_few(name):
    for p in option_paths(_classes()[name]):
        expected = FLAG_EXCEPTIONS.get(("sync." if name == "sync" else "") + p.path, _rule(p.path, p.default))
        assert command_flag(p) == expected, p.path


@pytest.mark.parametrize("command, cls", [("ape", "ape"), ("rpe", "rpe"), ("rel", "rel"), ("kitti", "kitti"),
                                          ("nees", "nees"), ("plot", "plot")])
def test_each_command_has_the_flags_of_its_options(command, cls):
    flags = {a for action in build_parser(command)._subparsers._group_actions[0].choices[command]._actions
             for a in action.option_strings}
    paths = option_paths(_classes()[cls])
    assert paths and {command_flag(p) for p in paths} <= flags
    if command in ("ape", "rpe", "rel", "kitti", "nees"):  # the REF EST commands: each input's own options
        assert {"--ref-format", "--est-format", "--ref-times", "--est-times", "--ref-topic", "--est-topic",
                "--ref-frames", "--est-frames", "--duplicates", "--ignore-covariances", "--use-record-time"} <= flags


@pytest.mark.parametrize("kind", list(METRICS))
def test_every_option_is_a_config_key_by_its_field_name(kind, tmp_path, synthetic):
    """Each option, written in the config under its field name (nested options as mappings),
    reaches the metric: the bench's options are those of the Python API with the same names."""
    cls = METRICS[kind].options
    for p in option_paths(cls):
        if p.default is None:
            continue
        value = list(p.default) if isinstance(p.default, tuple) else p.default
        body: dict = {}
        *parents, leaf = p.path.split(".")
        node = body
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
        cfg = tmp_path / "c.yaml"
        cfg.write_text(json.dumps({
            "sequences": {"s": {"groundtruth": synthetic("tum_groundtruth.txt")}},
            "algorithms": {"a": {"estimate": synthetic("tum_estimate.txt")}},
            "metrics": {kind: body}}))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            got = load_config(str(cfg)).metrics[0].options
        assert got == cls(**body) == cls(), p.path


def test_the_api_takes_the_same_names_and_says_where_a_misplaced_one_belongs(synthetic):
    ref = slameval.read_trajectory(synthetic("tum_groundtruth.txt"))
    est = slameval.read_trajectory(synthetic("tum_estimate.txt"), "tum")
    by_mapping = slameval.ape(ref, est, align={"method": "se3", "first": 50}, sync={"max_dt": 0.02})
    by_value = slameval.ape(ref, est, slameval.ApeOptions(align=slameval.AlignOptions("se3", first=50)),
                            sync=slameval.SyncOptions(max_dt=0.02))
    assert by_mapping.stats == by_value.stats and by_mapping.alignment.window.n_used == 50
    assert by_mapping.sync.max_dt == 0.02
    with pytest.raises(slameval.SlamevalError, match=r"ape has no option 'max_dt': it is a SyncOptions field; pass "
                                                      r"sync=\{'max_dt': \.\.\.\}"):
        slameval.ape(ref, est, max_dt=0.1)
    with pytest.raises(slameval.SlamevalError, match=r"ape has no option 'align_first': it is `align.first`, a field "
                                                      r"of AlignOptions; pass align=\{'first': \.\.\.\}"):
        slameval.ape(ref, est, align_first=10)
    with pytest.raises(slameval.SlamevalError, match=r"`align.first` must be at least 1, got 0"):
        slameval.ape(ref, est, align={"method": "se3", "first": 0})
    with pytest.raises(slameval.SlamevalError, match=r"`sync.max_dt` must be at least 0|`max_dt` must be at least 0"):
        slameval.ape(ref, est, sync={"max_dt": -1})
    with pytest.raises(slameval.SlamevalError, match=r"`align.firts` is not an option; the options there: method, "
                                                      r"first"):
        slameval.ape(ref, est, align={"firts": 3})


def test_a_warning_to_an_api_caller_points_at_the_callers_line(tmp_path):
    f = tmp_path / "t.txt"
    f.write_text("1.0 0 0 0 0 0 0 1\n1.0 1 0 0 0 0 0 1\n2.0 2 0 0 0 0 0 1\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        slameval.read_trajectory(str(f))  # this line
    assert [(w.filename, w.category) for w in caught] == [(__file__, slameval.SlamevalWarning)]


def test_a_nested_mapping_changes_only_the_fields_it_names():
    rel_default = slameval.RelOptions().align
    assert rel_default.method == "posyaw"  # rpg's default, the field's own
    assert slameval.RelOptions(align={"first": 10}).align == slameval.AlignOptions("posyaw", first=10)
    assert slameval.ApeOptions(align="sim3", offset={"estimate": True}).offset == slameval.OffsetOptions(True, 1.0)
    assert slameval.ReadOptions("kitti") == slameval.ReadOptions(format="kitti")


def test_a_bench_reads_bag_topics_per_input_as_the_commands_do(real, tmp_path):
    """The reading options are one ReadOptions per input in the bench too (topic, frames,
    use_record_time were the command line's only): the same numbers as the API."""
    bag = real("ROS_example.bag")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(json.dumps({
        "sequences": {"ex": {"groundtruth": bag, "topic": "groundtruth"}},
        "algorithms": {"orb": {"estimate": bag, "topic": "ORB-SLAM"}},
        "metrics": {"ape": {"align": "se3"}}}))
    config = load_config(str(cfg))
    task = config.tasks[0]
    assert (task.ref_read.topic, task.est_read.topic) == ("groundtruth", "ORB-SLAM")
    from slameval.runs import run_bench

    got = run_bench(config, jobs=1, progress=False).outcomes[0]
    direct = slameval.ape(slameval.read_trajectory(bag, topic="groundtruth"),
                          slameval.read_trajectory(bag, topic="ORB-SLAM"), align="se3")
    assert got.ok and got.values["rmse"] == direct.stats.rmse
    assert got.read["ref_topic"] == "groundtruth" and got.read["est_topic"] == "ORB-SLAM"
