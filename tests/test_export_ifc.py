"""IFC 4 export (engine/io/ifc.py, `buildingsketch export --format ifc`) read back by
ifcopenshell, a reader nobody here wrote: the spatial tree (a building per tree with masses, a
storey per floor), the element classes and their counts (walls per floor, windows and doors
filling openings that void their floor's wall, roofs, stairs), geometry in metres where the glb
has it, schema validation, and ifcopenshell's geometry kernel tessellating every product.
Skipped where ifcopenshell (the optional `ifc` extra) is not installed, except the check that
the CLI then says so in one line."""
from __future__ import annotations

import importlib.util
import subprocess
import sys

import numpy as np
import pytest

HAVE_IFC = importlib.util.find_spec("ifcopenshell") is not None
needs_ifc = pytest.mark.skipif(not HAVE_IFC, reason="ifcopenshell (the optional 'ifc' extra) is not installed")


def _stacked_engine():
    """A tower of two masses (the upper one wood with ribbon windows), a hip roof on top and
    stairs beside the lower mass: one tree."""
    from buildingsketch.engine.bench.harness import template_strokes
    from buildingsketch.engine.config import Config
    from buildingsketch.engine.io.sketch import run_entries
    from buildingsketch.engine.world import Engine

    eng = Engine(Config(generation_worker=False))
    run_entries(eng, [
        {"strokes": template_strokes("cuboid", 3, at=(0.0, 0.0), size=0.15, top=0.12, outline_only=True)},
        {"strokes": template_strokes("cuboid", 5, at=(0.0, 0.0), size=0.09, top=0.2, outline_only=True),
         "appearance": {"window": "ribbon", "wall": "wood"}},
        {"strokes": template_strokes("hip", 4, at=(0.0, 0.0), size=0.09)},
        {"strokes": template_strokes("stairs", 6, at=(0.12, 0.0), size=0.05)},
    ])
    return eng


def _expected(engine) -> dict:
    """What the file must hold, from the engine and report.json (not from the exporter)."""
    from buildingsketch.engine.io.report import build_report

    rep = build_report(engine)
    cats = {e: engine.registry[p.block_type].category for e, p in engine.blocks()}
    masses = [p for e, p in engine.blocks() if cats[e] == "mass"]
    return {
        "report": rep,
        "buildings": sum(1 for t in rep["totals"]["per_tree"] if t["masses"]),
        "storeys": sorted(t["floors"] for t in rep["totals"]["per_tree"] if t["masses"]),
        "walls": sum(int(p.params["floors"]) for p in masses),
        "windows": sum(int(p.params["windows"]) for p in masses),
        "doors": sum(bool(p.params["door"]) for p in masses),
        "roofs": sum(c == "roof" for c in cats.values()),
        "stairs": sum(c == "stairs" for c in cats.values()),
        "scale": float(engine.config.model_scale),
    }


def _export(engine, tmp, name):
    from buildingsketch.engine.io import export, ifc

    path = tmp / f"{name}.ifc"
    ifc.write_ifc(engine, path)
    export.write_glb(engine, tmp / f"{name}.glb")
    return path


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    pytest.importorskip("ifcopenshell")
    from buildingsketch.engine.cli import demo_session_path
    from buildingsketch.engine.io.sketch import replay

    tmp = tmp_path_factory.mktemp("ifc_demo")
    res = replay(demo_session_path())
    try:
        path = _export(res.engine, tmp, "demo")
        exp = _expected(res.engine)
    finally:
        res.engine.close()
    return path, exp


@pytest.fixture(scope="module")
def stacked(tmp_path_factory):
    pytest.importorskip("ifcopenshell")
    tmp = tmp_path_factory.mktemp("ifc_stack")
    eng = _stacked_engine()
    try:
        assert [p.block_type for _, p in eng.blocks()] == ["cuboid", "cuboid", "hip", "stairs"]
        path = _export(eng, tmp, "stack")
        exp = _expected(eng)
    finally:
        eng.close()
    return path, exp


def _open(path):
    import ifcopenshell

    return ifcopenshell.open(str(path))


def _storey_of(el):
    for rel in el.ContainedInStructure:
        return rel.RelatingStructure
    return None


