"""Straight-skeleton roofs over any simple outline (freeform masses; BuildingSketch §4.3).

The skeleton itself is CGAL's (`CGAL::extrude_skeleton`, exact predicates, weighted edges) through
the `compas_cgal` wheel's compiled module; only that extension is imported, not the compas Python
stack. Each outline edge sweeps inwards and upwards at its own angle: every edge at the roof's
pitch is a **hip** roof (convex or concave outlines, curved runs sampled as many short edges);
an edge at 90° does not move and its face is a vertical **gable** wall, the neighbouring slopes
running on to it (a weighted straight skeleton, as in procedural extrusions).

Without the library, or when CGAL or the mesh check refuses, the builders raise `SkeletonError`
and the generator uses `geometry.inset_roof` instead (`params["fallback"]` says why).

Conventions: outlines are (x, z) counter-clockwise from above (engine/geometry/polygon.py). CGAL
works in (X, Y) = (x, -z), where that orientation is counter-clockwise, height along +Z.
"""
from __future__ import annotations

import numpy as np
import manifold3d as m3
from scipy.spatial import cKDTree

from buildingsketch.engine.geometry import csg
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.mesh import Mesh

try:  # optional: a missing or broken wheel means the documented inset fallback, never a crash
    from compas_cgal import _straight_skeleton_2 as _ss
    from compas_cgal import _types_std  # noqa: F401  (registers the std::vector return types)
    IMPORT_ERROR = None
except Exception as _e:  # pragma: no cover - depends on the environment
    _ss = None
    IMPORT_ERROR = f"{type(_e).__name__}: {_e}"

# Relative size of the deterministic perturbation of the outline handed to CGAL: exactly
# co-circular input (a regular polygon) is a cascade of simultaneous events that CGAL resolves
# exactly but slowly (~300 ms for a regular 64-gon, ~10-20 ms after this 1e-7 nudge; larger
# nudges are faster still but leave clusters of nodes too far apart to weld). The roof's base is
# put back on the exact outline afterwards.
JITTER = 1e-7
GABLE_DEG = 90.0


class SkeletonError(RuntimeError):
    """The straight skeleton or its roof mesh could not be built (one line: the reason)."""


def available() -> bool:
    return _ss is not None


def prepare(outline) -> np.ndarray:
    """The outline CCW from above, without repeated points and without points on straight lines
    (CGAL wants no zero-length or collinear edges). Raises SkeletonError when it is not simple."""
    o = pg.ensure_ccw(outline)
    if len(o) < 3 or not np.isfinite(o).all():
        raise SkeletonError("outline has fewer than 3 finite points")
    size = float(np.sqrt(abs(pg.area_from_above(o))))
    if size <= 0:
        raise SkeletonError("outline has no area")
    keep = list(range(len(o)))
    changed = True
    while changed and len(keep) > 3:
        changed = False
        out = []
        m = len(keep)
        for k in range(m):
            a, b, c = o[keep[k - 1]], o[keep[k]], o[keep[(k + 1) % m]]
            e1, e2 = b - a, c - b
            l1, l2 = float(np.linalg.norm(e1)), float(np.linalg.norm(e2))
            if l1 < 1e-4 * size:
                changed = True
                continue
            cross = abs(e1[0] * e2[1] - e1[1] * e2[0])
            chord = c - a
            dev = cross / max(float(np.linalg.norm(chord)), 1e-300)  # b's distance to the chord a-c
            if (e1 @ e2) > 0 and cross <= 0.01 * l1 * l2 and dev <= 1e-3 * size:
                # (nearly) straight through: CGAL merges such points itself; drop it first
                changed = True
                continue
            out.append(keep[k])
        if len(out) < 3:
            break
        keep = out
    o = o[keep]
    if len(o) < 3 or not pg.is_simple(o):
        raise SkeletonError("outline is not a simple polygon")
    return o


