"""evo's habits answered: a command line in evo's words gets one error line (exit 2) with
slameval's words for them.

When argparse refuses a command line, the evo spellings in it (``-a``, ``-as``, ``-d 1 -u m``,
``-r angle_deg``, ``--t_max_diff 0.02``, ``--plot_mode xz``, ``-p``...) are named with the
slameval flag that does the same (``--align se3``, ``--align sim3``, ``--delta 1 --delta-unit
m``...), or said to have no equivalent. A format named first, as evo's commands take it
(``slameval ape tum GT EST``), is refused even when the rest parses, unless a file of that name
exists; so is an evo command name in place of slameval's (``slameval evo_ape ...``). A command
line that parses and names no format first is never second-guessed.

evo's flags are those of evo 1.38's ``evo_ape``, ``evo_rpe``, ``evo_traj`` and ``evo_res``
``--help`` (evo is GPL-3; nothing of its code is used here).
"""

from __future__ import annotations

import os

from slameval.cli import COMMANDS

EVO_FORMATS = ("tum", "kitti", "euroc", "bag", "bag2", "mcap")
# the commands whose first word is a trajectory (where evo's take the format first)
TRAJECTORY_COMMANDS = ("ape", "rpe", "kitti", "rel", "offset", "info", "convert", "plot")

# evo's commands -> what slameval says instead
EVO_COMMANDS = {
    "evo_ape": "evo_ape is slameval ape REF EST",
    "evo_rpe": "evo_rpe is slameval rpe REF EST",
    "evo_traj": "evo_traj is slameval info FILE (statistics, checks), slameval plot FILE... (figures) or slameval "
                "convert IN OUT (--save_as_*)",
    "evo_res": "evo_res is slameval table RESULT... (and slameval compare A B)",
    "evo_config": "evo_config is not in slameval: there is no settings file, every option is a flag",
    "evo_ipython": "evo_ipython is not in slameval: import slameval in Python (from slameval import ape)",
}


def _format_hint(word: str, command: str) -> str:
    """What to do with the format ``word`` given first, as evo's commands take it."""
    option = {"info": "--format", "convert": "--format", "plot": "--est-format"}.get(
        command, f"--ref-format {word} --est-format")
    topics = (", and the topics as --ref-topic T --est-topic T with the bag as REF and EST"
              if word in ("bag", "bag2", "mcap") and option.startswith("--ref") else "")
    return f"{word} first: the format is detected; drop it, or give {option} {word}{topics}"


_NONE = "not in slameval"

# evo's switches -> slameval's words
_SWITCHES = {
    "--align_origin": "--align origin",
    "--all_pairs": "--all-pairs",
    "--pairs_from_reference": "--pairs-from-ref",
    "-p": "--plot FILE (.png, .pdf or .svg: a file, no window)",
    "--plot": "--plot FILE (.png, .pdf or .svg: a file, no window)",
    "--rerun": "--rerun FILE.rrd",
    "--sync": "slameval plot's --align-to REF (it pairs the poses by time)",
    "--silent": "-q",
    "-f": "slameval info FILE (it runs every check)",
    "--full_check": "slameval info FILE (it runs every check)",
    "--save_as_tum": "slameval convert IN OUT --to tum",
    "--save_as_kitti": "slameval convert IN OUT --to kitti",
    "--invert_transform": "slameval convert's --invert-left / --invert-right",
    "--use_filenames": "--label NAME, once per result",
    "--no_warnings": "needless: slameval never asks for a confirmation",
    "-v": "needless: slameval has no verbose mode (--json prints every number)",
    "--verbose": "needless: slameval has no verbose mode (--json prints every number)",
    "--debug": "SLAMEVAL_DEBUG=1 (shows an internal error's traceback)",
    **dict.fromkeys(("--save_as_bag", "--save_as_bag2", "--merge", "--ignore_title", "--plot_markers",
                     "--use_rel_time", "--plot_full_ref", "--plot_relative_time", "--show_full_names",
                     "--propagate_transform"), _NONE),
}

