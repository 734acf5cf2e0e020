"""Scene files (atomic save, round trip) and plug-in discovery (named errors, isolation)."""
from __future__ import annotations

import json
import subprocess
import sys
from importlib.metadata import EntryPoint

import pytest

from buildingsketch.engine.io import atomic
from buildingsketch.engine.input.synth import SessionScript
from buildingsketch.engine.plugin_api import BlockType, PluginError, Registry, discover
from buildingsketch.engine.io.scene import SceneError, load_scene, save_scene, scene_bytes
from conftest import ToyRecognizer, square, toy_generate, toy_template


def built(make_engine):
    eng = make_engine()
    sc = SessionScript().generate([square()]).generate([square(y=0.5, half=0.03)], appearance={"wall": "wood"})
    sc.draw(square(cx=0.4)).idle(2)  # a pending stroke, not generated
    eng.run(sc.frames)
    return eng


def test_scene_round_trip(make_engine, toy_registry, tmp_path):
    eng = built(make_engine)
    path = tmp_path / "a.bsscene"
    save_scene(eng, path)
    loaded = load_scene(path, registry=toy_registry, recognizer=ToyRecognizer())
    try:
        assert scene_bytes(loaded) == scene_bytes(load_scene(path, registry=toy_registry, recognizer=ToyRecognizer()))
        a, b = eng.blocks(), loaded.blocks()
        assert [p.block_type for _, p in a] == [p.block_type for _, p in b]
        assert (a[1][1].mesh.vertices == b[1][1].mesh.vertices).all()
        assert b[1][1].appearance.wall == "wood"
        assert len(loaded.session.pending_strokes) == 1
        from buildingsketch.components import Hierarchy

        assert loaded.component(b[1][0], Hierarchy).parent == b[0][0]
        # the loaded world has the ids it was saved with (report.json, export node names and
        # ids inside params keep naming the same blocks), strokes included
        assert [e for e, _ in a] == [e for e, _ in b]
        assert sorted(e for e, _ in eng.strokes(states=("done", "consumed"))) == sorted(
            e for e, _ in loaded.strokes(states=("done", "consumed")))
        assert loaded.session.pending_strokes == eng.session.pending_strokes
        assert loaded.digest() == eng.digest()
    finally:
        loaded.close()


def test_scene_ids_beyond_the_gap_limit_are_mapped(make_engine, toy_registry, tmp_path):
    """A hostile or huge id is not reached by creating entities up to it: it gets a new id,
    and references to it follow."""
    import msgpack

    from buildingsketch.engine.io import scene as scene_mod

    eng = built(make_engine)
    doc = msgpack.unpackb(scene_bytes(eng), raw=False)
    eng.close()
    old = doc["blocks"][0]["id"]
    big = 1 << 40
    for d in doc["blocks"]:
        d["id"] = big if d["id"] == old else d["id"]
        d["parent"] = big if d["parent"] == old else d["parent"]
        d["tree"] = big if d["tree"] == old else d["tree"]
    path = tmp_path / "big.bsscene"
    path.write_bytes(msgpack.packb(doc))
    loaded = load_scene(path, registry=toy_registry, recognizer=ToyRecognizer())
    try:
        from buildingsketch.components import Hierarchy

        (first, _), (second, _) = loaded.blocks()
        assert first < scene_mod.MAX_ID_GAP * 2 and loaded.component(second, Hierarchy).parent == first
    finally:
        loaded.close()


def test_scene_save_is_atomic(make_engine, tmp_path, monkeypatch):
    eng = built(make_engine)
    path = tmp_path / "a.bsscene"
    save_scene(eng, path)
    before = path.read_bytes()

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(atomic.os, "replace", boom)
    with pytest.raises(OSError):
        save_scene(eng, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["a.bsscene"]  # no temp file left behind


def test_bad_scene_files(tmp_path, toy_registry):
    p = tmp_path / "x.bsscene"
    p.write_bytes(b"\xc1\xc1")
    with pytest.raises(SceneError):
        load_scene(p, registry=toy_registry)
    import msgpack

    p.write_bytes(msgpack.packb({"format": "buildingsketch-scene", "version": [1, 0], "strokes": [{"bad": 1}]}))
    with pytest.raises(SceneError) as ei:
        load_scene(p, registry=toy_registry)
    assert "strokes[0]: object missing required field id" in str(ei.value)


class FakeDist:
    def __init__(self, name, version):
        self.metadata = {"Name": name}
        self.version = version


def ep(name, value, dist=None):
    e = EntryPoint(name, value, "buildingsketch.blocks")
    if dist is not None:
        e = e._for(dist) if hasattr(e, "_for") else e
    return e


def test_discovery_reports_broken_plugins_by_name(tmp_path, monkeypatch):
    mod = tmp_path / "bs_fake_plugins.py"
    mod.write_text(
        "from buildingsketch.engine.plugin_api import BlockType\n"
        "def _t(rng): return []\n"
        "def _g(ctx): raise ValueError\n"
        "good = BlockType('fakegood', 'other', _t, _g)\n"
        "def many(): return [BlockType('fakeone', 'mass', _t, _g), BlockType('faketwo', 'roof', _t, _g)]\n"
        "badcat = BlockType('fakebad', 'spaceship', _t, _g)\n"
        "notatype = 42\n"
        "def raises(): raise RuntimeError('kaboom')\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    eps = [ep("good", "bs_fake_plugins:good"), ep("many", "bs_fake_plugins:many"),
           ep("missing", "bs_no_such_module:x"), ep("badcat", "bs_fake_plugins:badcat"),
           ep("notatype", "bs_fake_plugins:notatype"), ep("raises", "bs_fake_plugins:raises"),
           ep("dup", "bs_fake_plugins:good")]
    reg = discover(entry_points=eps)
    assert reg.names == ["fakegood", "fakeone", "faketwo"]
    by = {e.plugin: e.message for e in reg.errors}
    assert "ModuleNotFoundError" in by["missing"]
    assert "category" in by["fakebad"]
    assert "not BlockType" in by["notatype"]
    assert "kaboom" in by["raises"]
    assert "duplicate" in by["fakegood"]


def test_builtins_register_through_the_public_entry_point_group():
    from importlib.metadata import entry_points

    eps = {e.name: e.value for e in entry_points(group="buildingsketch.blocks")}
    assert eps["masses"] == "buildingsketch.plugins.masses:block_types"
    assert eps["roofs"] == "buildingsketch.plugins.roofs:block_types"
    assert eps["stairs"] == "buildingsketch.plugins.stairs:block_types"


def test_plugins_command_lists_builtins_json():
    out = subprocess.run([sys.executable, "-m", "buildingsketch", "plugins", "--json"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    names = {p["name"]: p for p in doc["plugins"]}
    for n in ("cuboid", "cylinder", "freeform", "gable", "hip", "shed", "pyramid", "cone", "dome", "stairs"):
        assert names[n]["provider"] == "buildingsketch"
        assert names[n]["version"]
    assert doc["errors"] == []


def test_registry_rejects_bad_names():
    reg = Registry([BlockType("Bad Name", "mass", toy_template, toy_generate)])
    assert len(reg) == 0 and isinstance(reg.errors[0], PluginError)
