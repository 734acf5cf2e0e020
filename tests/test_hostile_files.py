"""Hostile input files through the command line: each gives exit status 2 and one line on stderr
naming the file and the problem, never a traceback (issue 8, "No traceback on any file")."""
from __future__ import annotations

import msgpack
import pytest

from buildingsketch.engine.cli import main
from buildingsketch.engine.io.recording import FORMAT as REC_FORMAT
from buildingsketch.engine.io.scene import FORMAT as SCENE_FORMAT

DEEP = 200_000


def run_cli(capsys, *argv) -> str:
    rc = main(list(argv))
    out = capsys.readouterr()
    assert rc == 2, out.out + out.err
    assert out.err.count("\n") == 1 and out.err.startswith("buildingsketch: error: "), out.err
    assert "Traceback" not in out.err
    return out.err


def rec_bytes(header: dict, frames=({"t": 0.0, "hands": [], "press": None},), footer=None, version=(1, 0)) -> bytes:
    b = msgpack.packb({"format": REC_FORMAT, "version": list(version), "header": header})
    for f in frames:
        b += msgpack.packb(["F", f])
    if footer is not None:
        b += msgpack.packb(["E", footer])
    return b


# -- sketch .json ------------------------------------------------------------------------------
@pytest.mark.parametrize("doc, needle", [
    ("[" * DEEP + "]" * DEEP, "expected an object with a 'blocks' list"),
    ('{"blocks": ' + "[" * DEEP + "]" * DEEP + "}", "blocks[0]: expected object, got array"),
    ('{"blocks": [{"strokes": ' + "[" * DEEP + "]" * DEEP + "}]}", "blocks[0].strokes[0] is not a list of [x, y, z] points"),
    ('{"notes": ' + "[" * DEEP + "]" * DEEP + ', "blocks": []}', "nested too deeply"),
    ('{"blocks": [{"strokes": [[[0, 1, 1e999]]]}]}', "number out of range"),
    ('{"blocks": [{"strokes": [[[0, "1", 2]]]}]}', "blocks[0].strokes[0][0][1]: expected float, got str"),
    ('{"blocks": [{"strokes": [[[0, 0, 0]]], "appearance": {"floor_height": 99}}]}', "blocks[0].appearance.floor_height"),
    ('{"blocks": [{"strokes": [[[0, 0, 0]]], "appearance": {"wall": "lava"}}]}', "invalid enum value 'lava'"),
    ('{"blocks": [{"action": "teleport", "block": 1}]}', "blocks[0].action: invalid enum value 'teleport'"),
    ('{"blocks": [{"action": "move", "block": 1, "by": [0, 0]}]}', "blocks[0].by: expected array of length 3"),
    ('{"blocks": [{"action": "move", "block": 1}]}', "action 'move' needs 'by'"),
    ('{"blocks": [{"action": "move", "block": "1", "by": [0, 0, 0]}]}', "blocks[0].block: expected int | null, got str"),
    ('{"blocks": [{"action": "move", "block": 1.5, "by": [0, 0, 0]}]}', "blocks[0].block: expected int | null, got float"),
    ('{"blocks": [{"action": "move", "block": 0, "by": [0, 0, 0]}]}', "blocks[0].block: expected int >= 1"),
    ('{"blocks": [{"action": "rotate", "block": 1, "yaw_deg": 1e999}]}', "number out of range"),
    ('{"blocks": [{"action": "rotate", "block": 1, "yaw_deg": true}]}', "blocks[0].yaw_deg: expected float | null, got bool"),
    ('{"blocks": [{"action": "delete"}]}', "action 'delete' needs 'block'"),
    ('{"blocks": [{"action": "undo", "block": 1}]}', "'block' does not belong in action 'undo'"),
    ('{"blocks": [{"action": "appearance", "block": 1}]}', "action 'appearance' needs 'appearance'"),
    ('{"blocks": [{"strokes": [[[0, 0, 0]]], "by": [1, 0, 0]}]}', "'by' does not belong in a strokes entry"),
    ('{"blocks": [{"strokes": [[[0, 1, NaN]]]}]}', "NaN"),
    # a kilometre-long stroke would be resampled into terabytes by the stroke pipeline
    ('{"blocks": [{"strokes": [[[1e9, 0, 0], [-1e9, 0, 0]]]}]}', "blocks[0].strokes[0][0][0]: expected float <= 1000.0"),
    ('{"blocks": [{"action": "move", "block": 1, "by": [0, 5000, 0]}]}', "blocks[0].by[1]: expected float <= 1000.0"),
    ('{"blocks": [{"strokes": [' + ", ".join(["[" + ", ".join(["[0, 0, 0]"] * 60_000) + "]"] * 2) + "]}]}",
     "blocks[0] has 120000 points in its strokes; one Generate takes at most 100000"),
    ("\xff\xfe{", "not JSON"),
])
def test_hostile_sketch_files(tmp_path, capsys, doc, needle):
    p = tmp_path / "s.json"
    p.write_bytes(doc.encode("utf-8", "surrogateescape") if doc[0] != "\xff" else b"\xff\xfe{")
    err = run_cli(capsys, "sketch", str(p), "--out", str(tmp_path / "out"))
    assert str(p) in err and needle in err


