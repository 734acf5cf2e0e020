"""Generators for the built-in roofs (BuildingSketch §4.3; docs/generation.md).

Each roof reads its profile strokes (width, height, pitch, ridge position). Drawn close above a
compatible mass (gable/hip/shed/pyramid onto cuboid or freeform, cone/dome onto cylinder) the
roof's base is that mass's top outline exactly (base_y = its top_y, parent = its id) and the
profile is scaled to the mass (pitch kept). Otherwise the base comes from the strokes, and its
bottom points are attracted to a nearby building top edge within a small threshold.
Over a freeform mass the roof follows the outline (`buildingsketch.plugins.roofs.skeleton`:
straight-skeleton hip and gable, a shed plane, a pyramid to the pole); when that cannot be built
the inset (hip-like) roof of `geometry.inset_roof` stands in and `params["fallback"]` says why.
"""
from __future__ import annotations

import numpy as np

from buildingsketch.engine.geometry import csg, fitting, strokes as sk
from buildingsketch.plugins.roofs import geometry as rb
from buildingsketch.plugins.roofs import skeleton as skel
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.geometry.blocks import top_outline
from buildingsketch.engine.geometry.fitting import FitError
from buildingsketch.engine.geometry.rejections import rejecting
from buildingsketch.engine.plugin_api import GenerateContext, Generated, Rejected

# keep in step with plugins/roofs/__init__.py (fits_onto)
_BOX = ("cuboid", "freeform")
_ROUND = ("cylinder",)
FITS = {"gable": _BOX, "hip": _BOX, "shed": _BOX, "pyramid": _BOX, "cone": _ROUND, "dome": _ROUND}
MIN_WIDTH = 0.005


def _pts(a):
    return [[float(p[0]), float(p[1])] for p in np.asarray(a, dtype=np.float64)]


def _length(p):
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


# --------------------------------------------------------------------------------------------
# reading the strokes


def _profile(kind: str, strokes: list[np.ndarray]) -> dict:
    """What the strokes say: eave height, centre, direction, width, height and shape numbers."""
    if kind in ("gable", "hip", "shed", "dome"):
        p = max(strokes, key=_length)
        if kind == "shed" and p[0, 1] > p[-1, 1]:
            p = p[::-1]  # low end first
        d = sk.profile_frame(p)
        a, b = p[0], p[-1]
        mid = 0.5 * (a[[0, 2]] + b[[0, 2]])
        s = (p[:, [0, 2]] - mid) @ d
        W = float(s[-1] - s[0])
        if W < MIN_WIDTH:
            raise FitError(f"{kind} stroke is too narrow ({W * 100:.1f} cm)")
        if kind == "shed":
            H = float(b[1] - a[1])
            ang = np.degrees(np.arctan2(H, W))
            if ang < 3 or ang > 80:
                raise FitError(f"shed stroke slope {ang:.0f} deg is outside 3-80 deg")
            return {"eave_y": float(a[1]), "center": mid, "dir": d, "width": W, "height": H,
                    "ends": np.array([a, b])}
        eave = 0.5 * (a[1] + b[1])
        y = p[:, 1]
        top = float(y.max())
        if kind == "hip":
            Hm = top - eave
            H = float(np.median(y[y >= eave + 0.9 * Hm]) - eave) if Hm > 0 else 0.0
        else:
            H = top - eave
        if H < 0.05 * W:
            raise FitError(f"{kind} stroke has no peak above its ends")
        out = {"eave_y": float(eave), "center": mid, "dir": d, "width": W, "height": float(H), "ends": np.array([a, b])}
        if kind == "gable":
            k = int(np.argmax(y))
            out["ridge_offset"] = float(np.clip(s[k] / (W / 2), -0.8, 0.8))
        elif kind == "hip":
            r = y >= eave + 0.9 * H
            span = float(s[r].max() - s[r].min())
            R = float(np.clip((span - 0.1 * W) / 0.9, 0.05 * W, 0.9 * W))
            sc = 0.5 * float(s[r].max() + s[r].min())
            free = (W - R) / 2
            out["ridge"] = R
            out["ridge_offset"] = float(np.clip(sc / free, -1, 1)) if free > 0 else 0.0
        return out
    if kind == "pyramid":
        ss = sorted(strokes, key=_length, reverse=True)[:2]
        apexes = np.array([q[int(np.argmax(q[:, 1]))] for q in ss])
        ends = np.array([e for q in ss for e in (q[0], q[-1])])
        eave = float(ends[:, 1].mean())
        apex = apexes.mean(0)
        H = float(apex[1] - eave)
        d1 = sk.profile_frame(ss[0])
        W1 = float(abs((ss[0][-1, [0, 2]] - ss[0][0, [0, 2]]) @ d1))
        v1 = np.array([-d1[1], d1[0]])
        W2 = float(abs((ss[1][-1, [0, 2]] - ss[1][0, [0, 2]]) @ v1)) if len(ss) > 1 else W1
        W2 = max(W2, 0.3 * W1)
        if W1 < MIN_WIDTH:
            raise FitError(f"pyramid strokes are too narrow ({W1 * 100:.1f} cm)")
        if H < 0.05 * W1:
            raise FitError("pyramid strokes have no apex above their ends")
        return {"eave_y": eave, "center": apex[[0, 2]], "dir": d1, "width": W1, "width2": W2, "height": H,
                "ends": ends}
    if kind == "cone":
        ups, feet = [], []
        for q in strokes:
            u, f = (q[0], q[-1]) if q[0, 1] >= q[-1, 1] else (q[-1], q[0])
            ups.append(u)
            feet.append(f)
        apex = np.mean(ups, axis=0)
        feet = np.array(feet)
        if len(strokes) >= 2:
            r = float(np.mean(np.linalg.norm(feet[:, [0, 2]] - apex[[0, 2]], axis=1)))
        else:
            r = float(np.linalg.norm(feet[0, [0, 2]] - apex[[0, 2]]))
        eave = float(feet[:, 1].mean())
        H = float(apex[1] - eave)
        if 2 * r < MIN_WIDTH:
            raise FitError(f"cone strokes are too narrow ({2 * r * 100:.1f} cm)")
        if H < 0.05 * r:
            raise FitError("cone strokes have no apex above their feet")
        d = sk.profile_frame(np.array([feet[0], feet[-1]])) if len(feet) > 1 and np.linalg.norm(feet[0] - feet[-1]) > 1e-6 else np.array([1.0, 0.0])
        return {"eave_y": eave, "center": apex[[0, 2]], "dir": d, "width": 2 * r, "height": H, "ends": feet}
    raise FitError(f"unknown roof type {kind}")


