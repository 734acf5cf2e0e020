"""Shapes found in a photo or scan of a facade sketch, as the CSG paper's Algorithm 1 finds them.

    load -> Gaussian blur -> grayscale -> Canny -> morphological closing -> contours (a tree)
         -> polygon approximation (cv2.approxPolyDP) -> triangle | rect | circle | custom
         -> door when the bottom edge is within 5% of the facade height of its bottom, else window

`detect_shapes(image)` returns one dict per opening:

    {"shape": "rect" | "triangle" | "circle" | "custom", "kind": "window" | "door",
     "outline": [[u, v], ...]}     # counter-clockwise, u left -> right, v bottom -> top, in [0, 1]

What the paper leaves open, decided here:
- A pen line has two edges, so Canny gives every stroke an inner and an outer contour (four when
  the line is thicker than the closing kernel). Contours nested within a line width of each other
  are one stroke; the opening is the region the stroke encloses, grown by half the line width, so
  outlines follow the middle of the drawn line and overshooting corners do not count.
- The facade itself: a closed outline spanning at least half the image each way that holds other
  shapes is the facade, not an opening. u, v are then measured in it (its four corners are mapped
  to the unit square, which undoes a photo's slant or a scan's slight turn) and regions it closes
  with another stroke (a door standing on its bottom edge) are openings. Without one, the image
  is the facade.
- Lines inside an opening (glazing bars, panes) are details of that opening, not openings.
- Open strokes (a ground line, hatching), specks, and regions under 2% of the facade's smaller
  side are ignored.
- Rectangles are beautified (minimum-area rectangle, squared to the axes when within 10 degrees),
  circles become a 48-gon of the same area; triangles and custom polygons keep the approximated
  corners.

OpenCV (opencv-python-headless, the optional `facade` extra) is imported when first needed.
Bad input raises FacadeImageError with a one-line message.
"""
from __future__ import annotations

import io
import math
import os
import warnings
from dataclasses import dataclass

import numpy as np

MAX_FILE_BYTES = 64 << 20
MAX_PIXELS = 50_000_000  # a decompression bomb is refused before it is decoded
WORK_SIZE = 1600  # longer images are reduced to this many pixels on their longest side first
DOOR_BAND = 0.05  # the CSG paper: bottom edge below 5% of the image height -> door
MIN_SIZE = 0.02  # of the facade's smaller side
SQUARE_DEG = 10.0  # a rectangle turned less than this is squared to the axes
CIRCLE_POINTS = 48


class FacadeImageError(ValueError):
    """A one-line reason why an image could not be read as a facade sketch."""


def _cv2():
    try:
        import cv2
    except ImportError:
        raise FacadeImageError("facade images need OpenCV: pip install 'buildingsketch[facade]' "
                               "(or opencv-python-headless)") from None
    return cv2


# -- loading ------------------------------------------------------------------------------------
def load_image(image) -> np.ndarray:
    """An (H, W, 3) uint8 array (BGR, as OpenCV uses) from a path or an array. Arrays may be
    (H, W) grey, or (H, W, 3) / (H, W, 4) RGB(A) as PIL and imageio give them, uint8, uint16,
    bool or float in [0, 1]; transparent pixels count as white paper."""
    cv2 = _cv2()
    if isinstance(image, (str, bytes, os.PathLike)):
        return _load_file(os.fsdecode(image) if isinstance(image, bytes) else os.fspath(image))
    what = "image array"
    try:
        a = np.asarray(image)
    except Exception as e:
        raise FacadeImageError(f"{what}: not an array ({type(e).__name__})") from None
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] not in (3, 4)):
        raise FacadeImageError(f"{what}: shape {a.shape} is not (H, W), (H, W, 3) or (H, W, 4)")
    if a.size == 0:
        raise FacadeImageError(f"{what}: empty ({a.shape[0]}x{a.shape[1]} pixels)")
    if a.dtype == bool:
        a = a.astype(np.uint8) * 255
    elif a.dtype.kind == "f":
        if not np.isfinite(a).all():
            raise FacadeImageError(f"{what}: has NaN or infinite values")
        a = np.clip(a * 255.0 + 0.5, 0, 255).astype(np.uint8)
    elif a.dtype == np.uint16:
        a = (a >> 8).astype(np.uint8)
    elif a.dtype != np.uint8:
        if a.dtype.kind not in "iu":
            raise FacadeImageError(f"{what}: dtype {a.dtype} is not a pixel type")
        a = np.clip(a, 0, 255).astype(np.uint8)
    if a.ndim == 2:
        return cv2.cvtColor(np.ascontiguousarray(a), cv2.COLOR_GRAY2BGR)
    if a.shape[2] == 4:
        return _over_white(np.ascontiguousarray(a[:, :, [2, 1, 0, 3]]))
    return np.ascontiguousarray(a[:, :, ::-1])


