"""IFC 4 export (`model.ifc`) through ifcopenshell, the optional `ifc` extra.

Spatial structure (docs/outputs.md, "model.ifc"): one IfcProject (SI units: metres) -> one
IfcSite -> one IfcBuilding per hierarchy tree that has a mass -> one IfcBuildingStorey per floor
(the floors of the tree's masses, stacked masses continuing upwards; levels within
`STOREY_MERGE_M` of each other are one storey). Real-world metres through the model scale, as
the glb; IFC's Z is up, so a workspace point (x, y, z) is (x, -z, y) x scale.

What a mass becomes, cut from its generated mesh (the facade grammar's watertight solid with
window recesses) by manifold3d:
- per floor one IfcWall (IfcCurtainWall for glass-walled masses): the mass solid minus its
  outline inset by the wall thickness, split at the floor lines, so each is a closed ring of
  real thickness with the window and door holes, reveals and sills of the mesh. The thickness
  is 90% of the shallowest recess (the grammar's recess depth: brick 25 cm, concrete 35 cm...),
  so every recess goes through; a mass without openings gets `DEFAULT_WALL_M`.
- per floor one IfcSlab (FLOOR; BASESLAB on the ground) inside the walls, and a ROOF slab under
  the top; all `SLAB_M` thick.
- per window (a connected patch of glass at the back of a recess; a ribbon is one per floor) an
  IfcWindow (a pane `PANE_M` thick in the hole, at the inner side of the wall) filling an
  IfcOpeningElement that voids that floor's wall; per door (the frame-coloured recess at the
  foot of the ground floor) an IfcDoor (its leaf) likewise. The walls already have the holes
  (they are the mesh): the openings say where, for BIM tools' semantics; subtracting them
  changes no wall.
Roof blocks are IfcRoof, stairs IfcStair, other plug-ins' blocks IfcBuildingElementProxy, each
with its placed mesh, in the storey it stands on (a tree without a mass: in the site).

Geometry: IfcTriangulatedFaceSet items (one per palette material, styled with the glb's colour
and opacity), in the storey's coordinates (its placement at its elevation). Materials:
IfcMaterial named as the glb's (`wall_brick`, `glass`, `frame`, `roof`, `stairs`, and
`concrete` for slabs). Property sets: Pset_*Common (IsExternal, NumberOfStoreys,
GrossPlannedArea) and `BuildingSketch_Block` / `BuildingSketch_Building` /
`BuildingSketch_Storey` (block id, type, confidence, floors, floor height, gross floor area).
GlobalIds are derived from the engine digest and each element's role: the same scene gives
the same ids (and the same file but for the header's time stamp).

ifcopenshell is imported only here and only when used.
"""
from __future__ import annotations

import os
import uuid
from dataclasses import dataclass, field

import numpy as np

from buildingsketch.engine.io.atomic import write_atomic
from buildingsketch.engine.mesh import MATERIAL_ID, MATERIALS, Mesh
from buildingsketch.engine.palette import WALL_LOOKS, Look, look, material_key, wall_kind

MISSING = "IFC export needs ifcopenshell: pip install buildingsketch[ifc]"

DEFAULT_WALL_M = 0.25  # wall thickness of a mass without openings (real metres)
SLAB_M = 0.20  # floor / roof slab thickness, at most a quarter of the floor height
PANE_M = 0.05  # window pane (glass + frame) thickness; door leaves are as thick
STOREY_MERGE_M = 0.5  # levels of one tree closer than this are one storey
SLAB_MATERIAL = "concrete"

WALL, GLASS, FRAME, ROOF = (MATERIAL_ID[k] for k in ("wall", "glass", "frame", "roof"))
_NS = uuid.UUID("5b1f3c2e-8d0a-4c1e-9a57-2f6b9d0e4a11")  # GlobalIds: uuid5 under this namespace


class IfcUnavailable(RuntimeError):
    """ifcopenshell is not installed (the message says what to install)."""


def require_ifcopenshell():
    """The ifcopenshell module, or IfcUnavailable with MISSING."""
    try:
        import ifcopenshell
        import ifcopenshell.guid  # noqa: F401
    except ImportError:
        raise IfcUnavailable(MISSING) from None
    return ifcopenshell


# -- geometry: what a mass is made of (pure numpy / manifold3d, workspace metres) -------------

@dataclass
class Part:
    """One IFC element cut from a block. `mesh`: closed, workspace metres, as generated (the
    block's Transform is applied later). `floor`: storey index within its mass (None for
    non-mass blocks). `opening`: for a window or door, the solid that voids its floor's wall."""

    ifc_class: str
    role: str
    mesh: Mesh
    floor: int | None = None
    predefined: str | None = None
    opening: Mesh | None = None
    props: dict = field(default_factory=dict)