# --------------------------------------------------------------------------------------------
# the masses around


def _fit_target(ctx, kind, spec):
    tol = max(0.02, 0.35 * spec["height"])
    best = None
    for b in ctx.blocks or ():
        if b.block_type not in FITS[kind] or b.category != "mass":
            continue
        top = top_outline(b)
        if len(top) < 3 or not np.isfinite(top).all():
            continue
        dy = abs(spec["eave_y"] - float(b.top_y))
        if dy > tol:
            continue
        size = np.sqrt(abs(pg.area_from_above(top)))
        if not pg.contains_point(top, spec["center"], margin=0.15 * size):
            continue
        if best is None or dy < best[0]:
            best = (dy, b, pg.ensure_ccw(top))
    return best


def _snap(ctx, spec):
    """Attract the roof's bottom points to a nearby building top edge: returns (dx, dz, top_y,
    block id) or None."""
    thr = max(0.01, 0.1 * spec["width"])
    best = None
    for b in ctx.blocks or ():
        if b.category != "mass":
            continue
        top = top_outline(b)
        if len(top) < 3 or abs(spec["eave_y"] - float(b.top_y)) > thr:
            continue
        disp = []
        for e in spec["ends"]:
            q, _, dist = pg.nearest_on_boundary(top, e[[0, 2]])
            if dist <= thr:
                disp.append(q - e[[0, 2]])
        if disp:
            score = abs(spec["eave_y"] - float(b.top_y)) + float(np.mean([np.linalg.norm(x) for x in disp]))
            if best is None or score < best[0]:
                best = (score, np.mean(disp, axis=0), float(b.top_y), int(b.id))
    return None if best is None else best[1:]


def _best_axis(fr, d):
    """Frame re-expressed so that axis_u is the rectangle axis most parallel to d (sign: u.d > 0)."""
    u = np.asarray(fr["axis_u"], dtype=np.float64)
    v = np.array([-u[1], u[0]])
    hu, hv = fr["half_u"], fr["half_v"]
    if abs(v @ d) > abs(u @ d):
        u, hu, hv = v, hv, hu
    if u @ d < 0:
        u = -u
    return {"center": np.asarray(fr["center"], dtype=np.float64), "axis_u": u, "half_u": hu, "half_v": hv}


# --------------------------------------------------------------------------------------------
# building