def skeleton(outline, angles_deg, max_height: float | None = None) -> tuple[np.ndarray, list[list[int]], np.ndarray]:
    """Extrude the straight skeleton of a prepared outline (CCW from above, n points) with one
    angle per edge i -> i+1 (degrees from the ground; 90 = vertical wall). Returns (V (m, 3) as
    (x, height, z), base points exactly the outline's, faces (outward polygons,
    index lists; the base face included), base_index (m,): outline index of each vertex or -1)."""
    if _ss is None:
        raise SkeletonError(f"straight skeleton library unavailable ({IMPORT_ERROR})")
    o = pg.as2d(outline)
    n = len(o)
    size = float(np.sqrt(abs(pg.area_from_above(o))))
    P = np.column_stack([o[:, 0], -o[:, 1]])
    P = P + np.random.default_rng(n).uniform(-1.0, 1.0, P.shape) * (JITTER * size)
    ang = np.asarray(angles_deg, dtype=np.float64).reshape(-1)
    if len(ang) != n or not np.isfinite(ang).all() or (ang <= 0).any() or (ang > GABLE_DEG).any():
        raise SkeletonError("one angle in (0, 90] degrees per edge is needed")
    # CGAL pairs speed k with the edge that ends at point k (from point k-1)
    speeds = [float(ang[(k - 1) % n]) for k in range(n)]
    mh = float(max_height) if max_height is not None else -1.0
    try:
        V, faces = _ss.extrude_straight_skeleton(np.column_stack([P, np.zeros(n)]), [], [speeds], True, mh)
    except Exception as e:
        raise SkeletonError(f"straight skeleton failed ({type(e).__name__}: {e})") from None
    V = np.array(V, dtype=np.float64).reshape(-1, 3)
    faces = [list(map(int, f)) for f in faces]
    if not len(V) or not faces or not np.isfinite(V).all():
        raise SkeletonError("straight skeleton is empty")
    out = np.column_stack([V[:, 0], V[:, 2], -V[:, 1]])
    base = np.full(len(out), -1, dtype=np.int64)
    low = np.nonzero(np.abs(V[:, 2]) <= 1e-9 * size)[0]
    if len(low):
        d, idx = cKDTree(o).query(out[low][:, [0, 2]])
        ok = d <= 10 * JITTER * size
        base[low[ok]] = idx[ok]
        out[low[ok], 0], out[low[ok], 1], out[low[ok], 2] = o[idx[ok], 0], 0.0, o[idx[ok], 1]
    if (base >= 0).sum() < 3 or len(set(base[base >= 0].tolist())) != int((base >= 0).sum()):
        raise SkeletonError("straight skeleton lost its base")
    return _weld(out, faces, base, 1e-5 * size)


def _weld(V, faces, base, eps):
    """Merge raised skeleton nodes closer than eps (near-simultaneous events leave clusters of
    nodes a jitter apart, whose slivers no mesh check accepts); faces keep their shared nodes,
    so the roof stays watertight."""
    up = np.nonzero(base < 0)[0]
    root = np.arange(len(V))
    if len(up) > 1:
        for a, b in sorted(map(tuple, cKDTree(V[up]).query_pairs(eps, output_type="ndarray").tolist())):
            ra, rb = up[a], up[b]
            while root[ra] != ra:
                ra = root[ra]
            while root[rb] != rb:
                rb = root[rb]
            if ra != rb:
                root[max(ra, rb)] = min(ra, rb)
        for i in range(len(V)):
            r = i
            while root[r] != r:
                r = root[r]
            root[i] = r
    out = []
    for f in faces:
        g = [int(root[i]) for i in f]
        g = [x for k, x in enumerate(g) if x != g[k - 1]] if len(g) > 1 else g
        if len(g) >= 3:
            if len(set(g)) != len(g):
                raise SkeletonError("a roof face touches itself")
            out.append(g)
    used = sorted({i for f in out for i in f})
    remap = {old: k for k, old in enumerate(used)}
    return V[used], [[remap[i] for i in f] for f in out], base[used]


