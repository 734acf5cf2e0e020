"""Openings drawn onto facades (docs/openings.md): classification, the wall's coordinates, the
sketch path through every system with the real recognizer and plug-ins, refusals, undo/redo,
Apply appearance, moves, scenes, recordings and the cut_openings contract."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

from buildingsketch.components import Openings, Stroke
from buildingsketch.engine import actions
from buildingsketch.engine.config import Config
from buildingsketch.engine.geometry import openings as og
from buildingsketch.engine.input.projection import ray_triangles
from buildingsketch.engine.io.report import build_report
from buildingsketch.engine.io.sketch import run_entries
from buildingsketch.engine.mesh import MATERIAL_ID
from buildingsketch.engine.world import Engine

GLASS, FRAME = MATERIAL_ID["glass"], MATERIAL_ID["frame"]


def polyline(corners, n, jitter, rng, closed=True):
    """A hand-drawn-looking loop (or polyline) through `corners` ((K, 2) or (K, 3))."""
    c = np.asarray(corners, dtype=np.float64)
    seg = np.vstack([c, c[:1]]) if closed else c
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(seg, axis=0), axis=1))])
    t = np.linspace(0.0, s[-1], n)
    pts = np.column_stack([np.interp(t, s, seg[:, k]) for k in range(c.shape[1])])
    return pts + rng.normal(0.0, jitter, pts.shape)


def ring(cx, cy, rx, ry, n=100):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([cx + rx * np.cos(t), cy + ry * np.sin(t)])


# the test building: a 20 x 12 m cuboid, 18 m (6 floors of 3 m) high, at model scale 1:100
TOP = [[-0.1, 0.18, -0.06], [0.1, 0.18, -0.06], [0.1, 0.18, 0.06], [-0.1, 0.18, 0.06]]
Z = 0.06  # its front wall (facing +z)


def on_front(xy_corners, rng, n=140, jitter=0.0003, off=0.0):
    """A loop drawn on the front wall: (x, y) corners, z on the wall (+ `off`)."""
    c = np.asarray(xy_corners, dtype=np.float64)
    return np.column_stack([c, np.full(len(c), Z + off)])


def front_loop(xy_corners, rng, n=140, jitter=0.0003, off=0.0):
    return polyline(on_front(xy_corners, rng, off=off), n, jitter, rng).astype(np.float32)


def rect(x0, y0, x1, y1):
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def front_face(p) -> int:
    fp = np.asarray(p.footprint)
    mid = 0.5 * (fp + np.roll(fp, -1, axis=0))
    return int(np.argmax(mid[:, 1]))


@pytest.fixture
def building():
    """An engine holding the test cuboid (real recognizer and plug-ins, through the systems)."""
    rng = np.random.default_rng(7)
    eng = Engine(Config(generation_worker=False))
    run_entries(eng, [{"strokes": [polyline(TOP, 200, 0.001, rng).astype(np.float32)]}])
    (block, p), = eng.blocks()
    assert p.block_type == "cuboid" and p.params["floors"] == 6
    yield eng, block, rng
    eng.close()


def draw(eng, *loops):
    """One sketch entry (one Generate) with these strokes, after what the engine already has."""
    run_entries(eng, [{"strokes": list(loops)}])


def tick(eng, n=2):
    from buildingsketch.engine.input.frames import InputFrame

    for _ in range(n):
        eng.step(InputFrame(t=eng.session.frame.t + 1.0 / eng.config.tick_hz))


def openings(eng, block):
    return eng.component(block, Openings).items


def mats_at_depth(mesh, wall, face, depth, region):
    """Materials of the faces lying `depth` behind wall `face` whose centres fall in region
    (u0, v0, u1, v1)."""
    V = mesh.vertices.astype(np.float64)
    c = V[mesh.faces].mean(axis=1)
    a = wall.on_planes(c, [face])
    t, v, d = a["t"][0], a["v"][0], a["d"][0]
    u0, v0, u1, v1 = region
    sel = (t > u0) & (t < u1) & (v > v0) & (v < v1) & (np.abs(d + depth) < 1e-5)
    return mesh.materials[sel]


# -- pure geometry ---------------------------------------------------------------------------
def test_classify_names_and_beautifies_hand_drawn_outlines():
    """The paper's four classes on noisy loops (0.5 mm jitter on 4 cm shapes, random start):
    rectangles squared to the wall, circles made round, triangles and custom polygons kept."""
    rng = np.random.default_rng(3)
    shapes = {
        "rect": rect(0, 0, 0.04, 0.03),
        "triangle": [[0, 0], [0.04, 0], [0.02, 0.03]],
        "circle": ring(0, 0, 0.02, 0.02),
        "custom": [[0, 0], [0.04, 0], [0.04, 0.015], [0.02, 0.015], [0.02, 0.04], [0, 0.04]],
    }
    for want, corners in shapes.items():
        got = []
        for _ in range(20):
            pts = polyline(corners, 120, 0.0005, rng)
            pts = np.roll(pts, int(rng.integers(len(pts))), axis=0)
            got.append(og.classify(pts))
        right = [o for s, o in got if s == want]
        assert len(right) >= 17, (want, [s for s, _ in got])
        if want == "rect":
            o = right[0]
            assert len(o) == 4 and np.ptp(o[[0, 1], 1]) < 1e-12 and np.ptp(o[[1, 2], 0]) < 1e-12  # squared
            assert abs(np.ptp(o[:, 0]) - 0.04) < 0.002 and abs(np.ptp(o[:, 1]) - 0.03) < 0.002
        if want == "circle":
            r = np.linalg.norm(right[0] - right[0].mean(0), axis=1)
            assert np.ptp(r) < 1e-9 and abs(r.mean() - 0.02) < 0.001
        if want == "triangle":
            o = right[0]
            assert len(o) == 3 and np.sort(o[:, 1])[1] - np.sort(o[:, 1])[0] < 1e-12  # base levelled


def test_wall_coordinates_invert_on_tilted_and_curved_walls():
    """(u, v) -> 3-D -> (u, v) is exact on a tilted trapezoid and on a 48-sided cylinder, and
    the normals point out of the block."""
    base = np.array([[0.0, 0.0], [0.0, 0.1], [0.2, 0.1], [0.2, 0.0]])  # CCW from above
    top = np.array([[0.02, 0.02], [0.02, 0.08], [0.18, 0.08], [0.18, 0.02]])  # leaning in
    t = np.arange(48) * 2 * np.pi / 48
    circle = np.column_stack([0.08 * np.cos(t), -0.08 * np.sin(t)])  # CCW from above: -z
    rng = np.random.default_rng(0)
    for b, tp in ((base, top), (circle, circle)):
        wall = og.Wall(b, tp, 0.0, 0.3)
        centre = np.array([b[:, 0].mean(), 0.15, b[:, 1].mean()])
        for face in (0, 1, 2):
            uv = rng.uniform(0.05, 0.95, (30, 2))
            P = wall.point(face, uv[:, 0], uv[:, 1])
            loc = wall.locate(P)
            assert np.abs(loc["d"]).max() < 1e-9
            back = np.column_stack([((loc["edge"] - face) % wall.n) + loc["t"], loc["v"]])
            assert np.allclose(back, uv, atol=1e-9)
            nrm = wall.normal(face, uv[:, 0])
            out = P - centre
            assert ((nrm[:, [0, 2]] * out[:, [0, 2]]).sum(1) > 0).all()
            assert np.allclose(wall.from_metric(face, wall.to_metric(face, uv)), uv, atol=1e-9)


# -- the sketch path ---------------------------------------------------------------------------
def test_loops_on_a_facade_cut_a_window_and_a_door_with_frame_glass_and_leaf(building):
    eng, block, rng = building
    before = eng.component(block, Openings).items[:]
    tris = eng.blocks()[0][1].mesh.triangle_count
    window = front_loop(rect(-0.03, 0.095, 0.0, 0.115), rng)  # 3 x 2 m on the 4th floor
    door = front_loop(rect(0.04, 0.0008, 0.058, 0.025), rng)  # touches the ground: a door
    draw(eng, window, door)
    (e, p), = eng.blocks()
    assert before == [] and len(openings(eng, block)) == 2
    (w, d) = openings(eng, block)
    face = front_face(p)
    assert (w.kind, w.shape, w.face, w.source) == ("window", "rect", face, "sketch")
    assert (d.kind, d.shape, d.face) == ("door", "rect", face)
    assert min(v for _u, v in d.outline) == 0.0  # the door stands on the ground
    # beautified: the window's outline is the drawn rectangle, squared, in facade coordinates
    uv = np.asarray(w.outline)
    assert np.ptp(uv[[0, 1], 1]) < 1e-9 and np.ptp(uv[[1, 2], 0]) < 1e-9
    assert abs(np.ptp(uv[:, 0]) * 0.2 - 0.03) < 0.002 and abs(np.ptp(uv[:, 1]) * 0.18 - 0.02) < 0.002
    assert p.mesh.triangle_count != tris and p.mesh.is_watertight()
    # the pane: glass at the recess depth inside the window, the frame ring in front of it
    from buildingsketch.systems.openings import _dims, wall_of

    wall = wall_of(p)
    dims = _dims(eng, p, wall)
    u0, u1 = uv[:, 0].min(), uv[:, 0].max()
    v0, v1 = uv[:, 1].min(), uv[:, 1].max()
    inner = (u0 + 0.05 * (u1 - u0), v0 + 0.1 * (v1 - v0), u1 - 0.05 * (u1 - u0), v1 - 0.1 * (v1 - v0))
    assert set(mats_at_depth(p.mesh, wall, face, dims.depth, inner)) == {GLASS}
    ring_depth = dims.depth - dims.frame_depth
    assert FRAME in set(mats_at_depth(p.mesh, wall, face, ring_depth, (u0, v0, u1, v1)))
    du = np.asarray(d.outline)
    leaf = (du[:, 0].min() + 0.02, 0.2 * du[:, 1].max(), du[:, 0].max() - 0.02, 0.8 * du[:, 1].max())
    assert set(mats_at_depth(p.mesh, wall, face, dims.depth, leaf)) == {FRAME}  # a leaf, not glass
    # report.json lists them per block; the loops are consumed, not pending, nothing rejected
    rep = build_report(eng)
    assert rep["blocks"][0]["openings"][-2:] == [
        {"kind": "window", "shape": "rect", "face": face, "source": "sketch"},
        {"kind": "door", "shape": "rect", "face": face, "source": "sketch"}]
    assert rep["rejected"] == [] and eng.session.pending_strokes == []
    assert len(eng.blocks()) == 1  # no block was made from the loops
    # the grammar's windows and door the two took the place of are not listed any more
    replaced = w.replaces + d.replaces
    assert replaced and all(f == face for f, _k in replaced)
    counted = sum(g["count"] for g in p.params.get("grammar_openings", []))
    if counted:  # the mass generator lists the grammar's openings
        grammar = [o for o in rep["blocks"][0]["openings"] if o["source"] == "grammar"]
        assert len(grammar) == counted - len(replaced)


def test_a_loop_off_the_wall_is_a_block_not_an_opening(building):
    """2.5 cm in front of the facade is not on it: the loop is recognized as usual (here a
    small cuboid in the air is refused or built, but no opening is cut)."""
    eng, block, rng = building
    draw(eng, front_loop(rect(-0.03, 0.095, 0.0, 0.115), rng, off=0.025))
    assert openings(eng, block) == []
    assert not any("opening" in r.reason for r in eng.session.rejected)


def test_refused_openings_keep_their_strokes_with_a_reason(building):
    eng, block, rng = building
    (e, p), = eng.blocks()
    mesh = p.mesh
    too_big = front_loop(rect(-0.12, 0.035, 0.12, 0.055), rng)  # wider than the 20 m wall
    across = front_loop(rect(-0.03, 0.08, 0.0, 0.1), rng)  # crosses the slab at 9 m (0.09)
    draw(eng, too_big, across)
    reasons = [r.reason for r in eng.session.rejected]
    assert len(reasons) == 2 and all(r.startswith("opening refused: ") for r in reasons)
    m = re.search(r"larger than its wall: ([\d.]+) x ([\d.]+) m on a 20\.0 x 18\.0 m facade", reasons[0])
    assert m and abs(float(m.group(1)) - 24.0) <= 0.2 and abs(float(m.group(2)) - 2.0) <= 0.2, reasons[0]
    assert "crosses the floor slab between floors 3 and 4" in reasons[1]
    assert eng.blocks()[0][1].mesh is mesh and openings(eng, block) == []
    kept = [eng.component(s, Stroke) for s in eng.session.pending_strokes]
    assert len(kept) == 2 and all(st.rejected and st.state == "done" for st in kept)


def test_undo_and_redo_take_the_whole_cut_back_and_forth(building):
    eng, block, rng = building
    d0 = eng.digest()
    mesh0 = eng.blocks()[0][1].mesh
    draw(eng, front_loop(rect(-0.03, 0.095, 0.0, 0.115), rng), front_loop(rect(0.03, 0.125, 0.05, 0.145), rng))
    d1 = eng.digest()
    assert d1 != d0 and len(openings(eng, block)) == 2
    run_entries(eng, [{"action": "undo"}])
    assert openings(eng, block) == [] and eng.blocks()[0][1].mesh is mesh0 and eng.digest() != d1
    assert len(eng.session.pending_strokes) == 2  # the loops are back, to redraw or redo
    run_entries(eng, [{"action": "redo"}])
    assert len(openings(eng, block)) == 2 and eng.digest() == d1 and eng.session.pending_strokes == []


def test_openings_survive_apply_appearance_moves_and_scene_files(building, tmp_path):
    from buildingsketch.engine.io.scene import load_scene, save_scene
    from buildingsketch.systems.openings import _dims, wall_of

    eng, block, rng = building
    draw(eng, front_loop(rect(-0.03, 0.095, 0.0, 0.115), rng))
    (w,) = openings(eng, block)
    # another wall kind: the block is regenerated and the window cut again, deeper (concrete)
    actions.restyle_block(eng, block, {"wall": "concrete"})
    tick(eng)
    (e, p), = eng.blocks()
    assert p.appearance.wall == "concrete" and openings(eng, block) == [w]
    wall = wall_of(p)
    dims = _dims(eng, p, wall)
    uv = np.asarray(w.outline)
    mid = (uv[:, 0].min() + 0.01, uv[:, 1].min() + 0.02, uv[:, 0].max() - 0.01, uv[:, 1].max() - 0.02)
    assert set(mats_at_depth(p.mesh, wall, w.face, dims.depth, mid)) == {GLASS}
    assert dims.depth > og.Dims.of("brick", 100.0, wall).depth
    restyled = p.mesh
    with eng.active():  # Apply is one command with the openings cut again: undo, redo
        eng.commands.undo()
        assert eng.blocks()[0][1].appearance.wall == "brick" and openings(eng, block) == [w]
        eng.commands.redo()
    assert eng.blocks()[0][1].mesh is restyled and openings(eng, block) == [w]
    # moved and turned: still the same opening on the same facade (block coordinates)
    actions.move_block(eng, block, by=(0.3, 0.0, 0.1), yaw=0.5)
    tick(eng)
    assert openings(eng, block) == [w]
    rep = build_report(eng)
    assert rep["blocks"][0]["openings"][-1] == {"kind": "window", "shape": "rect", "face": w.face, "source": "sketch"}
    # saved and reopened
    path = tmp_path / "s.bsscene"
    save_scene(eng, path)
    eng2 = load_scene(path)
    try:
        (e2, p2), = eng2.blocks()
        assert eng2.component(e2, Openings).items == [w]
        assert eng2.digest() == eng.digest()
        assert p2.mesh.triangle_count == eng.blocks()[0][1].mesh.triangle_count
    finally:
        eng2.close()


def test_a_recorded_session_with_an_opening_replays_to_its_digest(tmp_path):
    """Drawn with pinches (frames), recorded, replayed: the same opening, the same digest."""
    from buildingsketch.engine.input.synth import SessionScript
    from buildingsketch.engine.io.sketch import replay

    rng = np.random.default_rng(11)
    sc = SessionScript()
    sc.generate([polyline(TOP, 200, 0.0008, rng)])
    sc.idle(12)
    sc.generate([polyline(on_front(rect(-0.03, 0.095, 0.0, 0.115), rng), 160, 0.0002, rng)])
    sc.idle(12)
    eng = Engine(Config())
    path = tmp_path / "o.bsrec"
    eng.start_recording(path)
    for f in sc.frames:
        eng.step(f)
    eng.stop_recording()
    try:
        (block, _p), = eng.blocks()
        assert [(o.kind, o.shape) for o in openings(eng, block)] == [("window", "rect")]
        res = replay(path)
        try:
            (b2, _), = res.engine.blocks()
            assert res.engine.component(b2, Openings).items == openings(eng, block)
            assert res.failures(expect_digest=True) == [] and res.engine.digest() == eng.digest()
        finally:
            res.engine.close()
    finally:
        eng.close()


# -- the contract for facade images and other code ---------------------------------------------
def test_cut_openings_cuts_what_fits_as_one_command_and_says_why_not(building):
    eng, block, rng = building
    (e, p), = eng.blocks()
    face = front_face(p)
    shapes = [
        {"shape": "rect", "kind": "window", "outline": rect(0.2, 0.55, 0.35, 0.65)},
        {"shape": "triangle", "kind": "window", "outline": [[0.5, 0.55], [0.7, 0.55], [0.6, 0.65]]},
        {"shape": "rect", "kind": "door", "outline": rect(0.45, 0.01, 0.55, 0.12)},
        {"shape": "rect", "kind": "window", "outline": rect(-0.2, 0.2, 1.3, 0.3)},  # larger than the wall
        {"shape": "hexagon", "kind": "window", "outline": rect(0.1, 0.1, 0.2, 0.2)},
        {"shape": "circle", "kind": "window", "outline": [[0.8, 0.4]]},
    ]
    reasons = actions.cut_openings(eng, block, face, shapes, source="image")
    assert len(reasons) == 3
    assert reasons[0].startswith("shape 4 (rect window): larger than its wall")
    assert reasons[1].startswith("shape 5: shape 'hexagon' is not one of")
    assert reasons[2].startswith("shape 6: outline needs 3 or more")
    made = openings(eng, block)
    assert [(o.kind, o.shape, o.source, o.face) for o in made] == [
        ("window", "rect", "image", face), ("window", "triangle", "image", face), ("door", "rect", "image", face)]
    assert made[2].outline[0][1] == 0.0  # the door's bottom went down to the ground
    assert eng.blocks()[0][1].mesh.is_watertight()
    with eng.active():
        eng.commands.undo()  # one command for all three
    assert openings(eng, block) == []
    # nothing to cut into: one line each, nothing changes
    d = eng.digest()
    assert actions.cut_openings(eng, 999, 0, shapes[:1]) == ["block 999 does not exist"]
    assert actions.cut_openings(eng, block, 7, shapes[:1])[0].startswith(f"block {block} has no facade 7")
    assert actions.cut_openings(eng, block, face, shapes[:1], source="photo")[0].startswith("unknown source")
    assert actions.cut_openings(eng, "x", 0, shapes[:1]) == ["block 'x' does not exist"]
    assert actions.cut_openings(eng, block, face, shapes[:1] * 1001) == ["1001 shapes in one cut (at most 1000)"]
    assert actions.cut_openings(eng, block, face, [None, 3])[0] == "shape 1: not a {shape, kind, outline} object"
    assert eng.digest() == d


def test_sketch_cli_cuts_openings_and_reports_them(tmp_path):
    """As a user runs it: a sketch file whose second entry is a loop on the first block's wall."""
    from conftest import run_sketch_cli

    rng = np.random.default_rng(5)
    doc = {"blocks": [{"strokes": [polyline(TOP, 200, 0.001, rng).round(5).tolist()]},
                      {"strokes": [front_loop(rect(-0.03, 0.095, 0.0, 0.115), rng).round(5).tolist(),
                                   polyline(on_front(ring(0.05, 0.135, 0.01, 0.01), rng), 120, 0.0002, rng).round(5).tolist()]}]}
    rep = run_sketch_cli(tmp_path, doc)
    (b,) = rep["blocks"]
    mine = [o for o in b["openings"] if o["source"] == "sketch"]
    assert [(o["kind"], o["shape"]) for o in mine] == [("window", "rect"), ("window", "circle")]
    assert b["watertight"] and rep["rejected"] == []
    json.dumps(rep)