def _rect_roof(kind, spec, fr, base_y, scale_ref):
    """Roof over a rectangle frame. scale_ref: 'mass' scales the profile to the frame."""
    d = spec["dir"]
    perp = np.array([-d[1], d[0]])
    info = {}
    if kind == "gable":
        f = _best_axis(fr, perp)  # ridge perpendicular to the profile plane
        Wm = 2 * f["half_v"]
        k = Wm / spec["width"] if scale_ref == "mass" else 1.0
        v = np.array([-f["axis_u"][1], f["axis_u"][0]])
        sign = 1.0 if v @ d >= 0 else -1.0
        H = spec["height"] * k
        mesh = rb.gable(f, base_y, H, sign * spec["ridge_offset"])
        info["pitch_deg"] = float(np.degrees(np.arctan2(H, Wm / 2)))
        return mesh, H, f, info
    if kind == "hip":
        f = _best_axis(fr, d)  # ridge in the profile plane
        Lm = 2 * f["half_u"]
        k = Lm / spec["width"] if scale_ref == "mass" else 1.0
        H = spec["height"] * k
        mesh = rb.hip(f, base_y, H, 0.5 * spec["ridge"] * k, spec["ridge_offset"])
        info["ridge_length"] = float(spec["ridge"] * k)
        return mesh, H, f, info
    if kind == "shed":
        f = _best_axis(fr, d)  # rises towards the stroke's high end
        H = spec["height"] / spec["width"] * 2 * f["half_u"]
        mesh = rb.shed(f, base_y, H)
        info["pitch_deg"] = float(np.degrees(np.arctan2(H, 2 * f["half_u"])))
        return mesh, H, f, info
    if kind == "pyramid":
        f = _best_axis(fr, d)
        if scale_ref == "mass":
            k = 0.5 * (2 * f["half_u"] / spec["width"] + 2 * f["half_v"] / spec["width2"])
        else:
            k = 1.0
        H = spec["height"] * k
        mesh = rb.pyramid(f, base_y, H, None if scale_ref == "mass" else spec["center"])
        return mesh, H, f, info
    raise FitError(f"{kind} is not a rectangle roof")


def _pitch(kind, spec):
    if kind == "shed":
        return float(np.arctan2(spec["height"], spec["width"]))
    if kind == "hip":
        return float(np.arctan2(spec["height"], max((spec["width"] - spec["ridge"]) / 2, 1e-9)))
    return float(np.arctan2(spec["height"], spec["width"] / 2))


def _outline_roof(kind, spec, top, base_y):
    """Roof over any simple outline (a freeform mass's top): straight-skeleton hip or gable
    (plugins/roofs/skeleton.py), a shed plane, a pyramid to the pole. If the skeleton cannot be
    built, the inset roof, with `fallback` saying why. Returns (mesh, params to add incl. height)."""
    pitch = _pitch(kind, spec)
    d = np.asarray(spec["dir"], dtype=np.float64)
    try:
        if kind == "hip":
            mesh, info = skel.hip(top, base_y, pitch)
        elif kind == "gable":  # the ridge runs perpendicular to the Λ stroke's plane
            mesh, info = skel.gable(top, base_y, pitch, ridge_dir=np.array([-d[1], d[0]]))
        elif kind == "shed":  # rises towards the stroke's high end
            mesh, info = skel.shed(top, base_y, pitch, d)
        else:
            mesh, info = skel.pyramid(top, base_y, pitch)
    except Exception as e:  # SkeletonError says why; anything else is named: fall back, never crash
        why = str(e) if isinstance(e, skel.SkeletonError) else f"{kind} roof over the outline failed ({type(e).__name__}: {e})"
        mesh, info = rb.inset_roof(top, base_y, pitch)
        return mesh, {"height": info["height"], "roof_shape": "inset",
                      "fallback": f"{info['roof_fallback']}: {why}"}
    return mesh, {"height": info["height"], "roof_shape": info["roof_shape"],
                  "gable_walls": info.get("gable_walls", [])}


def generate_roof(ctx: GenerateContext, kind: str) -> Generated:
    return rejecting(_generate, ctx, kind)


