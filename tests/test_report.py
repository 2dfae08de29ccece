"""The HTML report (--report): its content checked as text, then in a real headless Chromium
driven by Playwright: it loads with no console error and no network request, shows the
--json numbers, answers hover with the pose's stamp and error, and renders hostile file names
as text. Browser tests skip when Chromium or Playwright is missing, except in CI (CI=true),
where they fail."""

from __future__ import annotations

import base64
import hashlib
import json
import os
import re
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from slameval import ape
from slameval.core.associate import SyncOptions
from slameval.core.timestamps import ns_to_seconds_text
from slameval.formats import read_trajectory
from slameval.output.report import json_object, render_report, write_report
from slameval.synthetic import make_pair

CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
XSS_DIR = "<script>alert(1)<"  # with the file inside: the path reads <script>alert(1)</script>.txt
XSS_FILE = "<img src=x onerror=alert(1)>.txt"


# --------------------------------------------------------------------------- helpers


def run_cli(*args) -> subprocess.CompletedProcess:
    code = "import sys; from slameval.cli import main; sys.exit(main())"
    r = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r


def resolve(obj, path: str):
    """The value at a JSON path such as ``results[1].alignment.rotation[0][2]``."""
    for name, index in re.findall(r"([^.\[\]]+)|\[(\d+)\]", path):
        obj = obj[int(index)] if index else obj[name]
    return obj


def numeric_paths(obj, path: str = "") -> set[str]:
    out: set[str] = set()
    if isinstance(obj, dict):
        for k, v in obj.items():
            out |= numeric_paths(v, f"{path}.{k}" if path else k)
    elif isinstance(obj, list):
        if not (len(obj) > 64 and all(isinstance(x, (int, float)) for x in obj)):
            for i, v in enumerate(obj):
                out |= numeric_paths(v, f"{path}[{i}]")
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        out.add(path)
    return out


def shown(v) -> str:
    return str(v) if isinstance(v, int) else f"{v:.6g}"


def check_numbers(cells: list, truth: dict) -> int:
    """Every [data-path] cell holds the exact --json number and shows it to 6 digits."""
    assert cells, "no number cell in the page"
    for path, value, text in cells:
        v = resolve(truth, path)
        assert isinstance(v, (int, float)), path
        assert float(value) == v, f"{path}: page {value} != json {v!r}"
        assert text.strip() == shown(v), f"{path}: shows {text!r} for {v!r}"
    missing = numeric_paths(truth) - {c[0] for c in cells}
    assert not missing, f"--json numbers missing from the page: {sorted(missing)[:10]}"
    return len(cells)


def png_size(path) -> tuple[int, int]:
    data = Path(path).read_bytes()[:24]
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def chromium_path() -> str | None:
    for c in (os.environ.get("SLAMEVAL_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium"),
              shutil.which("chromium-browser")):
        if c and os.path.exists(c):
            return c
    return None


def unavailable(message: str):
    if os.environ.get("CI") == "true":
        pytest.fail(f"{message} (required in CI)")
    pytest.skip(message)


