"""Assembly: blocks rest on the ground or on each other, snap flush to neighbours, move and
rotate with what rests on them, and form hierarchy trees by contact, without cycles."""
from __future__ import annotations

import numpy as np
import pytest

from buildingsketch.components import Hierarchy, Primitive, Transform
from buildingsketch.engine.config import Config
from buildingsketch.engine.placement import placed_footprint, placed_levels
from buildingsketch.engine.plugin_api import BlockType, Generated, Registry
from buildingsketch.engine.io.sketch import run_entries
from buildingsketch.engine.world import Engine
from conftest import box_mesh, square, toy_template


def slab_generate(ctx):
    """A test-local box: its outline's box at the outline's height, down to the lowest stroke
    point (a downward stroke sets the base, as masses do) or 0 without one."""
    top_loop = ctx.strokes[0]
    (x0, _, z0), (x1, _, z1) = top_loop.min(axis=0), top_loop.max(axis=0)
    top = float(top_loop[:, 1].max())
    base = float(min(s[:, 1].min() for s in ctx.strokes[1:])) if len(ctx.strokes) > 1 else 0.0
    fp = np.array([[x0, z0], [x0, z1], [x1, z1], [x1, z0]], dtype=np.float64)
    return Generated({}, box_mesh(x0, x1, base, top, z0, z1), fp, base, top)


def roof_generate(ctx):
    """A thin test-local 'roof' slab drawn just above a block, attached to it by the generator."""
    g = slab_generate(ctx)
    under = [b for b in ctx.blocks if b.top_y <= g.top_y]
    parent = max(under, key=lambda b: b.top_y).id if under else None
    return Generated({}, g.mesh, g.footprint, g.base_y, g.top_y, parent)


class SlabRecognizer:
    """A documented fake: strokes whose first point is above 0.5 m are 'lid', others 'slab'."""

    segment = None

    def predict(self, strokes):
        from conftest import Prediction

        lab = "lid" if strokes[0][0][1] > 0.5 else "slab"
        return Prediction(lab, 0.99, {"slab": 0.99 if lab == "slab" else 0.0, "lid": 0.99 if lab == "lid" else 0.0})

    def model_hashes(self):
        return {"fake": "0"}


@pytest.fixture
def eng():
    reg = Registry([BlockType("slab", "mass", toy_template, slab_generate, provider="tests", version="1"),
                    BlockType("lid", "roof", toy_template, roof_generate, provider="tests", version="1")])
    e = Engine(Config(strict=True, generation_worker=False), registry=reg, recognizer=SlabRecognizer())
    yield e
    e.close()


def down(x, z, y0, y1):
    return np.stack([np.full(12, x), np.linspace(y0, y1, 12), np.full(12, z)], axis=1).astype(np.float32)


def build(eng, *entries):
    run_entries(eng, [{"strokes": list(s), "appearance": None} for s in entries])
    return [e for e, _ in eng.blocks()]


def levels(eng, e):
    return placed_levels(eng.component(e, Primitive), eng.component(e, Transform))


def move(eng, block, by=(0.0, 0.0, 0.0), yaw=0.0):
    """The widgets' path without a hand: drag the subtree, release, let it settle (one frame)."""
    from buildingsketch.engine.actions import move_block
    from buildingsketch.engine.input.frames import InputFrame

    move_block(eng, block, by=by, yaw=yaw)
    eng.step(InputFrame(t=eng.session.frame.t + 1 / 90))


def press(eng, name):
    from buildingsketch.engine.input.frames import InputFrame

    eng.step(InputFrame(t=eng.session.frame.t + 1 / 90, press=name))
    eng.step(InputFrame(t=eng.session.frame.t + 1 / 90))


def no_cycles(eng):
    for e, _ in eng.blocks():
        seen = set()
        x = e
        while x is not None:
            assert x not in seen, f"cycle through {x}"
            seen.add(x)
            x = eng.component(x, Hierarchy).parent


def test_a_mass_drawn_a_little_above_the_ground_rests_on_it():
    """Short downward strokes (the block would float 2 cm up, 20% of its height): it drops."""
    for gap, rests in ((0.02, True), (0.05, False)):  # 20% and 50% of a 10 cm tall block
        reg = Registry([BlockType("slab", "mass", toy_template, slab_generate, provider="t", version="1")])
        with Engine(Config(generation_worker=False), registry=reg, recognizer=SlabRecognizer()) as reg_eng:
            top = 0.1 + gap
            (b,) = build(reg_eng, [square(y=top, half=0.05), down(-0.05, -0.05, top, gap)])
            lo, hi = levels(reg_eng, b)
            h = reg_eng.component(b, Hierarchy)
            if rests:
                assert lo == pytest.approx(0.0, abs=1e-9) and not h.floating and h.support == "ground"
            else:
                assert lo == pytest.approx(gap) and h.floating
                from buildingsketch.engine.io.report import build_report

                assert build_report(reg_eng)["blocks"][0]["floating"] is True


