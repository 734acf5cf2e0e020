"""Facade sketch images (issue 12): shapes found as the CSG paper's Algorithm 1 finds them,
checked against what was drawn (the drawing parameters of scripts/make_facade_images.py, or of
the shapes drawn here), never against the detector's own output; and the `facade` command."""
from __future__ import annotations

import importlib.util
import json
import os
import sys
from importlib import resources

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2", reason="facade images need opencv-python-headless (the 'facade' extra)")

from buildingsketch.engine.geometry import facade_image as fi  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FACADES = resources.files("buildingsketch.assets") / "facades"
NAMES = ("clean_two_floors", "clean_shapes", "hand_drawn")


def _script():
    spec = importlib.util.spec_from_file_location("make_facade_images", os.path.join(ROOT, "scripts", "make_facade_images.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _truth(name):
    return json.loads((FACADES / f"{name}.json").read_text())["shapes"]


def _bbox(outline):
    o = np.asarray(outline, float)
    return np.concatenate([o.min(axis=0), o.max(axis=0)])


def _match(found, truth, tol):
    """Pair every drawn shape with one found shape (nearest centre); each pair must agree in
    class and kind and have its bounding box within `tol` (facade fractions) on every side."""
    assert len(found) == len(truth), (len(found), [(f["shape"], f["kind"]) for f in found])
    left = list(range(len(found)))
    worst = 0.0
    for t in truth:
        c = np.asarray(t["center"])
        j = min(left, key=lambda j: np.linalg.norm((_bbox(found[j]["outline"])[:2] + _bbox(found[j]["outline"])[2:]) / 2 - c))
        left.remove(j)
        f = found[j]
        err = float(np.abs(_bbox(f["outline"]) - np.asarray(t["bbox"])).max())
        assert (f["shape"], f["kind"]) == (t["shape"], t["kind"]), (t, f)
        assert err <= tol, (t["bbox"], _bbox(f["outline"]).round(4).tolist(), err)
        worst = max(worst, err)
    return worst


# -- the shipped examples -------------------------------------------------------------------------
@pytest.mark.parametrize("name,tol", [("clean_two_floors", 0.003), ("clean_shapes", 0.003), ("hand_drawn", 0.012)])
def test_shipped_sketches_give_the_shapes_drawn(name, tol):
    found = fi.detect_shapes(str(FACADES / f"{name}.png"))
    _match(found, _truth(name), tol)


def test_the_example_counts_are_what_the_issue_asks():
    two = fi.detect_shapes(str(FACADES / "clean_two_floors.png"))
    assert sorted(s["kind"] for s in two).count("window") == 8 and [s["kind"] for s in two].count("door") == 1
    mix = {s["shape"] for s in fi.detect_shapes(str(FACADES / "clean_shapes.png"))}
    assert mix == {"rect", "custom", "circle", "triangle"}
    hand = fi.detect_shapes(str(FACADES / "hand_drawn.png"))
    assert [s["shape"] for s in hand].count("circle") == 1 and [s["kind"] for s in hand].count("door") == 1


def test_truth_files_come_from_the_drawing_script_and_images_are_small():
    mod = _script()
    for name in NAMES:
        im, truth = mod.draw(name)
        assert truth == _truth(name), name
        shipped = cv2.imread(str(FACADES / f"{name}.png"), cv2.IMREAD_GRAYSCALE)
        assert shipped.shape == np.asarray(im).shape
        # the script redraws what is shipped (allowing a resampler's rounding between versions)
        assert float(np.abs(shipped.astype(int) - np.asarray(im, int)).mean()) < 1.0, name
        assert os.path.getsize(str(FACADES / f"{name}.png")) < 100_000


def test_outlines_keep_the_contract():
    for name in NAMES:
        for s in fi.detect_shapes(str(FACADES / f"{name}.png")):
            assert set(s) == {"shape", "kind", "outline"}
            o = np.asarray(s["outline"], float)
            assert o.ndim == 2 and o.shape[1] == 2 and (o >= 0).all() and (o <= 1).all()
            x, y = o[:, 0], o[:, 1]
            assert 0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) > 0  # counter-clockwise, v up
            assert len(o) == {"rect": 4, "triangle": 3, "circle": fi.CIRCLE_POINTS}.get(s["shape"], len(o))
            assert (s["kind"] == "door") == (o[:, 1].min() <= fi.DOOR_BAND)


# -- as photos and scans come in --------------------------------------------------------------
def test_arrays_in_any_common_layout_give_what_the_file_gives():
    path = str(FACADES / "clean_shapes.png")
    want = fi.detect_shapes(path)
    grey = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    rgb = np.repeat(grey[:, :, None], 3, axis=2)
    assert fi.detect_shapes(grey) == want
    assert fi.detect_shapes(rgb) == want
    assert fi.detect_shapes(grey.astype(np.float32) / 255.0) == want
    # ink on a transparent sheet: what is transparent is paper
    rgba = np.zeros(grey.shape + (4,), np.uint8)
    rgba[:, :, 3] = 255 - grey
    assert fi.detect_shapes(rgba) == want


def test_a_slanted_compressed_photo_of_the_sketch_is_rectified():
    """clean_two_floors photographed at an angle, 1.4x larger, JPEG at quality 60: the facade's
    outline is mapped back to a rectangle, so the shapes land where they were drawn."""
    img = cv2.imread(str(FACADES / "clean_two_floors.png"))
    h, w = img.shape[:2]
    src = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    dst = np.float32([[30, 10], [w * 1.4 - 60, 40], [w * 1.4 - 20, h * 1.4 - 15], [10, h * 1.4 - 5]])
    photo = cv2.warpPerspective(img, cv2.getPerspectiveTransform(src, dst), (int(w * 1.4), int(h * 1.4)),
                                borderValue=(255, 255, 255))
    ok, jpg = cv2.imencode(".jpg", photo, [cv2.IMWRITE_JPEG_QUALITY, 60])
    found = fi.detect_shapes(cv2.imdecode(jpg, cv2.IMREAD_COLOR)[:, :, ::-1])
    _match(found, _truth("clean_two_floors"), 0.006)


def test_a_large_scan_is_reduced_and_finds_the_same():
    img = cv2.imread(str(FACADES / "hand_drawn.png"))
    big = cv2.resize(img, None, fx=3.0, fy=3.0, interpolation=cv2.INTER_CUBIC)  # 1920 x 1440
    assert max(big.shape) > fi.WORK_SIZE
    _match(fi.detect_shapes(big), _truth("hand_drawn"), 0.012)


# -- the rules, on shapes drawn here --------------------------------------------------------------
W, H = 600, 400


def _sheet():
    return np.full((H, W), 250, np.uint8)


def _rect(img, u0, v0, u1, v1, thick=3):
    cv2.rectangle(img, (round(u0 * W), round((1 - v1) * H)), (round(u1 * W), round((1 - v0) * H)), 20, thick, cv2.LINE_AA)


def test_door_is_the_bottom_edge_within_five_percent_of_the_height():
    img = _sheet()
    _rect(img, 0.10, 0.04, 0.25, 0.40)  # bottom at 4%: a door
    _rect(img, 0.40, 0.065, 0.55, 0.40)  # 6.5%: a window
    _rect(img, 0.70, 0.50, 0.85, 0.80)  # high up: a window
    found = fi.detect_shapes(img)
    truth = [{"shape": "rect", "kind": k, "bbox": b, "center": [(b[0] + b[2]) / 2, (b[1] + b[3]) / 2]}
             for k, b in (("door", [0.10, 0.04, 0.25, 0.40]), ("window", [0.40, 0.065, 0.55, 0.40]),
                          ("window", [0.70, 0.50, 0.85, 0.80]))]
    _match(found, truth, 0.006)


def test_one_thick_stroke_is_one_shape_along_its_middle():
    """A marker line 14 px wide is wider than the closing kernel: Canny gives two loops, four
    contours; they are one stroke, and the outline runs along the middle of the line."""
    img = _sheet()
    _rect(img, 0.30, 0.30, 0.70, 0.75, thick=14)
    found = fi.detect_shapes(img)
    assert [(s["shape"], s["kind"]) for s in found] == [("rect", "window")]
    assert np.abs(_bbox(found[0]["outline"]) - [0.30, 0.30, 0.70, 0.75]).max() < 0.006


def test_panes_and_marks_inside_an_opening_are_its_details():
    img = _sheet()
    _rect(img, 0.2, 0.3, 0.5, 0.8)
    cv2.line(img, (int(0.35 * W), int(0.2 * H)), (int(0.35 * W), int(0.7 * H)), 20, 2)  # a glazing bar
    _rect(img, 0.25, 0.55, 0.30, 0.65)  # a small box drawn inside the window
    found = fi.detect_shapes(img)
    assert len(found) == 1 and found[0]["shape"] == "rect"
    assert np.abs(_bbox(found[0]["outline"]) - [0.2, 0.3, 0.5, 0.8]).max() < 0.006


def test_doors_standing_on_a_ground_line():
    """No facade outline, a ground line and two doors drawn as three sides on it: the line
    closes them, each is a door; the line itself is an open stroke and no opening."""
    img = _sheet()
    y = int(0.98 * H)
    cv2.line(img, (10, y), (W - 10, y), 20, 3, cv2.LINE_AA)
    for u0 in (0.2, 0.6):
        x0, x1, top = int(u0 * W), int((u0 + 0.12) * W), int(0.45 * H)
        cv2.polylines(img, [np.int32([[x0, y], [x0, top], [x1, top], [x1, y]]).reshape(-1, 1, 2)], False, 20, 3, cv2.LINE_AA)
    found = fi.detect_shapes(img)
    assert [(s["shape"], s["kind"]) for s in found] == [("rect", "door"), ("rect", "door")]
    assert [round(_bbox(s["outline"])[0], 2) for s in found] == [0.2, 0.6]


def test_a_ground_line_is_the_facade_bottom():
    """No outline, but a ground line at 80% of the sheet's height with the street below it
    empty: the facade ends there, so a door standing on it is a door (v from 0) and the window
    is measured from the line, not from the paper's edge."""
    img = _sheet()
    gy = 0.8 * H
    cv2.line(img, (20, int(gy)), (W - 20, int(gy)), 20, 3, cv2.LINE_AA)
    x0, x1, top = int(0.2 * W), int(0.32 * W), int(0.35 * H)
    cv2.polylines(img, [np.int32([[x0, gy], [x0, top], [x1, top], [x1, gy]]).reshape(-1, 1, 2)], False, 20, 3, cv2.LINE_AA)
    cv2.rectangle(img, (int(0.6 * W), int(0.2 * H)), (int(0.75 * W), int(0.5 * H)), 20, 3, cv2.LINE_AA)
    found = fi.detect_shapes(img)
    fv = lambda y: 1 - y / gy  # noqa: E731  (image y -> facade v)
    truth = [{"shape": "rect", "kind": "door", "bbox": [0.2, 0.0, 0.32, fv(top)]},
             {"shape": "rect", "kind": "window", "bbox": [0.6, fv(0.5 * H), 0.75, fv(0.2 * H)]}]
    for t in truth:
        t["center"] = [(t["bbox"][0] + t["bbox"][2]) / 2, (t["bbox"][1] + t["bbox"][3]) / 2]
    _match(found, truth, 0.01)
    # the same line with a shape drawn below it is no ground: the sheet's bottom is
    _rect(img, 0.45, 0.03, 0.55, 0.12)
    kinds = sorted(s["kind"] for s in fi.detect_shapes(img))
    assert kinds == ["door", "window", "window"]  # the low box is the door now; the one on the line is not


def test_open_strokes_specks_and_paper_grain_are_no_shapes():
    rng = np.random.default_rng(0)
    img = _sheet().astype(float) + rng.normal(0, 6, (H, W))  # grain
    img = img.clip(0, 255).astype(np.uint8)
    cv2.line(img, (20, 380), (580, 380), 20, 3)  # a ground line
    for i in range(6):  # hatching
        cv2.line(img, (400 + 12 * i, 100), (430 + 12 * i, 160), 40, 2)
    cv2.circle(img, (100, 100), 2, 20, -1)  # a speck
    assert fi.detect_shapes(img) == []
    assert fi.detect_shapes(_sheet()) == []  # an empty sheet


def test_a_facade_outline_with_nothing_in_it_is_no_opening():
    img = _sheet()
    _rect(img, 0.05, 0.05, 0.95, 0.95)
    # a lone big outline holds nothing, so it is not taken for the facade: it is one shape
    found = fi.detect_shapes(img)
    assert len(found) == 1 and np.abs(_bbox(found[0]["outline"]) - [0.05, 0.05, 0.95, 0.95]).max() < 0.006


# -- bad input: one line ----------------------------------------------------------------------------
def _one_line(e, *needles):
    msg = str(e.value)
    assert "\n" not in msg and len(msg) < 200, msg
    for n in needles:
        assert n in msg, msg


def test_bad_files_are_one_line_errors(tmp_path):
    good = (FACADES / "clean_shapes.png").read_bytes()
    cases = {
        "empty.png": b"",
        "corrupt.png": bytes(np.random.default_rng(1).integers(0, 256, 4000, dtype=np.uint8)),
        "truncated.png": good[: len(good) // 3],
        "text.jpg": b"this is not a picture\n" * 20,
    }
    for name, data in cases.items():
        p = tmp_path / name
        p.write_bytes(data)
        with pytest.raises(fi.FacadeImageError) as e:
            fi.detect_shapes(str(p))
        _one_line(e, str(p))
    with pytest.raises(fi.FacadeImageError) as e:
        fi.detect_shapes(str(tmp_path / "missing.png"))
    _one_line(e, "cannot read")
    with pytest.raises(fi.FacadeImageError) as e:
        fi.detect_shapes(str(tmp_path))
    _one_line(e, "not a regular file")


def _png_header(w, h):
    """A PNG that declares w x h pixels and holds none (a decompression bomb's header)."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)) + chunk(b"IEND", b"")


def test_huge_images_are_refused_before_decoding(tmp_path):
    for (w, h), needle in (((8000, 8000), "megapixel limit"), ((40000, 40000), "too large")):
        p = tmp_path / f"big{w}.png"
        p.write_bytes(_png_header(w, h))
        with pytest.raises(fi.FacadeImageError) as e:
            fi.detect_shapes(str(p))
        _one_line(e, str(p), needle)


def test_bad_arrays_are_one_line_errors():
    for bad, needle in ((np.zeros((0, 0), np.uint8), "empty"), (np.zeros((10, 10, 2), np.uint8), "shape"),
                        (np.full((50, 50), np.nan), "NaN"), (np.zeros((8, 8), np.uint8), "too small"),
                        (np.array([["a"]]), "dtype")):
        with pytest.raises(fi.FacadeImageError) as e:
            fi.detect_shapes(bad)
        _one_line(e, needle)


def test_without_opencv_the_error_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "cv2", None)
    with pytest.raises(fi.FacadeImageError) as e:
        fi.detect_shapes(str(FACADES / "clean_shapes.png"))
    _one_line(e, "pip install", "facade")


# -- the command ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """Built by the `sketch` command: a 2-floor cuboid 15 m across (7 m high at the default
    1:100) and beside it a 20 m tower. Returns (scene path, the report's two blocks)."""
    from buildingsketch.engine.bench.harness import template_strokes
    from buildingsketch.engine.cli import main

    d = tmp_path_factory.mktemp("facade_scene")
    low = template_strokes("cuboid", 3, at=(0.0, 0.0), size=0.15, top=0.07, outline_only=True)
    tower = template_strokes("cuboid", 5, at=(0.4, 0.0), size=0.1, top=0.2, outline_only=True)
    drum = template_strokes("cylinder", 2, at=(-0.4, 0.0), size=0.12, top=0.07, outline_only=True)
    (d / "in.json").write_text(json.dumps({"blocks": [{"strokes": [s.tolist() for s in low]},
                                                      {"strokes": [s.tolist() for s in tower]},
                                                      {"strokes": [s.tolist() for s in drum]}]}))
    assert main(["sketch", str(d / "in.json"), "--out", str(d / "out")]) == 0
    rep = json.loads((d / "out" / "report.json").read_text())
    assert [(b["type"], b["floors"]) for b in rep["blocks"]][0] == ("cuboid", 2), rep["blocks"]
    assert rep["blocks"][1]["floors"] >= 6 and rep["blocks"][2]["type"] == "cylinder"
    return str(d / "out" / "scene.bsscene"), rep["blocks"][0], rep["blocks"][1], rep["blocks"][2]


def _cli(capsys, *argv):
    from buildingsketch.engine.cli import main

    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_detect_only_prints_the_shapes(capsys):
    path = str(FACADES / "clean_two_floors.png")
    rc, out, err = _cli(capsys, "facade", path, "--detect-only")
    assert rc == 0 and err == ""
    assert json.loads(out)["shapes"] == fi.detect_shapes(path)


@pytest.mark.parametrize("case", ["corrupt", "empty", "no_shapes", "no_block", "no_face", "not_a_scene", "all_refused",
                                  "bad_floors"])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, scene, case):
    path, block, *_ = scene
    image = str(FACADES / "clean_two_floors.png")
    bid, face = block["id"], 0
    if case == "corrupt":
        image = str(tmp_path / "bad.png")
        open(image, "wb").write(b"\x89PNG\r\n\x1a\n" + b"\0" * 100)
    elif case == "empty":
        image = str(tmp_path / "empty.png")
        open(image, "wb").close()
    elif case == "no_shapes":
        image = str(tmp_path / "blank.png")
        cv2.imwrite(image, _sheet())
    elif case == "no_block":
        bid = 999
    elif case == "no_face":
        face = len(block["footprint"])
    elif case == "not_a_scene":
        path = image
    elif case == "all_refused":  # a two-storey sketch over a 7-storey tower: every opening crosses a slab
        bid = scene[2]["id"]
    extra = ["--floors", "2-3"] if case == "bad_floors" else []
    out = tmp_path / "out"
    before = open(path, "rb").read()
    rc, stdout, err = _cli(capsys, "facade", image, "--scene", path, "--block", str(bid), "--face", str(face),
                           "--out", str(out), *extra)
    assert rc == 2, (stdout, err)
    assert err.count("\n") == 1 and err.startswith("buildingsketch: error: "), err
    assert not out.exists()
    assert open(path, "rb").read() == before  # the input scene is untouched


def _openings(scene_path, entry):
    """The openings stored with the block made by `entry` in a saved scene."""
    from buildingsketch.components import Openings
    from buildingsketch.engine.io.scene import load_scene

    eng = load_scene(scene_path)
    try:
        e = next(e for e, p in eng.blocks() if p.entry == entry)
        return list(eng.component(e, Openings).items), eng.digest()
    finally:
        eng.close()


def test_the_command_cuts_the_sketch_into_the_facade(tmp_path, capsys, scene):
    path, block, *_ = scene
    out = tmp_path / "out"
    image = str(FACADES / "clean_two_floors.png")
    rc, stdout, err = _cli(capsys, "facade", image, "--scene", path, "--block", str(block["id"]), "--face", "1",
                           "--out", str(out))
    assert rc == 0, (stdout, err)
    assert "9 of 9 opening(s)" in stdout and err == ""
    for f in ("scene.bsscene", "model.glb", "model.obj", "model.mtl", "report.json", "facade_detected.png"):
        assert (out / f).is_file(), f
    assert not [p for p in os.listdir(out) if p.startswith(".")]  # no staging folder left behind
    rep = json.loads((out / "report.json").read_text())
    b = next(b for b in rep["blocks"] if b["entry"] == block["entry"])
    assert b["watertight"] and b["triangles"] > block["triangles"]
    cut = [o for o in b["openings"] if o["source"] == "image"]
    assert sorted((o["kind"], o["shape"], o["face"]) for o in cut) == sorted([("window", "rect", 1)] * 8 + [("door", "rect", 1)])
    # the openings sit where they were drawn, in the facade's own coordinates
    items, _ = _openings(str(out / "scene.bsscene"), block["entry"])
    truth = _truth("clean_two_floors")
    found = [{"shape": o.shape, "kind": o.kind, "outline": o.outline} for o in items if o.source == "image"]
    _match(found, truth, 0.02)
    # the input scene is untouched: it still has no openings
    assert _openings(path, block["entry"])[0] == []


def test_floors_put_a_short_sketch_on_a_tall_block(tmp_path, capsys, scene):
    path, _, tower, _ = scene
    out = tmp_path / "out"
    rc, stdout, err = _cli(capsys, "facade", str(FACADES / "hand_drawn.png"), "--scene", path, "--block", str(tower["id"]),
                           "--face", "0", "--floors", "1-2", "--out", str(out))
    assert rc == 0, (stdout, err)
    items, _ = _openings(str(out / "scene.bsscene"), tower["entry"])
    n = tower["floors"]
    found = [{"shape": o.shape, "kind": o.kind, "outline": o.outline} for o in items if o.source == "image"]
    assert len(found) == 8
    truth = [dict(t, bbox=[t["bbox"][0], t["bbox"][1] * 2 / n, t["bbox"][2], t["bbox"][3] * 2 / n],
                  center=[t["center"][0], t["center"][1] * 2 / n]) for t in _truth("hand_drawn")]
    rest = [t for t in truth if t["shape"] != "circle"]
    _match([f for f in found if f["shape"] != "circle"], rest, 0.02)
    # the round window keeps its centre and is round on the wall, not stretched with the sketch
    (circle,) = [f for f in found if f["shape"] == "circle"]
    (want,) = [t for t in truth if t["shape"] == "circle"]
    bb = _bbox(circle["outline"])
    assert np.abs((bb[:2] + bb[2:]) / 2 - want["center"]).max() < 0.01
    wall_w = np.linalg.norm(np.subtract(*np.asarray(tower["footprint"])[:2])) * 1.0
    width_m, height_m = (bb[2] - bb[0]) * wall_w, (bb[3] - bb[1]) * tower["height"]
    assert width_m == pytest.approx(height_m, rel=0.03)


def test_round_circles_keeps_centre_and_area_on_the_wall():
    a = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    circ = {"shape": "circle", "kind": "window", "outline": np.c_[0.5 + 0.1 * np.cos(a), 0.4 + 0.1 * np.sin(a)].tolist()}
    rect = {"shape": "rect", "kind": "window", "outline": [[0.1, 0.1], [0.2, 0.1], [0.2, 0.3], [0.1, 0.3]]}
    c2, r2 = fi.round_circles([circ, rect], aspect=2.0)  # a wall twice as wide as high
    assert r2 == rect
    o = np.asarray(c2["outline"])
    w, h = np.ptp(o[:, 0]) * 2.0, np.ptp(o[:, 1])  # in wall heights
    assert w == pytest.approx(h, rel=1e-3)
    assert np.allclose((o.min(0) + o.max(0)) / 2, [0.5, 0.4], atol=1e-3)
    area = lambda p: 0.5 * abs(np.dot(p[:, 0], np.roll(p[:, 1], -1)) - np.dot(p[:, 1], np.roll(p[:, 0], -1)))  # noqa: E731
    assert area(o) == pytest.approx(area(np.asarray(circ["outline"])), rel=0.01)


def test_without_the_openings_core_the_command_says_so(tmp_path, capsys, scene, monkeypatch):
    from buildingsketch.engine import actions

    monkeypatch.delattr(actions, "cut_openings")
    path, block, *_ = scene
    rc, _, err = _cli(capsys, "facade", str(FACADES / "clean_two_floors.png"), "--scene", path,
                      "--block", str(block["id"]), "--face", "0", "--out", str(tmp_path / "out"))
    assert rc == 2 and "cut_openings" in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_spread_over_keeps_proportions_along_several_walls():
    sq = {"shape": "rect", "kind": "window", "outline": [[0.25, 0.2], [0.5, 0.2], [0.5, 0.4], [0.25, 0.4]]}
    (out,) = fi.spread_over([sq], [1.0, 3.0])  # 1 m then 3 m: u 0.25 is the end of the first wall
    assert [round(u, 6) for u, _ in out["outline"]] == [1.0, round(1 + 1 / 3, 6), round(1 + 1 / 3, 6), 1.0]
    assert [v for _, v in out["outline"]] == [0.2, 0.2, 0.4, 0.4]
    assert fi.spread_over([sq], [2.0]) == [sq]


def test_whole_facade_wraps_the_sketch_round_a_drum(tmp_path, capsys, scene):
    """A cylinder's wall is one facade of many short edges: with --whole-facade the sketch
    spans all of them, where a single edge (a few tens of centimetres) could hold nothing."""
    path, *_, drum = scene
    image = str(FACADES / "clean_two_floors.png")
    rc, _, err = _cli(capsys, "facade", image, "--scene", path, "--block", str(drum["id"]), "--face", "0",
                      "--out", str(tmp_path / "one_edge"))
    assert rc == 2 and "no shape could be cut" in err and not (tmp_path / "one_edge").exists()
    out = tmp_path / "out"
    rc, stdout, err = _cli(capsys, "facade", image, "--scene", path, "--block", str(drum["id"]), "--face", "0",
                           "--whole-facade", "--out", str(out))
    assert rc == 0, (stdout, err)
    items, _ = _openings(str(out / "scene.bsscene"), drum["entry"])
    n = len(drum["footprint"])
    us = np.concatenate([np.asarray(o.outline)[:, 0] for o in items if o.source == "image"])
    assert len([o for o in items if o.source == "image"]) >= 8
    assert us.min() < 0.15 * n and us.max() > 0.85 * n  # round the whole drum, as drawn across the sheet


def test_the_python_function_does_what_the_command_does(scene):
    """cut_image: detect, place, cut; one undoable command, so an undo gives the block back."""
    from buildingsketch.components import Openings, Primitive
    from buildingsketch.engine.io.scene import load_scene

    path, block, *_ = scene
    eng = load_scene(path)
    try:
        e = next(e for e, p in eng.blocks() if p.entry == block["entry"])
        mesh_before, digest_before = eng.component(e, Primitive).mesh, eng.digest()
        res = fi.cut_image(eng, e, 1, str(FACADES / "clean_shapes.png"))
        assert res["refused"] == [] and res["face"] == 1 and res["edges"] == [1]
        assert res["shapes"] == fi.detect_shapes(str(FACADES / "clean_shapes.png"))
        items = eng.component(e, Openings).items
        assert sorted(o.shape for o in items) == sorted(s["shape"] for s in res["shapes"])
        assert eng.digest() != digest_before
        with eng.active():
            eng.commands.undo()
        assert eng.component(e, Openings).items == [] and eng.component(e, Primitive).mesh is mesh_before
        with pytest.raises(fi.FacadeImageError, match="no closed shapes"):
            blank = np.full((200, 300), 255, np.uint8)
            fi.cut_image(eng, e, 1, blank)
        with pytest.raises(fi.FacadeImageError, match="outside the block's floors"):
            fi.cut_image(eng, e, 1, str(FACADES / "clean_shapes.png"), floors=(2, 3))
    finally:
        eng.close()
