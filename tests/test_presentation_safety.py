"""Issue 23, points 15, 16 and 12 (labels): what slameval writes for people cannot be forged,
reordered or coloured by the names it shows, messages say what is wrong, and long labels do not
stall figures.

- point 15: a label, file name, topic or bench name with control characters (ESC, newlines),
  bidirectional controls (U+202E) or HTML shows them as escapes (``\\x1b``, ``\\n``,
  ``\\u202e``) in every output: the terminal, error and warning lines, Markdown (HTML escaped
  too), the HTML pages (and the data their script shows), LaTeX, CSV, JUnit XML, figures;
- point 16: an empty topic, a device as a transform or results file, an absurd
  --scheduler-timeout, a comment after the numbers of the first row, ``convert ... - | head``;
- point 12: figures draw labels cut to 40 characters with an ellipsis.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from slameval.cli import main
from slameval.formats import read_trajectory, write_trajectory
from slameval.output.markup import (
    FIGURE_TEXT_CHARS,
    csv_field,
    csv_text,
    esc,
    figure_text,
    md_cell,
    md_text,
    plain_text,
    tex_escape,
    xml_attr,
)
from slameval.synthetic import make_pair

# a label that would reorder (U+202E), inject HTML, colour the terminal (ESC) and forge a line
HOSTILE = "a\u202eb<img src=x onerror=alert(1)>\x1b[31m\nslameval: forged"
SHOWN = r"a\u202eb<img src=x onerror=alert(1)>\x1b[31m\nslameval: forged"
SLAMEVAL = Path(sys.executable).with_name("slameval")


def lines_of(capsys) -> tuple[list[str], list[str]]:
    out = capsys.readouterr()
    return out.out.splitlines(), out.err.splitlines()


# --------------------------------------------------------------------------- 15: the markup


def test_each_output_shows_the_characters_and_escapes_its_own():
    s = HOSTILE + "\t\udcff|&#x202E; R&D $x$ \u2028\x7f"
    shown = SHOWN + r"\t\xff|&#x202E; R&D $x$ \u2028\x7f"
    assert plain_text(s) == shown
    assert esc(s) == shown.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    assert md_text(s) == (r"a\u202eb&lt;img src=x onerror=alert(1)>\x1b[31m\nslameval: forged"
                          r"\t\xff|&amp;#x202E; R&D $x$ \u2028\x7f")
    assert md_cell(s) == md_text(s).replace("|", r"\|")
    assert tex_escape("a\u202e_b\n[c]") == r"a\textbackslash{}u202e\_b\textbackslash{}n{[}c{]}"
    assert csv_text("=1\u202e") == r"'=1\u202e" and csv_text("\x1b=1") == r"\x1b=1"
    assert csv_field('a,"b"\n') == r'"a,""b""\n"'
    assert xml_attr("a\u202e\x00<\ufffe") == r'"a\u202e\x00&lt;' + '\ufffd"'
    assert plain_text("plain: é 😀 \u00a0 \u200d") == "plain: é 😀 \u00a0 \u200d"  # printable text as it is


def test_figure_text_is_cut_and_is_no_mathtext():
    assert figure_text("x" * 100) == "x" * (FIGURE_TEXT_CHARS - 1) + "\u2026"
    assert len(figure_text("x" * 100)) == FIGURE_TEXT_CHARS == 40
    assert figure_text("x" * 40) == "x" * 40
    assert figure_text("a$x^2$b") == r"a\$x^2\$b"
    assert figure_text("_hidden") == " _hidden"  # matplotlib leaves labels starting with _ out of legends
    assert figure_text(HOSTILE) == SHOWN[:39] + "\u2026"


# --------------------------------------------------------------------------- 15: the terminal


def test_a_label_cannot_forge_or_colour_the_text_output(synthetic, capsys):
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    clean = "x" * len(SHOWN)  # the same width: the table is laid out alike
    assert main(["ape", gt, est, "--align", "se3", "--label", clean]) == 0
    expected, _ = lines_of(capsys)
    assert main(["ape", gt, est, "--align", "se3", "--label", HOSTILE]) == 0
    out, _ = lines_of(capsys)
    assert out == [line.replace(clean, SHOWN) for line in expected]
    assert out[1].startswith(f"{SHOWN} ({est}): nearest max-dt 0.01 s")


@pytest.mark.parametrize("command", ["rpe", "rel"])
def test_rpe_and_rel_show_the_label_so(synthetic, capsys, command):
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    assert main([command, gt, est, "--label", HOSTILE]) == 0
    out, _ = lines_of(capsys)
    assert out[1].startswith(f"{SHOWN} ({est}): ")
    assert not any("\x1b" in line or "\u202e" in line or line.startswith("slameval: forged") for line in out)


def test_file_names_are_shown_in_errors_warnings_and_info(tmp_path, synthetic, capsys):
    name = str(tmp_path / "e\x1b[2J\nslameval: ok.txt")
    shown = str(tmp_path / r"e\x1b[2J\nslameval: ok.txt")
    assert main(["ape", synthetic("tum_groundtruth.txt"), name]) == 2
    assert lines_of(capsys) == ([], [f"slameval: error: {shown}: no such file"])
    rows = Path(synthetic("tum_estimate.txt")).read_text().splitlines()
    data = [r for r in rows if not r.startswith("#")]
    Path(name).write_text("\n".join([data[0], data[0], *data[1:]]) + "\n")  # a repeated stamp: a warning
    assert main(["info", name]) == 0
    out, _ = lines_of(capsys)
    assert out[0] == f"{shown} (TUM): 201 poses"
    assert main(["ape", synthetic("tum_groundtruth.txt"), name, "--label", "e"]) == 0
    _, err = lines_of(capsys)
    assert err == [f"slameval: warning: {shown}:2: 1 pose(s) repeat the timestamp before; kept (--duplicates first "
                   "or last keeps one of each stamp)"]


def test_kitti_shows_label_and_paths(synthetic, capsys):
    gt, est = synthetic("kitti_groundtruth.txt"), synthetic("kitti_estimate.txt")
    assert main(["kitti", gt, est, "--lengths", "10", "--label", HOSTILE]) == 0
    out, _ = lines_of(capsys)
    assert out[1] == f"no alignment (as the devkit); label {SHOWN}"


def test_a_gate_line_shows_the_label(synthetic, capsys):
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    assert main(["ape", gt, est, "--label", HOSTILE, "--min-coverage", "99.5", "-q"]) == 1
    _, err = lines_of(capsys)
    assert err == [f"slameval: {SHOWN} ({est}) covers 98.99 % of the reference's time, below --min-coverage 99.5 %"]


# --------------------------------------------------------------------------- 15: tables, pages, XML


@pytest.fixture
def saved(tmp_path, synthetic, capsys) -> str:
    path = str(tmp_path / "r.json")
    assert main(["ape", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), "--label", HOSTILE,
                 "--save-results", path, "-q"]) == 0
    capsys.readouterr()
    return path


def test_table_formats_show_the_label(saved, capsys):
    assert main(["table", saved]) == 0
    md, _ = lines_of(capsys)
    assert md[2].startswith(r"| a\u202eb&lt;img src=x onerror=alert(1)>\x1b[31m\nslameval: forged | ape ")
    assert main(["table", saved, "--format", "csv"]) == 0
    rows = list(csv.reader(io.StringIO(capsys.readouterr().out)))
    assert len(rows) == 2 and rows[1][0] == SHOWN
    assert main(["table", saved, "--format", "latex"]) == 0
    tex, _ = lines_of(capsys)
    row = next(line for line in tex if line.startswith("a"))
    assert row.startswith(r"a\textbackslash{}u202eb\textless{}img src=x onerror=alert(1)\textgreater{}"
                          r"\textbackslash{}x1b{[}31m\textbackslash{}nslameval: forged & ape & ")


def test_the_report_and_its_script_data_show_the_label(tmp_path, synthetic, capsys):
    page = tmp_path / "r.html"
    assert main(["ape", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), "--label", HOSTILE,
                 "--report", str(page), "-q"]) == 0
    html = page.read_text(encoding="utf-8")
    assert "\u202e" not in html and "\x1b" not in html and "&#x202E;" not in html and "<img src=x" not in html
    assert r"a\u202eb&lt;img src=x onerror=alert(1)&gt;\x1b[31m\nslameval: forged" in html
    data = json.loads(re.search(r'<script type="application/json" id="slameval-data">(.*?)</script>', html)[1])
    assert [e["label"] for e in data["estimates"]] == [SHOWN]  # what the script sets as text
    raw = json.loads(re.search(r'<script type="application/json" id="slameval-json">(.*?)</script>', html)[1])
    assert raw["est"]["label"] == HOSTILE  # the --json object is the data, exactly


def test_bench_names_in_markdown_html_and_junit(tmp_path, synthetic, capsys):
    cfg = tmp_path / "b.yaml"
    cfg.write_text(f"sequences:\n  '<script>alert(1)</script>': {synthetic('tum_groundtruth.txt')}\n"
                   f"algorithms:\n  '<img src=x onerror=alert(2)>': {synthetic('tum_estimate.txt')}\n"
                   "metrics: [ape]\n", encoding="utf-8")
    page, junit = tmp_path / "b.html", tmp_path / "j.xml"
    assert main(["bench", str(cfg), "--no-record", "-q", "--report", str(page), "--junit", str(junit)]) == 0
    md, _ = lines_of(capsys)
    assert md[2:5] == ["| algorithm                       | &lt;script>alert(1)&lt;/script> |",
                       "|---------------------------------|---------------------------------|",
                       "| &lt;img src=x onerror=alert(2)> | 11.75 [99 %]                    |"]
    html = page.read_text(encoding="utf-8")
    assert "<script>" not in html and "<img src=x" not in html and "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert 'classname="&lt;img src=x onerror=alert(2)&gt;.&lt;script&gt;alert(1)&lt;/script&gt;.0"' in \
        junit.read_text(encoding="utf-8")


def test_compare_heading_shows_the_names(saved, capsys):
    assert main(["compare", saved, saved]) == 0
    out, _ = lines_of(capsys)
    assert out[:2] == [rf"baseline: {saved} (ape of a\u202eb&lt;img src=x onerror=alert(1)>\x1b[31m\nslameval: "
                       "forged on tum_groundtruth.txt)",
                       rf"current:  {saved} (ape of a\u202eb&lt;img src=x onerror=alert(1)>\x1b[31m\nslameval: "
                       "forged on tum_groundtruth.txt)"]


# --------------------------------------------------------------------------- 15 and 12: figures


def _texts(fig) -> list[str]:
    """Every text matplotlib draws in ``fig``: titles, legends, tick labels (made by drawing)."""
    from matplotlib.text import Text

    fig.savefig(io.BytesIO(), format="png")
    return [t.get_text() for t in fig.findobj(Text) if t.get_text() and t.get_visible()]


def test_figures_draw_labels_shown_and_cut(tmp_path, synthetic):
    pytest.importorskip("matplotlib")
    from slameval.formats import read_trajectory
    from slameval.metrics.absolute import ape
    from slameval.output.figures import plot_results

    ref, est = read_trajectory(synthetic("tum_groundtruth.txt")), read_trajectory(synthetic("tum_estimate.txt"))
    est_info = {"path": synthetic("tum_estimate.txt"), "format": "tum", "n": len(est)}
    results = [(ape(ref, est), dict(est_info, label=HOSTILE + "L" * 100_000)),
               (ape(ref, est), dict(est_info, label="$\\frac{1}{0}$"))]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fig = plot_results(results, str(tmp_path / "f.png"))
        texts = _texts(fig)
    assert [str(w.message) for w in caught] == []  # the layout holds: no "constrained_layout not applied"
    cut = figure_text(HOSTILE + "L" * 100_000)
    assert cut == SHOWN[:39] + "\u2026" and cut in texts
    assert r"\$\frac{1}{0}\$" in texts  # drawn as written, not as (failing) mathtext
    assert max(map(len, texts)) < 200 and not any("\x1b" in t or "\u202e" in t for t in texts)


def test_table_plot_draws_long_labels_cut(tmp_path, synthetic, capsys):
    pytest.importorskip("matplotlib")
    from slameval.runs.result_files import load_result
    from slameval.runs.saved_tables import table_figure

    path = str(tmp_path / "r.json")
    label = "L" * 100_000
    assert main(["ape", synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt"), "--label", label,
                 "--save-results", path, "-q"]) == 0
    fig = table_figure([load_result(path)], [])
    texts = _texts(fig)
    assert texts.count("L" * 39 + "\u2026") == 3  # the curves' legend, the box's tick, the histogram's legend
    assert max(map(len, texts)) == 40
    assert main(["table", path, "--plot", str(tmp_path / "t.png")]) == 0
    assert (tmp_path / "t.png").stat().st_size > 0


# --------------------------------------------------------------------------- 16: messages


@pytest.mark.parametrize("argv, flag, command", [
    (["ape", "BAG", "BAG", "--ref-topic", "groundtruth", "--est-topic", ""], "--est-topic", "ape"),
    (["ape", "BAG", "BAG", "--ref-topic", "", "--est-topic", "estimate"], "--ref-topic", "ape"),
    (["info", "BAG", "--topic", ""], "--topic", "info"),
    (["convert", "BAG", "OUT", "--topic", ""], "--topic", "convert"),
])
def test_an_empty_topic_is_said_so(synthetic, tmp_path, capsys, argv, flag, command):
    bag = synthetic("poses.bag")
    argv = [bag if a == "BAG" else str(tmp_path / "o.txt") if a == "OUT" else a for a in argv]
    assert main(argv) == 2
    assert lines_of(capsys) == ([], [f"slameval: error: {flag} is empty; name one of the bag's topics (slameval info "
                                     "FILE --topics lists them)"])


@pytest.mark.skipif(not os.path.exists("/dev/null"), reason="no /dev/null")
def test_a_device_or_folder_as_transform_or_results_file_is_named(synthetic, tmp_path, capsys):
    gt = synthetic("tum_groundtruth.txt")
    out = str(tmp_path / "o.txt")
    for path, kind in (("/dev/null", "a character device"), (str(tmp_path), "a directory")):
        assert main(["convert", gt, out, "--transform-left", path]) == 2
        assert lines_of(capsys) == ([], [f"slameval: error: {path}: is {kind}, not a transform file"])
        assert main(["compare", path, gt]) == 2
        assert lines_of(capsys) == ([], [f"slameval: error: {path}: is {kind}, not a results file"])
    fifo = str(tmp_path / "fifo")
    os.mkfifo(fifo)
    assert main(["compare", fifo, gt]) == 2
    assert lines_of(capsys) == ([], [f"slameval: error: {fifo}: is a FIFO (named pipe), not a results file"])
    assert main(["compare", str(tmp_path / "missing.json"), gt]) == 2
    assert lines_of(capsys)[1] == [f"slameval: error: {tmp_path / 'missing.json'}: no such results file (or give a "
                                   "history entry as @ID, @-1 for the latest)"]


@pytest.mark.parametrize("timeout", ["1e-300", "0.5"])
def test_an_absurdly_small_scheduler_timeout_is_refused_with_its_bound(tmp_path, synthetic, capsys, timeout):
    cfg = tmp_path / "b.yaml"
    cfg.write_text(f"sequences: {{s: {synthetic('tum_groundtruth.txt')}}}\n"
                   f"algorithms: {{a: {synthetic('tum_estimate.txt')}}}\nmetrics: [ape]\n")
    assert main(["bench", str(cfg), "--no-record", "-q", "--scheduler", "tcp://127.0.0.1:9",
                 "--scheduler-timeout", timeout]) == 2
    assert lines_of(capsys) == ([], [f"slameval: error: --scheduler-timeout must be at least 1 s (less cannot tell a "
                                     f"scheduler that answers from one that does not), got {float(timeout):g}"])


def _with_comments(lines: list[str], rows: list[int], comment: str) -> str:
    data = [i for i, line in enumerate(lines) if line.strip() and not line.startswith("#")]
    out = list(lines)
    for r in rows:
        out[data[r]] += comment
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("fixture, fmt", [("tum_estimate.txt", "tum"), ("kitti_estimate.txt", "kitti"),
                                          ("euroc_groundtruth.csv", "euroc")])
@pytest.mark.parametrize("rows", [[0], [5], [0, 1, 7]], ids=["first", "later", "several"])
@pytest.mark.parametrize("comment", [" # keyframe", "\t# x", "# y", " % matlab"])
def test_a_comment_after_the_numbers_is_one_on_every_row(tmp_path, synthetic, capsys, fixture, fmt, rows, comment):
    source = synthetic(fixture)
    lines = Path(source).read_text().splitlines()
    path = tmp_path / ("c.csv" if fmt == "euroc" else "c.txt")
    path.write_text(_with_comments(lines, rows, comment))
    expected = read_trajectory(source, fmt)
    got = read_trajectory(str(path), fmt)
    assert np.array_equal(got.positions, expected.positions)
    assert np.array_equal(got.orientations_xyzw, expected.orientations_xyzw)
    assert (got.stamps_ns is None and expected.stamps_ns is None) or np.array_equal(got.stamps_ns, expected.stamps_ns)
    if fmt != "kitti":  # a KITTI file is told by its 12 columns: detected as TUM 12 would be too
        assert main(["info", str(path)]) == 0  # the format told from the first row, its comment aside
        assert lines_of(capsys)[0][0] == f"{path} ({ {'tum': 'TUM', 'euroc': 'EuRoC CSV'}[fmt]}): {len(expected)} poses"


def test_a_comment_on_the_first_row_of_a_large_file(tmp_path):
    """Files of 4 MiB and more go to the pyarrow reader first, which declines a comment."""
    ref, _, _ = make_pair(3000, seed=1, ref_rate_hz=200.0)
    plain = tmp_path / "plain.txt"
    write_trajectory(str(plain), ref, "tum")
    lines = plain.read_text().splitlines()
    assert plain.stat().st_size >= 4 << 20
    commented = tmp_path / "commented.txt"
    commented.write_text(_with_comments(lines, [0, 1000], " # first"))
    expected, got = read_trajectory(str(plain), "tum"), read_trajectory(str(commented), "tum")
    assert np.array_equal(got.stamps_ns, expected.stamps_ns) and np.array_equal(got.positions, expected.positions)


def test_a_comma_before_the_comment_is_still_an_empty_column(tmp_path, synthetic, capsys):
    lines = Path(synthetic("euroc_groundtruth.csv")).read_text().splitlines()
    path = tmp_path / "c.csv"
    path.write_text(_with_comments(lines, [3], ", # c"))
    assert main(["info", str(path)]) == 2
    n = len(lines[next(i for i, line in enumerate(lines) if not line.startswith("#"))].split(","))
    line = [i for i, x in enumerate(lines, 1) if x.strip() and not x.startswith("#")][3]
    assert lines_of(capsys)[1] == [f"slameval: error: {path}:{line}: column {n + 1} is empty (a comma at the end of "
                                   f"the line): a EuRoC CSV row has 8 or 11 or 14 or 17 numbers"]


class _ShortWrites:
    """A stream's bytes buffer that takes at most 7 bytes per write, as a pipe may."""

    def __init__(self):
        self.got = bytearray()

    def write(self, data) -> int:
        self.got += bytes(data[:7])
        return min(len(data), 7)


