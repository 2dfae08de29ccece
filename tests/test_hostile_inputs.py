"""Hostile inputs (issue 15, points 5 and 6): configs built to exhaust memory or the stack
(alias bombs, deep nesting, huge numbers, a hundred million trials) are refused at once with
exit 2 and the line; NaN and infinity are refused everywhere in a config; every option
value of bench, history and compare is checked; names and labels cannot break or disguise
the tables and pages written from them (bidi controls, | and newlines, formula cells)."""

from __future__ import annotations

import csv
import io
import os
import re
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET

import pytest

from slameval.cli import main
from slameval.runs import ConfigErrors, load_config

TIMEOUT = 60  # seconds a refused bomb may take at the very most (it takes well under one)


def write(path, text: str) -> str:
    path.write_text(textwrap.dedent(text).lstrip("\n"), encoding="utf-8")
    return str(path)


def run_cli(argv: list[str]) -> subprocess.CompletedProcess:
    """The command line in a fresh process, bounded by TIMEOUT (a hang fails the test)."""
    code = f"import sys; from slameval.cli import main; sys.exit(main({argv!r}))"
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=TIMEOUT)


@pytest.fixture
def tum(synthetic):
    return {"gt": synthetic("tum_groundtruth.txt"), "est": synthetic("tum_estimate.txt")}


@pytest.fixture
def base(tum) -> str:
    """The body of a small valid config (one sequence, one algorithm, ape)."""
    return (f"sequences: {{s1: {tum['gt']}}}\n"
            f"algorithms: {{a: {tum['est']}}}\n"
            "metrics: {ape: {}}\n")


def error_of(capsys) -> str:
    err = capsys.readouterr().err
    assert "internal error" not in err and "Traceback" not in err
    return err


# --------------------------------------------------------------------------- F12: bombs