def _generate(ctx: GenerateContext, kind: str) -> Generated:
    strokes = [s for s in sk.as_strokes(ctx.strokes) if _length(s) > 1e-4]
    if not strokes:
        raise Rejected(f"no strokes to build a {kind} roof from")
    spec = _profile(kind, strokes)
    params = {"kind": kind, "fitted_to": None, "snapped_to": None, "overhang": 0.0}
    parent = None
    target = _fit_target(ctx, kind, spec)
    if target is not None:
        _, blk, top = target
        base_y = float(blk.top_y)
        parent = int(blk.id)
        params["fitted_to"] = parent
        if kind in ("cone", "dome"):
            c = top.mean(0)
            rm = float(np.sqrt(abs(pg.area_from_above(top)) / np.pi))
            H = spec["height"] * rm / (spec["width"] / 2)
            mesh = rb.cone(top, base_y, H, c) if kind == "cone" else rb.dome(top, base_y, H, c)
            base = top
        elif len(top) == 4 and blk.block_type == "cuboid":
            fr = fitting.rect_frame(top)
            over = 0.0
            # the profile clearly reaches past the walls (> 5% of the mass along it): the eaves
            # overhang by that much (<= 15%) on every side
            if kind == "gable":
                f0 = _best_axis(fr, np.array([-spec["dir"][1], spec["dir"][0]]))
                Wm = 2 * f0["half_v"]
            else:
                f0 = _best_axis(fr, spec["dir"])
                Wm = 2 * f0["half_u"]
            ext = (spec["width"] - Wm) / 2
            if ext > 0.05 * Wm:
                over = float(min(ext, 0.15 * Wm))
                fr = {**fr, "half_u": fr["half_u"] + over, "half_v": fr["half_v"] + over}
            mesh, H, f, info = _rect_roof(kind, spec, fr, base_y, "mass")
            params.update(info)
            params["overhang"] = over
            base = fitting.rect_from_frame(f["center"], f["axis_u"], f["half_u"], f["half_v"]) if over else top
        else:  # freeform (or an irregular) mass: the roof follows the outline
            mesh, info = _outline_roof(kind, spec, top, base_y)
            H = info.pop("height")
            params.update(info)
            base = top
    else:
        base_y = spec["eave_y"]
        shift = np.zeros(2)
        snap = _snap(ctx, spec)
        if snap is not None:
            shift, base_y, sid = snap
            parent = sid
            params["snapped_to"] = sid
        if base_y < -1e-3:
            raise Rejected(f"{kind} roof would stand below the ground (eave at {base_y * 100:.1f} cm)")
        base_y = max(base_y, 0.0)
        c = spec["center"] + shift
        d = spec["dir"]
        if kind in ("cone", "dome"):
            base = fitting.ellipse_polygon(c, spec["width"] / 2, spec["width"] / 2, 0.0, 48)
            H = spec["height"]
            mesh = rb.cone(base, base_y, H, c) if kind == "cone" else rb.dome(base, base_y, H, c)
        else:
            half = spec["width"] / 2
            if kind == "gable":
                fr = {"center": c, "axis_u": d, "half_u": half, "half_v": half}
            elif kind == "hip":
                fr = {"center": c, "axis_u": d, "half_u": half, "half_v": max((spec["width"] - spec["ridge"]) / 2, 0.2 * half)}
            elif kind == "shed":
                fr = {"center": c, "axis_u": d, "half_u": half, "half_v": half}
            else:
                fr = {"center": c, "axis_u": d, "half_u": half, "half_v": spec["width2"] / 2}
            spec = {**spec, "center": c}
            mesh, H, f, info = _rect_roof(kind, spec, fr, base_y, "strokes")
            params.update(info)
            base = fitting.rect_from_frame(f["center"], f["axis_u"], f["half_u"], f["half_v"])
    problem = csg.mesh_problem(mesh)
    if problem is not None:
        raise Rejected(f"{kind} roof mesh is invalid: {problem}")
    base = pg.ensure_ccw(base)
    top_y = float(mesh.vertices[:, 1].max())
    params.update({
        "base_outline": _pts(base),
        "base_y": float(base_y),
        "top_y": top_y,
        "height": float(top_y - base_y),
        "stroke_width": float(spec["width"]),
        "stroke_height": float(spec["height"]),
    })
    return Generated(params=params, mesh=mesh, footprint=np.asarray(base, dtype=np.float64),
                     base_y=float(base_y), top_y=top_y, parent=parent)


def gable(ctx: GenerateContext) -> Generated:
    return generate_roof(ctx, "gable")


def hip(ctx: GenerateContext) -> Generated:
    return generate_roof(ctx, "hip")


def shed(ctx: GenerateContext) -> Generated:
    return generate_roof(ctx, "shed")


def pyramid(ctx: GenerateContext) -> Generated:
    return generate_roof(ctx, "pyramid")


def cone(ctx: GenerateContext) -> Generated:
    return generate_roof(ctx, "cone")


def dome(ctx: GenerateContext) -> Generated:
    return generate_roof(ctx, "dome")
