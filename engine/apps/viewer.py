"""`buildingsketch view`: a self-contained HTML page that shows a model.glb in three.js with orbit
controls and the block list of its report.json (docs/viewer.md).

Everything is inlined: the three.js bundle vendored in assets/viewer/ (scripts/vendor_viewer.sh
builds it from npm at a pinned version), the page script, and the glb as base64. The page needs
no server and no network: it opens from file://.
"""
from __future__ import annotations

import base64
import html
import json
import os
import struct
from importlib import resources

from buildingsketch.engine.io.atomic import checked_size, write_atomic

MAX_GLB_BYTES = 256 << 20  # base64 makes the page 4/3 of this; browsers struggle well before
MAX_REPORT_BYTES = 64 << 20


class ViewerError(ValueError):
    """Bad input for the viewer, one line naming the file (the CLI exits 2 with it)."""


def _asset(name: str) -> str:
    p = resources.files("buildingsketch.assets") / "viewer" / name
    try:
        return p.read_text(encoding="utf-8")
    except (FileNotFoundError, NotADirectoryError):
        raise ViewerError(f"{p}: missing from the installed package (assets/viewer/ must be installed "
                          "as package data; reinstall buildingsketch)") from None


def resolve(path: str) -> tuple[str, str | None]:
    """(glb path, report.json path or None) for a model directory or a .glb file."""
    p = os.fspath(path)
    if os.path.isdir(p):
        glb = os.path.join(p, "model.glb")
        if not os.path.exists(glb):
            raise ViewerError(f"{p}: no model.glb in this directory (write one with "
                              f"`buildingsketch demo --out {p}`)")
    elif os.path.exists(p):
        glb = p
    else:
        raise ViewerError(f"{p}: no such file or directory")
    report = os.path.join(os.path.dirname(os.path.abspath(glb)), "report.json")
    return glb, (report if os.path.exists(report) else None)