def test_openings_on_a_curved_and_a_tilted_facade():
    """A window drawn on a cylinder's round wall follows it across several of its walls; a
    window on a leaning facade (a downward stroke tilts it) lies in that facade's plane."""
    rng = np.random.default_rng(2)
    R = 0.08
    t = np.linspace(0, 2 * np.pi, 200)
    cyl_top = np.column_stack([R * np.cos(t), 0.18 + 0 * t, R * np.sin(t)]) + rng.normal(0, 0.0008, (200, 3))

    def on_cylinder(a_y):  # (angle from +z towards +x, height)
        return np.column_stack([R * np.sin(a_y[:, 0]), a_y[:, 1], R * np.cos(a_y[:, 0])])

    curved = on_cylinder(polyline(rect(-0.35, 0.095, 0.35, 0.115), 200, 0.0, rng)) + rng.normal(0, 0.0003, (200, 3))
    x0 = 0.25  # a cuboid whose front leans back: z 0.08 at the ground, 0.05 at the top
    box_top = polyline([[x0 - 0.08, 0.15, -0.05], [x0 + 0.08, 0.15, -0.05], [x0 + 0.08, 0.15, 0.05], [x0 - 0.08, 0.15, 0.05]],
                       200, 0.0008, rng)
    lean = np.linspace([x0, 0.15, 0.05], [x0, 0.0, 0.08], 40) + rng.normal(0, 0.0004, (40, 3))
    xy = polyline(rect(x0 - 0.04, 0.065, x0, 0.085), 150, 0.0, rng)
    tilted = np.column_stack([xy[:, 0], xy[:, 1], 0.08 - 0.03 * xy[:, 1] / 0.15]) + rng.normal(0, 0.0003, (150, 3))
    eng = Engine(Config(generation_worker=False))
    try:
        run_entries(eng, [{"strokes": [cyl_top.astype(np.float32)]}, {"strokes": [curved.astype(np.float32)]},
                          {"strokes": [box_top.astype(np.float32), lean.astype(np.float32)]},
                          {"strokes": [tilted.astype(np.float32)]}])
        (c, pc), (b, pb) = eng.blocks()
        assert (pc.block_type, pb.block_type) == ("cylinder", "cuboid") and max(map(abs, pb.params["tilts_deg"])) > 5, \
            pb.params["tilts_deg"]
        (w,) = eng.component(c, Openings).items
        uv = np.asarray(w.outline)
        assert w.shape == "rect" and np.ptp(uv[:, 0]) > 2  # across more than two of its 48 walls
        assert pc.mesh.is_watertight()
        (w2,) = eng.component(b, Openings).items
        assert (w2.kind, w2.shape) == ("window", "rect") and pb.mesh.is_watertight()
        from buildingsketch.systems.openings import _dims, wall_of

        for p, o in ((pc, w), (pb, w2)):  # the pane lies at the recess depth behind the wall
            wall = wall_of(p)
            dims = _dims(eng, p, wall)
            q = np.asarray(o.outline)
            cu, cv = q.mean(axis=0)
            nrm = wall.normal(o.face, [cu])[0]
            start = wall.point(o.face, [cu], [cv])[0] + 0.05 * nrm  # 5 cm outside, looking in
            dist, tri = ray_triangles(start, -nrm, p.mesh.vertices[p.mesh.faces])
            assert p.mesh.materials[tri] == GLASS and abs(dist - 0.05 - dims.depth) < 2e-4
        assert eng.session.rejected == []
    finally:
        eng.close()