def _triangulate(V, faces) -> np.ndarray:
    """Planar polygon faces (outward, any shape) -> triangles, outward. Slopes and the underside
    are triangulated in plan, vertical (gable) faces in their own plane."""
    tris = []
    for f in faces:
        if len(f) == 3:
            tris.append(f)
            continue
        p = V[f]
        q = np.roll(p, -1, axis=0)
        # Newell's normal (robust for non-convex polygons); only its direction is used
        nx = float(np.sum((p[:, 1] - q[:, 1]) * (p[:, 2] + q[:, 2])))
        ny = float(np.sum((p[:, 2] - q[:, 2]) * (p[:, 0] + q[:, 0])))
        nz = float(np.sum((p[:, 0] - q[:, 0]) * (p[:, 1] + q[:, 1])))
        ln = (nx * nx + ny * ny + nz * nz) ** 0.5
        if ln <= 0:
            raise SkeletonError("a roof face has no area")
        if abs(ny) > 0.05 * ln:
            # counter-clockwise about +y is counter-clockwise in (x, -z); about -y in (x, z)
            uv = np.column_stack([p[:, 0], -p[:, 2] if ny > 0 else p[:, 2]])
        else:  # vertical: u along the face (horizontal), v up; (u, v, n) right-handed
            h = (nx * nx + nz * nz) ** 0.5
            ux, uz = nz / h, -nx / h
            uv = np.column_stack([p[:, 0] * ux + p[:, 2] * uz, p[:, 1]])
        t = np.asarray(m3.triangulate([uv]), dtype=np.int64).reshape(-1, 3)
        if len(t) != len(f) - 2:
            raise SkeletonError("a roof face could not be triangulated")
        tris.extend(np.asarray(f, dtype=np.int64)[t].tolist())
    return np.asarray(tris, dtype=np.int64).reshape(-1, 3)


def _mesh(V, faces, base_y: float) -> Mesh:
    """One watertight roof Mesh (sloped faces roof, vertical gable walls wall, underside roof)."""
    F = _triangulate(V, faces)
    P = V + np.array([0.0, base_y, 0.0])
    if csg.signed_volume(P, F) <= 0:
        raise SkeletonError("straight skeleton roof is inside out")
    parts = csg.Parts()
    try:
        mesh = parts.mesh(parts.add(csg.solid(P, F), "roof"))
    except csg.CSGError as e:
        raise SkeletonError(f"straight skeleton roof mesh is invalid ({e})") from None
    problem = csg.mesh_problem(mesh)
    if problem is not None:
        raise SkeletonError(f"straight skeleton roof mesh is invalid ({problem})")
    return mesh


def _edge_faces(faces, base, n) -> dict[int, int]:
    """Outline edge i (point i -> i+1) -> the index of the face that rises from it."""
    out = {}
    for k, f in enumerate(faces):
        b = [int(base[i]) for i in f]
        if all(x >= 0 for x in b):  # the underside
            continue
        m = len(f)
        for j in range(m):
            x, y = b[j], b[(j + 1) % m]
            if x >= 0 and y >= 0:
                if (y - x) % n == 1:
                    out[x] = k
                elif (x - y) % n == 1:
                    out[y] = k
    return out


def _deg(pitch_rad) -> float:
    return float(np.degrees(np.clip(pitch_rad, np.radians(5), np.radians(80))))


def hip(outline, base_y: float, pitch_rad: float) -> tuple[Mesh, dict]:
    """Every edge slopes at `pitch_rad`: the straight-skeleton hip roof of the outline."""
    o = prepare(outline)
    V, faces, base = skeleton(o, np.full(len(o), _deg(pitch_rad)))
    mesh = _mesh(V, faces, base_y)
    return mesh, {"roof_shape": "straight skeleton hip", "height": float(V[:, 1].max()),
                  "edges": int(len(o)), "gable_ends": []}