# evo's options with a value -> slameval's flag taking the same value
_RENAMED = {
    "--t_max_diff": "--max-dt", "--t_offset": "--offset", "--t_start": "--t-start", "--t_end": "--t-end",
    "--n_to_align": "--align-first", "-t": "--delta-tol", "--delta_tol": "--delta-tol", "-d": "--delta",
    "--project_to_plane": "--project-to-plane", "--save_results": "--save-results",
    "--save_plot": "--plot", "--transform_left": "--transform-left", "--transform_right": "--transform-right",
}
_UNMATCHED = ("--change_unit", "--downsample", "--motion_filter", "--plot_colormap_max", "--plot_colormap_min",
              "--plot_colormap_max_percentile", "--ros_map_yaml", "--map_tile", "--rerun_rec_id", "--logfile",
              "-c", "--config")

_DELTA_UNITS = {"f": "frames", "m": "m", "d": "deg", "r": "rad"}
# evo's options whose values slameval spells differently: flag -> (slameval's flag, evo's value -> slameval's)
_VALUES = {
    "--sync_method": ("--sync", {"nearest_time": "nearest", "interpolation": "interpolate"}),
    "--plot_mode": ("--plot-mode", {"xy": "xy", "xz": "xz", "yz": "yz", "xyz": "xyz", "yx": "xy", "zx": "xz",
                                    "zy": "yz"}),
    "--plot_x_dimension": ("--plot-x", {"index": "index", "seconds": "time", "distances": "distance"}),
    "-u": ("--delta-unit", _DELTA_UNITS),
    "--delta_unit": ("--delta-unit", _DELTA_UNITS),
}

# evo's -r / --pose_relation values -> slameval's words
_RELATIONS = {
    "trans_part": "--relation trans (the default)",
    "angle_deg": "--relation rot",
    "full": "--relation full",
    "angle_rad": f"{_NONE}: --relation rot is the angle in degrees",
    "rot_part": f"{_NONE} (|R - I|_F): --relation rot is the rotation angle in degrees",
    "point_distance": f"{_NONE} for rpe: --relation trans is the norm of the relative translation error",
    "point_distance_error_ratio": f"{_NONE}: --relation trans is the norm of the relative translation error",
}
_APE_RELATIONS = {**_RELATIONS, "point_distance": "--relation trans (the same numbers for ape)"}

_GROUPED = {"a": "-a", "s": "-s", "p": "-p", "v": "-v", "f": "-f"}  # evo's one-letter switches: -as is -a -s
_WITH_VALUE = {"-r", "--pose_relation", "--ref", "--save_table", *_RENAMED, *_UNMATCHED, *_VALUES}
_ALIGN = {"-a": False, "--align": False, "-s": True, "--correct_scale": True}  # evo's switch -> it corrects the scale


def _is_value(token: str | None) -> bool:
    """Whether ``token`` would be an option's value: not an option (a negative number is a value)."""
    if token is None:
        return False
    try:
        float(token)
        return True
    except ValueError:
        return not token.startswith("-")


def _said(flag: str, value: str | None, command: str) -> str | None:
    """slameval's words for evo's ``flag`` with ``value`` (None: not given), as `` is --flag
    VALUE`` or ``: not in slameval...``; None when ``flag`` is none of evo's."""
    if flag in ("-r", "--pose_relation"):
        words = (_APE_RELATIONS if command == "ape" else _RELATIONS).get(value or "", "--relation trans|rot|full")
    elif flag == "--ref" and command != "plot":
        return f": the reference is the first file here (slameval {command} REF EST...)"
    elif flag == "--ref":
        words = f"--align-to {value or 'REF'}"
    elif flag in _VALUES:
        name, values = _VALUES[flag]
        words = f"{name} {values.get(value or '', '|'.join(dict.fromkeys(values.values())))}"
    elif flag == "--save_table":
        words = f"--format csv > {value or 'FILE'} (slameval table prints md, csv, latex or json)"
    elif flag in _RENAMED:
        words = f"{_RENAMED[flag]} {value or 'VALUE'}"
    elif flag in _UNMATCHED:
        words = _NONE
    elif flag in _SWITCHES:
        words = _SWITCHES[flag]
    else:
        return None
    return f": {words}" if words.startswith((_NONE, "needless")) else f" is {words}"