def _components(faces: np.ndarray, sel: np.ndarray) -> list[np.ndarray]:
    """Face indices (into `faces`) of each connected patch of the selected faces (patches
    sharing a vertex are one), ordered by their first face."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    sel = np.asarray(sel, dtype=np.int64)
    if not len(sel):
        return []
    k = len(sel)
    nv = int(faces.max()) + 1
    rows = np.repeat(np.arange(k), 3)
    cols = k + faces[sel].ravel().astype(np.int64)
    g = sp.coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(k + nv, k + nv))
    _, lab = connected_components(g, directed=False)
    lab = lab[:k]
    order = np.unique(lab, return_index=True)[1]
    return [sel[lab == lab[i]] for i in sorted(order)]


def _submesh(mesh: Mesh, fidx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    f = mesh.faces[fidx]
    used, inv = np.unique(f.ravel(), return_inverse=True)
    return mesh.vertices[used].astype(np.float64), inv.reshape(-1, 3)


def _face_normals(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    a = np.linalg.norm(n, axis=1)
    return n / np.maximum(a, 1e-300)[:, None], 0.5 * a


def thicken(V: np.ndarray, F: np.ndarray, lo: float, hi: float, material: int) -> Mesh:
    """The closed solid swept by a surface patch (outward faces F) between offsets `lo` < `hi`
    along its vertex normals: the patch at `hi`, reversed at `lo`, a side quad per boundary
    edge. A planar patch gives a prism."""
    n, a = _face_normals(V, F)
    vn = np.zeros_like(V)
    for k in range(3):
        np.add.at(vn, F[:, k], n * a[:, None])
    vn /= np.maximum(np.linalg.norm(vn, axis=1), 1e-300)[:, None]
    nv = len(V)
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    key = e[:, 0] * nv + e[:, 1]
    rev = e[:, 1] * nv + e[:, 0]
    b = e[~np.isin(key, rev)]  # boundary edges, in the patch's winding
    i, j = b[:, 0], b[:, 1]
    sides = np.concatenate([np.stack([i, j, j + nv], 1), np.stack([i, j + nv, i + nv], 1)])
    verts = np.concatenate([V + vn * lo, V + vn * hi])
    faces = np.concatenate([F[:, ::-1], F + nv, sides])
    return Mesh(verts, faces, np.full(len(faces), material))


def _outline_at(base: np.ndarray, top: np.ndarray, y0: float, y1: float, y: float) -> np.ndarray:
    s = 0.0 if y1 <= y0 else (y - y0) / (y1 - y0)
    return base + (top - base) * s


def _depths(points: np.ndarray, base, top, y0: float, y1: float) -> np.ndarray:
    """Horizontal distance of each point (x, y, z) behind the mass's facade at its height
    (negative: in front of it, outside the outline)."""
    import shapely

    out = np.zeros(len(points))
    vertical = np.allclose(base, top, atol=1e-12)
    ys = np.zeros(len(points)) if vertical else np.round(points[:, 1], 9)
    for y in np.unique(ys):
        m = ys == y
        poly = shapely.Polygon(_outline_at(base, top, y0, y1, float(y)))
        xz = points[m][:, [0, 2]]
        d = shapely.distance(poly.exterior, shapely.points(xz))
        out[m] = np.where(shapely.contains_xy(poly, xz[:, 0], xz[:, 1]), d, -d)
    return out


def _prism(base: np.ndarray, top: np.ndarray, y0: float, y1: float, ya: float, yb: float, material: int) -> Mesh:
    """The solid between the outline at ya and at yb of a (possibly tilted) prism base@y0..top@y1."""
    from buildingsketch.engine.geometry import csg

    V, F = csg.prism_between(_outline_at(base, top, y0, y1, ya), _outline_at(base, top, y0, y1, yb), ya, yb)
    return Mesh(V, F, np.full(len(F), material))


def _manifold(mesh: Mesh):
    import manifold3d as m3

    from buildingsketch.engine.geometry import csg

    man = m3.Manifold(m3.Mesh(vert_properties=np.ascontiguousarray(mesh.vertices, dtype=np.float32),
                              tri_verts=np.ascontiguousarray(mesh.faces, dtype=np.uint32),
                              face_id=np.ascontiguousarray(mesh.materials, dtype=np.uint32)))
    if man.status() != m3.Error.NoError:
        raise csg.CSGError(f"invalid solid: {man.status().name}")
    return man


def _mesh_of(man, cut_levels=()) -> Mesh:
    """Engine Mesh of a Manifold, materials from the face ids (carried through booleans and
    splits); the caps a split makes (horizontal faces on a cut level) are wall."""
    mm = man.to_mesh()
    V = np.array(mm.vert_properties, dtype=np.float32)[:, :3].copy()
    F = np.array(mm.tri_verts, dtype=np.int64).reshape(-1, 3)
    mats = np.array(mm.face_id, dtype=np.int64) if len(mm.face_id) == len(F) else np.zeros(len(F), np.int64)
    mats = np.where((mats >= 0) & (mats < len(MATERIALS)), mats, WALL)
    if len(F) and len(cut_levels):
        n, _ = _face_normals(V.astype(np.float64), F)
        cy = V[F][:, :, 1].mean(axis=1)
        cap = (np.abs(n[:, 1]) > 0.999) & (np.min(np.abs(cy[:, None] - np.asarray(cut_levels)[None]), axis=1) < 1e-6)
        mats[cap] = WALL
    return Mesh(V, F, mats.astype(np.uint8))


def mass_parts(mesh: Mesh, params: dict, scale: float) -> list[Part]:
    """The IFC elements of a mass block (module docstring), in its generated coordinates.
    `params` are the mass generator's (outlines, levels, floors, wall kind); `scale` the model
    scale (workspace metre -> metres)."""
    from buildingsketch.engine.geometry import csg
    from buildingsketch.engine.geometry import polygon as pg

    base = np.asarray(params["base_outline"], dtype=np.float64).reshape(-1, 2)
    top = np.asarray(params["top_outline"], dtype=np.float64).reshape(-1, 2)
    y0, y1 = float(params["base_y"]), float(params["top_y"])
    floors = max(1, int(params.get("floors") or 1))
    H = y1 - y0
    fh = H / floors
    r = 1.0 / float(scale)  # one real metre in workspace metres
    curtain = params.get("wall") == "glass"
    on_ground = y0 <= 1e-9
    V = mesh.vertices.astype(np.float64)
    fn, _ = _face_normals(V, mesh.faces.astype(np.int64))
    parts: list[Part] = []

    # openings: each glass patch (not on a curtain wall) is a window; a frame-coloured patch at
    # the foot of the ground floor is a door. Their back surface (facing out) is what a pane or
    # leaf and the opening are swept from.
    found = []  # (kind, V, F of the back surface, depths of its vertices)
    if not curtain:
        for comp in _components(mesh.faces, np.nonzero(mesh.materials == GLASS)[0]):
            Vc, Fc = _submesh(mesh, comp)
            found.append(("window", Vc, Fc))
    # a door leaf: upright frame-coloured faces wholly behind the facade (frames, sills,
    # cornices and the plinth stand out in front of it; reveals reach it)
    upright = np.nonzero((mesh.materials == FRAME) & (np.abs(fn[:, 1]) < 0.3))[0]
    if on_ground and len(upright):
        used = np.unique(mesh.faces[upright])
        depth = np.full(len(V), -np.inf)
        depth[used] = _depths(V[used], base, top, y0, y1)
        deep = upright[depth[mesh.faces[upright]].min(axis=1) > 0.02 * r]
        doors = []
        for comp in _components(mesh.faces, deep):
            Vc, Fc = _submesh(mesh, comp)
            # at the foot of the ground floor and most of a storey tall (not a floor-line
            # groove of a curtain wall, nor a window frame on a facet set into a curved wall)
            if Vc[:, 1].min() < y0 + 0.25 * fh and np.ptp(Vc[:, 1]) > 0.3 * fh:
                doors.append((float(Vc[:, 1].min()), len(doors), Vc, Fc))
        listed = params.get("grammar_openings")
        if isinstance(listed, list):  # the grammar says how many it made
            want = sum(int(o.get("count", 1)) for o in listed if isinstance(o, dict) and o.get("kind") == "door")
            doors = sorted(doors)[:want]
        found += [("door", Vc, Fc) for *_, Vc, Fc in sorted(doors, key=lambda d: d[1])]
    found = [(k, Vc, Fc, _depths(Vc, base, top, y0, y1)) for k, Vc, Fc in found]
    dmin = min((float(d.min()) for *_, d in found), default=None)
    t = DEFAULT_WALL_M * r if dmin is None else min(0.9 * dmin, 2 * DEFAULT_WALL_M * r)

    # walls: the mass minus its inset core, split at the floor lines
    levels = [y0 + i * fh for i in range(1, floors)]
    walls = None
    core = None
    for tt in (t, 0.5 * t, 0.25 * t):
        bi, ti = pg.offset_edges(base, -tt), pg.offset_edges(top, -tt)
        if bi is not None and ti is not None and len(bi) == len(base) and len(ti) == len(top):
            t, core = tt, (bi, ti)
            break
    try:
        man = _manifold(mesh)
        if core is not None:
            e = 0.01 * H + r * 0.01
            ext = _prism(core[0], core[1], y0, y1, y0 - e, y1 + e, WALL)
            man = man - _manifold(ext)
            if hasattr(man, "simplify"):  # merge the boolean's sub-10-µm edges: CGAL-based
                man = man.simplify(1e-5 * r)  # kernels (BIM tools') reject such slivers
        walls, rest = [], man
        for z in levels:
            above, below = rest.split_by_plane((0.0, 1.0, 0.0), z)
            walls.append(below)
            rest = above
        walls.append(rest)
        walls = [_mesh_of(w, levels) for w in walls]
    except (csg.CSGError, RuntimeError, ValueError):
        walls = None
    if walls is None or any(not len(w.faces) for w in walls):
        walls = [_slice_faces(mesh, y0, levels, i) for i in range(floors)]  # open surfaces: last resort
    wall_class = "IfcCurtainWall" if curtain else "IfcWall"
    for i, w in enumerate(walls):
        parts.append(Part(wall_class, f"floor {i} walls", w, floor=i))

    # slabs inside the walls
    if core is not None:
        s = min(SLAB_M * r, 0.25 * fh)
        for i in range(floors):
            za = y0 + i * fh
            parts.append(Part("IfcSlab", f"floor {i} slab", _prism(core[0], core[1], y0, y1, za, za + s, WALL),
                              floor=i, predefined="BASESLAB" if i == 0 and on_ground else "FLOOR"))
        parts.append(Part("IfcSlab", "roof slab", _prism(core[0], core[1], y0, y1, y1 - s, y1, ROOF),
                          floor=floors - 1, predefined="ROOF"))

    # windows and doors: a pane / leaf at the inner side of the wall, an opening through it
    pane = min(PANE_M * r, 0.3 * t)
    margin = 0.05 * r
    counts = {"window": 0, "door": 0}
    shape = params.get("window") if isinstance(params.get("window"), str) else None
    for kind, Vc, Fc, d in found:
        lo = float(d.min()) - t  # offset from the back surface to the wall's inner face
        if lo < 0:  # a recess shallower than the wall (cannot happen with t < dmin): no hole
            continue
        mat = GLASS if kind == "window" else FRAME
        solid = thicken(Vc, Fc, lo + 0.02 * t, lo + 0.02 * t + pane, mat)
        # the opening is the hole's outline shrunk by 1 mm: its sides must not coincide with
        # the reveals (BIM kernels' booleans, CGAL's here, drop a wall on coplanar faces), and
        # subtracting it from the wall that already has the hole then changes nothing
        c = Vc.mean(axis=0)
        size = float(np.ptp(Vc, axis=0).max())
        shrunk = c + (Vc - c) * (1.0 - min(0.002 * r / max(size, 1e-12), 0.01))
        void = thicken(shrunk, Fc, lo - margin, float(d.max()) + margin, WALL)
        floor = int(np.clip((Vc[:, 1].mean() - y0) // fh, 0, floors - 1))
        k = counts[kind]
        counts[kind] += 1
        props = {}
        if kind == "window":
            ribbon = shape == "ribbon"
            props["Shape"] = "ribbon" if ribbon else (shape or "custom")
        parts.append(Part("IfcWindow" if kind == "window" else "IfcDoor", f"{kind} {k}", solid, floor=floor,
                          predefined="WINDOW" if kind == "window" else "DOOR", opening=void, props=props))
    return parts


def _slice_faces(mesh: Mesh, y0: float, levels: list[float], i: int) -> Mesh:
    """The mesh faces whose centroids lie in floor i (an open surface), when the solid cannot be
    cut (an invalid generator mesh)."""
    cy = mesh.vertices[mesh.faces].mean(axis=1)[:, 1]
    edges = [-np.inf] + list(levels) + [np.inf]
    sel = np.nonzero((cy >= edges[i]) & (cy < edges[i + 1]))[0]
    if not len(sel):
        return Mesh.empty()
    Vc, Fc = _submesh(mesh, sel)
    return Mesh(Vc, Fc, mesh.materials[sel])


# -- the IFC file ------------------------------------------------------------------------------

@dataclass
class _Block:
    e: int
    p: object
    tr: object
    hi: object
    category: str


def _placed(mesh: Mesh, p, tr) -> Mesh:
    from buildingsketch.engine.placement import pivot

    if tr.translation == (0.0, 0.0, 0.0) and tr.yaw == 0.0:
        return mesh
    return mesh.transformed(tr.translation, tr.yaw, pivot(p))


class _Writer:
    """Builds one ifcopenshell file with plain entity creation (ifcopenshell.api's per-call
    bookkeeping would dominate a 100-block scene)."""

    def __init__(self, scale: float, seed: str):
        self.ios = require_ifcopenshell()
        self.scale = float(scale)
        self.seed = seed
        self.f = self.ios.file(schema="IFC4")
        self.styles: dict[str, object] = {}
        self.materials: dict[str, object] = {}
        self.by_material: dict[str, list] = {}
        self.psets: dict[tuple, list] = {}  # (name, properties) -> the products that share it
        self.colour_lists: dict[tuple, object] = {}
        self.guids: set[str] = set()
        self._origin = None

    def guid(self, role: str) -> str:
        g = self.ios.guid.compress(uuid.uuid5(_NS, f"{self.seed}/{role}").hex)
        if g in self.guids:  # a role named twice: never hand out a GlobalId twice
            g = self.ios.guid.new()
        self.guids.add(g)
        return g

    def entity(self, ifc_class: str, role: str, name: str, **attrs):
        return self.f.create_entity(ifc_class, GlobalId=self.guid(role), Name=name, **attrs)

    def placement(self, rel, z: float = 0.0):
        f = self.f
        if z == 0.0:  # every product sits at its container's origin: one shared axis placement
            if self._origin is None:
                self._origin = f.createIfcAxis2Placement3D(f.createIfcCartesianPoint((0.0, 0.0, 0.0)), None, None)
            return f.createIfcLocalPlacement(rel, self._origin)
        return f.createIfcLocalPlacement(rel, f.createIfcAxis2Placement3D(f.createIfcCartesianPoint((0.0, 0.0, float(z))), None, None))

    def setup(self, name: str):
        from buildingsketch import __version__

        f = self.f
        # tessellated geometry is IFC4 Reference View (the default header says Coordination View)
        f.header.file_description.description = ("ViewDefinition [ReferenceView_V1.2]",)
        f.header.file_name.name = "model.ifc"
        f.header.file_name.originating_system = f"buildingsketch {__version__}"
        units = f.createIfcUnitAssignment([
            f.createIfcSIUnit(None, "LENGTHUNIT", None, "METRE"),
            f.createIfcSIUnit(None, "AREAUNIT", None, "SQUARE_METRE"),
            f.createIfcSIUnit(None, "VOLUMEUNIT", None, "CUBIC_METRE"),
            f.createIfcSIUnit(None, "PLANEANGLEUNIT", None, "RADIAN")])
        origin = f.createIfcAxis2Placement3D(f.createIfcCartesianPoint((0.0, 0.0, 0.0)), None, None)
        model = f.createIfcGeometricRepresentationContext(None, "Model", 3, 1.0e-5, origin, f.createIfcDirection((0.0, 1.0)))
        self.body = f.createIfcGeometricRepresentationSubContext("Body", "Model", None, None, None, None, model, None, "MODEL_VIEW", None)
        self.project = self.entity("IfcProject", "project", name, RepresentationContexts=[model], UnitsInContext=units)
        self.site = self.entity("IfcSite", "site", "Site", ObjectPlacement=self.placement(None), CompositionType="ELEMENT")
        self.aggregate(self.project, [self.site], "project")

    def aggregate(self, whole, parts, role):
        if parts:
            self.f.createIfcRelAggregates(self.guid(f"aggregates/{role}"), None, None, None, whole, parts)

    def contain(self, structure, products, role):
        if products:
            self.f.createIfcRelContainedInSpatialStructure(self.guid(f"contains/{role}"), None, None, None, products, structure)

    def style(self, key: str, lk: Look):
        s = self.styles.get(key)
        if s is None:
            f = self.f
            r, g, b, a = (float(c) for c in lk.rgba)
            colour = f.createIfcColourRgb(None, r, g, b)
            rendering = f.createIfcSurfaceStyleRendering(colour, 1.0 - a, None, None, None, None, None, None, "NOTDEFINED")
            s = f.createIfcSurfaceStyle(key, "BOTH", [rendering])
            self.styles[key] = s
        return s

    def material(self, key: str, lk: Look, product):
        m = self.materials.get(key)
        if m is None:
            f = self.f
            m = f.createIfcMaterial(key, None, "glass" if key == "glass" else None)
            styled = f.createIfcStyledItem(None, [self.style(key, lk)], None)
            rep = f.createIfcStyledRepresentation(self.body, "Style", "Material", [styled])
            f.createIfcMaterialDefinitionRepresentation(None, None, [rep], m)
            self.materials[key] = m
        self.by_material.setdefault(key, []).append(product)

    def shape(self, mesh: Mesh, z: float, wall: str):
        """Product definition shape of `mesh` (workspace metres) in a frame at elevation z
        (metres): one IfcTriangulatedFaceSet (closed when the mesh is: BIM tools subtract
        openings only from closed sets), styled with its main material's colour, every face's
        palette colour in an IfcIndexedColourMap when it has several materials. Returns (shape,
        main material key, its look), or None for an empty mesh."""
        if not len(mesh.faces):
            return None
        f = self.f
        v = mesh.vertices.astype(np.float64) * self.scale
        pts = np.stack([v[:, 0], -v[:, 2], v[:, 1] - z], axis=1)  # Y up -> Z up
        pts = np.round(pts, 6) + 0.0  # (+0.0: no "-0.")
        tri = v[mesh.faces]
        area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        uniq, inv = np.unique(mesh.materials, return_inverse=True)
        main = int(uniq[np.argmax(np.bincount(inv, weights=area))])
        coords = f.createIfcCartesianPointList3D(pts.tolist())
        fs = f.createIfcTriangulatedFaceSet(coords, None, bool(mesh.is_watertight()),
                                            (mesh.faces.astype(np.int64) + 1).tolist(), None)
        key, lk = material_key(main, wall), look(main, wall)
        f.createIfcStyledItem(fs, [self.style(key, lk)], None)
        if len(uniq) > 1:
            ck = (tuple(int(m) for m in uniq), wall)
            if ck not in self.colour_lists:
                self.colour_lists[ck] = f.createIfcColourRgbList([[float(c) for c in look(m, wall).rgba[:3]] for m in ck[0]])
            f.createIfcIndexedColourMap(fs, None, self.colour_lists[ck], (inv + 1).tolist())
        rep = f.createIfcShapeRepresentation(self.body, "Body", "Tessellation", [fs])
        return f.createIfcProductDefinitionShape(None, None, [rep]), key, lk

    def product(self, ifc_class: str, role: str, name: str, mesh: Mesh, rel_placement, z: float, wall: str,
                predefined: str | None = None, material: tuple[str, Look] | None = None):
        sh = self.shape(mesh, z, wall)
        if sh is None:
            return None
        attrs = {"ObjectPlacement": self.placement(rel_placement), "Representation": sh[0]}
        if predefined:
            attrs["PredefinedType"] = predefined
        ent = self.entity(ifc_class, role, name, **attrs)
        key, lk = material if material is not None else (sh[1], sh[2])
        self.material(key, lk, ent)
        return ent

    def pset(self, products, name: str, props: dict):
        """Attach a property set to `products`; products with equal sets share one (written by
        `finish`). Values: bool, int, float, str, or an (IFC type, value) pair; None is left out."""
        products = [p for p in products if p is not None]
        items = []
        for k, v in props.items():
            if v is None:
                continue
            if isinstance(v, tuple):
                typ, v = v
            elif isinstance(v, (bool, np.bool_)):
                typ, v = "IfcBoolean", bool(v)
            elif isinstance(v, (int, np.integer)):
                typ, v = "IfcInteger", int(v)
            elif isinstance(v, (float, np.floating)):
                typ, v = "IfcReal", float(v)
            else:
                typ, v = "IfcLabel", str(v)
            items.append((k, typ, v))
        if products and items:
            self.psets.setdefault((name, tuple(items)), []).extend(products)

    def _write_psets(self):
        f = self.f
        for (name, items), products in self.psets.items():
            vals = [f.createIfcPropertySingleValue(k, None, f.create_entity(typ, v), None) for k, typ, v in items]
            role = f"pset/{name}/{products[0].GlobalId}"
            ps = f.createIfcPropertySet(self.guid(role), None, name, None, vals)
            f.createIfcRelDefinesByProperties(self.guid(role + "/rel"), None, None, None, products, ps)

    def finish(self):
        f = self.f
        self._write_psets()
        for key, prods in self.by_material.items():
            f.createIfcRelAssociatesMaterial(self.guid(f"material/{key}"), None, None, None, prods, self.materials[key])


def ifc_model(engine):
    """The engine's blocks as an ifcopenshell file (IFC4); see the module docstring."""
    from buildingsketch.components import Hierarchy, Transform
    from buildingsketch.engine.io.report import massing
    from buildingsketch.engine.placement import placed_footprint, placed_levels

    scale = float(engine.config.model_scale)
    w = _Writer(scale, engine.digest())
    w.setup("buildingsketch")
    blocks: list[_Block] = []
    for e, p in engine.blocks():
        cat = engine.registry[p.block_type].category if p.block_type in engine.registry else "other"
        blocks.append(_Block(int(e), p, engine.component(e, Transform), engine.try_component(e, Hierarchy), cat))
    by_tree: dict[int, list[_Block]] = {}
    for b in blocks:
        by_tree.setdefault(int(b.hi.tree) if b.hi is not None else b.e, []).append(b)

    site_products = []
    buildings = []
    for tree in sorted(by_tree):
        members = by_tree[tree]
        masses = [b for b in members if b.category == "mass" and isinstance(b.p.params, dict) and "top_outline" in b.p.params]
        if not masses:
            for b in members:
                _element(w, b, w.site.ObjectPlacement, 0.0, site_products)
            continue
        # storeys: every mass's floor levels (metres), merged where they (nearly) coincide
        mass_info = {}
        levels = []
        for b in masses:
            base, top = placed_levels(b.p, b.tr)
            fl = max(1, int(b.p.params.get("floors") or 1))
            fh = (top - base) / fl
            mass_info[b.e] = massing(b.p, placed_footprint(b.p, b.tr), base, top, scale)
            levels += [round((base + i * fh) * scale, 6) for i in range(fl)]
        elevations = []
        for z in sorted(levels):
            if not elevations or z - elevations[-1] >= STOREY_MERGE_M:
                elevations.append(z)

        def storey_of(z_m: float) -> int:
            return max(0, int(np.searchsorted(elevations, z_m + STOREY_MERGE_M / 2, side="right")) - 1)

        root = next((b for b in members if b.hi is None or b.hi.parent is None), masses[0])
        bname = f"building {tree} ({root.p.block_type})"
        building = w.entity("IfcBuilding", f"building/{tree}", bname, ObjectPlacement=w.placement(w.site.ObjectPlacement),
                            CompositionType="ELEMENT")
        buildings.append(building)
        storeys = [w.entity("IfcBuildingStorey", f"storey/{tree}/{i}", f"Level {i}",
                            ObjectPlacement=w.placement(building.ObjectPlacement, z), Elevation=float(z), CompositionType="ELEMENT")
                   for i, z in enumerate(elevations)]
        w.aggregate(building, storeys, f"building/{tree}")
        contained: dict[int, list] = {i: [] for i in range(len(storeys))}
        storey_area = [0.0] * len(storeys)
        for b in members:
            base, _ = placed_levels(b.p, b.tr)
            if b in masses:
                _mass(w, b, scale, mass_info[b.e], storeys, elevations, storey_of, contained, storey_area)
            else:
                si = storey_of(base * scale)
                _element(w, b, storeys[si].ObjectPlacement, elevations[si], contained[si])
        for i, s in enumerate(storeys):
            w.contain(s, contained[i], f"storey/{tree}/{i}")
            w.pset([s], "BuildingSketch_Storey", {"Level": i, "GrossFloorAreaM2": ("IfcAreaMeasure", round(storey_area[i], 2))})
        gfa = round(sum(m["gross_floor_area_m2"] for m in mass_info.values()), 2)
        lo = min(placed_levels(b.p, b.tr)[0] for b in members)
        hi = max(placed_levels(b.p, b.tr)[1] for b in members)
        w.pset([building], "Pset_BuildingCommon", {"NumberOfStoreys": len(storeys), "GrossPlannedArea": ("IfcAreaMeasure", gfa)})
        w.pset([building], "BuildingSketch_Building", {
            "Tree": int(tree), "Blocks": len(members), "Masses": len(masses), "Storeys": len(storeys),
            "GrossFloorAreaM2": ("IfcAreaMeasure", gfa), "HeightM": ("IfcLengthMeasure", round((hi - lo) * scale, 3))})
    w.aggregate(w.site, buildings, "site")
    w.contain(w.site, site_products, "site")
    w.pset([w.site], "BuildingSketch_Scene", {"ModelScale": scale, "Blocks": len(blocks), "Buildings": len(buildings)})
    w.finish()
    return w.f