def _over_white(bgra: np.ndarray) -> np.ndarray:
    alpha = bgra[:, :, 3:4].astype(np.float32) / 255.0
    return (bgra[:, :, :3].astype(np.float32) * alpha + 255.0 * (1.0 - alpha) + 0.5).astype(np.uint8)


def _load_file(path: str) -> np.ndarray:
    cv2 = _cv2()
    from buildingsketch.engine.io.atomic import checked_size

    size = checked_size(path, MAX_FILE_BYTES, "facade images", FacadeImageError)
    if size == 0:
        raise FacadeImageError(f"{path}: empty file")
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise FacadeImageError(f"{path}: cannot read ({e.strerror})") from None
    has_alpha = False
    from PIL import Image

    try:  # the header only: size and transparency, before anything is decoded
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # the limit below says it
            with Image.open(io.BytesIO(data)) as im:
                w, h = im.size
                has_alpha = im.mode in ("RGBA", "LA", "PA") or "transparency" in im.info
    except Image.DecompressionBombError:
        raise FacadeImageError(f"{path}: image is too large to decode") from None
    except Exception:
        w = h = None  # PIL does not know it; OpenCV may
    if w is not None and w * h > MAX_PIXELS:
        raise FacadeImageError(f"{path}: {w}x{h} pixels is over the {MAX_PIXELS // 1_000_000} megapixel limit")
    buf = np.frombuffer(data, dtype=np.uint8)
    try:
        if has_alpha:
            a = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
            if a is not None and a.dtype == np.uint16:
                a = (a >> 8).astype(np.uint8)
            if a is not None and a.ndim == 3 and a.shape[2] == 4:
                a = _over_white(a)
            elif a is not None and a.ndim == 2:
                a = cv2.cvtColor(a, cv2.COLOR_GRAY2BGR)
        else:
            a = cv2.imdecode(buf, cv2.IMREAD_COLOR)  # applies a photo's EXIF orientation
    except cv2.error:
        a = None
    if a is None or a.size == 0:
        raise FacadeImageError(f"{path}: not an image OpenCV can read (corrupt, truncated or an unknown format)")
    if a.ndim != 3 or a.shape[2] != 3:
        raise FacadeImageError(f"{path}: unexpected image layout {a.shape}")
    if a.shape[0] * a.shape[1] > MAX_PIXELS:  # a format PIL could not size beforehand
        raise FacadeImageError(f"{path}: {a.shape[1]}x{a.shape[0]} pixels is over the {MAX_PIXELS // 1_000_000} megapixel limit")
    return a


# -- the contour tree ---------------------------------------------------------------------------
@dataclass
class _Region:
    points: np.ndarray  # (N, 2) float64 image pixels: the boundary of the region
    grow: float  # pixels to move the boundary outward to reach the middle of the stroke