def _slamevals_own(flag: str, value: str | None) -> bool:
    """Whether ``flag`` with ``value`` is slameval's own use of a spelling evo shares (evo's are
    switches): --plot FILE, --rerun FILE, --sync METHOD, --align METHOD, a mistyped method too
    (a following word that is a file is no method: the switch is evo's)."""
    if flag not in ("--plot", "--rerun", "--sync", "--align") or value is None:
        return False
    return flag in ("--plot", "--rerun") or not os.path.exists(value)


def _flag_hints(argv: list[str], command: str) -> list[str]:
    """Each evo flag of the refused command line ``argv`` (the words after the command) in
    slameval's words; evo's -a and -s are said together (``-a -s is --align sim3``), as are -d
    and -u (``-d 1 -u m is --delta 1 --delta-unit m``)."""
    align: list[str] = []  # the words that said -a / -s
    scale = aligned = False
    delta: list[tuple[str, str]] = []  # (evo's words, slameval's) of -d D and -u U
    hints: list[str] = []
    i = 0
    while i < len(argv) and argv[i] != "--":
        token = argv[i]
        i += 1
        if _is_value(token):
            continue
        name, eq, inline = token.partition("=") if token.startswith("--") else (token, "", "")
        grouped = not name.startswith("--") and len(name) > 2 and all(c in _GROUPED for c in name[1:])
        flags = [_GROUPED[c] for c in name[1:]] if grouped else [name]
        following = argv[i] if i < len(argv) and _is_value(argv[i]) else None
        value = inline if eq else following
        if not grouped and _slamevals_own(name, value):
            # slameval's own --align se3 beside evo's --correct_scale: what is meant is sim3
            aligned = aligned or (name == "--align" and value in ("se3", "sim3"))
            i += 0 if eq else 1
            continue
        if not grouped and name in _WITH_VALUE:
            i += 0 if eq or value is None else 1
        else:
            value = None
        for flag in flags:
            if flag in _ALIGN:
                if name not in align:
                    align.append(name)
                scale = scale or _ALIGN[flag]
                aligned = aligned or not _ALIGN[flag]
                continue
            said = _said(flag, value, command)
            shown = f"{flag} {value}" if value is not None else flag
            if said is None:
                continue
            if flag in ("-d", "-u", "--delta_unit"):
                delta.append((shown, said.removeprefix(" is ")))
            else:
                hints.append(shown + said)
    if delta:
        hints.insert(0, f"{' '.join(e for e, _ in delta)} is {' '.join(s for _, s in delta)}")
    if align:
        method = "sim3" if scale and aligned else "scale" if scale else "se3"
        hints.insert(0, f"{' '.join(align)} is --align {method}")
    return hints


def evo_hint(argv: list[str], refused: bool) -> str | None:
    """The one line saying ``argv``'s evo words (see the module) in slameval's, or None when it
    has none. ``refused``: argparse refused ``argv``, whose flags are then read too (otherwise
    only a format word first and an evo command name count)."""
    at = next((i for i, word in enumerate(argv) if not word.startswith("-")), None)
    if at is None:
        return None
    command = argv[at]
    if command in EVO_COMMANDS:
        return f"{EVO_COMMANDS[command]} (see: slameval --help)"
    if command not in COMMANDS:
        return None
    hints = []
    word = argv[at + 1] if at + 1 < len(argv) else None
    if command in TRAJECTORY_COMMANDS and word in EVO_FORMATS and not os.path.exists(word):
        hints.append(_format_hint(word, command))
    if refused:
        hints += _flag_hints(argv[at + 1:], command)
    if not hints:
        return None
    return f"evo's words: {'; '.join(hints)} (see: slameval {command} --help)"