def _ridge_ends(o, V, faces, base) -> list[int]:
    """Edges whose hip face is a triangle rising to the end of a ridge: the hip ends of a roof,
    which a gable roof turns into vertical walls. A ridge is a skeleton arc between two raised
    nodes, longer than 5% of the outline's size and within ~6° of level (a drawn arm's sides are
    never exactly parallel, so its ridge is never exactly level); an end edge is at least 10% of
    the size long (not one of the short edges a curve is sampled into)."""
    n = len(o)
    size = float(np.sqrt(abs(pg.area_from_above(o))))
    ridge_nodes = set()
    for f in faces:
        m = len(f)
        for j in range(m):
            a, b = f[j], f[(j + 1) % m]
            if base[a] >= 0 or base[b] >= 0:
                continue
            run = float(np.hypot(V[a, 0] - V[b, 0], V[a, 2] - V[b, 2]))
            if run > 0.05 * size and abs(V[a, 1] - V[b, 1]) <= 0.1 * run:
                ridge_nodes.update((a, b))
    ends = []
    for e, k in sorted(_edge_faces(faces, base, n).items()):
        f = faces[k]
        apex = [i for i in f if base[i] < 0]
        if len(f) == 3 and len(apex) == 1 and apex[0] in ridge_nodes:
            if float(np.linalg.norm(o[(e + 1) % n] - o[e])) >= 0.1 * size:
                ends.append(int(e))
    return ends


def _axis_ends(o, ridge_dir) -> list[int]:
    """No ridge in the hip roof (square-ish outlines): at each end of the outline along the ridge
    direction, the longest edge facing that way (outward normal within 30°), if it lies at that
    end (within 10% of the outline's length along the ridge) and spans at least 40% of its width
    across. Rounded ends have no such edge, and keep their hips."""
    d = np.asarray(ridge_dir, dtype=np.float64)
    d = d / max(np.linalg.norm(d), 1e-300)
    w = np.array([-d[1], d[0]])
    nrm = pg.outward_normals(o)
    nxt = np.roll(o, -1, axis=0)
    L = np.linalg.norm(nxt - o, axis=1)
    s, t = o @ d, o @ w
    span_s, span_t = float(np.ptp(s)), float(np.ptp(t))
    mid = 0.5 * (s + nxt @ d)
    across = np.abs(t - nxt @ w)
    ends = []
    for sgn in (1.0, -1.0):
        extreme = s.max() if sgn > 0 else s.min()
        ok = np.nonzero((sgn * (nrm @ d) >= np.cos(np.radians(30))) & (np.abs(mid - extreme) <= 0.1 * span_s)
                        & (across >= 0.4 * span_t))[0]
        if len(ok):
            ends.append(int(ok[np.argmax(L[ok])]))
    return ends


def gable(outline, base_y: float, pitch_rad: float, ridge_dir=None) -> tuple[Mesh, dict]:
    """Gable roof over an outline: the hip skeleton's ridge ends become vertical gable walls
    (rectangle: both short ends; L: both arm ends; T: three). Without a ridge to end, the two
    edges at the ends of `ridge_dir` (the axis the Λ stroke implies) are the gables; with neither,
    the hip roof (info["gable_ends"] is then empty)."""
    o = prepare(outline)
    deg = _deg(pitch_rad)
    V, faces, base = skeleton(o, np.full(len(o), deg))
    ends = _ridge_ends(o, V, faces, base)
    rule = "ridge ends"
    if not ends and ridge_dir is not None:
        ends = _axis_ends(o, ridge_dir)
        rule = "ends of the ridge axis"
    if not ends:
        return _mesh(V, faces, base_y), {"roof_shape": "straight skeleton hip (no gable end found)",
                                         "height": float(V[:, 1].max()), "edges": int(len(o)), "gable_ends": []}
    ang = np.full(len(o), deg)
    ang[ends] = GABLE_DEG
    # vertical edges need a ceiling; any height above the hip roof's apex leaves the roof whole
    cap = 4.0 * float(np.tan(np.radians(deg))) * float(np.ptp(o, axis=0).max()) + 1e-6
    V, faces, base = skeleton(o, ang, max_height=cap)
    if V[:, 1].max() >= 0.999 * cap:
        raise SkeletonError("gable roof reached its height cap")
    mesh = _mesh(V, faces, base_y)
    walls = [[[float(x) for x in o[e]], [float(x) for x in o[(e + 1) % len(o)]]] for e in ends]
    return mesh, {"roof_shape": f"straight skeleton gable ({rule})", "height": float(V[:, 1].max()),
                  "edges": int(len(o)), "gable_ends": [int(e) for e in ends], "gable_walls": walls}