# -- hand-frame .jsonl -------------------------------------------------------------------------
@pytest.mark.parametrize("line, needle", [
    ("[" * DEEP + "]" * DEEP, "nested too deeply"),
    ('{"t": 0.1, "hands": ' + "[" * DEEP + "]" * DEEP + "}", "nested too deeply"),
    ('{"t": 0.1, "hands": [], "x": ' + "{\"a\": " * 50_000 + "1" + "}" * 50_000 + "}", "nested too deeply"),
    ('{"t": "0.1", "hands": []}', ":1: t: expected float, got str"),
    ('{"t": 1e999, "hands": []}', ":1: t: expected float <= "),
    ('{"t": 0.1, "hands": [{"side": "right", "thumb_tip": [0, 0, "x"]}]}', "hands[0].thumb_tip[2]: expected float, got str"),
    ('{"t": 0.1, "hands": [{}, {}, {}, {}, {}]}', "hands: expected array of length <= 4"),
    ('{"t": 0.1, "hands": [], "controllers": [{"side": "left", "pose": [1, 2]}]}', "controllers[0].pose"),
    ('{"t": 0.1, "hands": [], "mouse": ["junk"]}', "mouse[0]: expected object, got str"),
    ('{"t": 0.1, "hands": [], "keys": [1]}', "keys[0]: expected str, got int"),
    ('{"t": 0.1, "hands": [], "appearance": {"floor_height": "tall"}}', "appearance.floor_height"),
    ('{"t": 0.1, "hands": [], "head": [0, 0, 0]}', "head: expected array of length 7"),
    ('{"t": ' + "1" * 5000 + "}", "not JSON"),
])
def test_hostile_handframe_files(tmp_path, capsys, line, needle):
    p = tmp_path / "h.jsonl"
    p.write_text(line + "\n")
    err = run_cli(capsys, "replay", str(p), "--out", str(tmp_path / "out"))
    assert str(p) in err and needle in err


def test_handframes_with_nan_joints_still_load(tmp_path):
    # trackers write NaN for lost joints; the input system treats them as dropouts
    from buildingsketch.engine.input.handframes import read_handframes

    p = tmp_path / "h.jsonl"
    p.write_text('{"t": 0.1, "hands": [{"side": "right", "thumb_tip": [NaN, 0, 0], "index_tip": [0, 0, 0]}]}\n')
    (f,) = read_handframes(p)
    assert f.hands[0].index_tip == (0.0, 0.0, 0.0)


