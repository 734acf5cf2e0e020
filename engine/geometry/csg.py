"""CSG helpers around manifold3d, and the conversion of a Manifold into one engine `Mesh` with a
material id on every face.

Every primitive that goes into a boolean is registered with `Parts.add(manifold, role, data)`,
which gives it a fresh original id (`as_original`). After the booleans, `Parts.mesh(result)` maps
each output triangle back to its primitive through `run_original_id` / `run_index` and decides
its material from the role (and, for some roles, the triangle's normal):

- ``body``: caps by normal (up -> roof, down -> ground), sides -> ``data`` (wall or glass)
- ``cut``: an opening cutter; faces facing along its outward normal (the recess back) -> glass,
  the reveals -> frame (``data`` = outward normal (3,))
- ``roof``: sloped faces -> roof, vertical faces (gable ends, shed walls) -> wall
- ``const``: every face -> the material id in ``data``

manifold3d pitfalls handled here (see shared/notes/platform-facts.md): `to_mesh()` arrays are
read-only views and are copied; outlines passed to manifold are CCW; no normals are requested,
so vertices stay shared and the mesh is watertight by index.
"""
from __future__ import annotations

import numpy as np
import manifold3d as m3
from scipy.spatial import cKDTree  # imported here so the first Generate does not pay for it

from buildingsketch.engine.mesh import MATERIAL_ID, Mesh

M = m3.Manifold
WALL, GLASS, FRAME, ROOF, STAIRS, GROUND = (MATERIAL_ID[k] for k in ("wall", "glass", "frame", "roof", "stairs", "ground"))


# manifold3d 4 raises ManifoldError from constructors and booleans; 3.x has no such class
MANIFOLD_ERRORS = tuple(c for c in (getattr(m3, "ManifoldError", None),) if c) or (RuntimeError,)


class CSGError(RuntimeError):
    """A boolean produced an invalid or empty solid."""


def solid(vertices, faces) -> m3.Manifold:
    """A Manifold from an indexed triangle mesh (outward CCW)."""
    v = np.ascontiguousarray(vertices, dtype=np.float32).reshape(-1, 3)
    f = np.ascontiguousarray(faces, dtype=np.uint32).reshape(-1, 3)
    try:
        man = M(m3.Mesh(vert_properties=v, tri_verts=f))
    except MANIFOLD_ERRORS as e:  # manifold3d 4 raises where 3.x set a status
        raise CSGError(f"invalid solid: {e or type(e).__name__}") from None
    if man.status() != m3.Error.NoError:
        raise CSGError(f"invalid solid: {man.status().name}")
    return man


def frame_matrix(origin, t, u, n) -> np.ndarray:
    """3x4 affine matrix mapping local x, y, z to the (t, u, n) axes at origin."""
    return np.column_stack([np.asarray(t, float), np.asarray(u, float), np.asarray(n, float), np.asarray(origin, float)])


def box(lo, hi, mat: np.ndarray | None = None) -> m3.Manifold:
    """Axis-aligned box [lo, hi] in local coordinates, optionally mapped by a 3x4 frame matrix."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    b = M.cube(tuple(hi - lo)).translate(tuple(lo))
    return b.transform(mat) if mat is not None else b


def compose(parts: list) -> m3.Manifold:
    """Union of solids that do not overlap. manifold3d 3.x had `Manifold.compose`; 4.x removed
    it, and its batch union already skips the boolean for parts whose boxes are disjoint, so
    one call serves both majors (and gives the same result on both)."""
    if len(parts) == 1:
        return parts[0]
    return M.batch_boolean(list(parts), m3.OpType.Add)


def hull(points) -> m3.Manifold:
    return M.hull_points(np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3))


def prism_between(base2d, top2d, y0: float, y1: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of the solid between two outlines with the same vertex count (CCW from
    above): base at y0, top at y1, side i = quad (base i, base i+1, top i+1, top i)."""
    b = np.asarray(base2d, dtype=np.float64)
    t = np.asarray(top2d, dtype=np.float64)
    k = len(b)
    V = np.vstack([np.column_stack([b[:, 0], np.full(k, y0), b[:, 1]]),
                   np.column_stack([t[:, 0], np.full(k, y1), t[:, 1]])])
    # caps: triangulate in (x, -z), where CCW from above is CCW
    tri_top = np.asarray(m3.triangulate([np.column_stack([t[:, 0], -t[:, 1]])]), dtype=np.int64).reshape(-1, 3)
    tri_bot = np.asarray(m3.triangulate([np.column_stack([b[:, 0], -b[:, 1]])]), dtype=np.int64).reshape(-1, 3)
    faces = [tri_top + k, tri_bot[:, ::-1]]
    i = np.arange(k)
    j = (i + 1) % k
    # outward side quads: base i -> base j -> top j -> top i is CCW seen from outside
    faces.append(np.stack([i, j, j + k], axis=1))
    faces.append(np.stack([i, j + k, i + k], axis=1))
    F = np.vstack(faces)
    return V, F


