"""`buildingsketch view` (engine/apps/viewer.py, docs/viewer.md): the page is self-contained and lists
every block; the vendored three.js matches its checksums; bad input is one line and exit 2; and
in a real headless Chromium (driven over the DevTools protocol on a pipe, stdlib only) the page
loads without console errors, shows the model, and a click on a row or a block highlights it.
The browser tests skip when no chromium is installed (`apt-get install -y chromium`)."""
from __future__ import annotations

import base64
import hashlib
import io
import json
import os
import queue
import re
import shutil
import subprocess
import tempfile
import threading
import time
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from buildingsketch.engine import cli
from buildingsketch.engine.apps import viewer

ROOT = Path(__file__).resolve().parents[1]
ASSETS = ROOT / "assets" / "viewer"
CHROMIUM = os.environ.get("BUILDINGSKETCH_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory):
    """The bundled demo replayed (model.glb + report.json), no render: the viewer's real input."""
    out = tmp_path_factory.mktemp("demo")
    assert cli.main(["replay", cli.demo_session_path(), "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def page(demo_dir):
    path, n = viewer.write_view(str(demo_dir))
    return Path(path).read_text(encoding="utf-8")


class _Rows(HTMLParser):
    """The block table's rows: {block id: [cell texts]}."""

    def __init__(self):
        super().__init__()
        self.rows, self._id, self._cell = {}, None, None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "tr" and "data-block-id" in a:
            self._id = int(a["data-block-id"])
            self.rows[self._id] = []
        elif tag == "td" and self._id is not None:
            self._cell = ""

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data

    def handle_endtag(self, tag):
        if tag == "td" and self._cell is not None:
            self.rows[self._id].append(self._cell.strip())
            self._cell = None
        elif tag == "tr":
            self._id = None


def rows_of(html_text: str) -> dict[int, list[str]]:
    p = _Rows()
    p.feed(html_text)
    return p.rows


def expected_row(b: dict, types: dict) -> list[str]:
    def num(v, fmt):
        return format(v, fmt) if v is not None else "–"
    par = b.get("parent")
    return [f"#{b['id']}", b["type"], num(b.get("floors"), "d"), num(b.get("gross_floor_area_m2"), ",.1f"),
            num(b.get("height_m"), ",.1f"), f"#{par} {types[par]}" if par is not None else "–"]


# --- the page, without a browser ------------------------------------------------------------

def test_page_is_self_contained(page, demo_dir):
    assert "<script src" not in page.lower() and "<link" not in page.lower()
    assert not re.search(r"""\bimport\s*\(?\s*["']""", page), "no module imports to resolve at view time"
    # The only URL in the page is the XHTML namespace name three.js passes to createElementNS.
    assert set(re.findall(r"https?://[^\s\"'<>)]+", page)) <= {"http://www.w3.org/1999/xhtml"}
    b64 = re.search(r'<script id="bs-model" type="application/octet-stream">([A-Za-z0-9+/=]+)</script>', page)
    assert b64 and base64.b64decode(b64.group(1)) == (demo_dir / "model.glb").read_bytes()
    assert (ASSETS / "three-bundle.min.js").read_text(encoding="utf-8") in page
    assert (ASSETS / "viewer.js").read_text(encoding="utf-8") in page


def test_page_lists_every_block_of_the_report(page, demo_dir):
    rep = json.loads((demo_dir / "report.json").read_text())
    types = {b["id"]: b["type"] for b in rep["blocks"]}
    rows = rows_of(page)
    assert list(rows) == sorted(types)
    for b in rep["blocks"]:
        assert rows[b["id"]] == expected_row(b, types)
    assert any(r[2] != "–" for r in rows.values()), "the demo's masses have floors"
    tot = rep["totals"]
    assert f"{tot['gross_floor_area_m2']:,.0f} m²" in page and f"{tot['trees']} building(s)" in page


def test_a_glb_alone_lists_its_node_extras(demo_dir, tmp_path):
    glb = tmp_path / "alone.glb"
    shutil.copyfile(demo_dir / "model.glb", glb)
    out, n = viewer.write_view(str(glb))
    assert out == str(tmp_path / "alone.html")
    rep = json.loads((demo_dir / "report.json").read_text())
    rows = rows_of(Path(out).read_text(encoding="utf-8"))
    assert {i: r[1] for i, r in rows.items()} == {b["id"]: b["type"] for b in rep["blocks"]}
    assert all(r[2] == "–" for r in rows.values())  # no floors without a report
    assert "No report.json beside the model" in Path(out).read_text(encoding="utf-8")


def test_hand_edited_figures_still_format(demo_dir, tmp_path):
    shutil.copyfile(demo_dir / "model.glb", tmp_path / "model.glb")
    rep = json.loads((demo_dir / "report.json").read_text())
    rep["blocks"][0].update(floors=12.0, gross_floor_area_m2="lots", parent="ground")
    (tmp_path / "report.json").write_text(json.dumps(rep))
    row = rows_of(Path(viewer.write_view(str(tmp_path))[0]).read_text(encoding="utf-8"))[rep["blocks"][0]["id"]]
    assert row[2:4] == ["12", "–"] and row[5] == "–"


def test_report_text_is_escaped(demo_dir, tmp_path):
    shutil.copyfile(demo_dir / "model.glb", tmp_path / "model.glb")
    rep = json.loads((demo_dir / "report.json").read_text())
    rep["blocks"][0]["type"] = "<img src=x onerror=alert(1)>"
    (tmp_path / "report.json").write_text(json.dumps(rep))
    text = Path(viewer.write_view(str(tmp_path))[0]).read_text(encoding="utf-8")
    assert "<img src=x" not in text and "&lt;img src=x onerror=alert(1)&gt;" in text


def test_script_end_in_inlined_code_is_refused():
    with pytest.raises(viewer.ViewerError, match="cannot be inlined"):
        viewer._inline_script('var s = "</script><script>alert(1)";', "x.js")


def test_vendored_three_matches_the_checksums():
    sums = {}
    lines = (ASSETS / "SHA256SUMS").read_text().splitlines()
    for line in lines[1:]:
        digest, name = line.split(maxsplit=1)
        sums[name] = digest
    for vendored, listed in (("three-bundle.min.js", "build/three-bundle.min.js"),
                             ("LICENSE.three.txt", "build/LICENSE.three.txt"), ("three-entry.js", "three-entry.js")):
        assert hashlib.sha256((ASSETS / vendored).read_bytes()).hexdigest() == sums[listed], vendored
    script = (ROOT / "scripts" / "vendor_viewer.sh").read_text()
    three = re.search(r"^THREE_VERSION=(\S+)$", script, re.M).group(1)
    esbuild = re.search(r"^ESBUILD_VERSION=(\S+)$", script, re.M).group(1)
    assert lines[0].startswith(f"# three@{three} esbuild@{esbuild} ")
    assert "Permission is hereby granted" in (ASSETS / "LICENSE.three.txt").read_text()
    size = sum(p.stat().st_size for p in ASSETS.iterdir())
    assert size < 1_500_000, f"assets/viewer/ is {size} bytes"


# --- the CLI --------------------------------------------------------------------------------

def test_cli_writes_the_page(demo_dir, tmp_path, capsys):
    assert cli.main(["view", str(demo_dir), "--out", str(tmp_path / "v.html")]) == 0
    assert f"wrote {tmp_path / 'v.html'} (7 block(s) listed)" in capsys.readouterr().out
    assert rows_of((tmp_path / "v.html").read_text(encoding="utf-8"))


def _bad_inputs(demo_dir: Path, tmp: Path):
    glb = (demo_dir / "model.glb").read_bytes()
    (tmp / "empty").mkdir()
    (tmp / "text.glb").write_text("hello, not a model\n" * 3)
    (tmp / "short.glb").write_bytes(glb[: len(glb) // 2])
    (tmp / "gltf1.glb").write_bytes(b"glTF" + (1).to_bytes(4, "little") + glb[8:])
    (tmp / "self").mkdir()
    (tmp / "self" / "model.glb").write_bytes(glb)
    for name, report in (("corrupt", '{"blocks": [{"id": 3, '), ("noblocks", '{"blocks": 7}'),
                         ("noid", '{"blocks": [{"type": "cuboid"}]}'), ("binary", b"\xff\xfe{")):
        d = tmp / name
        d.mkdir()
        (d / "model.glb").write_bytes(glb)
        (d / "report.json").write_bytes(report if isinstance(report, bytes) else report.encode())
    return [
        ([str(tmp / "nowhere")], tmp / "nowhere", "no such file"),
        ([str(tmp / "empty")], tmp / "empty", "no model.glb"),
        ([str(tmp / "text.glb")], tmp / "text.glb", "not a glb"),
        ([str(tmp / "short.glb")], tmp / "short.glb", "truncated"),
        ([str(tmp / "gltf1.glb")], tmp / "gltf1.glb", "version 1"),
        ([str(tmp / "corrupt")], tmp / "corrupt" / "report.json", "not valid JSON"),
        ([str(tmp / "noblocks")], tmp / "noblocks" / "report.json", "no 'blocks' list"),
        ([str(tmp / "noid")], tmp / "noid" / "report.json", "no integer 'id'"),
        ([str(tmp / "binary")], tmp / "binary" / "report.json", "not UTF-8"),
        ([str(demo_dir), "--out", str(tmp)], tmp, "is a directory"),
        ([str(tmp / "self" / "model.glb"), "--out", str(tmp / "self" / "model.glb")],
         tmp / "self" / "model.glb", "is the input itself"),
    ]


def test_bad_input_is_one_line_and_exit_2(demo_dir, tmp_path, capsys):
    for argv, named, problem in _bad_inputs(demo_dir, tmp_path):
        assert cli.main(["view", *argv]) == 2, argv
        cap = capsys.readouterr()
        lines = cap.err.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in cap.err, cap.err
        assert str(named) in lines[0] and problem in lines[0], lines[0]
        assert not cap.out


# --- a real headless Chromium ---------------------------------------------------------------

class DevTools:
    """Just enough of the Chrome DevTools protocol over --remote-debugging-pipe (fd 3 in, fd 4
    out, NUL-separated JSON), so no websocket client is needed."""

    def __init__(self, exe: str, size=(1280, 800)):
        self.profile = tempfile.mkdtemp(prefix="bs-chromium-")
        flags = ["--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
                 "--enable-unsafe-swiftshader", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", f"--user-data-dir={self.profile}",
                 f"--window-size={size[0]},{size[1]}", "--remote-debugging-pipe", "about:blank"]
        self.stderr = open(os.path.join(self.profile, "stderr.log"), "wb")
        # sh moves our two pipes to fds 3 and 4, where Chromium expects them.
        self.proc = subprocess.Popen(["/bin/sh", "-c", 'exec "$@" 3<&0 4>&1 </dev/null >/dev/null', "sh", exe, *flags],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.stderr)
        self.inbox: queue.Queue = queue.Queue()
        self.events: list[dict] = []
        self._id = 0
        threading.Thread(target=self._read, daemon=True).start()
        try:
            self._attach(size)
        except BaseException:
            self.close()  # no stray browser or profile folder when the start fails
            raise

    def _attach(self, size):
        page = next(t for t in self.call("Target.getTargets")["targetInfos"] if t["type"] == "page")
        self.session = self.call("Target.attachToTarget", {"targetId": page["targetId"], "flatten": True})["sessionId"]
        for domain in ("Runtime", "Log", "Page"):
            self.call(f"{domain}.enable", session=True)
        # The page's viewport, whatever the headless window's frame takes.
        self.call("Emulation.setDeviceMetricsOverride", {"width": size[0], "height": size[1],
                                                          "deviceScaleFactor": 1, "mobile": False}, session=True)

    def _read(self):
        buf = b""
        while chunk := self.proc.stdout.read1(1 << 16):
            *msgs, buf = (buf + chunk).split(b"\0")
            for m in msgs:
                self.inbox.put(json.loads(m))
        self.inbox.put(None)

    def call(self, method: str, params: dict | None = None, session: bool = False, timeout: float = 20.0):
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = self.session
        try:
            self.proc.stdin.write(json.dumps(msg).encode() + b"\0")
            self.proc.stdin.flush()
        except BrokenPipeError:
            raise self._exited(method) from None
        end = time.monotonic() + timeout
        while True:
            try:
                m = self.inbox.get(timeout=max(end - time.monotonic(), 0.01))
            except queue.Empty:
                raise TimeoutError(f"chromium did not answer {method} in {timeout} s") from None
            if m is None:
                raise self._exited(method)
            if m.get("id") == self._id:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                return m.get("result", {})
            self.events.append(m)

    def _exited(self, method: str) -> RuntimeError:
        self.stderr.flush()
        with open(self.stderr.name, "rb") as f:
            tail = f.read()[-2000:].decode(errors="replace")
        return RuntimeError(f"chromium exited during {method}; its stderr ends:\n{tail}")

    def js(self, expression: str):
        r = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True}, session=True)
        if "exceptionDetails" in r:
            raise RuntimeError(f"{expression}: {r['exceptionDetails']}")
        return r["result"].get("value")

    def open(self, url: str, timeout: float = 15.0) -> str:
        self.call("Page.navigate", {"url": url}, session=True)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            state = self.js("document.body ? document.body.dataset.viewerState || null : null")
            if state in ("ready", "error"):
                return state
            time.sleep(0.05)
        raise TimeoutError(f"{url}: the viewer did not finish loading in {timeout} s")

    def click(self, x: float, y: float):
        for kind in ("mousePressed", "mouseReleased"):
            self.call("Input.dispatchMouseEvent", {"type": kind, "x": x, "y": y, "button": "left", "clickCount": 1},
                      session=True)

    def screenshot(self) -> np.ndarray:
        from PIL import Image

        data = base64.b64decode(self.call("Page.captureScreenshot", {"format": "png"}, session=True)["data"])
        return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)

    def problems(self) -> list[str]:
        """Console errors and warnings, uncaught exceptions and error/warning log entries since the
        last call. SwiftShader's "GL Driver Message ... GPU stall due to ReadPixels" is a
        performance note of the software GPU about screenshots, not something the page did."""
        out = []
        for e in self.events:
            p = e.get("params", {})
            if e.get("method") == "Runtime.consoleAPICalled" and p.get("type") in ("error", "warning", "assert"):
                out.append(f"console.{p['type']}: " + " ".join(str(a.get("value", a.get("description"))) for a in p["args"]))
            elif e.get("method") == "Runtime.exceptionThrown":
                d = p["exceptionDetails"]
                out.append(f"uncaught: {d.get('exception', {}).get('description') or d.get('text')}")
            elif e.get("method") == "Log.entryAdded" and p["entry"]["level"] in ("error", "warning"):
                if "GL Driver Message" not in p["entry"]["text"]:
                    out.append(f"log {p['entry']['level']}: {p['entry']['text']}")
        self.events.clear()
        return out

    def close(self):
        try:
            if self.proc.poll() is None:
                self.call("Browser.close", timeout=5)
        except Exception:  # already gone or not answering: killed below
            pass
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.stderr.close()
        shutil.rmtree(self.profile, ignore_errors=True)


@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM:
        pytest.skip("chromium is not installed (apt-get install -y chromium); the page was not tried in a browser")
    b = DevTools(CHROMIUM)
    yield b
    b.close()


@pytest.fixture(scope="module")
def session(browser, demo_dir):
    """One visit to the demo's page: load, screenshot, click a row, screenshot, click a block."""
    path, _ = viewer.write_view(str(demo_dir))
    s = {"state": browser.open(Path(path).as_uri())}
    s["load_problems"] = browser.problems()
    s["view"] = browser.js("JSON.stringify(document.getElementById('bs-view').getBoundingClientRect())")
    s["body"] = browser.js("JSON.stringify({...document.body.dataset})")
    s["dom_rows"] = browser.js("""JSON.stringify([...document.querySelectorAll('#bs-blocks tbody tr')].map(
        tr => [Number(tr.dataset.blockId), [...tr.cells].map(td => td.textContent.trim())]))""")
    s["shot"] = browser.screenshot()
    r = json.loads(browser.js("JSON.stringify(document.querySelector('tr[data-block-id=\"19\"]').getBoundingClientRect())"))
    browser.click(r["x"] + r["width"] / 2, r["y"] + r["height"] / 2)
    time.sleep(0.3)  # the highlight is drawn on the next animation frame
    s["after_row"] = browser.js("JSON.stringify([document.body.dataset.selected, "
                                "[...document.querySelectorAll('tr.selected')].map(tr => tr.dataset.blockId)])")
    s["shot_selected"] = browser.screenshot()
    s["highlighted"] = browser.js("buildingsketchViewer.highlighted()")
    p = browser.js("JSON.stringify(buildingsketchViewer.screenPoint(3))")
    browser.click(**json.loads(p))
    time.sleep(0.1)
    s["after_view_click"] = browser.js("document.body.dataset.selected || null")
    s["click_problems"] = browser.problems()
    return s


def test_browser_loads_the_page_without_console_errors(session):
    assert session["state"] == "ready", session["body"]
    assert session["load_problems"] == [] and session["click_problems"] == []
    body = json.loads(session["body"])
    assert body["blocksInModel"] == body["blocks"] == "7", "every listed block is a node of the glb"


def test_browser_block_list_in_the_dom(session, demo_dir):
    rep = json.loads((demo_dir / "report.json").read_text())
    types = {b["id"]: b["type"] for b in rep["blocks"]}
    assert dict((i, c) for i, c in json.loads(session["dom_rows"])) == {b["id"]: expected_row(b, types) for b in rep["blocks"]}


def _view_pixels(session, img):
    v = json.loads(session["view"])
    x0, y0, w, h = (int(v[k]) for k in ("x", "y", "width", "height"))
    return img[y0:y0 + h, x0:x0 + w]


def test_browser_screenshot_shows_the_model(session):
    view = _view_pixels(session, session["shot"])
    h, w, _ = view.shape
    assert w > 600 and h > 600
    bg = view[2, 2]  # sky at the corner
    assert abs(bg - [221, 228, 236]).max() < 8, f"background {bg}"
    middle = view[h // 4: 3 * h // 4, w // 4: 3 * w // 4]
    # Grid lines and soft shadows are within 40 of the sky; walls, roofs, windows are not.
    model = np.abs(middle - bg).max(axis=2) > 40
    assert model.mean() > 0.06, f"only {model.mean():.1%} of the middle is model"
    # Shaded walls, roofs, windows: several distinct colours (an unlit or failed draw is one or
    # two). Counted coarsely (32 levels a channel) so that a palette change does not matter.
    bins, counts = np.unique(middle[model] // 32, axis=0, return_counts=True)
    assert (counts > 300).sum() >= 5, f"model pixels fall in only {(counts > 300).sum()} colour bins"


def test_browser_row_click_highlights_the_block(session):
    assert json.loads(session["after_row"]) == ["19", ["19"]]
    # The cylinder's own meshes only: its dome (#23) is a child node in the glb and stays unlit.
    assert session["highlighted"] and set(session["highlighted"]) == {19}
    before, after = _view_pixels(session, session["shot"]), _view_pixels(session, session["shot_selected"])
    changed = np.abs(after - before).max(axis=2) > 30
    assert changed.mean() > 0.003, "the highlight changed almost nothing"
    warm = lambda im: (im[..., 0] - im[..., 2])[changed].mean()  # noqa: E731
    assert warm(after) - warm(before) > 30, "the changed pixels did not turn orange"


def test_browser_click_on_a_block_selects_it(session):
    assert session["after_view_click"] == "3"


def test_browser_reports_a_broken_model(browser, tmp_path):
    """The page's own error path: an embedded model three.js cannot read is an error state and a
    console error (so the checks above would see one)."""
    out = tmp_path / "broken.html"
    out.write_text(viewer.build_html(b"glTF" + b"\x02\0\0\0" + b"\0" * 40, [], "broken", "", ""), encoding="utf-8")
    assert browser.open(out.as_uri()) == "error"
    assert any("buildingsketch view: the model could not be read" in p for p in browser.problems())
    assert "Could not show the model" in browser.js("document.getElementById('bs-status').textContent")