def test_desktop_mouse_loop_on_a_facade_in_geometry_mode(building):
    """As a desktop user: key g (draw on blocks), drag a loop over the front wall (the cursor
    lands on the wall, in and out of the grammar's window recesses), Return: a window."""
    from buildingsketch.engine.input.desktop import DesktopInput
    from buildingsketch.engine.input.projection import Camera

    eng, block, rng = building
    cam = Camera.looking_at((0.1, 0.25, 0.6), (0.0, 0.1, 0.0), width=1000, height=700, fovy=50)
    desk = DesktopInput(cam, engine=eng, height=0.0)
    t = eng.session.frame.t + 1 / 90
    eng.step(desk.frame(t, keys=["g"]))
    pts = polyline(on_front(rect(-0.06, 0.125, -0.02, 0.145), rng), 80, 0.0, rng)
    events = [{"type": "down", "x": cam.to_pixel(pts[0])[0], "y": cam.to_pixel(pts[0])[1], "button": "left"}]
    events += [{"type": "move", "x": x, "y": y} for x, y in (cam.to_pixel(p) for p in pts[1:])]
    events += [{"type": "up", "x": events[-1]["x"], "y": events[-1]["y"], "button": "left"}]
    for ev in events:
        t += 1 / 90
        eng.step(desk.frame(t, [ev]))
    for keys in ([], ["Return"], [], []):
        t += 1 / 90
        eng.step(desk.frame(t, keys=keys))
    eng.finish()
    assert [(o.kind, o.shape) for o in openings(eng, block)] == [("window", "rect")], eng.session.messages[-3:]
    assert len(eng.blocks()) == 1


