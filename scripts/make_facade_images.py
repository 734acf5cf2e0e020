"""Draw the example facade sketch images (assets/facades/*.png) and their truth (*.json).

Each image is drawn from a list of shapes given in facade pixels (x right, y up from the
facade's bottom-left corner); the truth file holds the same shapes in facade coordinates
(u, v in [0, 1], v up) with their kind, straight from these drawing parameters, so the tests
compare the detector (engine/geometry/facade_image.py) with what was drawn, not with itself.

    clean_two_floors  a facade outline, 2 floors of rectangular windows (the upper ones with a
                      cross of glazing bars), a door standing on the outline's bottom edge
    clean_shapes      no outline (the image is the facade): rectangle, arched, round and
                      triangular windows and a free-standing door
    hand_drawn        a pencil-like sketch: wobbly lines drawn one side at a time with overshoot
                      at the corners, uneven pressure, small gaps, the whole sheet turned 2.5
                      degrees, on textured paper

Deterministic (fixed seeds); drawn 4x supersampled with PIL and reduced, so lines are
antialiased as a scan's are.

    python scripts/make_facade_images.py [--out assets/facades]
"""
from __future__ import annotations

import argparse
import json
import math
import os

import numpy as np
from PIL import Image, ImageDraw, ImageFilter

SS = 4  # supersampling factor


# -- shapes, in facade pixels (x right, y up from the facade's bottom-left corner) -------------
def rect(x0, y0, x1, y1, kind="window", bars=False):
    return {"shape": "rect", "kind": kind, "poly": [(x0, y0), (x1, y0), (x1, y1), (x0, y1)], "bars": bars}


def arched(x0, y0, x1, y1, n=24):
    """A rectangle with a half disc on top; (y1 is the top of the arch)."""
    r = (x1 - x0) / 2
    cx, spring = (x0 + x1) / 2, y1 - r
    arc = [(cx + r * math.cos(math.pi * i / n), spring + r * math.sin(math.pi * i / n)) for i in range(n + 1)]
    return {"shape": "custom", "kind": "window", "poly": [(x0, y0), (x1, y0)] + arc[1:-1] + [(x0, spring)]}


def circle(cx, cy, r, n=64):
    return {"shape": "circle", "kind": "window",
            "poly": [(cx + r * math.cos(2 * math.pi * i / n), cy + r * math.sin(2 * math.pi * i / n)) for i in range(n)]}


def triangle(x0, y0, x1, y1):
    return {"shape": "triangle", "kind": "window", "poly": [(x0, y0), (x1, y0), ((x0 + x1) / 2, y1)]}


def two_floors():
    fw, fh = 560, 380
    shapes = []
    for row, (y0, y1, bars) in enumerate(((215, 335, True), (70, 170, False))):
        for x0 in (50, 150, 380, 470):
            shapes.append(rect(x0, y0, x0 + 60, y1, bars=bars))
    shapes.append(rect(245, 0, 315, 150, kind="door"))  # stands on the outline's bottom edge
    return {"size": (640, 480), "frame": (40, 50, 40 + fw, 50 + fh), "outline": True, "shapes": shapes,
            "style": "clean", "seed": 1}


def shapes_mix():
    shapes = [
        rect(40, 250, 120, 360),
        arched(180, 240, 260, 380),
        circle(350, 310, 45),
        triangle(440, 260, 580, 370),
        rect(60, 60, 150, 160),
        rect(270, 8, 350, 200, kind="door"),  # 8 px above the bottom: within 5% of 480
        arched(440, 50, 520, 190),
    ]
    return {"size": (640, 480), "frame": (0, 0, 640, 480), "outline": False, "shapes": shapes,
            "style": "clean", "seed": 2}