def pyramid(outline, base_y: float, pitch_rad: float) -> tuple[Mesh, dict]:
    """Every face rises to one apex at the outline's pole (the point farthest inside), at
    `pitch_rad` over the pole's distance to the outline, when the whole outline is visible from
    it (star-shaped: convex-ish outlines); otherwise the straight-skeleton hip roof."""
    o = prepare(outline)
    c = pg.pole(o)
    if not pg.star_visible_from(o, c):
        mesh, info = hip(o, base_y, pitch_rad)
        info["roof_shape"] = "straight skeleton hip (outline not star-shaped from its pole)"
        return mesh, info
    r = pg.distance_to_boundary(o, c)
    H = float(np.tan(np.clip(pitch_rad, np.radians(5), np.radians(80))) * r)
    n = len(o)
    V = np.vstack([np.column_stack([o[:, 0], np.zeros(n), o[:, 1]]), [[c[0], H, c[1]]]])
    i = np.arange(n)
    # CCW from above: the slope over edge i -> i+1 seen from outside is (i+1, i, apex)
    # outward: each slope runs along its edge as the outline does, the underside the other way
    faces = [[int(k), int((k + 1) % n), n] for k in i] + [list(range(n))[::-1]]
    mesh = _mesh(V, faces, base_y)
    return mesh, {"roof_shape": "pyramid to the pole", "height": H, "edges": int(n), "gable_ends": []}


def shed(outline, base_y: float, pitch_rad: float, rise_dir) -> tuple[Mesh, dict]:
    """Mono-pitch over an outline: one plane rising at `pitch_rad` along `rise_dir` (x, z) from
    the outline's lowest point, vertical walls below it on every edge (the outline prism cut by
    the plane)."""
    o = prepare(outline)
    d = np.asarray(rise_dir, dtype=np.float64)
    d = d / max(np.linalg.norm(d), 1e-300)
    s = o @ d
    s0, s1 = float(s.min()), float(s.max())
    k = float(np.tan(np.clip(pitch_rad, np.radians(3), np.radians(80))))
    size = float(np.sqrt(abs(pg.area_from_above(o))))
    eave = 0.02 * size * k + 1e-6  # a low eave wall keeps every wall face a real quad
    H = eave + k * (s1 - s0)
    try:
        # extrude along +Z in (x, -z) (CCW), then map Z -> y and -Y -> z
        prism = m3.Manifold.extrude(m3.CrossSection([np.column_stack([o[:, 0], -o[:, 1]])]), H)
        prism = prism.transform(np.array([[1.0, 0, 0, 0], [0, 0, 1.0, base_y], [0, -1.0, 0, 0]]))
        # keep what lies below the roof plane y = base_y + eave + k (p.d - s0)
        nrm = np.array([-k * d[0], 1.0, -k * d[1]])
        ln = float(np.linalg.norm(nrm))
        off = (base_y + eave - k * s0) / ln
        cut = prism.trim_by_plane((-nrm / ln).tolist(), -off)
        parts = csg.Parts()
        mesh = parts.mesh(parts.add(cut, "roof"))
    except (csg.CSGError, *csg.MANIFOLD_ERRORS) as e:
        raise SkeletonError(f"shed roof failed ({e})") from None
    problem = csg.mesh_problem(mesh)
    if problem is not None:
        raise SkeletonError(f"shed roof mesh is invalid ({problem})")
    return mesh, {"roof_shape": "shed plane over the outline", "height": float(H), "edges": int(len(o)),
                  "gable_ends": [], "eave_wall": float(eave)}
