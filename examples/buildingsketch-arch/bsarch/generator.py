"""The `arch` generator: one ∩ stroke -> a gateway wall, a box minus a round-topped opening.

The stroke traces the *opening*: its legs are the jambs, its rounded top the arch (intrados).
Fitting, in the stroke's vertical plane (found by PCA of the points seen from above):
- opening width = the spread of the points along the plane; the opening's centre line is
  halfway between the legs;
- spring line (where the legs end and the curve starts) and rise: the half ellipse through the
  top that best fits the points above the spring line (a 1-D search), legs vertical below it;
- base: the top of a block under the arch if the legs end close to it, else the ground (legs
  that stop short of the ground are extended down to it).
Around the opening the block gets piers and a lintel 20% of the opening width thick and a depth
of half the opening width. All sizes are workspace metres (the engine scales on export).

Built with manifold3d, so the mesh is closed and manifold; material "wall" everywhere.
Raises `Rejected` with a one-line reason for degenerate input.
"""
from __future__ import annotations

import numpy as np

from buildingsketch.engine.mesh import MATERIAL_ID, Mesh
from buildingsketch.engine.plugin_api import GenerateContext, Generated, Rejected

MIN_SIZE = 0.01  # metres: anything smaller is a slip of the hand
ARC_SEGMENTS = 40