class _Tree:
    def __init__(self, contours, hierarchy, cv2):
        self.c = [c.reshape(-1, 2).astype(np.float64) for c in contours]
        self.area = [abs(float(cv2.contourArea(c))) for c in contours]
        self.perim = [float(cv2.arcLength(c, True)) for c in contours]
        n = len(contours)
        self.children: list[list[int]] = [[] for _ in range(n)]
        self.roots: list[int] = []
        h = hierarchy.reshape(-1, 4) if hierarchy is not None else np.zeros((0, 4), int)
        for i in range(n):
            parent = int(h[i][3])
            (self.children[parent] if parent >= 0 else self.roots).append(i)

    def ring(self, outer: int, inner: list[int]) -> float:
        """The mean width of the ring between a contour and the ones nested in it."""
        return 2.0 * (self.area[outer] - sum(self.area[i] for i in inner)) / max(
            self.perim[outer] + sum(self.perim[i] for i in inner), 1e-9)

    def thin(self, hole: int, inner: list[int], gmax: float, cv2) -> bool:
        """Whether what lies between a hole and the contours inside it is nowhere wider than
        `gmax`: ink (one stroke's body between its two edges), not paper."""
        x, y, bw, bh = cv2.boundingRect(self.c[hole].astype(np.float32))
        off = np.array([x - 1, y - 1])
        mask = np.zeros((bh + 2, bw + 2), np.uint8)
        cv2.drawContours(mask, [np.round(self.c[hole] - off).astype(np.int32).reshape(-1, 1, 2)], -1, 255, cv2.FILLED)
        cv2.drawContours(mask, [np.round(self.c[i] - off).astype(np.int32).reshape(-1, 1, 2) for i in inner], -1, 0, cv2.FILLED)
        return float(cv2.distanceTransform(mask, cv2.DIST_L2, 3).max()) <= gmax / 2

    def stroke(self, o: int, gmax: float, cv2) -> tuple[list[int], list[int]]:
        """(the contours one stroke leaves, the holes it closes), from its outermost contour
        `o` inward: an edge loop's two sides, and where the line is wider than the closing
        kernel, its outer and inner edge loops (several inner ones where bars or another
        stroke divide what it closes)."""
        members, regions, todo = [o], [], [o]
        while todo:
            cur = todo.pop()
            holes = self.children[cur]
            if len(holes) == 1 and self.ring(cur, holes) <= gmax:
                h = holes[0]
                members.append(h)
                inner = self.children[h]
                if inner and self.thin(h, inner, gmax, cv2):
                    members += inner
                    todo += inner
                else:
                    regions.append(h)
            else:
                regions += holes
        return members, regions


def _solidity(cv2, pts: np.ndarray) -> float:
    hull = cv2.convexHull(pts.astype(np.float32))
    return abs(float(cv2.contourArea(pts.astype(np.float32)))) / max(abs(float(cv2.contourArea(hull))), 1e-9)


@dataclass
class _Stroke:
    members: list[int]  # its contours, outermost first
    regions: list[int]  # the holes it closes
    parent: int | None  # index of the stroke in one of whose regions this one lies
    children: list[int]