def hand_drawn():
    fw, fh = 520, 360
    shapes = [rect(x0, 205, x0 + 62, 315) for x0 in (45, 160, 330, 420)]
    shapes += [rect(x0, 60, x0 + 62, 160) for x0 in (45, 420)]
    shapes.append(rect(215, 0, 300, 150, kind="door"))
    shapes.append(circle(370, 110, 36))
    return {"size": (640, 480), "frame": (60, 60, 60 + fw, 60 + fh), "outline": True, "shapes": shapes,
            "style": "hand", "seed": 3, "rotate_deg": 2.5}


SKETCHES = {"clean_two_floors": two_floors, "clean_shapes": shapes_mix, "hand_drawn": hand_drawn}


# -- drawing ------------------------------------------------------------------------------------
def _to_px(spec, pts):
    """Facade pixels (y up) -> image pixels at supersampled scale (y down)."""
    x0, y0, x1, y1 = spec["frame"]
    return [((x0 + x) * SS, (y1 - y) * SS) for x, y in pts]


def _outline_and_bars(spec):
    """Every closed polyline to draw, in facade pixels: the facade outline, each shape, and the
    glazing bars (open polylines) of windows that have them."""
    x0, y0, x1, y1 = spec["frame"]
    closed, open_ = [], []
    if spec["outline"]:
        closed.append([(0, 0), (x1 - x0, 0), (x1 - x0, y1 - y0), (0, y1 - y0)])
    for s in spec["shapes"]:
        closed.append(s["poly"])
        if s.get("bars"):
            (a, b), (c, d) = s["poly"][0], s["poly"][2]
            open_.append([((a + c) / 2, b), ((a + c) / 2, d)])
            open_.append([(a, (b + d) / 2), (c, (b + d) / 2)])
    return closed, open_


def _draw_clean(spec) -> Image.Image:
    w, h = spec["size"]
    im = Image.new("L", (w * SS, h * SS), 255)
    dr = ImageDraw.Draw(im)
    closed, open_ = _outline_and_bars(spec)
    for poly in closed:
        p = _to_px(spec, poly)
        dr.line(p + [p[0]], fill=25, width=3 * SS, joint="curve")
    for line in open_:
        dr.line(_to_px(spec, line), fill=25, width=2 * SS)
    return im.resize((w, h), Image.LANCZOS)