def _plane(xz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centre (2,), unit direction along the drawing plane (2,), perpendicular (2,))."""
    c = xz.mean(axis=0)
    d = xz - c
    w, v = np.linalg.eigh(d.T @ d)
    e = v[:, int(np.argmax(w))]
    if e[0] < -1e-9 or (abs(e[0]) <= 1e-9 and e[1] < 0):  # deterministic sign
        e = -e
    return c, e, np.array([-e[1], e[0]])


def _fit_spring(u: np.ndarray, y: np.ndarray, a: float, top: float) -> tuple[float, float]:
    """Spring height and rise of the half ellipse (half width a) that best fits the points."""
    best = None
    for rise in np.linspace(0.15, 1.6, 59) * a:
        ys = top - rise
        above = y > ys
        r_top = np.sqrt((u[above] / a) ** 2 + ((y[above] - ys) / rise) ** 2) - 1.0
        r_leg = (np.abs(u[~above]) - a) / a
        err = (np.sum(r_top ** 2) + np.sum(r_leg ** 2)) / len(u)
        if best is None or err < best[0]:
            best = (err, ys, rise)
    return float(best[1]), float(best[2])


def _opening_outline(a: float, spring: float, rise: float, below: float) -> np.ndarray:
    """The opening in the (x, y) wall plane, counter-clockwise, reaching `below` under the base."""
    ang = np.linspace(0.0, np.pi, ARC_SEGMENTS + 1)
    arc = np.stack([a * np.cos(ang), spring + rise * np.sin(ang)], axis=1)  # right to left, over the top
    return np.concatenate([[[a, -below]], arc, [[-a, -below]]])


def _ccw_from_above(fp: np.ndarray) -> np.ndarray:
    x, z = fp[:, 0], fp[:, 1]
    area = -0.5 * (np.dot(x, np.roll(z, -1)) - np.dot(np.roll(x, -1), z))
    return fp if area > 0 else fp[::-1].copy()


def arch(ctx: GenerateContext) -> Generated:
    try:
        import manifold3d as m3
    except ImportError as e:  # pragma: no cover - a declared dependency
        raise Rejected(f"arch needs manifold3d ({e})") from None

    strokes = [np.asarray(s, dtype=np.float64).reshape(-1, 3) for s in ctx.strokes if len(s)]
    if not strokes:
        raise Rejected("no strokes")
    pts = np.concatenate(strokes)
    if not np.isfinite(pts).all():
        raise Rejected("stroke has non-finite points")
    if len(pts) < 8:
        raise Rejected("too few points for an arch (draw one ∩ stroke with legs down to the ground)")
    centre, e_u, e_n = _plane(pts[:, [0, 2]])
    rel = pts[:, [0, 2]] - centre
    u, off, y = rel @ e_u, rel @ e_n, pts[:, 1]
    width = float(np.ptp(u))
    if width < MIN_SIZE:
        raise Rejected(f"the arch is too narrow ({width * 100:.1f} cm wide)")
    top, bottom = float(y.max()), float(y.min())
    height = top - bottom
    if height < MIN_SIZE:
        raise Rejected("the stroke is flat: draw the arch in a vertical plane")
    if float(np.ptp(off)) > 0.5 * width:
        raise Rejected("the stroke is not in one vertical plane")
    # the legs' centre lines (medians, robust to jitter) give the opening's width and centre
    lo, hi = float(u.min()), float(u.max())
    left = float(np.median(u[u < lo + 0.15 * width]))
    right = float(np.median(u[u > hi - 0.15 * width]))
    uc = (left + right) / 2.0
    u = u - uc
    width = right - left
    if width < MIN_SIZE:
        raise Rejected(f"the arch is too narrow ({width * 100:.1f} cm between its legs)")
    a = width / 2.0
    for side, name in ((-1, "left"), (1, "right")):
        leg = y[side * u > 0.7 * a]
        if not len(leg) or leg.min() > bottom + 0.35 * height:
            raise Rejected(f"the {name} leg does not reach down: an arch needs two legs")
    middle = y[np.abs(u) < 0.25 * a]
    if not len(middle) or middle.min() < bottom + 0.5 * height:
        raise Rejected("the stroke dips in the middle: draw one ∩, not a W or a loop")
    crown = y[np.abs(u) < 0.3 * a]
    if len(crown) >= 5:
        top = float(np.percentile(crown, 90))
    spring, rise = _fit_spring(u, y, a, top)
    if spring - bottom < 0.2 * width:
        raise Rejected(f"the legs are too short ({(spring - bottom) * 100:.1f} cm for a {width * 100:.1f} cm "
                       "arch): this looks like a dome, not an arch")

    # where it stands: the ground, or a block top the legs end close to
    cx, cz = centre + uc * e_u
    base, parent = 0.0, None
    tol = 0.15 * height + 0.005
    for b in ctx.blocks:
        fp = np.asarray(b.footprint, dtype=np.float64).reshape(-1, 2)
        if not len(fp):
            continue
        (x0, z0), (x1, z1) = fp.min(axis=0), fp.max(axis=0)
        if x0 <= cx <= x1 and z0 <= cz <= z1 and base < b.top_y <= bottom + tol:
            base, parent = float(b.top_y), int(b.id)

    pier = 0.2 * width
    depth = 0.5 * width
    apex = top - base
    outer_w, outer_h = width + 2.0 * pier, apex + pier
    sp = spring - base
    margin = 0.25 * depth + 1e-3
    box = m3.Manifold.cube((outer_w, outer_h, depth)).translate((-outer_w / 2.0, 0.0, -depth / 2.0))
    hole = m3.CrossSection([_opening_outline(a, sp, rise, margin)]).extrude(depth + 2 * margin)
    hole = hole.translate((0.0, 0.0, -depth / 2.0 - margin))
    solid = box - hole
    if solid.status() != m3.Error.NoError or solid.num_tri() == 0:
        raise Rejected(f"could not build the arch solid ({solid.status()})")
    mm = solid.to_mesh()
    local = np.asarray(mm.vert_properties, dtype=np.float64)[:, :3].copy()
    faces = np.asarray(mm.tri_verts, dtype=np.int64).copy()

    # local (x along the wall, y up, z through the wall) -> world; a proper rotation keeps the winding
    ex = np.array([e_u[0], 0.0, e_u[1]])
    ez = np.array([-e_u[1], 0.0, e_u[0]])
    origin = np.array([cx, base, cz])
    world = origin + local[:, :1] * ex + local[:, 1:2] * np.array([0.0, 1.0, 0.0]) + local[:, 2:3] * ez
    mesh = Mesh(world, faces, np.full(len(faces), MATERIAL_ID["wall"]))
    if not mesh.is_watertight():
        raise Rejected("the arch mesh is not closed (degenerate stroke)")

    corners = np.array([[-outer_w / 2, -depth / 2], [outer_w / 2, -depth / 2],
                        [outer_w / 2, depth / 2], [-outer_w / 2, depth / 2]])
    fp = np.array([cx, cz]) + corners[:, :1] * e_u + corners[:, 1:2] * np.array([-e_u[1], e_u[0]])
    params = {
        "opening_width": round(width, 6), "opening_height": round(apex, 6), "spring_height": round(sp, 6),
        "rise": round(rise, 6), "pier": round(pier, 6), "depth": round(depth, 6),
        "width": round(outer_w, 6), "height": round(outer_h, 6),
        "yaw": round(float(np.arctan2(-e_u[1], e_u[0])), 6),
    }
    return Generated(params, mesh, _ccw_from_above(fp), base, base + outer_h, parent)