def _regions(img_bgr: np.ndarray, cv2) -> tuple[list[_Region], np.ndarray | None, float, float | None]:
    """The enclosed regions that may be openings, the facade's outline (image pixels, None when
    the image is the facade), the line width found and the ground line's y (or None)."""
    h, w = img_bgr.shape[:2]
    side = min(h, w)
    # Algorithm 1: blur, grayscale, Canny, closing, contours
    blurred = cv2.GaussianBlur(img_bgr, (5, 5), 0)
    gray = cv2.cvtColor(blurred, cv2.COLOR_BGR2GRAY)
    lo, hi = _canny_thresholds(gray)
    edges = cv2.Canny(gray, lo, hi, L2gradient=True)
    k = max(5, int(round(side * 0.008)) | 1)
    closed = cv2.morphologyEx(edges, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    found = cv2.findContours(closed, cv2.RETR_TREE, cv2.CHAIN_APPROX_NONE)
    contours, hierarchy = found[-2], found[-1]
    if not contours:
        return [], None, 0.0, None
    t = _Tree(contours, hierarchy, cv2)
    gmax = max(2.0 * k, 0.05 * side)  # the widest line taken for one stroke
    min_area = (MIN_SIZE * side) ** 2

    strokes: list[_Stroke] = []
    todo = [(r, None) for r in t.roots]
    while todo:  # contour polarity alternates with depth: roots and holes' children are outer
        o, parent = todo.pop(0)
        if t.area[o] < min_area:
            continue  # a speck, and whatever is inside it
        members, regions = t.stroke(o, gmax, cv2)
        strokes.append(_Stroke(members, regions, parent, []))
        me = len(strokes) - 1
        if parent is not None:
            strokes[parent].children.append(me)
        todo += [(g, me) for r in regions for g in t.children[r]]

    widths = [t.ring(s.members[0], s.regions) for s in strokes if len(s.regions) == 1 and len(s.members) > 1]
    line_w = float(np.median(widths)) if widths else 0.0

    # the facade: the innermost big closed outline that holds other strokes
    frame = None
    for i, s in enumerate(strokes):
        if not s.regions or not s.children:
            continue
        main = max(s.regions, key=lambda r: t.area[r])
        _, _, bw, bh = cv2.boundingRect(t.c[main].astype(np.float32))
        if bw >= 0.5 * w and bh >= 0.5 * h and (frame is None or _descends(strokes, i, frame)):
            frame = i
    regions = []
    if frame is None:
        candidates = [i for i, s in enumerate(strokes) if s.parent is None]
        frame_pts = None
    else:
        fs = strokes[frame]
        main = max(fs.regions, key=lambda r: t.area[r])
        frame_pts = t.c[main]
        # regions the facade outline closes with another stroke (a door on its bottom line)
        regions += [_Region(t.c[r], line_w / 2) for r in fs.regions if r != main and t.area[r] >= min_area]
        candidates = list(fs.children)  # what is drawn inside other openings is their detail
    for i in candidates:
        s = strokes[i]
        big = [r for r in s.regions if t.area[r] >= min_area]
        if not big:
            continue  # an open stroke or a blot: nothing inside it
        o = s.members[0]
        if len(big) == 1:  # its inside, grown to the middle of the line
            own = t.ring(o, s.regions) / 2 if len(s.members) > 1 else line_w / 2
            regions.append(_Region(t.c[big[0]], min(own, 0.75 * line_w) if line_w > 0 else own))
        elif _solidity(cv2, t.c[o]) >= 0.85 and sum(t.area[r] for r in s.regions) >= 0.5 * t.area[o]:
            regions.append(_Region(t.c[o], -line_w / 2))  # one window crossed by glazing bars
        else:
            regions += [_Region(t.c[r], line_w / 2) for r in big]  # e.g. doors along a ground line
    ground = _ground_line(cv2, closed, regions, line_w, k) if frame is None else None
    return regions, frame_pts, line_w, ground


def _ground_line(cv2, closed: np.ndarray, regions: list[_Region], line_w: float, k: int) -> float | None:
    """Without a facade outline, the facade's bottom is a ground line when one is drawn: the
    lowest straight, nearly level line across at least half the sheet with nothing below it
    (y in image pixels, at the middle of the line); None otherwise (the image's bottom)."""
    h, w = closed.shape[:2]
    found = cv2.HoughLinesP(closed, 1, np.pi / 360, threshold=max(20, int(0.3 * w)),
                            minLineLength=0.5 * w, maxLineGap=2 * k)
    if found is None:
        return None
    seg = found.reshape(-1, 4).astype(np.float64)
    level = np.abs(seg[:, 3] - seg[:, 1]) <= np.tan(np.radians(5.0)) * np.abs(seg[:, 2] - seg[:, 0])
    ys = ((seg[:, 1] + seg[:, 3]) / 2)[level]
    if not len(ys):
        return None
    low = ys.max()
    near = ys >= low - 2 * max(line_w, 1.0) - 2
    y = float(ys[near].mean())  # its two edges: the middle
    if y > h - max(3.0, 0.02 * h) or any(float(r.points[:, 1].max()) > y + max(line_w, 2.0) for r in regions):
        return None  # at the sheet's edge anyway, or something is drawn below it
    # a line, not the bottom side of a shape: what stands on it covers at most 80% of it
    ends = seg[level][near]
    length = float(ends[:, [0, 2]].max() - ends[:, [0, 2]].min())
    standing = sum(float(np.ptp(r.points[:, 0])) for r in regions if float(r.points[:, 1].max()) >= y - 2 * line_w - 3)
    return y if standing <= 0.8 * length else None


def _descends(strokes: list[_Stroke], i: int, ancestor: int) -> bool:
    p = strokes[i].parent
    while p is not None:
        if p == ancestor:
            return True
        p = strokes[p].parent
    return False


def _canny_thresholds(gray: np.ndarray) -> tuple[float, float]:
    """Hysteresis thresholds from the sheet's own contrast (paper: the median; ink: the darkest
    0.5%), in L2 Sobel units: a line of that contrast blurred over a few pixels still passes the
    upper one at a quarter of its darkness, and the lower one follows it where the pressure
    fades; paper grain and a scan's blotches stay below both."""
    paper = float(np.median(gray))
    ink = float(np.percentile(gray, 0.5))
    hi = max(25.0, 0.8 * max(paper - ink, 0.0))
    return 0.4 * hi, hi


# -- shapes ---------------------------------------------------------------------------------------
def _frame_quad(cv2, frame_pts: np.ndarray | None, w: int, h: int, grow: float = 0.0,
                bottom: float | None = None) -> np.ndarray:
    """The facade's corners in image pixels: top-left, top-right, bottom-right, bottom-left;
    `frame_pts` is the wall region inside the outline, `grow` moves the corners out to the
    middle of its line. Without an outline: the image, down to `bottom` (a ground line)."""
    if frame_pts is None:
        b = float(h if bottom is None else bottom)
        return np.array([[0, 0], [w, 0], [w, b], [0, b]], dtype=np.float64)
    # its convex hull: a door standing on the bottom line notches the wall region
    hull = cv2.convexHull(frame_pts.astype(np.float32).reshape(-1, 1, 2))
    approx = cv2.approxPolyDP(hull, 0.02 * cv2.arcLength(hull, True), True).reshape(-1, 2)
    four = len(approx) == 4 and cv2.isContourConvex(approx.reshape(-1, 1, 2))
    if not four:
        approx = cv2.boxPoints(cv2.minAreaRect(hull))  # a gabled outline: its turned box
    approx = approx.astype(np.float64)
    s, d = approx.sum(axis=1), np.diff(approx, axis=1).ravel()
    quad = np.array([approx[np.argmin(s)], approx[np.argmin(d)], approx[np.argmax(s)], approx[np.argmax(d)]])
    if len({tuple(q) for q in quad.tolist()}) < 4:
        x, y, bw, bh = cv2.boundingRect(hull)
        return np.array([[x, y], [x + bw, y], [x + bw, y + bh], [x, y + bh]], dtype=np.float64)
    quad = _refine_corners(cv2, frame_pts, quad) if four else quad
    if grow > 0:
        g = _offset(quad, grow)
        if len(g) == 4:
            s, d = g.sum(axis=1), np.diff(g, axis=1).ravel()
            quad = np.array([g[np.argmin(s)], g[np.argmin(d)], g[np.argmax(s)], g[np.argmax(d)]])
    return quad


def _refine_corners(cv2, pts: np.ndarray, quad: np.ndarray) -> np.ndarray:
    """The corners where lines fitted to the outline's sides meet: approxPolyDP keeps a point
    of each rounded corner, a few pixels off. Points away from a side (a door's notch) do not
    count; the polygon is kept when a side has too few points or the fit goes astray."""
    pts = np.asarray(pts, dtype=np.float64)
    quad = np.asarray(quad, dtype=np.float64)
    k = len(quad)
    lines = []
    for i in range(k):
        a, b = quad[i], quad[(i + 1) % k]
        length = float(np.linalg.norm(b - a))
        t_dir = (b - a) / length
        rel = pts - a
        t, dist = rel @ t_dir / length, np.abs(rel @ np.array([-t_dir[1], t_dir[0]]))
        near = pts[(t > 0.15) & (t < 0.85) & (dist < max(3.0, 0.02 * length))]
        if len(near) < 10:
            return quad
        vx, vy, x0, y0 = cv2.fitLine(near.astype(np.float32), cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
        lines.append((np.array([x0, y0], np.float64), np.array([vx, vy], np.float64)))
    corners = []
    for i in range(k):  # corner i joins side i - 1 and side i
        (p1, d1), (p2, d2) = lines[i - 1], lines[i]
        m = np.column_stack([d1, -d2])
        if abs(np.linalg.det(m)) < 1e-6:
            return quad
        corners.append(p1 + np.linalg.solve(m, p2 - p1)[0] * d1)
    corners = np.asarray(corners)
    side = float(np.linalg.norm(quad - np.roll(quad, -1, axis=0), axis=1).min())
    return corners if np.abs(corners - quad).max() <= 0.1 * side else quad


def _frame_transform(cv2, frame_pts: np.ndarray | None, w: int, h: int, grow: float = 0.0,
                     bottom: float | None = None):
    """(function mapping image pixels -> facade pixels (x right, y down), facade width, height):
    the facade's four corners go to a rectangle of its mean side lengths, which undoes a photo's
    slant and a scan's turn."""
    if frame_pts is None:
        return (lambda p: p.astype(np.float64)), float(w), float(h if bottom is None else bottom)
    tl, tr, br, bl = quad = _frame_quad(cv2, frame_pts, w, h, grow)
    fw = float((np.linalg.norm(tr - tl) + np.linalg.norm(br - bl)) / 2)
    fh = float((np.linalg.norm(bl - tl) + np.linalg.norm(br - tr)) / 2)
    dst = np.array([[0, 0], [fw, 0], [fw, fh], [0, fh]], dtype=np.float32)
    m = cv2.getPerspectiveTransform(quad.astype(np.float32), dst).astype(np.float64)

    def warp(p):
        return cv2.perspectiveTransform(p.reshape(-1, 1, 2).astype(np.float64), m).reshape(-1, 2)
    return warp, fw, fh


def _interior_angles_ok(poly: np.ndarray, tol_deg: float = 15.0) -> bool:
    n = len(poly)
    for i in range(n):
        a, b, c = poly[i - 1], poly[i], poly[(i + 1) % n]
        u, v = a - b, c - b
        cosang = float(np.dot(u, v) / max(np.linalg.norm(u) * np.linalg.norm(v), 1e-12))
        if abs(math.degrees(math.acos(max(-1.0, min(1.0, cosang)))) - 90.0) > tol_deg:
            return False
    return True


def _offset(poly: np.ndarray, d: float) -> np.ndarray:
    """The polygon moved outward by d (inward for d < 0), corners kept sharp."""
    if abs(d) < 1e-9:
        return poly
    from shapely.geometry import Polygon

    g = Polygon(poly).buffer(d, join_style="mitre", mitre_limit=20.0)
    if g.is_empty or g.geom_type != "Polygon":
        return poly
    return np.asarray(g.exterior.coords, dtype=np.float64)[:-1]


def _classify(cv2, pts: np.ndarray, grow: float) -> tuple[str, np.ndarray] | None:
    """(class, outline in facade pixels) of one region boundary, or None when degenerate."""
    c = pts.astype(np.float32).reshape(-1, 1, 2)
    peri = float(cv2.arcLength(c, True))
    area = abs(float(cv2.contourArea(c)))
    if peri <= 0 or area <= 0:
        return None
    approx = cv2.approxPolyDP(c, 0.03 * peri, True).reshape(-1, 2).astype(np.float64)
    convex = len(approx) >= 3 and bool(cv2.isContourConvex(approx.astype(np.float32).reshape(-1, 1, 2)))
    if len(approx) == 3:
        return "triangle", _offset(_refine_corners(cv2, pts, approx), grow)
    if len(approx) == 4 and convex and _interior_angles_ok(approx):
        (cx, cy), (rw, rh), ang = cv2.minAreaRect(c)
        while ang > 45.0:  # the same box, its angle brought into (-45, 45]
            ang, rw, rh = ang - 90.0, rh, rw
        while ang <= -45.0:
            ang, rw, rh = ang + 90.0, rh, rw
        if abs(ang) <= SQUARE_DEG:
            ang = 0.0
        box = cv2.boxPoints(((cx, cy), (rw + 2 * grow, rh + 2 * grow), ang))
        return "rect", np.asarray(box, dtype=np.float64)
    hull = cv2.convexHull(c)
    hull_peri = float(cv2.arcLength(hull, True))
    x, y, bw, bh = cv2.boundingRect(c)
    aspect = bw / max(bh, 1e-9)
    circularity = 4.0 * math.pi * area / max(hull_peri ** 2, 1e-9)
    ellipse_fill = area / max(math.pi * bw * bh / 4.0, 1e-9)
    if circularity >= 0.85 and 0.8 <= aspect <= 1.25 and 0.85 <= ellipse_fill <= 1.15:
        m = cv2.moments(c)
        cx, cy = m["m10"] / m["m00"], m["m01"] / m["m00"]
        r = math.sqrt(area / math.pi) + grow
        a = np.linspace(0.0, 2.0 * math.pi, CIRCLE_POINTS, endpoint=False)
        return "circle", np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], axis=1)
    fine = cv2.approxPolyDP(c, max(1.0, 0.005 * peri), True).reshape(-1, 2).astype(np.float64)
    if len(fine) < 3:
        return None
    return "custom", _offset(fine, grow)