# -- recordings .bsrec -------------------------------------------------------------------------
@pytest.mark.parametrize("header, needle", [
    ({"config": [1, 2]}, "header.config: expected object | null, got array"),
    ({"config": {"tick_hz": "fast"}}, "header.config.tick_hz: expected float, got str"),
    ({"config": {"tick_hz": 0}}, "header.config.tick_hz: expected float >= 1.0"),
    ({"config": {"tick_hz": float("nan")}}, "header.config.tick_hz"),
    ({"config": {"seed": -1}}, "header.config.seed: expected int >= 0"),
    ({"config": {"drawing_hand": "middle"}}, "header.config.drawing_hand: invalid enum value 'middle'"),
    ({"config": {"pinch": {"press_at": "x"}}}, "header.config.pinch.press_at: expected number, got str"),
    ({"config": {"pinch": {"controller_tip": ["a", 0, 0]}}}, "header.config.pinch.controller_tip[0]"),
    ({"config": {"pipeline": {"resample": [1]}}}, "header.config.pipeline.resample: expected number, got list"),
    ({"config": {"pinch": [1]}}, "header.config.pinch: expected object, got array"),
    ({"config": {"pipeline": {"resample": 1e-9}}}, "header.config.pipeline.resample: expected a number in [0.0001, 1.0]"),
    ({"config": {"pipeline": {"smooth_samples": 10 ** 9}}}, "header.config.pipeline.smooth_samples: expected a number in [1, 64]"),
    ({"plugins": ["cuboid"]}, "header.plugins: expected object | null, got array"),
    ({"plugins": {"cuboid": 3}}, "header.plugins[...]: expected str"),
    ({"models": {"recognizer": None}}, "header.models[...]: expected str, got null"),
])
def test_hostile_recording_headers(tmp_path, capsys, header, needle):
    p = tmp_path / "r.bsrec"
    p.write_bytes(rec_bytes(header))
    err = run_cli(capsys, "replay", str(p), "--out", str(tmp_path / "out"))
    assert str(p) in err and needle in err


@pytest.mark.parametrize("start, needle", [
    (b"", "not a buildingsketch recording"),
    (msgpack.packb([REC_FORMAT]), "not a buildingsketch recording"),
    (msgpack.packb({"format": REC_FORMAT, "version": [], "header": {}}), "no valid format version"),
    (msgpack.packb({"format": REC_FORMAT, "version": ["x", 0], "header": {}}), "no valid format version"),
    (msgpack.packb({"format": REC_FORMAT, "version": [9, 0], "header": {}}), "newer than this engine reads"),
    (msgpack.packb({"format": REC_FORMAT, "version": [1, 0], "header": [1]}), "header is missing"),
    (b"\x91" * DEEP, "not a buildingsketch recording"),  # 200,000 nested one-element arrays
])
def test_hostile_recording_starts(tmp_path, capsys, start, needle):
    p = tmp_path / "r.bsrec"
    p.write_bytes(start)
    err = run_cli(capsys, "replay", str(p), "--out", str(tmp_path / "out"))
    assert str(p) in err and needle in err


@pytest.mark.parametrize("tail, warning", [
    (msgpack.packb(["F", {"t": "soon"}]), "bad frame 1: t: expected float, got str; stopped there"),
    (msgpack.packb(["F", {"t": 1.0, "hands": "no"}]), "bad frame 1: hands: expected array | null, got str"),
    (b"\x92\xa1F" + b"\x91" * DEEP, "corrupt data"),
    (msgpack.packb(["E", {"frames": "one", "digest": 7}]), "footer is malformed"),
    (msgpack.packb(["X", 1]), "unexpected record after frame 1"),
])
def test_hostile_recording_tails_replay_what_is_whole_with_a_warning(tmp_path, tail, warning):
    from buildingsketch.engine.io.recording import read_recording

    p = tmp_path / "r.bsrec"
    p.write_bytes(rec_bytes({}) + tail)
    rec = read_recording(p)
    assert len(rec.frames) == 1
    assert any(warning in w for w in rec.warnings), rec.warnings
    assert all("\n" not in w for w in rec.warnings)