def _block_props(b: _Block) -> dict:
    return {"BlockId": b.e, "BlockType": b.p.block_type, "Category": b.category, "Confidence": round(float(b.p.confidence), 4),
            "Parent": None if b.hi is None or b.hi.parent is None else int(b.hi.parent),
            "Tree": int(b.hi.tree) if b.hi is not None else b.e}


_CLASSES = {"roof": ("IfcRoof", None), "stairs": ("IfcStair", None)}


def _element(w: _Writer, b: _Block, rel_placement, z: float, out: list) -> None:
    """A non-mass block: one element with its placed mesh."""
    ifc_class, predefined = _CLASSES.get(b.category, ("IfcBuildingElementProxy", None))
    kind = b.p.params.get("kind") if isinstance(b.p.params, dict) else None
    if ifc_class == "IfcRoof":
        predefined = {"gable": "GABLE_ROOF", "hip": "HIP_ROOF", "dome": "DOME_ROOF", "flat": "FLAT_ROOF",
                      "shed": "SHED_ROOF", "mansard": "MANSARD_ROOF", "barrel": "BARREL_ROOF"}.get(kind, "USERDEFINED")
    elif ifc_class == "IfcStair":
        predefined = "HALF_TURN_STAIR" if kind == "stairs" else "USERDEFINED"
    name = f"block_{b.e}_{b.p.block_type}"
    ent = w.product(ifc_class, f"block/{b.e}", name, _placed(b.p.mesh, b.p, b.tr), rel_placement, z,
                    wall_kind(b.p.appearance), predefined)
    if ent is None:
        return
    if predefined == "USERDEFINED":
        ent.ObjectType = str(kind or b.p.block_type)
    out.append(ent)
    w.pset([ent], "BuildingSketch_Block", _block_props(b))
    common = {"IfcRoof": "Pset_RoofCommon", "IfcStair": "Pset_StairCommon"}.get(ifc_class)
    if common:
        w.pset([ent], common, {"IsExternal": True})