def test_while_drawing_on_a_facade_the_live_prediction_says_opening(building):
    from buildingsketch.engine.input.synth import SessionScript

    eng, block, rng = building
    seen = []
    eng.events.subscribe("recognized", lambda p: seen.append(p.label))
    sc = SessionScript()
    sc.draw(polyline(on_front(rect(-0.05, 0.125, -0.01, 0.14), rng), 150, 0.0002, rng))
    t0 = eng.session.frame.t
    for f in sc.frames:
        f.t += t0
        eng.step(f)
    # from once the pen has moved more than a few millimetres on the wall
    assert len(seen) > 3 and seen[-1] == "opening" and seen.count("opening") >= len(seen) - 1, seen
    assert f"block {block}'s facade" in eng.session.live_prediction.reason


def test_a_freeform_facade_and_a_door_onto_a_podium_roof():
    rng = np.random.default_rng(9)
    L = [[-0.1, 0.15, -0.08], [0.1, 0.15, -0.08], [0.1, 0.15, 0.0], [0.0, 0.15, 0.0], [0.0, 0.15, 0.08], [-0.1, 0.15, 0.08]]
    podium = [[0.3, 0.09, -0.06], [0.5, 0.09, -0.06], [0.5, 0.09, 0.06], [0.3, 0.09, 0.06]]
    tower = [[0.33, 0.24, -0.04], [0.47, 0.24, -0.04], [0.47, 0.24, 0.04], [0.33, 0.24, 0.04]]
    f32 = np.float32
    entries = [{"strokes": [polyline(L, 240, 0.0008, rng).astype(f32)]},
               {"strokes": [polyline(np.column_stack([rect(-0.08, 0.065, -0.04, 0.082), np.full(4, 0.08)]), 140, 0.0003, rng).astype(f32)]},
               {"strokes": [polyline(podium, 200, 0.0008, rng).astype(f32)]},
               {"strokes": [polyline(tower, 200, 0.0008, rng).astype(f32)]},
               {"strokes": [polyline(np.column_stack([rect(0.37, 0.0905, 0.4, 0.11), np.full(4, 0.04)]), 140, 0.0003, rng).astype(f32)]}]
    eng = Engine(Config(generation_worker=False))
    try:
        run_entries(eng, entries)
        (a, pa), (_b, _pb), (c, pc) = eng.blocks()
        assert pa.block_type == "freeform" and [(o.kind, o.shape) for o in eng.component(a, Openings).items] == [("window", "rect")]
        assert eng.component(c, Openings).items[0].kind == "door"  # the tower's lowest floor
        assert pa.mesh.is_watertight() and pc.mesh.is_watertight() and eng.session.rejected == []
    finally:
        eng.close()