def read_glb(path: str) -> tuple[bytes, dict]:
    """The file's bytes and its glTF JSON chunk, after checking the GLB container (glTF 2.0 §4.4)."""
    checked_size(path, MAX_GLB_BYTES, "a glb model", ViewerError)
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_GLB_BYTES + 1)
    except OSError as e:
        raise ViewerError(f"{path}: cannot read ({e.strerror})") from None
    if len(data) < 20 or data[:4] != b"glTF":
        raise ViewerError(f"{path}: not a glb file (no binary glTF header)")
    version, length = struct.unpack_from("<II", data, 4)
    if version != 2:
        raise ViewerError(f"{path}: glTF binary version {version}, only version 2 is supported")
    if length != len(data):
        raise ViewerError(f"{path}: the header says {length} bytes but the file has {len(data)} (truncated?)")
    clen, ctype = struct.unpack_from("<II", data, 12)
    if ctype != 0x4E4F534A or 20 + clen > len(data):  # "JSON"
        raise ViewerError(f"{path}: the first glb chunk is not a complete JSON chunk")
    try:
        doc = json.loads(data[20:20 + clen].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ViewerError(f"{path}: the glb's JSON chunk is not valid JSON ({e})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("asset"), dict):
        raise ViewerError(f"{path}: the glb's JSON has no 'asset' object (not a glTF document)")
    return data, doc


def read_report(path: str) -> dict:
    """report.json, checked for what the page lists: a `blocks` list of objects with an integer id."""
    checked_size(path, MAX_REPORT_BYTES, "report.json", ViewerError)
    try:
        with open(path, "rb") as f:
            rep = json.loads(f.read().decode("utf-8"))
    except OSError as e:
        raise ViewerError(f"{path}: cannot read ({e.strerror})") from None
    except UnicodeDecodeError as e:
        raise ViewerError(f"{path}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    except json.JSONDecodeError as e:
        raise ViewerError(f"{path}: not valid JSON ({e.msg} at line {e.lineno} column {e.colno})") from None
    blocks = rep.get("blocks") if isinstance(rep, dict) else None
    if not isinstance(blocks, list):
        raise ViewerError(f"{path}: no 'blocks' list (not a buildingsketch report)")
    for i, b in enumerate(blocks):
        if not (isinstance(b, dict) and type(b.get("id")) is int):
            raise ViewerError(f"{path}: blocks[{i}] has no integer 'id'")
    return rep


def _glb_rows(doc: dict) -> list[dict]:
    """Block rows from the glb's node extras, for a glb without a report.json beside it."""
    rows = []
    for n in doc.get("nodes") or []:
        ex = n.get("extras") if isinstance(n, dict) else None
        if isinstance(ex, dict) and type(ex.get("block_id")) is int:
            rows.append({"id": ex["block_id"], "type": ex.get("block_type"), "parent": ex.get("parent")})
    return sorted(rows, key=lambda r: r["id"])


def _num(v, fmt: str) -> str:
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        return "–"
    try:
        return format(v, fmt)
    except ValueError:  # a hand-edited report's 12.0 floors under "d"
        return format(v, "g")


def _rows_html(rows: list[dict]) -> str:
    types = {r["id"]: r.get("type") for r in rows}
    out = []
    for r in rows:
        t = str(r.get("type") or "?")
        par = r.get("parent")
        parent = (f"#{par} {types.get(par) or ''}".strip() if type(par) is int else "–")
        out.append(
            f'<tr data-block-id="{r["id"]}" data-block-type="{html.escape(t)}" tabindex="0">'
            f'<td>#{r["id"]}</td><td>{html.escape(t)}</td><td class="n">{_num(r.get("floors"), "d")}</td>'
            f'<td class="n">{_num(r.get("gross_floor_area_m2"), ",.1f")}</td>'
            f'<td class="n">{_num(r.get("height_m"), ",.1f")}</td><td>{html.escape(parent)}</td></tr>')
    return "\n".join(out)


def _inline_script(code: str, name: str) -> str:
    # An HTML parser ends a script at "</script" whatever the JavaScript means, and "<!--" inside
    # a script switches it into the escaped state; the vendored code has neither (checked here).
    low = code.lower()
    if "</script" in low or "<!--" in low:
        raise ViewerError(f"{name}: contains '</script' or '<!--', cannot be inlined")
    return f"<script>\n{code}\n</script>"


STYLE = """
html, body { margin: 0; height: 100%; font: 14px/1.4 system-ui, sans-serif; color: #1d2630; }
#bs-app { display: flex; height: 100%; }
#bs-view { flex: 1; min-width: 0; position: relative; }
#bs-view canvas { display: block; }
#bs-panel { width: 480px; max-width: 50%; overflow: auto; border-left: 1px solid #c9d1da; background: #f7f9fb; padding: 12px 14px; box-sizing: border-box; }
h1 { font-size: 17px; margin: 0 0 4px; }
.summary { margin: 0 0 10px; color: #46525e; }
table { border-collapse: collapse; width: 100%; }
th, td { text-align: left; padding: 3px 5px; border-bottom: 1px solid #dde3e9; white-space: nowrap; }
th { font-weight: 600; font-size: 12px; color: #46525e; }
td.n, th.n { text-align: right; font-variant-numeric: tabular-nums; }
tbody tr { cursor: pointer; }
tbody tr:hover { background: #e8eef4; }
tbody tr.selected { background: #ffe2b8; }
tbody tr.absent { color: #9aa4ae; }
#bs-status { min-height: 1.4em; margin: 8px 0 0; color: #46525e; }
#bs-status.error { color: #b00020; font-weight: 600; }
.note { font-size: 12px; color: #6b7784; margin-top: 12px; }
"""


def build_html(glb: bytes, rows: list[dict], title: str, summary: str, note: str) -> str:
    three = _asset("three-bundle.min.js")
    page = _asset("viewer.js")
    b64 = base64.b64encode(glb).decode("ascii")
    return f"""<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="buildingsketch view">
<title>{html.escape(title)}</title>
<style>{STYLE}</style>
</head>
<body data-viewer-state="loading" data-blocks="{len(rows)}">
<div id="bs-app">
<div id="bs-view"></div>
<aside id="bs-panel">
<h1>{html.escape(title)}</h1>
<p class="summary">{html.escape(summary)}</p>
<table id="bs-blocks">
<thead><tr><th>block</th><th>type</th><th class="n">floors</th><th class="n">floor area m²</th><th class="n">height m</th><th>parent</th></tr></thead>
<tbody>
{_rows_html(rows)}
</tbody>
</table>
<p id="bs-status"></p>
<p class="note">{html.escape(note)} Drag to orbit, right-drag to pan, wheel to zoom; click a row or a
block to highlight it. three.js (MIT licence, Copyright 2010-2026 Three.js Authors) is embedded in
this page.</p>
</aside>
</div>
<script id="bs-model" type="application/octet-stream">{b64}</script>
{_inline_script(three, "three-bundle.min.js")}
{_inline_script(page, "viewer.js")}
</body>
</html>
"""


def _summary(rep: dict | None, n: int) -> str:
    tot = rep.get("totals") if rep else None
    if not isinstance(tot, dict):
        return f"{n} block(s)"
    parts = [f"{n} block(s)"]
    if isinstance(tot.get("trees"), int):
        parts.append(f"{tot['trees']} building(s)")
    if isinstance(tot.get("gross_floor_area_m2"), (int, float)):
        parts.append(f"gross floor area {tot['gross_floor_area_m2']:,.0f} m²")
    return ", ".join(parts)


def default_out(path: str, glb: str) -> str:
    if os.path.isdir(path):
        return os.path.join(path, "view.html")
    return os.path.splitext(glb)[0] + ".html"


def write_view(path: str, out: str | None = None) -> tuple[str, int]:
    """Write the page for a model directory or .glb; returns (page path, blocks listed)."""
    glb_path, report_path = resolve(path)
    glb, doc = read_glb(glb_path)
    rep = read_report(report_path) if report_path else None
    if rep is not None:
        rows = sorted(rep["blocks"], key=lambda b: b["id"])
        note = f"Block list from {os.path.basename(report_path)}."
    else:
        rows = _glb_rows(doc)
        note = "No report.json beside the model: the block list comes from the glb's node extras."
    name = os.path.basename(os.path.normpath(os.path.abspath(path))) if os.path.isdir(path) else os.path.basename(glb_path)
    page = build_html(glb, rows, f"buildingsketch — {name}", _summary(rep, len(rows)), note)
    out = out or default_out(path, glb_path)
    for src in (glb_path, report_path):
        if src and os.path.exists(out) and os.path.samefile(out, src):
            raise ViewerError(f"{out}: is the input itself (give the page another name, e.g. view.html)")
    if os.path.isdir(out):
        raise ViewerError(f"{out}: is a directory (give the page's file name, e.g. {os.path.join(out, 'view.html')})")
    try:
        write_atomic(out, page.encode("utf-8"))
    except OSError as e:
        raise ViewerError(f"{out}: cannot write ({e.strerror})") from None
    return out, len(rows)