def test_a_block_drawn_near_a_top_rests_there_and_becomes_its_child(eng):
    a, b = build(eng, [square(y=0.2, half=0.08)],
                 [square(y=0.33, half=0.04), down(-0.04, -0.04, 0.33, 0.215)])  # 1.5 cm above a's top
    assert levels(eng, b)[0] == pytest.approx(0.2, abs=1e-6)
    hb = eng.component(b, Hierarchy)
    assert hb.parent == a and hb.tree == a and hb.support == "block"
    assert eng.component(a, Hierarchy).children == [b]


def test_moving_a_mass_carries_its_roof_and_undo_restores_both(eng):
    a, r = build(eng, [square(y=0.2, half=0.06)], [square(y=0.6, half=0.06), down(0.06, 0.06, 0.6, 0.2)])
    assert eng.component(r, Hierarchy).parent == a
    move(eng, a, by=(0.3, 0.0, 0.1))
    for e in (a, r):
        assert eng.component(e, Transform).translation == pytest.approx((0.3, 0.0, 0.1))
    assert eng.component(r, Hierarchy).parent == a
    press(eng, "undo")
    for e in (a, r):
        assert eng.component(e, Transform).translation == pytest.approx((0.0, 0.0, 0.0))
    press(eng, "redo")
    assert eng.component(r, Transform).translation == pytest.approx((0.3, 0.0, 0.1))


def test_rotating_a_root_with_a_roof_turns_both_without_a_cycle(eng):
    a, r = build(eng, [square(y=0.2, half=0.06)], [square(y=0.6, cx=0.02, half=0.03), down(0.0, 0.0, 0.6, 0.2)])
    move(eng, a, yaw=0.7)
    no_cycles(eng)
    assert eng.component(r, Hierarchy).parent == a and eng.component(a, Hierarchy).parent is None
    assert eng.component(r, Transform).yaw == pytest.approx(0.7)
    # the roof turned about the mass's centre: its centre is where the turn puts it
    rc = placed_footprint(eng.component(r, Primitive), eng.component(r, Transform)).mean(axis=0)
    c, s = np.cos(0.7), np.sin(0.7)
    assert rc == pytest.approx([c * 0.02, -s * 0.02], abs=1e-9)


def test_nothing_sinks_below_the_ground(eng):
    (a,) = build(eng, [square(y=0.2, half=0.06)])
    move(eng, a, by=(0.0, -0.5, 0.0))
    assert levels(eng, a)[0] == pytest.approx(0.0, abs=1e-12)


def test_moving_a_child_off_its_parent_makes_it_a_tree_of_its_own(eng):
    a, b = build(eng, [square(y=0.2, half=0.08)], [square(y=0.3, half=0.03), down(0, 0, 0.3, 0.2)])
    move(eng, b, by=(0.5, -0.2, 0.0))  # off to the side, down to the ground
    hb = eng.component(b, Hierarchy)
    assert hb.parent is None and hb.tree == b and eng.component(a, Hierarchy).children == []
    press(eng, "undo")
    assert eng.component(b, Hierarchy).parent == a


def test_deleting_a_mass_deletes_what_rests_on_it_and_undo_restores_both(eng):
    from buildingsketch.engine.commands import DeleteBlock

    a, r, other = build(eng, [square(y=0.2, half=0.06)], [square(y=0.6, half=0.06), down(0.06, 0.06, 0.6, 0.2)],
                        [square(cx=0.5, y=0.1, half=0.05)])
    with eng.active():
        eng.commands.push(DeleteBlock(a))
    press(eng, "draw")  # any frame: the hierarchy updates
    assert [e for e, _ in eng.blocks()] == [other]
    press(eng, "undo")
    assert [e for e, _ in eng.blocks()] == [a, r, other]
    assert eng.component(r, Hierarchy).parent == a and eng.component(a, Hierarchy).children == [r]


def _quad(cx, cz, hx, hz, yaw, y):
    c, s = np.cos(yaw), np.sin(yaw)
    pts = []
    for u in np.linspace(0, 4, 81):
        k, f = int(u) % 4, u - int(u)
        corners = [(-hx, -hz), (hx, -hz), (hx, hz), (-hx, hz), (-hx, -hz)]
        a, b = np.array(corners[k]), np.array(corners[k + 1])
        x, z = a + (b - a) * f
        pts.append((cx + c * x - s * z, y, cz + s * x + c * z))
    return np.array(pts, dtype=np.float32)