def _wobbly(rng, a, b, overshoot):
    """Points along a hand-drawn line from a to b (supersampled px): extended past both ends,
    bent by a slow random wave of about 1 px (final scale)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    length = float(np.hypot(*d)) or 1.0
    t_dir, n_dir = d / length, np.array([-d[1], d[0]]) / length
    e0, e1 = rng.uniform(0, overshoot, 2) * SS
    n = max(int(length / (2 * SS)), 8)
    s = np.linspace(-e0, length + e1, n)
    amp = rng.uniform(0.6, 1.3) * SS
    wave = amp * np.sin(2 * np.pi * (s / length) * rng.uniform(0.5, 1.5) + rng.uniform(0, 2 * np.pi))
    wave += 0.3 * SS * np.sin(2 * np.pi * (s / length) * rng.uniform(3, 5) + rng.uniform(0, 2 * np.pi))
    return a + s[:, None] * t_dir + wave[:, None] * n_dir


def _pencil(dr, rng, pts, gap_prob):
    """One stroke with uneven pressure (width 2-4 px, grey 35-110) and now and then a small gap."""
    base = rng.uniform(0, 1)
    k = len(pts)
    skip_at = int(rng.integers(k // 4, 3 * k // 4)) if rng.random() < gap_prob else -1
    for i in range(k - 1):
        if skip_at >= 0 and skip_at <= i < skip_at + 1:  # a gap of about 2 px (final scale)
            continue
        p = 0.5 + 0.5 * math.sin(2 * math.pi * (i / k + base))  # pressure along the stroke
        width = int(round((2.0 + 2.0 * p) * SS))
        grey = int(110 - 75 * p + rng.integers(-8, 9))
        dr.line([tuple(pts[i]), tuple(pts[i + 1])], fill=grey, width=width, joint="curve")


def _draw_hand(spec) -> Image.Image:
    w, h = spec["size"]
    rng = np.random.default_rng(spec["seed"])
    # a transparent sheet of strokes, turned as a scan is, then laid on paper
    ink = Image.new("L", (w * SS, h * SS), 255)
    dr = ImageDraw.Draw(ink)
    closed, open_ = _outline_and_bars(spec)
    for poly, is_closed in [(p, True) for p in closed] + [(p, False) for p in open_]:
        p = _to_px(spec, poly)
        if is_closed and len(p) > 8:  # a round shape: one loop, its ends not quite meeting
            start = int(rng.integers(len(p)))
            pts = np.asarray(p[start:] + p[:start] + p[start:start + 5], float)  # a little past closing
            pts += rng.normal(0, 0.6 * SS, pts.shape)
            pts = np.array([np.convolve(pts[:, i], np.ones(5) / 5, mode="valid") for i in range(2)]).T
            _pencil(dr, rng, pts, gap_prob=0.0)
            continue
        segs = list(zip(p, p[1:] + p[:1])) if is_closed else list(zip(p, p[1:]))
        for a, b in segs:  # one stroke per side, as people draw boxes
            _pencil(dr, rng, _wobbly(rng, a, b, overshoot=6 if is_closed else 0), gap_prob=0.3)
    ink = ink.rotate(spec.get("rotate_deg", 0.0), resample=Image.BICUBIC, fillcolor=255)
    ink = ink.resize((w, h), Image.LANCZOS)
    # paper: a slow blotchy tone plus fine grain (kept coarse-grained so the PNG stays small)
    blotch = rng.normal(0, 1, (h // 16 + 1, w // 16 + 1))
    blotch = np.asarray(Image.fromarray(((blotch * 20) + 128).clip(0, 255).astype(np.uint8)).resize((w, h), Image.BICUBIC), float) - 128
    grain = np.kron(rng.normal(0, 2.0, (h // 2 + 1, w // 2 + 1)), np.ones((2, 2)))[:h, :w]
    paper = 232 + 0.35 * blotch + grain
    a = np.asarray(ink, float) / 255.0
    out = paper * a  # ink multiplies, as graphite on paper does
    out = np.asarray(Image.fromarray(out.clip(0, 255).astype(np.uint8)).filter(ImageFilter.SMOOTH), float)
    out = np.round(out / 4) * 4  # a scanner's few grey levels keep the file small
    return Image.fromarray(out.clip(0, 255).astype(np.uint8))


def draw(name: str) -> tuple[Image.Image, list[dict]]:
    """The image and its truth: each shape's kind, class, facade-coordinate bounding box
    [u0, v0, u1, v1], centre [u, v] and outline, from the drawing parameters."""
    spec = SKETCHES[name]()
    im = _draw_hand(spec) if spec["style"] == "hand" else _draw_clean(spec)
    x0, y0, x1, y1 = spec["frame"]
    fw, fh = x1 - x0, y1 - y0
    truth = []
    for s in spec["shapes"]:
        uv = np.asarray(s["poly"], float) / [fw, fh]
        lo, hi = uv.min(axis=0), uv.max(axis=0)
        truth.append({"shape": s["shape"], "kind": s["kind"],
                      "bbox": [round(float(c), 4) for c in (*lo, *hi)],
                      "center": [round(float(c), 4) for c in (lo + hi) / 2],
                      "outline": [[round(float(u), 4), round(float(v), 4)] for u, v in uv]})
    return im, truth


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "assets", "facades"))
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    for name in SKETCHES:
        im, truth = draw(name)
        png = os.path.join(args.out, f"{name}.png")
        im.save(png, optimize=True)
        with open(os.path.join(args.out, f"{name}.json"), "w") as f:
            json.dump({"image": f"{name}.png", "size": list(im.size), "shapes": truth}, f, indent=1)
            f.write("\n")
        print(f"{png}: {len(truth)} shapes, {os.path.getsize(png) // 1024} KB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