def detect_shapes(image, *, door_band: float = DOOR_BAND, min_size: float = MIN_SIZE) -> list[dict]:
    """The openings drawn in a facade sketch (a path, or an image array): a list of
    {"shape", "kind", "outline"} with outline [[u, v], ...] in [0, 1], counter-clockwise,
    u left -> right and v bottom -> top of the facade. An empty list when nothing is drawn.
    Raises FacadeImageError (one line) for a file or array that is not a readable image."""
    cv2 = _cv2()
    img = load_image(image)
    h, w = img.shape[:2]
    if min(h, w) < 16:
        raise FacadeImageError(f"image is {w}x{h} pixels: too small to hold a facade sketch")
    scale = WORK_SIZE / max(h, w)
    if scale < 1.0:
        img = cv2.resize(img, (max(1, round(w * scale)), max(1, round(h * scale))), interpolation=cv2.INTER_AREA)
        h, w = img.shape[:2]
    regions, frame_pts, line_w, ground = _regions(img, cv2)
    warp, fw, fh = _frame_transform(cv2, frame_pts, w, h, line_w / 2, ground)
    side = min(fw, fh)
    shapes = []
    for reg in regions:
        p = warp(reg.points)
        if not np.isfinite(p).all():
            continue
        (_, _), (rw, rh), _ = cv2.minAreaRect(p.astype(np.float32))
        area = abs(float(cv2.contourArea(p.astype(np.float32))))
        if min(rw, rh) < min_size * side or area > 0.9 * fw * fh:
            continue
        got = _classify(cv2, p, reg.grow)
        if got is None:
            continue
        cls, outline = got
        uv = np.stack([outline[:, 0] / fw, 1.0 - outline[:, 1] / fh], axis=1).clip(0.0, 1.0)
        if _signed_area(uv) < 0:
            uv = uv[::-1]
        if abs(_signed_area(uv)) < 1e-6:
            continue
        kind = "door" if float(uv[:, 1].min()) <= door_band else "window"
        shapes.append({"shape": cls, "kind": kind, "outline": [[round(float(a), 4), round(float(b), 4)] for a, b in uv]})
    shapes.sort(key=lambda s: (round(min(q[1] for q in s["outline"]), 2), min(q[0] for q in s["outline"])))
    return shapes