def signed_volume(vertices, faces) -> float:
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


class Parts:
    """Registry of the primitives of one build: original id -> (role, data)."""

    def __init__(self):
        self.roles: dict[int, tuple[str, object]] = {}

    def add(self, man: m3.Manifold, role: str, data=None) -> m3.Manifold:
        m = man.as_original()
        self.roles[int(m.original_id())] = (role, data)
        return m

    def mesh(self, man: m3.Manifold) -> Mesh:
        """One watertight engine Mesh with a material per face. Raises CSGError when invalid."""
        try:  # booleans are lazy: manifold3d 4 raises here, 3.x sets the status
            if man.status() != m3.Error.NoError:
                raise CSGError(f"boolean failed: {man.status().name}")
            mm = man.to_mesh()
        except MANIFOLD_ERRORS as e:
            raise CSGError(f"boolean failed: {e or type(e).__name__}") from None
        V = np.array(mm.vert_properties, dtype=np.float32)[:, :3].copy()
        F = np.array(mm.tri_verts, dtype=np.int64).copy()
        if len(F) == 0:
            raise CSGError("boolean result is empty")
        ri = np.asarray(mm.run_index, dtype=np.int64) // 3
        rid = np.asarray(mm.run_original_id, dtype=np.int64)
        v64 = V.astype(np.float64)
        nrm = np.cross(v64[F[:, 1]] - v64[F[:, 0]], v64[F[:, 2]] - v64[F[:, 0]])
        ln = np.linalg.norm(nrm, axis=1)
        nrm = nrm / np.maximum(ln, 1e-300)[:, None]
        nrun = len(rid)
        counts = np.diff(ri[: nrun + 1])
        code = np.zeros(nrun, dtype=np.int64)  # 0 const, 1 body, 2 cut, 3 roof
        val = np.full(nrun, WALL, dtype=np.int64)  # const material or body side material
        cdir = np.zeros((nrun, 3))
        kinds = {"const": 0, "body": 1, "cut": 2, "roof": 3, "cutgroup": 4}
        groups = []
        bands = []  # body runs with sill courses: faces inside a band are frame
        for k in range(nrun):
            role, data = self.roles.get(int(rid[k]), ("const", WALL))
            code[k] = kinds.get(role, 0)
            if role == "cutgroup":
                groups.append((k, data))
            if role == "cut":
                cdir[k] = np.asarray(data, dtype=np.float64)
            elif role == "body" and isinstance(data, tuple):
                val[k] = int(data[0])
                bands.append((k, data[1]))
            elif role in ("const", "body"):
                val[k] = WALL if data is None else int(data)
        tc = np.repeat(code, counts)
        tv = np.repeat(val, counts)
        td = np.repeat(cdir, counts, axis=0)
        ny = nrm[:, 1]
        mat = tv.copy()
        b = tc == 1
        mat[b] = np.where(ny[b] > 0.95, ROOF, np.where(ny[b] < -0.95, GROUND, tv[b]))
        c = tc == 2
        mat[c] = np.where((nrm[c] * td[c]).sum(1) > 0.5, GLASS, FRAME)
        r = tc == 3
        mat[r] = np.where(np.abs(ny[r]) < 0.02, WALL, ROOF)
        for k, bl in bands:
            s, e = int(ri[k]), int(ri[k + 1])
            cy = v64[F[s:e], 1].mean(axis=1)
            tol = 1e-9 + 1e-7 * float(np.abs(v64[:, 1]).max())
            inb = np.zeros(e - s, dtype=bool)
            for a, b in bl:
                inb |= (cy >= a - tol) & (cy <= b + tol)
            mat[s:e][inb] = FRAME
        for k, (origins, normals, tangents) in groups:
            s, e = int(ri[k]), int(ri[k + 1])
            if e <= s:
                continue
            cen = v64[F[s:e]].mean(axis=1)
            # each recess face belongs to the nearest window centre (windows are a tile apart,
            # much farther than a recess is deep or wide)
            _, w = cKDTree(np.asarray(origins, dtype=np.float64)).query(cen)
            d = (nrm[s:e] * np.asarray(normals)[w]).sum(1)
            mat[s:e] = np.where(d > 0.5, GLASS, FRAME)
        mat = mat.astype(np.uint8)
        area = 0.5 * ln
        if (area <= MIN_AREA).any():
            V, F, mat = weld_slivers(V, F, mat)
        return Mesh(V, F.astype(np.int32), mat)