def test_a_mass_drawn_against_a_facade_snaps_flush_and_parallel():
    from buildingsketch.engine.geometry import snapping as sn

    # a neighbour's facade at x = 0.1; the new block's facing edge 4 mm off and 5 degrees turned
    fp_a = np.array([[-0.1, -0.1], [-0.1, 0.1], [0.1, 0.1], [0.1, -0.1]])
    if sn.polygon(fp_a).exterior.is_ccw:  # x, z with z as 'y' reads the other way round
        fp_a = fp_a[::-1]
    yaw = np.radians(5)
    loc = np.array([[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]])
    c, s = np.cos(yaw), np.sin(yaw)
    fp_b = np.stack([c * loc[:, 0] - s * loc[:, 1], s * loc[:, 0] + c * loc[:, 1]], axis=1) + [0.154, 0.0]
    if sn.polygon(fp_b).exterior.is_ccw != sn.polygon(fp_a).exterior.is_ccw:
        fp_b = fp_b[::-1]
    snap = sn.facade_snap(fp_b, fp_b.mean(axis=0), [fp_a], 0.01, 12.0)
    assert snap is not None
    dyaw, d = snap
    from buildingsketch.engine.placement import rotate_xz

    out = rotate_xz(fp_b - fp_b.mean(axis=0), dyaw) + fp_b.mean(axis=0) + d
    assert out[:, 0].min() == pytest.approx(0.1, abs=1e-9)  # flush with x = 0.1
    edge = sorted(out, key=lambda p: p[0])[:2]
    assert edge[0][0] == pytest.approx(edge[1][0], abs=1e-9)  # parallel to it
    assert sn.facade_snap(fp_b + [0.05, 0.0], fp_b.mean(axis=0) + [0.05, 0.0], [fp_a], 0.01, 12.0) is None


def test_snapping_can_be_turned_off():
    reg = Registry([BlockType("slab", "mass", toy_template, slab_generate, provider="t", version="1")])
    cfg = Config(generation_worker=False, snapping={"enabled": False})
    with Engine(cfg, registry=reg, recognizer=SlabRecognizer()) as e:
        (b,) = build(e, [square(y=0.12, half=0.05), down(-0.05, -0.05, 0.12, 0.02)])
        assert levels(e, b)[0] == pytest.approx(0.02) and e.component(b, Hierarchy).floating


def test_random_stacks_and_moves_never_make_a_cycle(eng):
    rng = np.random.default_rng(0)
    entries = []
    for i in range(12):
        y = 0.1 * (1 + i % 3)
        entries.append([square(cx=rng.uniform(-0.1, 0.1), cz=rng.uniform(-0.1, 0.1), y=y + 0.1, half=0.05),
                        down(0, 0, y + 0.1, y)])
    ids = build(eng, *entries)
    for k in range(30):
        e = int(rng.choice(ids))
        if eng.component(e, Primitive).alive:
            move(eng, e, by=tuple(rng.uniform(-0.1, 0.1, 3)), yaw=float(rng.uniform(-1, 1)))
        if k % 7 == 3:
            press(eng, "undo")
        no_cycles(eng)
        for x, _ in eng.blocks():
            h = eng.component(x, Hierarchy)
            if h.parent is not None:
                assert x in eng.component(h.parent, Hierarchy).children
                assert eng.component(h.parent, Primitive).alive


def test_apply_appearance_regenerates_one_block_as_one_undoable_command():
    """The real cuboid plug-in: Apply another window type and wall to one block, then undo."""
    from buildingsketch.engine.actions import restyle_block
    from buildingsketch.engine.bench.harness import template_strokes

    class Cuboids:
        segment = None

        def predict(self, strokes):
            from conftest import Prediction

            return Prediction("cuboid", 0.99, {"cuboid": 0.99})

        def model_hashes(self):
            return {}

    with Engine(Config(generation_worker=False), recognizer=Cuboids()) as e:
        (b,) = build(e, template_strokes("cuboid", 3, at=(0.0, 0.0), size=0.12, top=0.2, outline_only=True))
        p = e.component(b, Primitive)
        tris, wall = p.mesh.triangle_count, p.appearance.wall
        restyle_block(e, b, {"window": "none", "wall": "glass"}, entry=2)
        press(e, "draw")
        p = e.component(b, Primitive)
        assert p.appearance.wall == "glass" and p.appearance.window == "none" and p.mesh.triangle_count != tris
        press(e, "undo")
        p = e.component(b, Primitive)
        assert p.appearance.wall == wall and p.mesh.triangle_count == tris