@needs_ifc
@pytest.mark.parametrize("scene", ["demo", "stacked"])
def test_spatial_tree_and_counts(scene, request):
    path, exp = request.getfixturevalue(scene)
    f = _open(path)
    assert f.schema == "IFC4"
    assert len(f.by_type("IfcProject")) == 1 and len(f.by_type("IfcSite")) == 1
    (length,) = [u for u in f.by_type("IfcSIUnit") if u.UnitType == "LENGTHUNIT"]
    assert length.Name == "METRE" and length.Prefix is None
    buildings = f.by_type("IfcBuilding")
    assert len(buildings) == exp["buildings"]
    per_building = sorted(len([o for r in b.IsDecomposedBy for o in r.RelatedObjects if o.is_a("IfcBuildingStorey")])
                          for b in buildings)
    assert per_building == exp["storeys"]
    assert len(f.by_type("IfcBuildingStorey")) == sum(exp["storeys"])
    walls = f.by_type("IfcWall") + f.by_type("IfcCurtainWall")
    assert len(walls) == exp["walls"]  # one per floor of every mass
    assert len(f.by_type("IfcWindow")) == exp["windows"] > 0
    assert len(f.by_type("IfcDoor")) == exp["doors"] > 0
    assert len(f.by_type("IfcRoof")) == exp["roofs"]
    assert len(f.by_type("IfcStair")) == exp["stairs"]
    assert len(f.by_type("IfcSlab")) >= exp["walls"]  # a floor slab per floor (and roof slabs)
    # storeys go up in order, each with its own walls
    for b in buildings:
        storeys = [o for r in b.IsDecomposedBy for o in r.RelatedObjects]
        z = [s.Elevation for s in storeys]
        assert z == sorted(z) and z[0] == pytest.approx(0.0, abs=1e-6)
        for s in storeys:
            held = [e for r in s.ContainsElements for e in r.RelatedElements]
            assert any(e.is_a("IfcWall") or e.is_a("IfcCurtainWall") for e in held), s.Name


@needs_ifc
def test_stacked_tower_storeys_roof_and_stairs(stacked):
    path, exp = stacked
    f = _open(path)
    (b,) = f.by_type("IfcBuilding")
    storeys = [o for r in b.IsDecomposedBy for o in r.RelatedObjects]
    assert len(storeys) == 4 + 3 == exp["report"]["totals"]["per_tree"][0]["floors"]
    (roof,) = f.by_type("IfcRoof")
    assert roof.PredefinedType == "HIP_ROOF"
    assert _storey_of(roof) == storeys[-1]  # on the top floor of the upper mass
    (stair,) = f.by_type("IfcStair")
    assert _storey_of(stair) == storeys[0]  # stands on the ground beside the lower mass
    # the upper mass's ribbon: one window per floor, on its three storeys
    upper = [w for w in f.by_type("IfcWindow") if _storey_of(w) in storeys[4:]]
    assert len(upper) == 3


@needs_ifc
@pytest.mark.parametrize("scene", ["demo", "stacked"])
def test_windows_and_doors_fill_openings_that_void_their_floors_wall(scene, request):
    path, _ = request.getfixturevalue(scene)
    f = _open(path)
    openings = f.by_type("IfcOpeningElement")
    assert len(openings) == len(f.by_type("IfcWindow")) + len(f.by_type("IfcDoor"))
    for el in f.by_type("IfcWindow") + f.by_type("IfcDoor"):
        (fill,) = el.FillsVoids
        (void,) = fill.RelatingOpeningElement.VoidsElements
        wall = void.RelatingBuildingElement
        assert wall.is_a("IfcWall") or wall.is_a("IfcCurtainWall")
        assert _storey_of(wall) == _storey_of(el)
        assert el.OverallHeight > 0.3 and el.OverallWidth > 0.05


def _world_points(f) -> dict:
    """Every product's face-set coordinates in world metres (placements applied), by id."""
    import ifcopenshell.util.placement as up

    out = {}
    for p in f.by_type("IfcProduct"):
        if p.Representation is None or p.is_a("IfcOpeningElement"):
            continue
        m = up.get_local_placement(p.ObjectPlacement)
        pts = [np.asarray(it.Coordinates.CoordList, dtype=np.float64)
               for rep in p.Representation.Representations for it in rep.Items]
        P = np.concatenate(pts)
        out[p.id()] = P @ m[:3, :3].T + m[:3, 3]
    return out