def _mass(w: _Writer, b: _Block, scale: float, info: dict, storeys, elevations, storey_of, contained, storey_area) -> None:
    """A mass block: its walls, slabs, windows and doors (mass_parts) in the storeys of its floors."""
    from buildingsketch.engine.placement import placed_levels

    wall = wall_kind(b.p.appearance)
    base, top = placed_levels(b.p, b.tr)
    floors = max(1, int(b.p.params.get("floors") or 1))
    fh = (top - base) / floors
    name = f"block_{b.e}_{b.p.block_type}"
    parts = mass_parts(b.p.mesh, b.p.params, scale)
    walls: dict[int, object] = {}
    props = {**_block_props(b), "Floors": info["floors"], "FloorHeightM": ("IfcLengthMeasure", round(fh * scale, 4)),
             "HeightM": ("IfcLengthMeasure", info["height_m"]), "GrossFloorAreaM2": ("IfcAreaMeasure", info["gross_floor_area_m2"]),
             "FootprintAreaM2": ("IfcAreaMeasure", info["footprint_area_m2"]), "Wall": wall,
             "Window": b.p.params.get("window"), "Windows": b.p.params.get("windows"), "Door": bool(b.p.params.get("door"))}
    listed = [o for k in ("grammar_openings", "openings") for o in (b.p.params.get(k) or []) if isinstance(o, dict)]
    if listed:
        props["OpeningsListed"] = len(listed)
    for i in range(floors):
        storey_area[storey_of((base + i * fh) * scale)] += info["footprint_area_m2"]
    # walls and slabs first: the windows' openings void the wall of their floor
    for part in sorted(parts, key=lambda q: q.opening is not None):
        si = storey_of((base + part.floor * fh) * scale)
        mesh = _placed(part.mesh, b.p, b.tr)
        if part.ifc_class == "IfcSlab":
            material = (SLAB_MATERIAL, WALL_LOOKS["concrete"]) if part.predefined != "ROOF" else None
        else:
            material = None
        ent = w.product(part.ifc_class, f"block/{b.e}/{part.role}", f"{name} {part.role}", mesh,
                        storeys[si].ObjectPlacement, elevations[si], wall, part.predefined, material)
        if ent is None:
            continue
        contained[si].append(ent)
        if part.ifc_class in ("IfcWall", "IfcCurtainWall"):
            walls[part.floor] = ent
            w.pset([ent], "BuildingSketch_Block", props)
            w.pset([ent], "Pset_WallCommon" if part.ifc_class == "IfcWall" else "Pset_CurtainWallCommon", {"IsExternal": True})
        else:
            w.pset([ent], "BuildingSketch_Part", {"BlockId": b.e, **part.props})
            common = {"IfcSlab": "Pset_SlabCommon", "IfcWindow": "Pset_WindowCommon", "IfcDoor": "Pset_DoorCommon"}[part.ifc_class]
            w.pset([ent], common, {"IsExternal": part.ifc_class != "IfcSlab" or part.predefined == "ROOF"})
        if part.opening is not None:
            host = walls.get(part.floor)
            ent.OverallHeight, ent.OverallWidth = _extent(part.mesh, scale)
            if host is None:
                continue
            sh = w.shape(_placed(part.opening, b.p, b.tr), elevations[si], wall)
            op = w.entity("IfcOpeningElement", f"block/{b.e}/{part.role}/opening", f"{name} {part.role} opening",
                          ObjectPlacement=w.placement(host.ObjectPlacement), Representation=sh[0], PredefinedType="OPENING")
            w.f.createIfcRelVoidsElement(w.guid(f"voids/{b.e}/{part.role}"), None, None, None, host, op)
            w.f.createIfcRelFillsElement(w.guid(f"fills/{b.e}/{part.role}"), None, None, None, op, ent)


def _extent(mesh: Mesh, scale: float) -> tuple[float, float]:
    """Height and width (metres) of a pane or leaf: its vertical extent, and its extent along
    the horizontal direction across its main face (for a ribbon: the chord of its ends)."""
    V = mesh.vertices.astype(np.float64)
    n, a = _face_normals(V, mesh.faces.astype(np.int64))
    m = (n * a[:, None])[n @ np.array([0.0, 1.0, 0.0]) < 0.9].copy()
    m = np.abs(m).sum(axis=0) * np.sign(m.sum(axis=0) + 1e-30)
    t = np.array([-m[2], 0.0, m[0]])
    t /= max(float(np.linalg.norm(t)), 1e-300)
    along = V @ t
    return float(np.ptp(V[:, 1]) * scale), float(np.ptp(along) * scale)


def ifc_bytes(engine) -> bytes:
    return ifc_model(engine).to_string().encode("utf-8")


def write_ifc(engine, path) -> None:
    """`path` (model.ifc), written atomically. Raises IfcUnavailable without ifcopenshell."""
    f = ifc_model(engine)
    f.header.file_name.name = os.path.basename(os.fspath(path))
    write_atomic(path, f.to_string().encode("utf-8"))