def test_scripted_actions_in_a_sketch_file_move_rotate_restyle_delete_undo(tmp_path):
    """The sketch file's action entries (interfaces.md), through the CLI with the real plug-ins
    and models: a tower with a roof is moved (the roof comes along), turned, restyled, deleted,
    undone; an action naming a block that does not exist is that entry's rejection."""
    from buildingsketch.engine.bench.harness import template_strokes

    tower = template_strokes("cuboid", 3, at=(0.0, 0.0), size=0.15, top=0.2, outline_only=True)
    roof = template_strokes("hip", 4, at=(0.0, 0.0), size=0.15)
    lift = 0.2 - min(float(s[:, 1].min()) for s in roof) + 0.003
    roof = [s + np.array([0, lift, 0], dtype=np.float32) for s in roof]
    doc = {"blocks": [
        {"strokes": [s.tolist() for s in tower]},
        {"strokes": [s.tolist() for s in roof]},
        {"action": "move", "block": 1, "by": [0.3, 0.0, 0.0]},
        {"action": "rotate", "block": 1, "yaw_deg": 30},
        {"action": "appearance", "block": 1, "appearance": {"window": "arched", "wall": "stucco"}},
        {"action": "move", "block": 9, "by": [0.1, 0.0, 0.0]},
        {"action": "delete", "block": 1},
        {"action": "undo"},
    ]}
    from conftest import run_sketch_cli

    rep = run_sketch_cli(tmp_path, doc)
    mass, hip = rep["blocks"]
    assert (mass["type"], hip["type"]) == ("cuboid", "hip") and (mass["entry"], hip["entry"]) == (1, 2)
    assert hip["parent"] == mass["id"] and hip["tree"] == mass["id"]
    assert mass["appearance"]["window"] == "arched" and mass["appearance"]["wall"] == "stucco"
    cm = np.mean(mass["footprint"], axis=0)
    ch = np.mean(hip["footprint"], axis=0)
    assert cm[0] == pytest.approx(0.3, abs=0.02) and ch[0] == pytest.approx(cm[0], abs=0.01)
    assert hip["base_y"] == pytest.approx(mass["top_y"], abs=1e-6)
    assert [(x["entry"], x["kind"]) for x in rep["rejected"]] == [(6, "action")]
    assert "entry 9" in rep["rejected"][0]["reason"]


def test_a_saved_scene_loads_to_the_same_digest_and_keeps_assembly_state(tmp_path):
    from buildingsketch.engine.cli import demo_session_path
    from buildingsketch.engine.input.frames import InputFrame
    from buildingsketch.engine.io.sketch import replay
    from buildingsketch.engine.io.scene import load_scene, save_scene

    res = replay(demo_session_path())
    try:
        eng = res.engine
        (b1, _), = eng.blocks()[:1]
        move_target = b1
        from buildingsketch.engine.actions import move_block

        move_block(eng, move_target, by=(0.0, 0.0, 0.05))
        eng.step(InputFrame(t=eng.session.frame.t + 1 / 90))
        want = eng.digest()
        save_scene(eng, tmp_path / "s.bsscene")
    finally:
        res.engine.close()
    with load_scene(tmp_path / "s.bsscene") as again:
        assert again.digest() == want
        again.step(InputFrame(t=100.0))
        assert again.digest() == want  # the trees renewed from contact are the saved ones
        roofs = [e for e, p in again.blocks() if p.block_type in ("hip", "gable", "dome")]
        assert all(again.component(e, Hierarchy).parent is not None for e in roofs)


def test_two_gables_crossing_on_one_mass_merge_into_one_watertight_roof():
    """Real plug-ins and models: a square mass, a gable drawn along x, one along z. The second
    Generate unions them (a cross gable with valleys) as one block; undo brings back the first."""
    from buildingsketch.engine.input.frames import InputFrame
    from meshchecks import assert_valid_mesh

    def lam(axis, top=0.2, w=0.1, h=0.06, n=60):
        t = np.linspace(-1, 1, n)
        u, y, z = w * t, top + 0.004 + h * (1 - np.abs(t)), np.zeros(n)
        return (np.stack([u, y, z], 1) if axis == "x" else np.stack([z, y, u], 1)).astype(np.float32)

    with Engine(Config(generation_worker=False)) as e:
        mass, first, = build(e, [square(y=0.2, half=0.1, n=120)], [lam("x")])
        assert e.component(first, Primitive).block_type == "gable"
        build(e, [lam("z")])
        blocks = [b for b, _ in e.blocks()]
        assert len(blocks) == 2 and first not in blocks
        roof = e.component(blocks[1], Primitive)
        assert roof.block_type == "gable" and roof.params["merged_from"] == [2]
        assert_valid_mesh(roof.mesh)
        assert roof.mesh.triangle_count > 8 and e.component(blocks[1], Hierarchy).parent == mass
        e.step(InputFrame(t=e.session.frame.t + 1 / 90, press="undo"))
        e.step(InputFrame(t=e.session.frame.t + 1 / 90))
        assert [b for b, _ in e.blocks()] == [mass, first]
