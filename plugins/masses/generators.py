"""Generators for the built-in building masses (BuildingSketch §4.3; docs/generation.md).

A mass is a top outline plus 0-4 downward strokes. The top outline (the highest closed,
roughly horizontal stroke) is projected onto the ground plane and fitted: a minimum-area
rectangle (cuboid), a direct least-squares ellipse (cylinder) or lines and cubic Hermite splines
from the corner/line/curve segmentation (freeform). Without downward strokes the block reaches
the ground or the top of the mass beneath it; with them the height is their mean vertical extent
and each tilts the facade it starts from. Facades are detailed by the split grammar in
`buildingsketch.engine.geometry.facade`.
"""
from __future__ import annotations

import numpy as np

from buildingsketch.engine.geometry import facade, fitting, strokes as sk
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.geometry.fitting import FitError
from buildingsketch.engine.geometry.rejections import rejecting
from buildingsketch.engine.plugin_api import GenerateContext, Generated, Rejected

MIN_SIZE = 0.005  # m: thinner outlines are rejected
MIN_HEIGHT = 0.002  # m
MAX_ELLIPSE_ASPECT = 4.0


def _f(x) -> float:
    return float(x)


def _pts(a) -> list[list[float]]:
    return [[float(p[0]), float(p[1])] for p in np.asarray(a, dtype=np.float64)]


def segment_labels(ctx: GenerateContext, pts3: np.ndarray) -> tuple[np.ndarray, str]:
    """Per-point labels 0 corner / 1 line / 2 curve for the top loop: the engine's segmenter
    (ctx.segment), else the recognition package's straw segmenter, else the tiny fallback."""
    n = len(pts3)

    def usable(lab):
        # the right length, and at least 3 points that are not corners
        return len(lab) == n and np.isfinite(lab).all() and int(np.isin(lab, (1, 2)).sum()) >= 3

    if ctx.segment is not None:
        try:
            lab = np.asarray(ctx.segment(np.ascontiguousarray(pts3, dtype=np.float32)), dtype=np.float64).reshape(-1)
            if usable(lab):
                return lab.astype(np.int64), "context"
        except Exception:  # a broken segmenter must not break generation
            pass
    try:
        from buildingsketch.engine.recognition.straw import segment as straw_segment
    except ImportError:
        straw_segment = None
    if straw_segment is not None:
        try:
            lab = np.asarray(straw_segment(np.ascontiguousarray(pts3, dtype=np.float32)), dtype=np.float64).reshape(-1)
            if usable(lab):
                return lab.astype(np.int64), "straw"
        except Exception:
            pass
    return fitting.fallback_segment(pts3).astype(np.int64), "fallback"


def _mass_below(ctx: GenerateContext, outline: np.ndarray, top_y: float):
    """The highest existing mass whose footprint overlaps the outline and whose top is below."""
    if not ctx.blocks:
        return None
    area = abs(pg.area_from_above(outline))
    best = None
    for b in ctx.blocks:
        if b.category != "mass":
            continue
        fp = np.asarray(b.footprint, dtype=np.float64).reshape(-1, 2)
        if len(fp) < 3 or not np.isfinite(fp).all() or b.top_y >= top_y - MIN_HEIGHT:
            continue
        try:
            ov = pg.overlap_area(outline, fp)
        except Exception:
            continue
        if ov > 0.02 * min(area, abs(pg.area_from_above(fp))):
            if best is None or b.top_y > best.top_y:
                best = b
    return best


def _fit(kind: str, ctx: GenerateContext, loop3: np.ndarray):
    loop = loop3[:, [0, 2]]
    extra: dict = {}
    runs = None
    if kind == "cuboid":
        outline, fr = fitting.fit_rectangle(loop)
        extra["rect"] = {"center": _pts([fr["center"]])[0], "axis": _pts([fr["axis_u"]])[0],
                         "length": _f(2 * fr["half_u"]), "width": _f(2 * fr["half_v"])}
        if min(fr["half_u"], fr["half_v"]) * 2 < MIN_SIZE:
            raise FitError("top outline is too thin for a cuboid")
        runs = [[0], [1], [2], [3]]  # four right-angled corners: four facades
    elif kind == "cylinder":
        e = fitting.fit_ellipse(loop)
        if e["b"] * 2 < MIN_SIZE:
            raise FitError("top outline is too thin for a cylinder")
        if e["a"] / e["b"] > MAX_ELLIPSE_ASPECT:
            raise FitError(f"top outline is too elongated for a cylinder (aspect {e['a'] / e['b']:.1f})")
        # the ellipse must describe the drawn loop, not a far-off conic through a few points
        r = np.sqrt(e["a"] * e["b"])
        if np.linalg.norm(e["center"] - loop.mean(0)) > 0.5 * r:
            raise FitError("top outline is not elliptic")
        outline = fitting.ellipse_polygon(e["center"], e["a"], e["b"], e["angle"], 48)
        extra["ellipse"] = {"center": _pts([e["center"]])[0], "a": _f(e["a"]), "b": _f(e["b"]), "angle": _f(e["angle"])}
        runs = [list(range(len(outline)))]
    else:
        labels, source = segment_labels(ctx, loop3)
        outline, desc = fitting.freeform_outline(loop, labels)
        extra["segments"] = desc
        extra["segmenter"] = source
    # a fitted rectangle or ellipse polygon is CCW and simple by construction (and a cuboid's
    # sides were checked against MIN_SIZE above); a freeform outline is checked here
    if kind == "freeform":
        outline = pg.ensure_ccw(outline)
        if not pg.is_simple(outline):
            raise FitError("top outline crosses itself")
    if kind != "cuboid" and abs(pg.area_from_above(outline)) < MIN_SIZE ** 2:
        raise FitError("top outline encloses almost no area")
    return outline, runs, extra