def test_standard_output_writes_all_of_a_cut_short_write():
    from slameval.formats.output_paths import _write_std

    class Stream:
        encoding, errors = "utf-8", "strict"
        buffer = _ShortWrites()

        def flush(self) -> None:
            pass

    stream = Stream()
    _write_std(stream, "1.0 2.0 é\n" * 5)
    assert bytes(stream.buffer.got) == ("1.0 2.0 é\n" * 5).encode()


@pytest.mark.skipif(not SLAMEVAL.exists() or not sys.platform.startswith("linux"),
                    reason="the console script as a process")
def test_convert_to_a_pipe_closed_early_ends_quietly(tmp_path):
    """``slameval convert big.txt - | head -1``: exit 0, nothing on stderr (not "wrote 200000
    poses", which the reader never got), as every command whose pipe closes early."""
    ref, _, _ = make_pair(1000, seed=2)
    big = tmp_path / "big.txt"
    write_trajectory(str(big), ref, "tum")
    env = {k: v for k, v in os.environ.items() if k != "SLAMEVAL_DEBUG"}
    p = subprocess.Popen([str(SLAMEVAL), "convert", str(big), "-"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, env=env)
    assert p.stdout is not None
    first = p.stdout.readline()
    p.stdout.close()
    _, err = p.communicate(timeout=60)
    assert first == Path(big).read_text().splitlines(keepends=True)[0]
    assert (p.returncode, err) == (0, "")
    r = subprocess.run([str(SLAMEVAL), "convert", str(big), "-"], capture_output=True, text=True, env=env, timeout=60)
    assert (r.returncode, r.stdout, r.stderr) == (0, big.read_text(), f"wrote the standard output: {len(ref)} poses "
                                                                      "as tum\n")