def test_a_recording_cannot_switch_strict_mode_on(tmp_path):
    from buildingsketch.engine.io.recording import read_recording

    p = tmp_path / "r.bsrec"
    p.write_bytes(rec_bytes({"config": {"strict": True, "tick_hz": 60}}, footer={"frames": 1, "digest": None}))
    rec = read_recording(p)
    assert rec.header["config"]["strict"] is False and rec.header["config"]["tick_hz"] == 60.0


# -- scenes .bsscene (read by `desktop --open` and `vr --open`) ----------------------------------
def _arr(dtype: str, shape: list, data: bytes) -> list:
    return [dtype, shape, data]


def scene_doc(**over) -> dict:
    import numpy as np

    v = np.zeros((3, 3), dtype="<f4")
    block = {"id": 7, "type": "cuboid", "alive": True, "params": {},
             "vertices": _arr("<f4", [3, 3], v.tobytes()), "faces": _arr("<i4", [1, 3], np.array([[0, 1, 2]], "<i4").tobytes()),
             "materials": _arr("|u1", [1], b"\x00"), "footprint": _arr("<f8", [0, 2], b""), "base_y": 0.0, "top_y": 0.1,
             "confidence": 0.9, "strokes": [], "appearance": {"floor_height": 3.0, "window": "rect", "wall": "brick"},
             "timings_ms": {}, "translation": [0.0, 0.0, 0.0], "yaw": 0.0, "parent": None, "tree": 7}
    doc = {"format": SCENE_FORMAT, "version": [1, 0], "config": {}, "appearance": {"floor_height": 3.0},
           "pending": [], "entry_counter": 1, "strokes": [], "blocks": [block], "rejected": []}
    for k, v in over.items():
        if k.startswith("block_"):
            block[k[6:]] = v
        else:
            doc[k] = v
    return doc


@pytest.mark.parametrize("over, needle", [
    ({"version": []}, "scene has no valid format version (got [])"),
    ({"version": ["x"]}, "scene has no valid format version (got ['x'])"),
    ({"version": ["x", 0]}, "scene has no valid format version"),
    ({"version": [2, 0]}, "scene format 2.0 is newer than this engine reads"),
    ({"config": [1]}, "config: expected object | null, got array"),
    ({"config": {"tick_hz": "fast"}}, "config.tick_hz: expected float, got str"),
    ({"blocks": "many"}, "blocks: expected array, got str"),
    ({"block_faces": _arr("<i4", [1, 3], b"\x00" * 8 + b"\x09\x00\x00\x00")}, "face indices outside its 3 vertices"),
    ({"block_faces": _arr("<i4", [1 << 31, 1 << 31, 1 << 31, 3], b"")}, "array size does not match its shape"),
    ({"block_faces": _arr("<f4", [1, 3], b"\x00" * 12)}, "expected integers"),
    ({"block_materials": _arr("|u1", [1], b"\x63")}, "material id outside"),
    ({"block_vertices": _arr("<f4", [1, 3], b"\x00\x00\xc0\x7f" * 3)}, "NaN or infinite values"),
    ({"block_vertices": _arr(">f4", [1, 3], b"\x00" * 12)}, "vertices"),
    ({"block_parent": 7}, "block 7: its parents form a cycle"),
    ({"block_parent": 99}, "block 7: parent 99 is not a block"),
    ({"block_appearance": {"roof": "thatch"}}, "unknown field"),
    ({"block_confidence": 5.0}, "blocks[0].confidence: expected float <= 1.0"),
    ({"strokes": [{"id": 1, "order": 1, "state": "drawing", "hand": "right", "closed": False, "points": _arr("<f4", [0, 3], b""),
                   "raw": _arr("<f4", [0, 3], b""), "times": _arr("<f8", [0], b"")}]}, "strokes[0].state: invalid enum value 'drawing'"),
    ({"strokes": [{"id": 1, "order": 1, "state": "done", "hand": "right", "closed": False, "points": _arr("<f4", [2, 3], b"\0" * 24),
                   "raw": _arr("<f4", [0, 3], b""), "times": _arr("<f8", [1], b"\0" * 8)}]}, "stroke 1: 2 points but 1 times"),
    ({"strokes": [{"id": 7, "order": 1, "state": "done", "hand": "right", "closed": False, "points": _arr("<f4", [0, 3], b""),
                   "raw": _arr("<f4", [0, 3], b""), "times": _arr("<f8", [0], b"")}]}, "two strokes or blocks share an id"),
])
def test_hostile_scene_files(tmp_path, capsys, over, needle):
    p = tmp_path / "x.bsscene"
    p.write_bytes(msgpack.packb(scene_doc(**over), use_bin_type=True))
    err = run_cli(capsys, "vr", "--open", str(p))  # the scene loads before any device is asked
    assert str(p) in err and needle in err