@needs_ifc
@pytest.mark.parametrize("scene", ["demo", "stacked"])
def test_geometry_is_in_metres_where_the_glb_has_it(scene, request):
    import trimesh

    path, exp = request.getfixturevalue(scene)
    f = _open(path)
    pts = np.concatenate(list(_world_points(f).values()))
    sc = trimesh.load(str(path.with_suffix(".glb")), process=False)
    lo, hi = sc.bounds  # glTF: metres, Y up
    # IFC: Z up, (x, y, z)_gltf = (X, Z, -Y)_ifc
    glb = np.array([[lo[0], -hi[2], lo[1]], [hi[0], -lo[2], hi[1]]])
    ifcb = np.array([pts.min(axis=0), pts.max(axis=0)])
    assert np.allclose(ifcb, glb, atol=0.01), (ifcb, glb)
    # and per building: the bbox of its elements is its tree's blocks' (report.json x scale)
    s = exp["scale"]
    pp = _world_points(f)
    rep = exp["report"]
    for b in f.by_type("IfcBuilding"):
        tree = int(b.Name.split()[1])
        boxes = np.array([blk["bbox"] for blk in rep["blocks"] if blk["tree"] == tree]) * s
        want = np.array([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])
        want = np.array([[want[0, 0], -want[1, 2], want[0, 1]], [want[1, 0], -want[0, 2], want[1, 1]]])
        els = [e for st in (o for r in b.IsDecomposedBy for o in r.RelatedObjects)
               for r in st.ContainsElements for e in r.RelatedElements]
        P = np.concatenate([pp[e.id()] for e in els])
        assert np.allclose([P.min(axis=0), P.max(axis=0)], want, atol=0.01), b.Name


@needs_ifc
def test_properties_materials_and_styles(demo):
    import ifcopenshell.util.element as ue

    path, exp = demo
    f = _open(path)
    trees = {t["tree"]: t for t in exp["report"]["totals"]["per_tree"]}
    for b in f.by_type("IfcBuilding"):
        ps = ue.get_psets(b)
        tree = trees[ps["BuildingSketch_Building"]["Tree"]]
        assert ps["Pset_BuildingCommon"]["NumberOfStoreys"] == tree["floors"]
        assert ps["Pset_BuildingCommon"]["GrossPlannedArea"] == pytest.approx(tree["gross_floor_area_m2"], abs=0.01)
    blocks = {blk["id"]: blk for blk in exp["report"]["blocks"]}
    for w in f.by_type("IfcWall") + f.by_type("IfcCurtainWall"):
        ps = ue.get_psets(w)
        blk = blocks[ps["BuildingSketch_Block"]["BlockId"]]
        assert ps["BuildingSketch_Block"]["BlockType"] == blk["type"]
        assert ps["BuildingSketch_Block"]["Floors"] == blk["floors"]
        assert ps["BuildingSketch_Block"]["GrossFloorAreaM2"] == pytest.approx(blk["gross_floor_area_m2"], abs=0.01)
        assert ps["Pset_WallCommon" if w.is_a("IfcWall") else "Pset_CurtainWallCommon"]["IsExternal"] is True
        mat = ue.get_material(w)
        assert mat.Name == f"wall_{blk['appearance']['wall']}" or (mat.Name == "glass" and w.is_a("IfcCurtainWall"))
    names = {m.Name for m in f.by_type("IfcMaterial")}
    assert {"glass", "roof", "concrete"} <= names
    for win in f.by_type("IfcWindow"):
        assert ue.get_material(win).Name == "glass"
    # every face set is styled (the palette colour), glass translucent
    styled = {s.Item.id() for s in f.by_type("IfcStyledItem") if s.Item is not None}
    assert all(fs.id() in styled for fs in f.by_type("IfcTriangulatedFaceSet"))
    glass = [s for s in f.by_type("IfcSurfaceStyle") if s.Name == "glass"]
    assert glass and glass[0].Styles[0].Transparency > 0.3


@needs_ifc
@pytest.mark.parametrize("scene", ["demo", "stacked"])
def test_schema_validation_finds_nothing(scene, request):
    import ifcopenshell.validate

    path, _ = request.getfixturevalue(scene)
    log = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(_open(path), log, express_rules=scene == "stacked")
    assert log.statements == []


def _tessellate(f, products, subtract: bool) -> dict:
    import ifcopenshell.geom

    s = ifcopenshell.geom.settings()
    s.set("disable-opening-subtractions", not subtract)
    it = ifcopenshell.geom.iterator(s, f, 1, include=products, geometry_library="cgal")
    out = {}
    assert it.initialize()
    while True:
        sh = it.get()
        out[sh.id] = (np.asarray(sh.geometry.verts).reshape(-1, 3), np.asarray(sh.geometry.faces).reshape(-1, 3))
        if not it.next():
            break
    return out


