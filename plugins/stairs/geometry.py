"""Switchback stairs beside a facade (BuildingSketch §4.3): per floor, a flight rises half a
floor along the facade, turns on a landing, and a second flight rises back to a landing at the
next floor; one turn per floor. Flights are extruded step profiles; railings are solid
balustrade panels along each flight's outer edge and the landings; everything is unioned with
manifold3d into one watertight mesh (stairs material for steps and landings, frame for railings).
Sizes are real metres through the model scale."""
from __future__ import annotations

import numpy as np

from buildingsketch.engine.geometry import csg
from buildingsketch.engine.mesh import Mesh

M = csg.M


def _extrude_profile(prof_ty, n0, n1, mat):
    """Polygon in (t, y) extruded over n in [n0, n1], mapped by the 3x4 frame matrix (t, y, n)."""
    prof = np.asarray(prof_ty, dtype=np.float64)
    area = 0.5 * (np.dot(prof[:, 0], np.roll(prof[:, 1], -1)) - np.dot(np.roll(prof[:, 0], -1), prof[:, 1]))
    if area < 0:
        prof = prof[::-1]
    cs = csg.m3.CrossSection([prof])
    return cs.extrude(n1 - n0).translate((0.0, 0.0, n0)).transform(mat)


def _extrude_triangulated(prof, tris, n0, n1, mat):
    """A polygon in (t, y) with its own triangulation, extruded over n in [n0, n1] -> Manifold."""
    P = np.asarray(prof, dtype=np.float64)
    T = np.asarray(tris, dtype=np.int64)
    area = 0.5 * (np.dot(P[:, 0], np.roll(P[:, 1], -1)) - np.dot(np.roll(P[:, 0], -1), P[:, 1]))
    if area < 0:  # make the outline counter-clockwise in (t, y)
        P = P[::-1].copy()
        T = (len(P) - 1 - T)[:, ::-1]
    # orient each triangle counter-clockwise in (t, y)
    a, b, c = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
    cr = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    T = np.where((cr < 0)[:, None], T[:, ::-1], T)
    m = len(P)
    V = np.vstack([np.column_stack([P, np.full(m, n0)]), np.column_stack([P, np.full(m, n1)])])
    i = np.arange(m)
    j = (i + 1) % m
    F = np.vstack([T + m, T[:, ::-1], np.stack([i, j, j + m], 1), np.stack([i, j + m, i + m], 1)])
    return csg.solid(V, F).transform(mat)