def billion_laughs(levels: int = 9) -> str:
    lines = ["lol0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for i in range(1, levels + 1):
        lines.append(f"lol{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    return "\n".join(lines) + "\n"


def test_billion_laughs_refused_before_expansion(tmp_path, base):
    # under an unknown key: the bomb must not be built just to be reported as unknown
    cfg = write(tmp_path / "laughs.yaml", base + "extra:\n" + textwrap.indent(billion_laughs(), "  "))
    p = run_cli(["bench", cfg, "--no-record", "-q"])
    assert p.returncode == 2, p.stderr
    assert "aliases expand the config by more than 100000 values" in p.stderr
    assert re.search(r"laughs\.yaml:\d+: ", p.stderr) and "Traceback" not in p.stderr


def test_recursive_alias_and_alias_depth_refused(tmp_path, base, capsys):
    cfg = write(tmp_path / "rec.yaml", base + "labels: &l {x: *l}\n")
    assert main(["bench", cfg, "--no-record", "-q"]) == 2
    assert "rec.yaml:4: the alias *l is inside its own anchor" in error_of(capsys)
    # each anchor 40 levels deep, holding the one before: shallow as written, deep once expanded
    chain = "".join(f"k{i}: &d{i} " + "[" * 40 + (f"*d{i - 1}" if i else "1") + "]" * 40 + "\n" for i in range(3))
    cfg = write(tmp_path / "chain.yaml", base + chain)
    assert main(["bench", cfg, "--no-record", "-q"]) == 2
    assert "chain.yaml:5: nested deeper than 64 levels (through the alias *d0)" in error_of(capsys)


def test_anchors_and_merge_keys_still_work(tmp_path, tum):
    cfg = write(tmp_path / "merge.yaml", f"""
        sequences: {{s1: {tum['gt']}}}
        algorithms: {{a: {tum['est']}}}
        metrics:
          ape: &common {{align: se3}}
          rpe: {{<<: *common, delta: 2}}
          rel: {{<<: [*common], align: posyaw}}
        labels: {{robot: &r r2, copy: *r}}
    """)
    c = load_config(cfg)
    by_name = {m.name: m.options_json for m in c.metrics}
    assert by_name["ape"]["align"]["method"] == "se3" and by_name["rpe"]["align"]["method"] == "se3"
    assert by_name["rel"]["align"]["method"] == "posyaw"  # the mapping's own key wins over the merged one
    assert c.labels == {"robot": "r2", "copy": "r2"}


@pytest.mark.parametrize("kind", ["flow", "block"])
def test_deep_yaml_nesting_refused_with_line(tmp_path, base, capsys, kind):
    if kind == "flow":
        tail = "title: " + "[" * 50_000 + "]" * 50_000 + "\n"
        line = 4
    else:
        tail = "labels:\n" + "".join(" " * (i + 1) + f"k{i}:\n" for i in range(80)) + " " * 81 + "x\n"
        line = 4 + 64 - 1
    cfg = write(tmp_path / "deep.yaml", base + tail)
    assert main(["bench", cfg, "--no-record", "-q"]) == 2
    assert f"deep.yaml:{line}: nested deeper than 64 levels" in error_of(capsys)


def test_deep_toml_nesting_refused(tmp_path, capsys):
    cfg = write(tmp_path / "deep.toml", "title = 'x'\nlabels = " + "[" * 50_000 + "]" * 50_000 + "\n")
    assert main(["bench", cfg, "--no-record", "-q"]) == 2
    assert "deep.toml:2: invalid TOML: nested deeper than 64 levels" in error_of(capsys)
    # a dotted key of 50,000 parts (the parser would take minutes and gigabytes)
    cfg = write(tmp_path / "dotted.toml", "title = 'x'\n" + ".".join(["a"] * 50_000) + " = 1\n")
    p = run_cli(["bench", cfg, "--no-record", "-q"])
    assert p.returncode == 2 and "dotted.toml:2: invalid TOML: a key of more than 64 parts" in p.stderr
    # brackets inside strings and comments are not nesting
    cfg = write(tmp_path / "strings.toml", "title = '" + "[" * 100 + "' # " + "{" * 100 + "\n"
                + 'x = """\n' + "[" * 100 + '\n"""\n')
    assert main(["bench", cfg, "--no-record", "-q"]) == 2
    assert "nested deeper" not in error_of(capsys)


@pytest.mark.parametrize("digits", [31, 5000])
def test_huge_numbers_refused_with_key_and_line(tmp_path, base, capsys, digits):
    cfg = write(tmp_path / "big.yaml", base + f"sync: {{max_dt: {'9' * digits}}}\n")
    assert main(["bench", cfg, "--no-record", "-q"]) == 2
    assert "big.yaml:4: sync.max_dt: a number of more than 30 digits" in error_of(capsys)
    cfg = write(tmp_path / "big.toml", f"title = 'x'\n[sync]\nmax_dt = {'9' * digits}\n")
    assert main(["bench", cfg, "--no-record", "-q"]) == 2
    assert "big.toml:3: invalid TOML: a number of more than 30 digits" in error_of(capsys)


def test_hundred_million_trials_refused_at_once(tmp_path, tum):
    cfg = write(tmp_path / "trials.yaml", f"""
        sequences: {{s1: {tum['gt']}}}
        algorithms:
          a: {{estimate: "runs/{{sequence}}_{{trial}}.txt", trials: 100000000}}
        metrics: {{ape: {{}}, rpe: {{}}}}
    """)
    p = run_cli(["bench", cfg, "--no-record", "-q"])
    assert p.returncode == 2, p.stderr
    assert "trials.yaml:3: algorithms.a.trials: the benchmark would make 200000000 runs" in p.stderr
    assert "more than the limit of 100000" in p.stderr and "--max-runs" in p.stderr


def test_max_runs_raises_the_limit(tmp_path, tum, capsys):
    (tmp_path / "runs").mkdir()
    os.symlink(tum["est"], tmp_path / "runs" / "s1_0.txt")
    cfg = write(tmp_path / "b.yaml", f"""
        sequences: {{s1: {tum['gt']}}}
        algorithms:
          a: {{estimate: "runs/{{sequence}}_{{trial}}.txt", trials: 1}}
          b: {{estimate: "{tum['est']}"}}
        metrics: {{ape: {{}}, rpe: {{}}}}
    """)
    assert main(["bench", cfg, "--no-record", "-q", "--max-runs", "3"]) == 2
    assert "the benchmark would make 4 runs" in error_of(capsys)
    assert main(["bench", cfg, "--no-record", "-q", "--max-runs", "4"]) == 0
    assert "4 runs, 4 ok" in capsys.readouterr().out
    with pytest.raises(ConfigErrors):
        load_config(cfg, max_runs=3)
    assert load_config(cfg, max_runs=4).n_runs == 4


# --------------------------------------------------------------------------- F13: NaN, infinity


@pytest.mark.parametrize("value", [".nan", ".inf", "-.Inf"])
@pytest.mark.parametrize("where", ["top", "sequence", "algorithm", "label"])
def test_non_finite_values_refused_with_key_and_line(tmp_path, tum, capsys, value, where):
    seq = f"{{groundtruth: {tum['gt']}, sync: {{max_dt: {value}}}}}" if where == "sequence" else tum["gt"]
    alg = f"{{estimate: {tum['est']}, sync: {{max_dt: {value}}}}}" if where == "algorithm" else tum["est"]
    cfg = write(tmp_path / "nan.yaml", f"""
        sequences:
          s1: {seq}
        algorithms:
          a: {alg}
        metrics: {{ape: {{}}}}
        sync: {{max_dt: {value if where == "top" else 0.01}}}
        labels: {{x: {value if where == "label" else 1}}}
    """)
    assert main(["bench", cfg, "--no-record", "-q"]) == 2
    err = error_of(capsys)
    expected = {"top": "nan.yaml:6: sync.max_dt", "sequence": "nan.yaml:2: sequences.s1.sync.max_dt",
                "algorithm": "nan.yaml:4: algorithms.a.sync.max_dt", "label": "nan.yaml:7: labels.x"}[where]
    assert f"{expected}: must be a finite number" in err


def test_non_finite_toml_refused_with_key(tmp_path, tum, capsys):
    cfg = write(tmp_path / "nan.toml", f"""
        [sequences.s1]
        groundtruth = "{tum['gt']}"
        sync = {{max_dt = nan}}
        [algorithms]
        a = "{tum['est']}"
        [metrics.ape]
    """)
    assert main(["bench", cfg, "--no-record", "-q"]) == 2
    assert "nan.toml: sequences.s1.sync.max_dt: must be a finite number, got nan" in error_of(capsys)


def test_unreadable_yaml_values_and_control_characters_exit_2(tmp_path, base, capsys):
    cfg = write(tmp_path / "tags.yaml", base + "title: !custom x\nroot: 2020-13-45\n")
    assert main(["bench", cfg, "--no-record", "-q"]) == 2
    err = error_of(capsys)
    assert "tags.yaml:4: title: cannot read 'x': unknown tag !custom" in err
    assert "tags.yaml:5: root: cannot read '2020-13-45'" in err
    cfg = write(tmp_path / "ctl.yaml", base + 'labels: {x: "red\\x1b[31m", y: "\\ud800"}\n')
    assert main(["bench", cfg, "--no-record", "-q"]) == 2
    err = error_of(capsys)
    assert "ctl.yaml:4: labels.x: the text 'red\\x1b[31m' holds a control character (U+001B)" in err
    assert "labels.y: the text '\\ud800' holds a lone surrogate (U+D800)" in err


# --------------------------------------------------------------------------- F16: option values


@pytest.mark.parametrize("argv, message", [
    (["--digits", "-5"], "--digits must be 1..17"),
    (["--digits", "0"], "--digits must be 1..17"),
    (["--digits", "18"], "--digits must be 1..17"),
    (["--jobs", "0"], "--jobs must be at least 1"),
    (["--max-runs", "0"], "--max-runs must be at least 1"),
    (["--scheduler-timeout", "nan"], "--scheduler-timeout must be a finite number > 0"),
    (["--scheduler-timeout", "0"], "--scheduler-timeout must be a finite number > 0"),
    (["--scheduler", "nohost"], "--scheduler takes tcp://HOST:PORT"),
    (["--scheduler", "tcp://h:99999"], "--scheduler takes tcp://HOST:PORT"),
    (["--scheduler", "local:0"], "--scheduler local:N takes a number of workers from 1 to"),
    (["--fail-if", "ape.rmse > 1e999"], "the threshold must be a finite number"),
])
def test_bench_option_values_exit_2(tmp_path, base, capsys, argv, message):
    cfg = write(tmp_path / "b.yaml", base)
    assert main(["bench", cfg, "--no-record", "-q", *argv]) == 2
    assert message in error_of(capsys)


@pytest.fixture
def recorded(tmp_path, base):
    """A history with one entry, and its results file."""
    cfg = write(tmp_path / "b.yaml", base)
    db, res = str(tmp_path / "h.db"), str(tmp_path / "r.json")
    assert main(["bench", cfg, "-q", "--db", db, "-o", res]) == 0
    return db, res


@pytest.mark.parametrize("argv, message", [
    (["history", "--digits", "-5"], "--digits must be 1..17"),
    (["history", "--list", "--limit", "0"], "--limit must be at least 1"),
    (["history", "--metric", "ape.nosuchvalue"], "no recorded ape result has a number for 'nosuchvalue'"),
    (["compare", "@-1", "@-1", "--digits", "-5"], "--digits must be 1..17"),
    (["compare", "@-1", "@-1", "--rel-tol", "nan"], "--rel-tol must be a finite number >= 0"),
    (["compare", "@-1", "@-1", "--abs-tol", "inf"], "--abs-tol must be a finite number >= 0"),
    (["compare", "@-1", "@-1", "--abs-tol", "-1"], "--abs-tol must be a finite number >= 0"),
    (["compare", "@-1", "RES", "--value", "nosuchvalue"], "--value nosuchvalue: no run of either results has"),
])
def test_history_and_compare_option_values_exit_2(recorded, capsys, argv, message):
    db, res = recorded
    capsys.readouterr()
    argv = [res if a == "RES" else a for a in argv]
    assert main([*argv, "--db", db]) == 2
    assert message in error_of(capsys)


def test_kitti_huge_step_exit_2_with_an_integer_bound(synthetic, capsys):
    gt, est = synthetic("kitti_groundtruth.txt"), synthetic("kitti_estimate.txt")
    assert main(["kitti", gt, est, "--lengths", "1", "--step", "99999999999999999999"]) == 2
    err = error_of(capsys)
    assert "--step must be at most 4611686018427387904, got 99999999999999999999" in err
    assert "e+18" not in err


# --------------------------------------------------------------------------- F18: escaping


@pytest.fixture
def hostile(tmp_path, tum):
    """A benchmark whose names and labels hold a right-to-left override, | and newlines, and
    begin like spreadsheet formulas."""
    return write(tmp_path / "hostile.yaml", f"""
        title: "Title | with\\nnewline"
        sequences:
          "=HYPERLINK(1)": {{groundtruth: {tum['gt']}, label: "fr2\\u202Etxt.exe|x\\ny"}}
        algorithms:
          "@cmd": {{estimate: {tum['est']}, label: "[draft] a|b\\r\\nc"}}
          "-2+3": {{estimate: {tum['est']}}}
          "+plus": {{estimate: {tum['est']}}}
        metrics: {{ape: {{}}}}
    """)


def md_cells(line: str) -> list[str]:
    """The cells of a Markdown table row, split at the pipes that are not escaped."""
    cells, cur, i = [], "", 0
    body = line.strip()[1:-1]
    while i < len(body):
        c = body[i]
        if c == "\\" and i + 1 < len(body):
            cur += body[i:i + 2]
            i += 2
            continue
        if c == "|":
            cells.append(cur)
            cur = ""
        else:
            cur += c
        i += 1
    return cells + [cur]


def test_bidi_control_shown_in_html_tex_and_markdown(tmp_path, hostile, capsys):
    """Shown as \\u202e, not obeyed: a numeric character reference (&#x202E;) would be applied
    by the browser and by a Markdown renderer."""
    html, tex = tmp_path / "r.html", tmp_path / "t.tex"
    assert main(["bench", hostile, "--no-record", "-q", "--report", str(html), "-o", str(tex)]) == 0
    page, table = html.read_text(encoding="utf-8"), tex.read_text(encoding="utf-8")
    assert "\u202e" not in page and "&#x202E;" not in page and r"fr2\u202etxt.exe" in page
    assert "\u202e" not in table and r"fr2\textbackslash{}u202etxt.exe" in table
    md = capsys.readouterr().out  # the Markdown on stdout
    assert "\u202e" not in md and "&#x202E;" not in md and r"fr2\u202etxt.exe" in md


def test_pipe_and_newline_in_markdown_and_tex_cells(tmp_path, hostile, capsys):
    tex = tmp_path / "t.tex"
    assert main(["bench", hostile, "--no-record", "-q", "-o", str(tex)]) == 0
    md = capsys.readouterr().out
    assert "## Title | with\\nnewline\n" in md  # the newline shown as \n
    rows = [ln for ln in md.splitlines() if ln.startswith("|")]
    assert len(rows) == 2 + 3  # header, rule, three algorithms: no row broken by a newline
    assert {len(md_cells(r)) for r in rows} == {2}  # no cell split by a |
    assert r"fr2\u202etxt.exe\|x\ny" in rows[0] and r"[draft] a\|b\r\nc" in md
    body = tex.read_text(encoding="utf-8")
    start, end = body.index(r"\midrule"), body.index(r"\bottomrule")
    lines = body[start:end].splitlines()[1:]
    assert len(lines) == 3 and all(ln.endswith(r" \\") and ln.count(" & ") == 1 for ln in lines)
    # [ not read as the optional argument of \\; the CR LF shown
    assert r"{[}draft{]} a\textbar{}b\textbackslash{}r\textbackslash{}nc & " in body
    assert "|" not in body.replace(r"\textbar{}", "")


def test_csv_formula_cells_prefixed_and_numbers_untouched(tmp_path, hostile, capsys):
    out = tmp_path / "t.csv"
    db = str(tmp_path / "h.db")
    assert main(["bench", hostile, "-q", "--db", db, "-o", str(out), "--label=-k=@v"]) == 0
    rows = list(csv.DictReader(io.StringIO(out.read_text(encoding="utf-8"))))
    assert {r["algorithm"] for r in rows} == {"'@cmd", "'-2+3", "'+plus"}
    assert {r["sequence"] for r in rows} == {"'=HYPERLINK(1)"}
    assert all(float(r["mean"]) > 0 and float(r["std"]) == 0 for r in rows)
    capsys.readouterr()
    # the history's CSV: text cells prefixed, numbers (also negative ones) as they are
    assert main(["history", "--db", db, "--format", "csv"]) == 0
    hist = list(csv.reader(io.StringIO(capsys.readouterr().out)))
    algorithms = {r[3] for r in hist[1:]}
    assert algorithms == {"'@cmd", "'-2+3", "'+plus"} and {r[2] for r in hist[1:]} == {"'-k=@v"}
    from slameval.output.markup import csv_text

    assert [csv_text(s) for s in ("-0.5", "+1e-05", "-", "-inf", "12", "name")] == \
        ["-0.5", "+1e-05", "-", "-inf", "12", "name"]
    assert [csv_text(s) for s in ("=1+1", "-1+1", "@SUM(A1)", "\tx", "\rx")] == \
        ["'=1+1", "'-1+1", "'@SUM(A1)", "\\tx", "\\rx"]  # a tab or CR shown: no formula


def test_junit_xml_is_well_formed_whatever_the_text():
    from slameval.runs.gates import junit_xml

    run = {"algorithm": "a\u202e", "sequence": "s\x01", "trial": "0", "metric": "ape", "status": "failed",
           "error": "bad \x00 byte <&>"}
    text = junit_xml([], [run])
    assert "\u202e" not in text and r"a\u202e.s\x01.0" in text
    case = ET.fromstring(text).find(".//testcase")
    assert case is not None and case.get("classname") == r"a\u202e.s\x01.0"
    error = case.find("error")
    assert error is not None and error.get("message") == "bad \\x00 byte <&>"


@pytest.mark.parametrize(("text", "message"), [
    ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ('{"format": ' + "9" * 5000 + "}", "an integer of 5000 digits"),
])
def test_compare_refuses_results_files_that_are_bombs(tmp_path, capsys, text, message):
    path = write(tmp_path / "bomb.json", text)
    assert main(["compare", path, path]) == 2
    assert error_of(capsys) == f"slameval: error: {path}: not a slameval bench results file: {message}\n"
