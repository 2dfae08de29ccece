"""evo's habits answered: a command line in evo's words is exit 2 with one line naming
slameval's words (slameval.cli.evo_hints); a command line in slameval's words is never
second-guessed."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest

from slameval.cli import main

GT, EST = "tum_groundtruth.txt", "tum_estimate.txt"

HINTS = [
    (["ape", GT, EST, "-a"], "-a is --align se3", "ape"),
    (["ape", GT, EST, "-as"], "-as is --align sim3", "ape"),
    (["ape", GT, EST, "-a", "-s"], "-a -s is --align sim3", "ape"),
    (["ape", GT, EST, "--align", "--correct_scale"], "--align --correct_scale is --align sim3", "ape"),
    (["ape", GT, EST, "-s"], "-s is --align scale", "ape"),
    (["ape", GT, EST, "--align"], "--align is --align se3", "ape"),
    (["ape", GT, EST, "--align_origin"], "--align_origin is --align origin", "ape"),
    (["rpe", GT, EST, "-d", "1", "-u", "m"], "-d 1 -u m is --delta 1 --delta-unit m", "rpe"),
    (["rpe", GT, EST, "-d", "10", "-u", "d"], "-d 10 -u d is --delta 10 --delta-unit deg", "rpe"),
    (["rpe", GT, EST, "-u", "f"], "-u f is --delta-unit frames", "rpe"),
    (["rpe", GT, EST, "--delta", "2", "--delta_unit", "r"], "--delta_unit r is --delta-unit rad", "rpe"),
    (["rpe", GT, EST, "-r", "angle_deg"], "-r angle_deg is --relation rot", "rpe"),
    (["ape", GT, EST, "--pose_relation", "full"], "--pose_relation full is --relation full", "ape"),
    (["ape", GT, EST, "-r", "trans_part"], "-r trans_part is --relation trans (the default)", "ape"),
    (["ape", GT, EST, "-r", "point_distance"], "-r point_distance is --relation trans (the same numbers for ape)",
     "ape"),
    (["rpe", GT, EST, "-r", "point_distance"], "-r point_distance: not in slameval for rpe: --relation trans is the "
                                               "norm of the relative translation error", "rpe"),
    (["ape", GT, EST, "-r", "angle_rad"], "-r angle_rad: not in slameval: --relation rot is the angle in degrees",
     "ape"),
    (["ape", GT, EST, "-r", "rot_part"], "-r rot_part: not in slameval (|R - I|_F): --relation rot is the rotation "
                                         "angle in degrees", "ape"),
    (["rpe", GT, EST, "-r", "point_distance_error_ratio"], "-r point_distance_error_ratio: not in slameval: "
                                                           "--relation trans is the norm of the relative translation "
                                                           "error", "rpe"),
    (["ape", GT, EST, "--t_max_diff", "0.02"], "--t_max_diff 0.02 is --max-dt 0.02", "ape"),
    (["ape", GT, EST, "--t_offset", "-0.5"], "--t_offset -0.5 is --offset -0.5", "ape"),
    (["ape", GT, EST, "--t_offset=0.1"], "--t_offset 0.1 is --offset 0.1", "ape"),
    (["ape", GT, EST, "--n_to_align", "10"], "--n_to_align 10 is --align-first 10", "ape"),
    (["ape", GT, EST, "--plot_mode", "xz"], "--plot_mode xz is --plot-mode xz", "ape"),
    (["plot", EST, "--plot_mode", "zy"], "--plot_mode zy is --plot-mode yz", "plot"),
    (["ape", GT, EST, "--plot_x_dimension", "seconds"], "--plot_x_dimension seconds is --plot-x time", "ape"),
    (["ape", GT, EST, "--save_results", "r.zip"], "--save_results r.zip is --save-results r.zip", "ape"),
    (["ape", GT, EST, "--save_plot", "f.pdf"], "--save_plot f.pdf is --plot f.pdf", "ape"),
    (["ape", GT, EST, "-p"], "-p is --plot FILE (.png, .pdf or .svg: a file, no window)", "ape"),
    (["ape", GT, EST, "--plot"], "--plot is --plot FILE (.png, .pdf or .svg: a file, no window)", "ape"),
    (["ape", GT, EST, "-ap"], "-ap is --align se3; -p is --plot FILE (.png, .pdf or .svg: a file, no window)", "ape"),
    (["ape", GT, EST, "--sync_method", "interpolation"], "--sync_method interpolation is --sync interpolate", "ape"),
    (["rpe", GT, EST, "--all_pairs"], "--all_pairs is --all-pairs", "rpe"),
    (["rpe", GT, EST, "--pairs_from_reference"], "--pairs_from_reference is --pairs-from-ref", "rpe"),
    (["rpe", GT, EST, "--all_pairs", "-t", "0.2"], "--all_pairs is --all-pairs; -t 0.2 is --delta-tol 0.2", "rpe"),
    (["ape", GT, EST, "--project_to_plane", "xy"], "--project_to_plane xy is --project-to-plane xy", "ape"),
    (["ape", GT, EST, "--t_start", "5", "--t_end", "9"], "--t_start 5 is --t-start 5; --t_end 9 is --t-end 9", "ape"),
    (["ape", GT, EST, "--rerun"], "--rerun is --rerun FILE.rrd", "ape"),
    (["ape", GT, EST, "--silent"], "--silent is -q", "ape"),
    (["ape", GT, EST, "--downsample", "100"], "--downsample 100: not in slameval", "ape"),
    (["ape", GT, EST, "--change_unit", "mm"], "--change_unit mm: not in slameval", "ape"),
    (["ape", GT, EST, "--no_warnings"], "--no_warnings: needless: slameval never asks for a confirmation", "ape"),
    (["ape", GT, EST, "--ref", GT], f"--ref {GT}: the reference is the first file here (slameval ape REF EST...)",
     "ape"),
    (["plot", EST, "--ref", GT], f"--ref {GT} is --align-to {GT}", "plot"),
    (["plot", EST, "--sync"], "--sync is slameval plot's --align-to REF (it pairs the poses by time)", "plot"),
    (["convert", EST, "out.kitti", "--save_as_kitti"], "--save_as_kitti is slameval convert IN OUT --to kitti",
     "convert"),
    (["info", EST, "--full_check"], "--full_check is slameval info FILE (it runs every check)", "info"),
    (["table", "r.json", "--save_table", "t.csv"],
     "--save_table t.csv is --format csv > t.csv (slameval table prints md, csv, latex or json)", "table"),
    (["ape", "tum", GT, EST], "tum first: the format is detected; drop it, or give --ref-format tum --est-format tum",
     "ape"),
    (["rpe", "kitti", GT, EST, "-a"], "kitti first: the format is detected; drop it, or give --ref-format kitti "
                                      "--est-format kitti; -a is --align se3", "rpe"),
    (["ape", "bag", "x.bag", "/gt", "/est"], "bag first: the format is detected; drop it, or give --ref-format bag "
                                             "--est-format bag, and the topics as --ref-topic T --est-topic T with "
                                             "the bag as REF and EST", "ape"),
    (["info", "euroc", EST], "euroc first: the format is detected; drop it, or give --format euroc", "info"),
    (["plot", "tum", EST, "--plot", "x.png"], "tum first: the format is detected; drop it, or give --est-format tum",
     "plot"),
]


@pytest.mark.parametrize(("argv", "hint", "command"), HINTS, ids=[" ".join(h[0]) for h in HINTS])
def test_evo_words_get_slamevals(argv, hint, command, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == f"slameval: error: evo's words: {hint} (see: slameval {command} --help)\n"


@pytest.mark.parametrize(("argv", "line"), [
    (["evo_ape", "tum", GT, EST, "-a"], "evo_ape is slameval ape REF EST"),
    (["evo_res", "a.zip"], "evo_res is slameval table RESULT... (and slameval compare A B)"),
    (["evo_config", "show"], "evo_config is not in slameval: there is no settings file, every option is a flag"),
])
def test_evo_commands_get_slamevals(argv, line, capsys):
    assert main(argv) == 2
    assert capsys.readouterr().err == f"slameval: error: {line} (see: slameval --help)\n"


def test_other_errors_stay_argparse_s(capsys):
    assert main(["ape", GT, EST, "--bogus"]) == 2
    assert capsys.readouterr().err == "slameval: error: unrecognized arguments: --bogus (see: slameval --help)\n"
    assert main(["ape", GT, EST, "--align", "se4"]) == 2
    assert "invalid choice: 'se4'" in capsys.readouterr().err


def test_slamevals_words_are_not_second_guessed(tmp_path, synthetic, monkeypatch, capsys):
    """--align METHOD, --plot FILE, --sync METHOD are slameval's; a file named like a format is a file."""
    monkeypatch.chdir(tmp_path)
    shutil.copy(synthetic(GT), tmp_path / "tum")  # a reference that happens to be called "tum"
    out = tmp_path / "f.png"
    assert main(["ape", "tum", synthetic(EST), "--align", "se3", "--sync", "nearest", "--plot", str(out),
                 "--json", "-q"]) == 0
    assert json.loads(capsys.readouterr().out)["alignment"]["method"] == "se3"
    assert out.exists()
    # slameval's --plot FILE with an evo flag beside it: only the evo flag is named
    assert main(["ape", "tum", synthetic(EST), "--plot", str(out), "-a"]) == 2
    assert capsys.readouterr().err == "slameval: error: evo's words: -a is --align se3 (see: slameval ape --help)\n"
    # demo DIR is an output folder: "tum" is a fine name for it
    assert main(["demo", str(tmp_path / "tum_demo"), "--poses", "200", "-q"]) == 0


def test_a_valid_command_line_does_not_look_for_evos_words(synthetic):
    """The hints are read only on the way to an error: a command that runs never imports them."""
    code = ("import sys; from slameval.cli import main; "
            f"status = main(['ape', {synthetic(GT)!r}, {synthetic(EST)!r}, '--align', 'se3', '--json', '-q']); "
            "sys.exit(10 + status if 'slameval.cli.evo_hints' in sys.modules else status)")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True).returncode == 0