def switchback(origin_xz, t_dir, n_dir, base_y: float, floors: int, floor_h: float, r) -> tuple[Mesh, dict, np.ndarray]:
    """Stairs next to a facade. origin_xz: point on the facade base line at the stairs' centre;
    t_dir / n_dir: unit (x, z) along the facade and outward (the stairs start `r(0.05)` outside
    origin); r: real metres -> workspace metres. Returns (mesh, info, footprint (4, 2))."""
    t2 = np.asarray(t_dir, dtype=np.float64)
    n2 = np.asarray(n_dir, dtype=np.float64)
    o = np.asarray(origin_xz, dtype=np.float64)
    T = np.array([t2[0], 0.0, t2[1]])
    N = np.array([n2[0], 0.0, n2[1]])
    Y = np.array([0.0, 1.0, 0.0])
    if np.cross(T, Y) @ N < 0:  # keep the frame right-handed
        T, t2 = -T, -t2
    mat = np.column_stack([T, Y, N, [o[0], base_y, o[1]]])
    half = floor_h / 2
    k = int(max(2, round(half / r(0.17))))
    rise = half / k
    tread = r(0.28)
    w = r(1.1)
    land = r(1.2)
    th = min(r(0.2), 0.6 * rise * k)
    gap = r(0.05)
    rail_h, rail_t = r(0.9), r(0.06)
    run = k * tread
    t0, t1 = -run / 2, run / 2
    # small offsets keep every pair of touching parts from sharing a plane (coplanar contacts
    # leave needle triangles in manifold3d unions)
    dn = 0.25 * rail_t
    dy = 0.15 * rise
    eps = 0.1 * tread
    lane_gap = r(0.1)
    nA0, nA1 = gap, gap + w
    nB0, nB1 = gap + w + lane_gap, gap + 2 * w + lane_gap
    parts = csg.Parts()
    pieces = []

    def flight(y_s, forward):
        """Staircase profile rising `half` over `run` (overlapping the landings by eps at both
        ends) and its triangulation. All inner step corners lie on one line, so a generic
        triangulator may join three of them into a zero-area triangle: triangulate explicitly
        (one tooth per step, the band under the pitch line fanned from a bottom corner)."""
        e = [(-eps, 0.0)]
        r = [(-eps, rise)]
        for i in range(1, k):
            e.append((i * tread, i * rise))
            r.append((i * tread, (i + 1) * rise))
        e.append((run + eps, half))
        u1, u0 = (run + eps, half - th), (-eps, -th)
        # polygon order: e0 r0 e1 r1 ... e_{k-1} r_{k-1} e_k u1 u0
        pts = []
        for i in range(k):
            pts += [e[i], r[i]]
        pts += [e[k], u1, u0]
        P = np.array(pts, dtype=np.float64)
        ie = [2 * i for i in range(k)] + [2 * k]
        ir = [2 * i + 1 for i in range(k)]
        iu1, iu0 = 2 * k + 1, 2 * k + 2
        tris = [(ie[i], ir[i], ie[i + 1]) for i in range(k)]  # teeth
        tris += [(iu0, ie[i], ie[i + 1]) for i in range(k)]  # band fan
        tris += [(iu0, ie[k], iu1)]
        P[:, 0] = t0 + P[:, 0] if forward else t1 - P[:, 0]
        P[:, 1] += y_s
        return P, np.array(tris, dtype=np.int64)

    def panel(y_s, forward):
        # panels stop short of the landings (dn), so no panel end face lies in a landing's face
        ta, tb = (t0 + dn, t1 - dn) if forward else (t1 - dn, t0 + dn)
        return np.array([(ta, y_s - 0.5 * th), (tb, y_s + half - 0.5 * th), (tb, y_s + half + rail_h), (ta, y_s + rail_h)])

    def add(man, mat_id):
        pieces.append(parts.add(man, "const", mat_id))

    for f in range(floors):
        y = f * floor_h
        add(_extrude_triangulated(*flight(y, True), nA0, nA1, mat), csg.STAIRS)
        add(_extrude_profile(panel(y, True), nA1 - rail_t, nA1 + dn, mat), csg.FRAME)
        ym = y + half
        add(csg.box((t1, ym - th + dy, nA0 - dn), (t1 + land, ym + dy, nB1 + dn), mat), csg.STAIRS)
        add(csg.box((t1 + land - rail_t - dn, ym, nA0), (t1 + land - dn, ym + rail_h, nB1), mat), csg.FRAME)
        add(_extrude_triangulated(*flight(ym, False), nB0, nB1, mat), csg.STAIRS)
        add(_extrude_profile(panel(ym, False), nB1 - rail_t, nB1 + dn, mat), csg.FRAME)
        yt = y + floor_h
        add(csg.box((t0 - land, yt - th + dy, nA0 - dn), (t0, yt + dy, nB1 + dn), mat), csg.STAIRS)
        add(csg.box((t0 - land + dn, yt, nB1 - rail_t), (t0 - dn, yt + rail_h, nB1), mat), csg.FRAME)
    res = M.batch_boolean(pieces, csg.m3.OpType.Add)
    mesh = parts.mesh(res)
    ta, tb = t0 - land, t1 + land
    corners = np.array([o + a * t2 + b * n2 for a, b in ((ta, nA0 - dn), (tb, nA0 - dn), (tb, nB1 + dn), (ta, nB1 + dn))])
    info = {"turns": int(floors), "steps_per_flight": int(k), "flights": int(2 * floors),
            "riser": float(rise), "tread": float(tread), "width": float(w)}
    return mesh, info, corners