MIN_AREA = 1e-14  # m^2: a triangle with 0.1 um sides


def weld_slivers(V, F, mat, eps: float = 1e-7):
    """Merge vertices closer than eps (manifold3d sometimes leaves needle triangles where a cutter
    edge passes through a facade corner) and drop the triangles that collapse."""
    v = np.asarray(V, dtype=np.float64)
    pairs = cKDTree(v).query_pairs(eps, output_type="ndarray")
    parent = np.arange(len(v))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in sorted(map(tuple, pairs)):
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    root = np.array([find(i) for i in range(len(v))])
    f = root[np.asarray(F, dtype=np.int64)]
    ok = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    f, m = f[ok], np.asarray(mat)[ok]
    # remove pairs of identical opposite triangles left by a collapse
    key = np.sort(f, axis=1)
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    keep = cnt[inv.reshape(-1)] == 1
    f, m = f[keep], m[keep]
    used, fi = np.unique(f, return_inverse=True)
    return np.asarray(V)[used], fi.reshape(-1, 3), m


def mesh_problem(mesh: Mesh, min_area: float = MIN_AREA, watertight: bool = True) -> str | None:
    """None when the mesh is watertight, positively oriented and free of degenerate triangles;
    otherwise a one-line description of the first problem found. `watertight=False` skips the
    edge check (manifold3d output is manifold by construction; used in the hot path)."""
    if mesh.triangle_count == 0:
        return "mesh is empty"
    v = mesh.vertices.astype(np.float64)
    if not np.isfinite(v).all():
        return "mesh has non-finite vertices"
    if watertight and not mesh.is_watertight():
        return "mesh is not watertight"
    f = mesh.faces
    a = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    if (a <= min_area).any():
        return f"mesh has {int((a <= min_area).sum())} degenerate triangles"
    if signed_volume(v, f) <= 0:
        return "mesh is inside out (non-positive volume)"
    return None


def union_keeping_materials(meshes: list[Mesh]) -> Mesh:
    """One watertight mesh: the boolean union of closed meshes (roofs that cross), each output
    triangle taking the material of the input face it lies on (same plane, same facing; manifold
    keeps which input a triangle came from, not which face). Raises CSGError when invalid."""
    mans = [solid(m.vertices, m.faces).as_original() for m in meshes]
    try:
        res = M.batch_boolean(mans, m3.OpType.Add)
        mm = res.to_mesh()
    except MANIFOLD_ERRORS as e:
        raise CSGError(f"boolean failed: {e or type(e).__name__}") from None
    V = np.array(mm.vert_properties, dtype=np.float64)[:, :3]
    F = np.array(mm.tri_verts, dtype=np.int64)
    if not len(F):
        raise CSGError("boolean result is empty")
    by_id = {int(m.original_id()): k for k, m in enumerate(mans)}
    ri = np.asarray(mm.run_index, dtype=np.int64) // 3
    rid = np.asarray(mm.run_original_id, dtype=np.int64)
    src = np.repeat([by_id.get(int(r), 0) for r in rid], np.diff(ri[: len(rid) + 1]))
    cen = V[F].mean(axis=1)
    nrm = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    mats = np.zeros(len(F), dtype=np.uint8)
    for k, m in enumerate(meshes):
        sel = np.nonzero(src == k)[0]
        if not len(sel):
            continue
        v = m.vertices.astype(np.float64)
        fn = np.cross(v[m.faces[:, 1]] - v[m.faces[:, 0]], v[m.faces[:, 2]] - v[m.faces[:, 0]])
        fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
        off = (fn * v[m.faces[:, 0]]).sum(1)
        # plane distance of each output centroid to each input face, penalised when facing away
        dist = np.abs(cen[sel] @ fn.T - off[None]) + (1.0 - nrm[sel] @ fn.T)
        mats[sel] = m.materials[np.argmin(dist, axis=1)]
    return Mesh(V.astype(np.float32), F, mats)