@needs_ifc
@pytest.mark.parametrize("scene", ["demo", "stacked"])
def test_the_geometry_kernel_tessellates_every_product_and_openings_change_no_wall(scene, request):
    import trimesh

    path, _ = request.getfixturevalue(scene)
    f = _open(path)
    products = [p for p in f.by_type("IfcProduct") if p.Representation is not None and not p.is_a("IfcOpeningElement")]
    plain = _tessellate(f, products, subtract=False)
    assert set(plain) == {p.id() for p in products}
    assert all(len(fa) for _, fa in plain.values())
    if scene == "demo":  # subtracting the cylinder's 41 arched openings takes CGAL minutes
        return
    walls = f.by_type("IfcWall") + f.by_type("IfcCurtainWall")
    cut = _tessellate(f, walls, subtract=True)
    for w in walls:
        a = trimesh.Trimesh(*plain[w.id()])
        b = trimesh.Trimesh(*cut[w.id()])
        assert a.is_watertight and a.volume > 0
        # the walls already have the holes the openings describe: voiding them removes nothing
        assert b.volume == pytest.approx(a.volume, rel=1e-3), w.Name
        # and they are walls, not the whole floor: the inset core is hollow
        ext = a.bounds[1] - a.bounds[0]
        assert a.volume < 0.5 * ext[0] * ext[1] * ext[2]


@needs_ifc
def test_same_scene_same_global_ids_and_all_distinct(tmp_path, stacked):
    from buildingsketch.engine.io import ifc

    path, _ = stacked
    eng = _stacked_engine()
    try:
        ifc.write_ifc(eng, tmp_path / "again.ifc")
    finally:
        eng.close()
    ids = [e.GlobalId for e in _open(path).by_type("IfcRoot")]
    assert len(ids) == len(set(ids))
    assert [e.GlobalId for e in _open(tmp_path / "again.ifc").by_type("IfcRoot")] == ids


@needs_ifc
def test_an_empty_scene_is_a_valid_project_without_buildings(tmp_path):
    import ifcopenshell.validate

    from buildingsketch.engine.config import Config
    from buildingsketch.engine.io import ifc
    from buildingsketch.engine.world import Engine

    eng = Engine(Config(generation_worker=False))
    try:
        ifc.write_ifc(eng, tmp_path / "empty.ifc")
    finally:
        eng.close()
    f = _open(tmp_path / "empty.ifc")
    assert len(f.by_type("IfcProject")) == 1 and len(f.by_type("IfcSite")) == 1
    assert not f.by_type("IfcBuilding") and not f.by_type("IfcElement")
    log = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(f, log)
    assert log.statements == []


@needs_ifc
def test_a_moved_mass_exports_where_it_now_stands(tmp_path):
    from buildingsketch.engine.actions import move_block
    from buildingsketch.engine.io import ifc

    eng = _stacked_engine()
    try:
        ifc.write_ifc(eng, tmp_path / "before.ifc")
        root = eng.blocks()[0][0]
        move_block(eng, root, by=(0.05, 0.0, 0.02))
        ifc.write_ifc(eng, tmp_path / "after.ifc")
        scale = float(eng.config.model_scale)
    finally:
        eng.close()
    a = np.concatenate(list(_world_points(_open(tmp_path / "before.ifc")).values()))
    b = np.concatenate(list(_world_points(_open(tmp_path / "after.ifc")).values()))
    # the whole tree moves with its root: +x 5 cm, +z 2 cm in the workspace -> (+5 m, -2 m) in IFC
    shift = np.array([0.05, -0.02, 0.0]) * scale
    assert np.allclose(b.min(axis=0), a.min(axis=0) + shift, atol=0.01)
    assert np.allclose(b.max(axis=0), a.max(axis=0) + shift, atol=0.01)


@needs_ifc
def test_cli_export_format_ifc_writes_only_model_ifc(tmp_path):
    from buildingsketch.engine.cli import demo_session_path, main

    out = tmp_path / "out"
    assert main(["export", demo_session_path(), "--format", "ifc", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["model.ifc"]
    assert len(_open(out / "model.ifc").by_type("IfcBuilding")) == 4


def test_cli_export_ifc_without_ifcopenshell_says_what_to_install(tmp_path):
    """Run in a child process whose `import ifcopenshell` fails, whether or not it is installed."""
    code = ("import sys; sys.modules['ifcopenshell'] = None\n"
            "from buildingsketch.engine.cli import main, demo_session_path\n"
            f"sys.exit(main(['export', demo_session_path(), '--format', 'glb', '--format', 'ifc', '--out', {str(tmp_path / 'out')!r}]))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert lines == ["buildingsketch: error: IFC export needs ifcopenshell: pip install buildingsketch[ifc]"]
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())  # nothing half-written