def generate_mass(ctx: GenerateContext, kind: str) -> Generated:
    return rejecting(_generate, ctx, kind)


def _generate(ctx: GenerateContext, kind: str) -> Generated:
    strokes = sk.as_strokes(ctx.strokes)
    if not strokes:
        raise Rejected("no strokes to build a mass from")
    top, top_y, downs, ignored = sk.split_mass_strokes(strokes)
    loop2 = fitting.trim_loop(top[:, [0, 2]])
    loop3 = top[: len(loop2)]
    outline, runs, extra = _fit(kind, ctx, loop3)
    style = facade.Style.from_appearance(ctx.appearance, ctx.model_scale)
    if runs is None:
        runs = facade.facade_runs(outline)
    below = _mass_below(ctx, outline, top_y)
    level = float(below.top_y) if below is not None else 0.0
    parent = int(below.id) if below is not None else None
    tilts = [0.0] * len(runs)
    base_outline = outline
    if downs:
        H = float(np.mean([s[:, 1].max() - s[:, 1].min() for s, _, _ in downs]))
        base_y = top_y - H
        if base_y < level or abs(base_y - level) <= max(0.005, 0.1 * H):
            base_y = level  # reaches (or nearly reaches) the ground / the block beneath
        else:
            parent = None  # floating above the block beneath: not resting on it
    else:
        base_y = level
    H = top_y - base_y
    if not np.isfinite(H) or H < MIN_HEIGHT:
        where = "the top of the block beneath" if below is not None else "the ground"
        raise Rejected(f"top outline is at or below {where} (height {H * 100:.1f} cm)")
    if downs:
        offs, tilts = sk.facade_offsets(outline, runs, top_y, H, downs)
        if np.any(offs != 0):
            # too much tilt folds the base outline: reduce every tilt by the same factor until
            # it does not (recorded in params), down to vertical facades
            for f in (1.0, 0.8, 0.6, 0.4, 0.2, 0.0):
                b = pg.offset_edges(outline, offs * f) if f > 0 else outline
                if b is not None:
                    break
            base_outline = b
            if f < 1.0:
                extra["tilt_scaled"] = f
                tilts = [float(np.degrees(np.arctan(np.tan(np.radians(t)) * f))) for t in tilts]
    # build_mass assembles the mesh closed and 2-manifold by construction (no boolean); the
    # engine checks every generator's result once (engine/validity.py): no check here
    mesh, info = facade.build_mass(outline, base_outline, base_y, top_y, style, door=base_y <= 1e-9, runs=runs)
    params = {
        "kind": kind,
        "top_outline": _pts(outline),
        "base_outline": _pts(base_outline),
        "top_y": _f(top_y),
        "base_y": _f(base_y),
        "height": _f(H),
        "floors": int(info["floors"]),
        "floor_height": _f(info["floor_height"]),
        "floor_height_m": _f(info["floor_height"] * style.scale),
        "window": style.window,
        "wall": style.wall,
        "windows": int(info["windows"]),
        "door": bool(info["door"]),
        "grammar_openings": info["grammar_openings"],
        "facades": len(runs),
        "tilts_deg": [_f(t) for t in tilts],
        "downward_strokes": len(downs),
        "ignored_strokes": int(ignored),
        "model_scale": _f(style.scale),
    }
    for k in ("openings_fallback", "ribbon_fallback", "window_spacing_stretched"):
        if k in info:
            params[k] = info[k] if isinstance(info[k], str) else _f(info[k])
    if "windowless_facades" in info:
        params["windowless_facades"] = int(info["windowless_facades"])
    params.update(extra)
    return Generated(params=params, mesh=mesh, footprint=np.asarray(base_outline, dtype=np.float64),
                     base_y=_f(base_y), top_y=_f(top_y), parent=parent)


def cuboid(ctx: GenerateContext) -> Generated:
    """Box mass: minimum-area rectangle of the top outline (rotating calipers)."""
    return generate_mass(ctx, "cuboid")


def cylinder(ctx: GenerateContext) -> Generated:
    """Elliptic cylinder: direct least-squares ellipse of the top outline."""
    return generate_mass(ctx, "cylinder")


def freeform(ctx: GenerateContext) -> Generated:
    """Prism over lines and cubic Hermite splines from the corner/line/curve segmentation."""
    return generate_mass(ctx, "freeform")