# --------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="session")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        unavailable("playwright is not installed (pip install playwright)")
    exe = chromium_path()
    if exe is None:
        unavailable("chromium not found (apt-get install chromium)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS, headless=True)
        yield b
        b.close()


class Page:
    """A report opened offline, with its console messages, page errors, requests and dialogs."""

    def __init__(self, browser, path: Path, width: int = 1400, height: int = 1000):
        self.context = browser.new_context(viewport={"width": width, "height": height}, offline=True)
        self.page = self.context.new_page()
        self.console, self.errors, self.requests, self.dialogs = [], [], [], []
        self.page.on("console", lambda m: self.console.append((m.type, m.text)))
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.on("dialog", lambda d: (self.dialogs.append(d.message), d.dismiss()))
        self.url = path.resolve().as_uri()
        self.page.goto(self.url)
        self.page.wait_for_function("window.slameval && window.slameval.ready === true", timeout=15_000)

    def check_clean(self):
        assert self.errors == [], self.errors
        bad = [m for m in self.console if m[0] in ("error", "warning")]
        assert bad == [], bad
        assert self.requests == [self.url], f"network requests besides the page: {self.requests}"
        assert self.dialogs == []
        assert self.page.evaluate("window.slameval.errors") == []

    def cells(self) -> list:
        return self.page.eval_on_selector_all(
            "[data-path]", "els => els.map(e => [e.dataset.path, e.dataset.value, e.textContent])")

    def hover(self, x: float, y: float) -> dict:
        self.page.mouse.move(x, y)
        self.page.wait_for_function("!document.getElementById('tooltip').hidden", timeout=5000)
        return self.page.evaluate(
            "(() => { const t = document.getElementById('tooltip'); "
            "return Object.assign({text: t.innerText}, t.dataset); })()")

    def first_paint_ms(self):
        return self.page.evaluate("""() => new Promise(done => {
            const got = performance.getEntriesByName('first-contentful-paint');
            if (got.length) return done(got[0].startTime);
            new PerformanceObserver(list => {
              for (const e of list.getEntries()) if (e.name === 'first-contentful-paint') done(e.startTime);
            }).observe({type: 'paint', buffered: true});
            setTimeout(() => done(null), 5000);
        })""")

    def close(self):
        self.context.close()


@pytest.fixture
def open_page(browser):
    pages = []

    def opener(path, **kw):
        p = Page(browser, Path(path), **kw)
        pages.append(p)
        return p

    yield opener
    for p in pages:
        p.close()


@pytest.fixture(scope="module")
def tum_report(synthetic, tmp_path_factory):
    """``slameval ape GT EST --align se3 --json --report`` on the TUM fixtures: (html path, json, result)."""
    out = tmp_path_factory.mktemp("tum") / "report.html"
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    r = run_cli("ape", gt, est, "--align", "se3", "--json", "--report", out)
    res = ape(read_trajectory(gt), read_trajectory(est), align="se3", sync=SyncOptions())
    return out, json.loads(r.stdout), res


# --------------------------------------------------------------------------- the page as text


def test_page_is_self_contained_and_loads_nothing(tum_report):
    path, _, _ = tum_report
    text = path.read_text()
    # nothing but data: URLs and links within the page (#warnings-0, #panel-trajectory)
    assert re.findall(r"""(?:src|href)\s*=\s*["']?(?!data:|#[\w-]+["'])[^"'\s>]""", text) == []
    assert "http://" not in text and "https://" not in text
    csp = re.search(r'http-equiv="Content-Security-Policy" content="([^"]+)"', text).group(1)
    assert "default-src 'none'" in csp
    (script,) = re.findall(r"<script>(.*?)</script>", text, flags=re.S)
    digest = base64.b64encode(hashlib.sha256(script.encode()).digest()).decode()
    assert f"'sha256-{digest}'" in csp, "the script is allowed by its hash, nothing else"
    assert path.stat().st_size < 2_000_000


def test_input_files_are_listed_with_their_sha256(tum_report, synthetic):
    path, _, _ = tum_report
    text = path.read_text()
    for name in ("tum_groundtruth.txt", "tum_estimate.txt"):
        digest = hashlib.sha256(Path(synthetic(name)).read_bytes()).hexdigest()
        assert digest in text
    from slameval import __version__

    assert f'<td id="version">{__version__}</td>' in text
    assert "slameval ape " in text and "--align se3" in text


def test_user_strings_are_escaped_in_the_html():
    ref, est, _ = make_pair(300)
    res = ape(ref, est, align="se3")
    text = render_report([(res, {"path": XSS_FILE, "format": "tum", "n": len(est)})],
                         ref_info={"path": XSS_DIR + "/script>.txt", "format": "tum", "n": len(ref)},
                         argv=["ape", XSS_DIR + "/script>.txt", XSS_FILE])
    assert "<img" not in text
    assert "<script>alert" not in text
    assert "&lt;img src=x onerror=alert(1)&gt;.txt" in text
    assert "&lt;script&gt;alert(1)&lt;/script&gt;.txt" in text
    assert text.count("<script") == 3  # the two data blocks and the renderer


def test_the_commands_own_json_can_be_given():
    ref, est, _ = make_pair(300)
    res = ape(ref, est)
    own = {"results": [dict(res.to_dict(), extra=12.5)]}
    text = render_report([(res, {"path": "e.txt"})], json_obj=own)
    assert 'data-path="results[0].extra" data-value="12.5"' in text


@pytest.fixture(scope="module")
def million(tmp_path_factory) -> Path:
    """The report of a 1M-pose estimate (against 1M reference poses)."""
    ref, est, _ = make_pair(1_000_000, ref_rate_hz=20.0)
    res = ape(ref, est, align="se3")
    out = tmp_path_factory.mktemp("million") / "big.html"
    write_report([(res, {"path": "big.txt", "format": "tum", "n": len(est)})], str(out),
                 ref_info={"path": "gt.txt", "format": "tum", "n": len(ref)}, argv=["ape", "gt.txt", "big.txt"])
    return out


def test_a_million_poses_stay_under_10_mb(million):
    assert million.stat().st_size < 10_000_000


# --------------------------------------------------------------------------- in Chromium


def test_report_in_chromium_matches_json_and_hover(tum_report, open_page, tmp_path):
    path, truth, res = tum_report
    assert truth["stats"]["rmse"] == res.stats.rmse  # the API and the command agree
    p = open_page(path)
    p.check_clean()
    assert p.first_paint_ms() is not None  # it paints (how fast is for the speed scripts)
    n = check_numbers(p.cells(), truth)
    assert n > 40
    page = p.page
    assert page.inner_text("#stats tbody tr th") == "tum_estimate.txt"

    page.locator("#panel-trajectory").scroll_into_view_if_needed()
    stamps = ns_to_seconds_text(res.ref.stamps_ns)
    shown_n = page.evaluate("window.slameval.trajectoryPoint(0, 0).shown")
    assert shown_n == len(res.errors) == 190  # all drawn
    for j in (0, shown_n // 3, shown_n // 2, shown_n - 1):
        pt = page.evaluate(f"window.slameval.trajectoryPoint(0, {j})")
        tip = p.hover(pt["x"], pt["y"])
        assert tip["kind"] == "pose"
        k = int(tip["index"])
        assert abs(k - pt["index"]) < 10 or np.linalg.norm(
            res.est_aligned.positions[k, :2] - res.est_aligned.positions[pt["index"], :2]) < 0.05
        assert tip["stamp"] == stamps[k]
        assert float(tip["value"]) == res.errors[k]
        assert f"stamp {stamps[k]} s" in tip["text"]
        shown_err = float(re.search(r"APE translation \(m\): (\S+)", tip["text"]).group(1))
        assert shown_err == pytest.approx(res.errors[k], rel=1e-5)
        assert f"pose {k} of {len(res.errors)}" in tip["text"]

    page.locator("#panel-errors").scroll_into_view_if_needed()
    pt = page.evaluate("window.slameval.seriesPoint(0, 100)")
    tip = p.hover(pt["x"], pt["y"])
    assert tip["kind"] == "error"
    k = int(tip["index"])
    assert float(tip["value"]) == res.errors[k] and tip["stamp"] == stamps[k]

    shot = tmp_path / "report.png"
    page.screenshot(path=str(shot), full_page=True)
    w, h = png_size(shot)
    assert w == 1400 and h > 1500
    p.check_clean()


def test_projection_pan_zoom_and_reset(tum_report, open_page):
    path, _, _ = tum_report
    p = open_page(path)
    page = p.page
    page.locator("#panel-trajectory").scroll_into_view_if_needed()
    get = "(() => { const t = window.slameval.plots.trajectory; return [t.o.xlabel, t.o.ylabel, t.sx, t.cx]; })()"
    xl, yl, sx0, cx0 = page.evaluate(get)
    assert (xl, yl) == ("x (m)", "y (m)")
    box = page.locator("#panel-trajectory canvas.overlay").bounding_box()
    mx, my = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(mx, my)
    page.mouse.wheel(0, -400)
    page.wait_for_timeout(100)
    _, _, sx1, cxz = page.evaluate(get)
    assert sx1 > sx0 * 1.5, "the wheel zooms in"
    page.mouse.move(mx, my)
    page.mouse.down()
    page.mouse.move(mx + 120, my, steps=4)
    page.mouse.up()
    _, _, _, cx1 = page.evaluate(get)
    assert cx1 == pytest.approx(cxz - 120 / sx1, rel=1e-6, abs=1e-9), "a drag pans"
    page.mouse.dblclick(mx, my)
    page.wait_for_timeout(100)
    _, _, sx2, cx2 = page.evaluate(get)
    assert sx2 == pytest.approx(sx0) and cx2 == pytest.approx(cx0)
    page.click("#panel-trajectory .seg button[data-value='xz']")
    xl, yl, _, _ = page.evaluate(get)
    assert (xl, yl) == ("x (m)", "z (m)")
    p.check_clean()


def test_hostile_file_names_render_as_text(synthetic, tmp_path, open_page):
    d = tmp_path / XSS_DIR
    d.mkdir()
    a = d / "script>.txt"
    b = tmp_path / XSS_FILE
    shutil.copy(synthetic("tum_estimate.txt"), a)
    shutil.copy(synthetic("tum_estimate.txt"), b)
    out = tmp_path / "xss.html"
    r = run_cli("ape", synthetic("tum_groundtruth.txt"), a, b, "--align", "se3", "--json", "--report", out, "-q")
    truth = json.loads(r.stdout)
    p = open_page(out)
    p.check_clean()
    page = p.page
    assert page.evaluate("document.querySelectorAll('img').length") == 0
    assert page.evaluate("document.scripts.length") == 3
    inputs = page.inner_text("#inputs")
    assert str(a) in inputs and str(b) in inputs
    assert str(a).endswith("<script>alert(1)</script>.txt")
    assert XSS_FILE in page.inner_text("#stats")
    legend = page.eval_on_selector_all("#panel-trajectory .legend .name", "els => els.map(e => e.textContent)")
    assert legend == ["script>.txt", XSS_FILE]
    assert XSS_FILE in page.inner_text("#command")
    check_numbers(p.cells(), truth)
    assert p.dialogs == []


def test_several_estimates_compare(synthetic, tmp_path, open_page):
    out = tmp_path / "cmp.html"
    gt = synthetic("tum_groundtruth.txt")
    ests = [synthetic("tum_estimate.txt"), synthetic("tum_estimate_drift.txt")]
    r = run_cli("ape", gt, *ests, "--align", "se3", "--json", "--report", out, "-q")
    truth = json.loads(r.stdout)
    p = open_page(out)
    p.check_clean()
    page = p.page
    rows = page.eval_on_selector_all("#stats tbody tr", "els => els.map(e => e.className)")
    assert len(rows) == 2
    rmse = [x["stats"]["rmse"] for x in truth["results"]]
    assert rows[int(np.argmin(rmse))] == "best"
    assert page.evaluate("window.slameval.seriesPoint(1, 0).shown") > 0
    for panel in ("trajectory", "errors", "distribution"):
        items = page.eval_on_selector_all(f"#panel-{panel} .legend .name", "els => els.map(e => e.textContent)")
        assert items == ["tum_estimate.txt", "tum_estimate_drift.txt"]
    check_numbers(p.cells(), truth)
    page.screenshot(path=str(tmp_path / "compare.png"), full_page=True)


@pytest.mark.parametrize("command", [
    ["rpe", "tum_groundtruth.txt", "tum_estimate.txt", "--delta", "1", "--delta-unit", "m", "--align", "se3"],
    ["kitti", "kitti_groundtruth.txt", "kitti_estimate.txt"],
    ["rel", "tum_groundtruth.txt", "tum_estimate.txt", "--align", "se3"],
])
def test_every_metric_report_loads_and_shows_its_numbers(command, synthetic, tmp_path, open_page):
    out = tmp_path / f"{command[0]}.html"
    args = [command[0], synthetic(command[1]), synthetic(command[2]), *command[3:]]
    r = run_cli(*args, "--json", "--report", out, "-q")
    truth = json.loads(r.stdout)
    p = open_page(out)
    p.check_clean()
    check_numbers(p.cells(), truth)
    page = p.page
    plots = page.evaluate("Object.keys(window.slameval.plots)")
    assert "trajectory" in plots
    if command[0] == "rpe":
        assert {"errors", "distribution", "group-0"} <= set(plots)
    if command[0] == "kitti":
        assert {"curve-0", "curve-1", "curve-2", "curve-3", "group-0", "group-1"} <= set(plots)
        assert page.evaluate("window.slameval.plots.trajectory.o.ylabel") == "z (m)", "KITTI drives in x-z"
    if command[0] == "rel":
        assert {"group-0", "group-1", "group-2", "group-3"} <= set(plots)
    page.screenshot(path=str(tmp_path / f"{command[0]}.png"), full_page=True)
    p.check_clean()


def test_a_million_pose_report_paints_decimated(million, open_page):
    p = open_page(million)
    p.check_clean()
    assert p.first_paint_ms() is not None  # it paints (how fast is for the speed scripts)
    assert p.page.evaluate("window.slameval.trajectoryPoint(0, 0).shown") <= 40_001


def test_demo_writes_its_report(tmp_path, open_page):
    out = tmp_path / "demo.html"
    r = run_cli("demo", tmp_path / "demo", "--poses", "500", "--report", out)
    assert "wrote the report" in r.stdout
    p = open_page(out)
    p.check_clean()
    assert "slameval ape " in p.page.inner_text("#command")


# --------------------------------------------------------------------------- plots that tell the truth


def _pixels_of(page, panel: str, x: float, colour: tuple[int, int, int]) -> int:
    """How many pixels of the main canvas of ``panel`` in the plot column at data x ``x`` have
    ``colour`` (give or take 40 per channel)."""
    return page.evaluate("""([panel, x, colour]) => {
        const plot = window.slameval.plots[panel], c = plot.canvas, d = plot.dpr;
        const px = Math.round(plot.X(x) * d), top = Math.round(plot.m.t * d), h = Math.round(plot.ph * d);
        const data = c.getContext('2d').getImageData(px - 1, top, 3, h).data;
        let n = 0;
        for (let i = 0; i < data.length; i += 4) {
          if (Math.abs(data[i] - colour[0]) < 40 && Math.abs(data[i + 1] - colour[1]) < 40 &&
              Math.abs(data[i + 2] - colour[2]) < 40 && data[i + 3] > 200) n++;
        }
        return n;
    }""", [panel, x, list(colour)])


@pytest.mark.filterwarnings("ignore::slameval.core.errors.SlamevalWarning")  # fr2's repeated stamp
def test_report_breaks_lines_at_the_fr2_desk_gap(real, tmp_path, open_page):
    ref, est = read_trajectory(real("fr2_desk_groundtruth.txt")), read_trajectory(real("fr2_desk_ORB.txt"))
    res = ape(ref, est, align="se3")
    t = (res.ref.stamps_ns - res.ref.stamps_ns[0]) / 1e9
    hole = int(np.argmax(np.diff(t)))
    assert t[hole + 1] - t[hole] > 12  # the ground truth's gap, 31 -> 45 s after the first match
    out = tmp_path / "fr2.html"
    write_report([(res, {"path": "fr2_desk_ORB.txt"})], str(out), quiet=True)
    p = open_page(out)
    p.check_clean()
    page = p.page
    page.locator("#panel-errors").scroll_into_view_if_needed()
    assert page.inner_text("#origin-note") == "absolute coordinates (m)"
    p.check_clean()  # before reading pixels back (Chromium warns about repeated readbacks)
    blue = (0x1F, 0x77, 0xB4)
    middle = (t[hole] + t[hole + 1]) / 2
    assert _pixels_of(page, "errors", middle, blue) == 0, "no line across the gap"
    assert _pixels_of(page, "errors", t[hole + 200], blue) > 0, "the curve is drawn where there are errors"


def _trajectory_axes(page) -> tuple[list[str], str, list[float]]:
    """The trajectory panel's axis labels, its origin note, and where its first estimate point
    reads in the axes' own coordinates."""
    page.locator("#panel-trajectory").scroll_into_view_if_needed()
    labels = page.evaluate("[window.slameval.plots.trajectory.o.xlabel, window.slameval.plots.trajectory.o.ylabel]")
    start = page.evaluate("""(() => { const t = window.slameval.plots.trajectory, r = t.overlay.getBoundingClientRect(),
        pt = window.slameval.trajectoryPoint(0, 0); return [t.invX(pt.x - r.left), t.invY(pt.y - r.top)]; })()""")
    return labels, page.inner_text("#origin-note"), start


def test_report_axes_say_what_origin_they_show(real, tmp_path, open_page):
    from slameval.core.trajectory import Trajectory

    # V102: small coordinates stay absolute, so the HTML's start reads as the PNG's (0.5, 2.1)
    v102 = ape(read_trajectory(real("V102_groundtruth.csv")), read_trajectory(real("V102.txt")), align="se3")
    out = tmp_path / "v102.html"
    write_report([(v102, {"path": "V102.txt"})], str(out), quiet=True)
    p = open_page(out)
    page = p.page
    labels, note, start = _trajectory_axes(page)
    assert labels == ["x (m)", "y (m)"]
    assert note == "absolute coordinates (m)"
    np.testing.assert_allclose(start, v102.est_aligned.positions[0, :2], atol=1e-5)
    assert abs(start[0] - 0.5) < 0.1 and abs(start[1] - 2.1) < 0.1
    p.check_clean()

    # UTM (georeferenced.tum, ~5.4e6 m): shown from a stated rounded origin
    geo = read_trajectory(real("georeferenced.tum"))
    rng = np.random.default_rng(0)
    noisy = Trajectory(geo.positions + rng.normal(0, 0.05, geo.positions.shape), geo.orientations_xyzw,
                       geo.stamps_ns)
    res = ape(geo, noisy, align="se3")
    out = tmp_path / "geo.html"
    write_report([(res, {"path": "georeferenced.tum"})], str(out), quiet=True)
    p = open_page(out)
    page = p.page
    labels, note, start = _trajectory_axes(page)
    assert labels == ["x \u2212 458000 (m)", "y \u2212 5429000 (m)"]
    assert note == "coordinates relative to the origin (458000, 5429000, 0) m"
    np.testing.assert_allclose(np.add(start, [458000, 5429000]), res.est_aligned.positions[0, :2], atol=0.05)
    page.click("#panel-trajectory .seg button[data-value='xz']")
    assert page.evaluate("window.slameval.plots.trajectory.o.ylabel") == "z (m)"  # 163 m: short enough
    p.check_clean()


def test_rpe_report_shows_errors_at_pair_starts_on_the_reference(synthetic, tmp_path, open_page):
    from slameval.metrics.relative import rpe

    ref, est = read_trajectory(synthetic("tum_groundtruth.txt")), read_trajectory(synthetic("tum_estimate.txt"))
    res = rpe(ref, est, delta=1, delta_unit="m")
    out = tmp_path / "rpe.html"
    write_report([(res, {"path": "est.txt"})], str(out), quiet=True)
    text = out.read_text()
    data = json.loads(re.search(r'id="slameval-data">(.*?)</script>', text).group(1))
    (e,) = data["estimates"]
    assert e["dots"] is True and e["vec"] is None, "no error vectors between unaligned frames"
    assert e["start"] is None and e["end"] is None, "only the reference's start and end are marked"
    at = np.frombuffer(base64.b64decode(e["idx"]), "<i4")
    np.testing.assert_array_equal(at, np.sort(res.first))
    dots = np.frombuffer(base64.b64decode(e["est"]), "<f4").reshape(-1, 3)
    np.testing.assert_allclose(dots, res.ref.positions[at], atol=1e-4)
    p = open_page(out)
    page = p.page
    page.locator("#panel-trajectory").scroll_into_view_if_needed()
    assert "at each pair's start on the reference" in page.inner_text("#panel-trajectory h3")
    pt = page.evaluate("window.slameval.trajectoryPoint(0, 5)")
    tip = p.hover(pt["x"], pt["y"])
    order = np.argsort(res.first, kind="stable")
    j = int(np.searchsorted(res.first[order], int(tip["index"])))
    assert res.first[order][j] == int(tip["index"]), "a dot is at a pair's start"
    assert float(tip["value"]) == res.errors[order][j], "and shows that pair's error"
    p.check_clean()


def test_plot_command_report_in_chromium(synthetic, tmp_path, open_page):
    """``slameval plot --report``: the trajectories over the reference and their six curves."""
    gt, est = synthetic("tum_groundtruth.txt"), synthetic("tum_estimate.txt")
    out = tmp_path / "plot.html"
    run_cli("plot", est, "--align-to", gt, "--report", out, "-q")
    p = open_page(out)
    p.check_clean()
    page = p.page
    assert page.inner_text("#panel-trajectory h3") == "Trajectories"
    assert page.inner_text("#origin-note") == "absolute coordinates (m)"
    titles = page.eval_on_selector_all("section.panel h3", "els => els.map(e => e.textContent)")
    assert titles == ["Trajectories"] + [f"{n} over time" for n in ("x", "y", "z", "roll", "pitch", "yaw")]
    truth = ape(read_trajectory(gt), read_trajectory(est), align="se3")
    aligned = truth.alignment.apply(read_trajectory(est))
    page.locator("#panel-trajectory").scroll_into_view_if_needed()
    pt = page.evaluate("window.slameval.trajectoryPoint(1, 0)")
    tip = p.hover(pt["x"], pt["y"])
    assert tip["est"] == "1" and tip["stamp"] == ns_to_seconds_text(aligned.stamps_ns[:1])[0]
    start = page.evaluate("""(() => { const t = window.slameval.plots.trajectory, r = t.overlay.getBoundingClientRect(),
        pt = window.slameval.trajectoryPoint(1, 0); return [t.invX(pt.x - r.left), t.invY(pt.y - r.top)]; })()""")
    np.testing.assert_allclose(start, aligned.positions[0, :2], atol=1e-5)
    cells = {c[0]: float(c[1]) for c in p.cells()}
    assert cells["trajectories[0].sync.n_matched"] == truth.sync.n_matched
    p.check_clean()


def test_best_ranks_comparable_coverage_and_warnings_sit_beside_the_number(tmp_path, open_page):
    ref, est, _ = make_pair(3000, seed=1, noise_m=0.03)
    _, est2, _ = make_pair(3000, seed=2, noise_m=0.005)
    full = ape(ref, est, align="se3")
    part = ape(ref, est2.subset(slice(0, 1200)), align="se3")  # better rmse, 40 % of the run
    warned = ape(ref, est, align={"method": "se3", "first": 3})
    assert part.stats.rmse < full.stats.rmse and part.coverage.percent < full.coverage.percent - 5
    assert [w.code for w in warned.warnings] == ["alignment_degenerate"]
    results = [(full, {"path": "full.txt"}), (part, {"path": "part.txt"}), (warned, {"path": "warned.txt"})]
    out = tmp_path / "cmp.html"
    write_report(results, str(out), quiet=True)
    p = open_page(out)
    p.check_clean()
    page = p.page
    rows = page.eval_on_selector_all("#stats tbody tr", """rows => rows.map(r => ({
        cls: r.className, cells: Array.from(r.children).map(c => c.textContent.trim())}))""")
    heads = page.eval_on_selector_all("#stats thead th", "els => els.map(e => e.textContent)")
    assert heads[:4] == ["estimate", "rmse", "coverage", "warnings"], "coverage and warnings beside the rmse"
    cov = heads.index("coverage")
    assert [r["cells"][cov] for r in rows[:2]] == ["99.9 %", "40 %"]  # part: 1200 of 3000 poses
    best = min(full.stats.rmse, warned.stats.rmse)
    assert [("best" in r["cls"]) for r in rows] == [full.stats.rmse == best, False, warned.stats.rmse == best]
    assert rows[1]["cells"][-1] == "not comparable" and "not-comparable" in rows[1]["cls"]
    assert rows[0]["cells"][heads.index("warnings")] == "\u2014"
    assert rows[2]["cells"][heads.index("warnings")] == "\u26a0 alignment_degenerate"
    (item,) = page.eval_on_selector_all("#warnings li", "els => els.map(e => [e.dataset.est, e.textContent])")
    assert item[0] == "2" and "alignment is degenerate" in item[1]
    assert "within 5 points" in page.inner_text("#comparable-note")
    check_numbers(p.cells(), json_object(results, None))


def test_ape_report_shows_the_errors_breakdown(tum_report, open_page):
    path, _, res = tum_report
    data = json.loads(re.search(r'id="slameval-data">(.*?)</script>', path.read_text()).group(1))
    position, rotation = data["curves"]
    assert position["ylabel"] == "error (m)" and rotation["ylabel"] == "error (deg)"
    parts = res.breakdown()
    for curve, names in ((position, "xyz"), (rotation, ("roll", "pitch", "yaw"))):
        assert [s["name"] for s in curve["series"]] == list(names)
        for s in curve["series"]:
            np.testing.assert_array_equal(s["y"], parts[s["name"]])  # 190 poses: all shown
    p = open_page(path)
    page = p.page
    page.locator("#panel-curve-1").scroll_into_view_if_needed()
    keys = page.eval_on_selector_all("#panel-curve-1 .curve-key .name", "els => els.map(e => e.textContent)")
    assert keys == ["roll", "pitch", "yaw"]
    p.check_clean()


def test_summary_opens_with_the_diagnosis_and_its_events_go_to_the_trajectory(tmp_path, open_page):
    from slameval.synthetic import make_run

    ref, est, _ = make_run("jumps", seed=1)
    res = ape(ref, est, align="se3")
    jumps = res.diagnosis.jumps
    out = tmp_path / "jumps.html"
    write_report([(res, {"path": "jumps.txt"})], str(out), quiet=True)
    p = open_page(out)
    p.check_clean()
    page = p.page
    first = page.evaluate("document.querySelector('#summary h2').nextElementSibling.id")
    assert first == "diagnosis", "the summary opens with the diagnosis"
    assert page.inner_text("#diagnosis p.diagnosis") == res.diagnosis.line()
    links = page.eval_on_selector_all("a.event", "els => els.map(e => [e.dataset.index, e.textContent])")
    assert [int(i) for i, _ in links] == [j.index for j in jumps]
    assert links[0][1].startswith(f"J1 {jumps[0].t_s:.2f} s: ")
    page.click("a.event[data-jump='1']")
    page.wait_for_timeout(200)
    assert page.evaluate("window.slameval.focused") == {"est": 0, "jump": 1, "index": jumps[1].index}
    box = page.locator("#panel-trajectory canvas.overlay").bounding_box()
    pt = page.evaluate("window.slameval.eventPoint(0, 1)")
    plot = page.evaluate("(() => { const t = window.slameval.plots.trajectory; "
                         "return [t.m.l + t.pw / 2, t.m.t + t.ph / 2]; })()")
    assert pt["x"] - box["x"] == pytest.approx(plot[0], abs=1) and pt["y"] - box["y"] == pytest.approx(plot[1], abs=1)
    inside = page.evaluate("(() => { const r = document.querySelector('#panel-trajectory').getBoundingClientRect(); "
                           "return r.top < window.innerHeight && r.bottom > 0; })()")
    assert inside, "the trajectory is scrolled into view"
    data = json.loads(re.search(r'id="slameval-data">(.*?)</script>', out.read_text()).group(1))
    marks = data["estimates"][0]["jumps"]
    np.testing.assert_allclose([m["pos"] for m in marks], res.est_aligned.positions[[j.index for j in jumps]])
    assert [m["t"] for m in marks] == pytest.approx([j.t_s for j in jumps], abs=1e-9)  # from the reference's start
    p.check_clean()


def test_the_report_lists_ten_jumps_and_folds_the_rest(tmp_path):
    from slameval.core.trajectory import Trajectory

    t = np.arange(6000) / 20.0
    pos = np.stack([np.cos(0.02 * t) * 30, np.sin(0.02 * t) * 30, 0.1 * t], axis=1)
    ref = Trajectory(pos, None, 10**12 + np.round(t * 1e9).astype(np.int64))
    rng = np.random.default_rng(3)
    e = pos + rng.normal(scale=0.002, size=pos.shape)
    sizes = rng.permutation(0.1 + 0.02 * np.arange(14))
    for k, size in enumerate(sizes):
        e[200 + 400 * k:, 1] += size  # a jump at pose 200 + 400 k: at 10 + 20 k s
    res = ape(ref, ref.with_poses(e, None), align="none")
    out = tmp_path / "many.html"
    write_report([(res, {"path": "many.txt"})], str(out), quiet=True)
    html = out.read_text()
    listed = re.findall(r'<a href="#panel-trajectory" class="event"[^>]*>(J\d+) ([\d.]+) s:', html)
    big = sorted(np.argsort(-sizes)[:10])  # the ten largest jumps made, in time order
    assert listed == [(f"J{n + 1}", f"{10 + 20 * k:.2f}") for n, k in enumerate(big)]
    folded = re.search(r'<details class="more-events" data-est="0"><summary>4 smaller jumps, not marked</summary>'
                       r"<ul>(.*?)</ul></details>", html)
    assert folded and folded.group(1).count("<li>") == 4