def test_the_scene_fixture_itself_loads(tmp_path, toy_registry):
    from buildingsketch.engine.io.scene import load_scene

    p = tmp_path / "x.bsscene"
    p.write_bytes(msgpack.packb(scene_doc(), use_bin_type=True))
    eng = load_scene(p, registry=toy_registry)
    try:
        assert [b.block_type for _, b in eng.blocks()] == ["cuboid"]
    finally:
        eng.close()


def test_deeply_nested_scene_is_one_line(tmp_path, capsys):
    p = tmp_path / "x.bsscene"
    p.write_bytes(b"\x91" * DEEP)
    err = run_cli(capsys, "vr", "--open", str(p))
    assert str(p) in err and "not a scene file" in err


def test_the_config_schema_covers_every_config_field():
    # a Config field the schema does not know would reach the engine unchecked from any file
    from dataclasses import fields

    from buildingsketch.engine.config import Config
    from buildingsketch.engine.io.schemas import ConfigSchema, validate_config

    assert {f.name for f in fields(Config)} <= set(ConfigSchema.__struct_fields__)
    assert Config.from_dict(validate_config(Config().to_dict())) == Config()  # defaults pass unchanged


@pytest.mark.parametrize("kind", ["directory", "fifo"])
@pytest.mark.parametrize("ext, argv", [(".bsrec", ["replay", "{}", "--out", "o"]), (".jsonl", ["replay", "{}", "--out", "o"]),
                                       (".json", ["sketch", "{}", "--out", "o"]), (".bsscene", ["vr", "--open", "{}"])])
def test_directories_and_fifos_are_refused(tmp_path, capsys, monkeypatch, kind, ext, argv):
    # a FIFO or a device would block or never end; a directory cannot be read
    import os

    p = tmp_path / f"x{ext}"
    os.mkdir(p) if kind == "directory" else os.mkfifo(p)
    monkeypatch.chdir(tmp_path)
    err = run_cli(capsys, *[str(p) if a == "{}" else a for a in argv])
    assert f"{p}: not a regular file" in err


def test_the_sketch_point_limit_is_the_recognizers():
    from buildingsketch.engine.recognition.features import MAX_POINTS
    from buildingsketch.engine.io.schemas import MAX_ENTRY_POINTS

    assert MAX_ENTRY_POINTS == MAX_POINTS


def test_the_appearance_schema_offers_what_the_generators_draw():
    import typing

    from buildingsketch.engine.geometry.facade import WINDOWS
    from buildingsketch.engine.palette import WALL_LOOKS
    from buildingsketch.engine.io.schemas import WALLS
    from buildingsketch.engine.io.schemas import WINDOWS as SCHEMA_WINDOWS

    assert typing.get_args(SCHEMA_WINDOWS) == tuple(WINDOWS) and typing.get_args(WALLS) == tuple(WALL_LOOKS)