def _signed_area(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def annotate(image, shapes: list[dict]) -> np.ndarray:
    """The image (BGR) with the detected shapes drawn over it, as Algorithm 1 saves its output
    image: windows blue, doors red, labelled with their class. Outlines are mapped back through
    the facade's own frame (the outline found again), so what is drawn is where they were found."""
    cv2 = _cv2()
    img = load_image(image).copy()
    h, w = img.shape[:2]
    scale = min(1.0, WORK_SIZE / max(h, w))
    small = cv2.resize(img, (max(1, round(w * scale)), max(1, round(h * scale))), interpolation=cv2.INTER_AREA) \
        if scale < 1.0 else img
    _, frame_pts, line_w, ground = _regions(small, cv2)
    sh, sw = small.shape[:2]
    quad = _frame_quad(cv2, frame_pts, sw, sh, line_w / 2, ground)
    m = cv2.getPerspectiveTransform(np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32), quad.astype(np.float32))
    thick = max(2, round(max(h, w) / 400))
    for s in shapes:
        uv = np.asarray(s["outline"], np.float64).reshape(-1, 1, 2)
        px = cv2.perspectiveTransform(uv, m.astype(np.float64)).reshape(-1, 2) / scale
        colour = (40, 40, 220) if s["kind"] == "door" else (220, 120, 30)
        cv2.polylines(img, [np.round(px).astype(np.int32).reshape(-1, 1, 2)], True, colour, thick, cv2.LINE_AA)
        x, y = px[:, 0].min(), px[:, 1].min()
        cv2.putText(img, s["shape"], (int(x) + 3, int(y) + 14 * thick // 2 + 4), cv2.FONT_HERSHEY_SIMPLEX,
                    0.4 * thick / 2 + 0.1, colour, max(1, thick // 2), cv2.LINE_AA)
    return img


def round_circles(shapes: list[dict], aspect: float) -> list[dict]:
    """The shapes for a wall `aspect` times as wide as high: u, v stretch the sketch to the
    wall, which would make a round window an ellipse, so circles are made round again there
    (same centre, same area on the wall). Other shapes stretch with the wall."""
    if not (aspect > 0 and math.isfinite(aspect)):
        return shapes
    out = []
    for s in shapes:
        if s.get("shape") != "circle":
            out.append(s)
            continue
        uv = np.asarray(s["outline"], dtype=np.float64)
        c = (uv.min(axis=0) + uv.max(axis=0)) / 2
        r = math.sqrt(abs(_signed_area(uv)) * aspect / math.pi)  # in wall heights
        a = np.linspace(0.0, 2.0 * math.pi, CIRCLE_POINTS, endpoint=False)
        pts = np.stack([c[0] + r / aspect * np.cos(a), c[1] + r * np.sin(a)], axis=1)
        out.append(dict(s, outline=[[round(float(u), 4), round(float(v), 4)] for u, v in pts]))
    return out


def spread_over(shapes: list[dict], lengths) -> list[dict]:
    """The shapes for a sketch that spans several consecutive walls of these lengths (a curved
    facade is many short footprint edges): u in [0, 1] of the whole span becomes the openings'
    face units, where u = i + t is fraction t of the i-th wall (docs/openings.md), so each
    shape keeps its proportions along the span."""
    lengths = np.asarray(lengths, dtype=np.float64)
    if len(lengths) <= 1:
        return shapes
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    idx = np.arange(len(cum), dtype=np.float64)
    out = []
    for s in shapes:
        uv = np.asarray(s["outline"], dtype=np.float64)
        u = np.interp(uv[:, 0] * cum[-1], cum, idx)
        out.append(dict(s, outline=[[round(float(a), 6), float(b)] for a, b in zip(u, uv[:, 1])]))
    return out


# -- onto a block ---------------------------------------------------------------------------------
def on_floors(shapes: list[dict], first: int, last: int, floors: int) -> list[dict]:
    """The shapes of a sketch that shows only floors `first`..`last` (from 1) of a wall of
    `floors` equal floors: v squeezed into them."""
    if not 1 <= first <= last <= floors:
        raise FacadeImageError(f"floors {first}-{last} are outside the block's floors 1-{floors}")
    v0, v1 = (first - 1) / floors, last / floors
    return [dict(s, outline=[[u, round(v0 + v * (v1 - v0), 6)] for u, v in s["outline"]]) for s in shapes]


def place_on_block(engine, block: int, face: int, shapes: list[dict], *, floors: tuple[int, int] | None = None,
                   whole_facade: bool = False) -> tuple[int, list[int], list[dict]]:
    """(the face to cut into, the footprint edges the sketch spans, the shapes as
    `engine.actions.cut_openings` takes them) for a sketch of facade `face` of `block`: onto
    `floors` (first, last) only if given, over the whole facade through edge `face` (the run of
    edges meeting at under 25 degrees, e.g. round a drum) if `whole_facade`, round windows made
    round on the wall. Blocks without walls get the shapes unchanged (cut_openings says why)."""
    from buildingsketch.components import Primitive
    from buildingsketch.engine.geometry.openings import OpeningError, Wall

    p = engine.component(block, Primitive)
    if floors is not None:
        n = p.params.get("floors") if isinstance(p.params, dict) else None
        shapes = on_floors(shapes, int(floors[0]), int(floors[1]), int(n) if isinstance(n, (int, float)) and n >= 1 else 1)
    try:
        wall = Wall.of_block(p.params, p.footprint, p.base_y, p.top_y)
    except (OpeningError, KeyError, TypeError, ValueError):
        return face, [face], shapes
    if not 0 <= face < wall.n:
        return face, [face], shapes
    edges = [face]
    if whole_facade:  # from the run's first edge; round a loop without corners, from `face`
        run = wall.runs[int(wall.run_of[face])]
        edges = list(run) if len(run) < wall.n else [(face + i) % wall.n for i in range(wall.n)]
    lengths = [float(wall.len_mid[e]) for e in edges]
    shapes = round_circles(shapes, sum(lengths) / float(wall.slant[edges[0]]))
    return edges[0], edges, spread_over(shapes, lengths)


def cut_image(engine, block: int, face: int, image, **placing) -> dict:
    """The Python side of `buildingsketch facade`: the shapes drawn in `image` cut into facade
    `face` of `block` (an engine entity) as one undoable command. `placing`: place_on_block's
    floors / whole_facade. Returns {"shapes": as detected, "face", "edges", "refused": one-line
    reasons}. Raises FacadeImageError for an unreadable image or one with no shapes."""
    from buildingsketch.engine.actions import cut_openings

    found = detect_shapes(image)
    if not found:
        raise FacadeImageError("no closed shapes found in the sketch (nothing to cut)")
    f, edges, shapes = place_on_block(engine, block, face, found, **placing)
    refused = list(cut_openings(engine, block, f, shapes, source="image"))
    return {"shapes": found, "face": f, "edges": edges, "refused": refused}
