"""Fuzzing every reader of untrusted files (hypothesis; bounded and derandomized, so the suite
stays fast and deterministic): random bytes, mutated valid files, deeply nested values and a
wrong-typed value in any field. Each file must either load or raise the reader's own error
class with a one-line message naming the file; no other exception may escape. Loaded
recordings are also replayed, so what passes the reader cannot crash the engine either."""
from __future__ import annotations

import copy
import json

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from buildingsketch.engine.config import Config
from buildingsketch.engine.input.frames import Hand, InputFrame
from buildingsketch.engine.input.handframes import InputFileError, read_handframes
from buildingsketch.engine.io.recording import FORMAT as REC_FORMAT
from buildingsketch.engine.io.recording import RecordingError, read_recording
from buildingsketch.engine.io.sketch import _parse_sketch
from buildingsketch.engine.io.scene import SceneError, load_scene, scene_bytes
from buildingsketch.engine.world import Engine
from conftest import ToyRecognizer, square

FUZZ = settings(max_examples=120, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
DEEP = "@@DEEP@@"  # stands for a value nested thousands of levels deep, spliced into the bytes

leaves = (st.none() | st.booleans() | st.integers(-(2 ** 70), 2 ** 70) | st.floats() | st.text(max_size=8)
          | st.just(DEEP))
json_values = st.recursive(leaves, lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=4), c, max_size=3),
                           max_leaves=8)
msgpack_leaves = (st.none() | st.booleans() | st.integers(-(2 ** 63), 2 ** 64 - 1) | st.floats() | st.text(max_size=8)
                  | st.binary(max_size=8) | st.just(DEEP))  # msgpack has no integers beyond 64 bits
msgpack_values = st.recursive(msgpack_leaves,
                              lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=4), c, max_size=3),
                              max_leaves=8)
depths = st.integers(100, 50_000)
mutations = st.lists(st.tuples(st.sampled_from(["flip", "insert", "delete", "cut"]), st.integers(0, 1 << 30),
                               st.integers(0, 255)), min_size=1, max_size=6)


def mutate(data: bytes, ops) -> bytes:
    b = bytearray(data)
    for op, pos, byte in ops:
        if not b:
            break
        i = pos % len(b)
        if op == "flip":
            b[i] ^= byte or 1
        elif op == "insert":
            b.insert(i, byte)
        elif op == "delete":
            del b[i]
        else:
            del b[i:]
    return bytes(b)


def paths(obj, prefix=()):
    """Every place in a nested document: (key, key, ...) tuples, inner nodes included."""
    out = [prefix] if prefix else []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out += paths(v, prefix + (i,))
    return out


def replaced(doc, path, value):
    doc = copy.deepcopy(doc)
    node = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return doc


def deep_json(text: str, depth: int) -> str:
    return text.replace(json.dumps(DEEP), "[" * depth + "]" * depth)


def deep_msgpack(data: bytes, depth: int) -> bytes:
    return data.replace(msgpack.packb(DEEP), b"\x91" * depth + b"\xc0")


def one_line(err: Exception, path) -> None:
    msg = str(err)
    assert "\n" not in msg and msg.startswith(str(path)), msg


# -- valid files to start from -----------------------------------------------------------------
def frames() -> list[InputFrame]:
    pts = square()
    out = []
    for i, p in enumerate(pts[:6]):
        out.append(InputFrame(t=0.1 + i / 90, hands=[Hand("right", True, tuple(map(float, p)), tuple(map(float, p + 0.01)),
                                                          (0.0, 0.2, 0.0), 0.9, {"wrist": (0.0, 0.1, 0.0)})],
                              press="generate" if i == 5 else None, head=(0, 1.6, 0, 0, 0, 0, 1),
                              controllers=[{"side": "left", "pose": [0, 1, 0, 0, 0, 0, 1], "trigger": 0.2,
                                            "buttons": ["grip"]}],
                              mouse=[{"type": "move", "x": 1.0, "y": 2.0}], keys=["m"],
                              appearance={"window": "arched"} if i == 2 else None))
    return out


FRAME_RECORDS = [f.to_record() for f in frames()]
JSONL = "".join(json.dumps(r) + "\n" for r in FRAME_RECORDS)
SKETCH = {"blocks": [{"strokes": [square().tolist(), [[0.0, 0.3, 0.0], [0.0, 0.1, 0.0]]],
                      "appearance": {"floor_height": 3.0, "window": "rect", "wall": "brick"}},
                     {"action": "move", "block": 1, "by": [0.1, 0.0, 0.0]},
                     {"action": "rotate", "block": 1, "yaw_deg": 15},
                     {"action": "appearance", "block": 1, "appearance": {"window": "arched"}},
                     {"action": "delete", "block": 1}, {"action": "undo"}, {"action": "redo"}]}
REC_START = {"format": REC_FORMAT, "version": [1, 0],
             "header": {"engine": "0.1.0", "plugins": {"toybox": "tests 1"}, "models": {"toy": "0"},
                        "config": Config().to_dict(), "seed": 0}}
REC_RECORDS = [REC_START] + [["F", r] for r in FRAME_RECORDS] + [["E", {"frames": len(FRAME_RECORDS), "digest": "ab"}]]


def rec_bytes(records) -> bytes:
    return b"".join(msgpack.packb(r, use_bin_type=True) for r in records)


@pytest.fixture(scope="module")
def scene_doc(request):
    from buildingsketch.engine.input.synth import SessionScript
    from buildingsketch.engine.plugin_api import BlockType, Registry

    from conftest import toy_generate, toy_template

    reg = Registry([BlockType("toybox", "mass", toy_template, toy_generate, provider="tests", version="1")])
    eng = Engine(Config(), registry=reg, recognizer=ToyRecognizer())
    eng.run(SessionScript().generate([square()]).frames)
    doc = msgpack.unpackb(scene_bytes(eng), raw=False)
    eng.close()
    assert doc["blocks"] and doc["strokes"]
    return reg, doc


# -- hand frames ---------------------------------------------------------------------------------
def load_handframes(path, data: bytes) -> None:
    path.write_bytes(data)
    try:
        list(read_handframes(path))
    except InputFileError as e:
        one_line(e, path)


@FUZZ
@given(data=st.binary(max_size=600))
def test_handframes_random_bytes(tmp_path, data):
    load_handframes(tmp_path / "h.jsonl", data)


@FUZZ
@given(ops=mutations)
def test_handframes_mutated(tmp_path, ops):
    load_handframes(tmp_path / "h.jsonl", mutate(JSONL.encode(), ops))


@FUZZ
@given(where=st.integers(0, 1 << 30), value=json_values, depth=depths)
def test_handframes_wrong_types(tmp_path, where, value, depth):
    ps = paths(FRAME_RECORDS)
    doc = replaced(FRAME_RECORDS, ps[where % len(ps)], value)
    text = "".join(json.dumps(r) + "\n" for r in doc) if isinstance(doc, list) else json.dumps(doc)
    load_handframes(tmp_path / "h.jsonl", deep_json(text, depth).encode())


# -- sketch files --------------------------------------------------------------------------------
def load_sketch(path, data: bytes) -> None:
    path.write_bytes(data)
    try:
        _parse_sketch(str(path))
    except InputFileError as e:
        one_line(e, path)


@FUZZ
@given(data=st.binary(max_size=600))
def test_sketch_random_bytes(tmp_path, data):
    load_sketch(tmp_path / "s.json", data)


@FUZZ
@given(ops=mutations)
def test_sketch_mutated(tmp_path, ops):
    load_sketch(tmp_path / "s.json", mutate(json.dumps(SKETCH).encode(), ops))


@FUZZ
@given(where=st.integers(0, 1 << 30), value=json_values, depth=depths)
def test_sketch_wrong_types(tmp_path, where, value, depth):
    ps = paths(SKETCH)
    doc = replaced(SKETCH, ps[where % len(ps)], value)
    load_sketch(tmp_path / "s.json", deep_json(json.dumps(doc), depth).encode())


def test_the_valid_sketch_loads_with_its_actions(tmp_path):
    p = tmp_path / "s.json"
    p.write_text(json.dumps(SKETCH))
    entries = _parse_sketch(str(p))
    assert [e.get("action") for e in entries] == [None, "move", "rotate", "appearance", "delete", "undo", "redo"]
    assert entries[0]["strokes"][0].dtype == np.float32 and entries[1] == {"action": "move", "block": 1, "by": [0.1, 0.0, 0.0]}
    assert entries[3]["appearance"] == {"window": "arched"}


# -- recordings ----------------------------------------------------------------------------------
def load_recording(path, data: bytes, replay_it: bool = False) -> None:
    path.write_bytes(data)
    try:
        rec = read_recording(path)
    except RecordingError as e:
        one_line(e, path)
        return
    assert all("\n" not in w for w in rec.warnings)
    if replay_it and rec.frames:
        # what the reader lets through must not crash the engine (non-strict, as the CLI runs)
        eng = Engine(Config.from_dict({**rec.header["config"], "generation_worker": False}),
                     registry=FUZZ_REGISTRY, recognizer=ToyRecognizer())
        try:
            eng.run(rec.frames)
            eng.digest()
        finally:
            eng.close()
        assert not eng.errors, eng.errors


def _registry():
    from buildingsketch.engine.plugin_api import BlockType, Registry

    from conftest import toy_generate, toy_template

    return Registry([BlockType("toybox", "mass", toy_template, toy_generate, provider="tests", version="1")])


FUZZ_REGISTRY = _registry()


@FUZZ
@given(data=st.binary(max_size=600))
def test_recording_random_bytes(tmp_path, data):
    load_recording(tmp_path / "r.bsrec", data)


@FUZZ
@given(ops=mutations)
def test_recording_mutated(tmp_path, ops):
    load_recording(tmp_path / "r.bsrec", mutate(rec_bytes(REC_RECORDS), ops))


@settings(FUZZ, max_examples=60)
@given(where=st.integers(0, 1 << 30), value=msgpack_values, depth=depths)
def test_recording_wrong_types_and_replay(tmp_path, where, value, depth):
    ps = paths(REC_RECORDS)
    doc = replaced(REC_RECORDS, ps[where % len(ps)], value)
    load_recording(tmp_path / "r.bsrec", deep_msgpack(rec_bytes(doc), depth), replay_it=True)


# -- scenes --------------------------------------------------------------------------------------
def load(path, data: bytes, registry) -> None:
    path.write_bytes(data)
    try:
        eng = load_scene(path, registry=registry, recognizer=ToyRecognizer())
    except SceneError as e:
        one_line(e, path)
        return
    try:
        eng.digest()
    finally:
        eng.close()


@FUZZ
@given(data=st.binary(max_size=600))
def test_scene_random_bytes(tmp_path, scene_doc, data):
    load(tmp_path / "x.bsscene", data, scene_doc[0])


@settings(FUZZ, max_examples=80)
@given(ops=mutations)
def test_scene_mutated(tmp_path, scene_doc, ops):
    reg, doc = scene_doc
    load(tmp_path / "x.bsscene", mutate(msgpack.packb(doc, use_bin_type=True), ops), reg)


@settings(FUZZ, max_examples=80)
@given(where=st.integers(0, 1 << 30), value=msgpack_values, depth=depths)
def test_scene_wrong_types(tmp_path, scene_doc, where, value, depth):
    reg, doc = scene_doc
    ps = paths(doc)
    bad = replaced(doc, ps[where % len(ps)], value)
    load(tmp_path / "x.bsscene", deep_msgpack(msgpack.packb(bad, use_bin_type=True), depth), reg)


# any sequence of well-formed entries must run: actions on blocks that were never made, were
# deleted, or are undone are that entry's rejection, never a crash
entry_strategy = st.one_of(
    st.builds(lambda cx, cz: {"strokes": [square(cx=cx, cz=cz).tolist()]}, st.sampled_from([0.0, 0.3]), st.sampled_from([0.0, 0.3])),
    st.builds(lambda b, by: {"action": "move", "block": b, "by": by}, st.integers(1, 6),
              st.sampled_from([[0.1, 0.0, 0.0], [0.0, -5.0, 0.0], [0.0, 0.0, 999.0]])),
    st.builds(lambda b, y: {"action": "rotate", "block": b, "yaw_deg": y}, st.integers(1, 6), st.sampled_from([15.0, -720.0, 1e8])),
    st.builds(lambda b: {"action": "delete", "block": b}, st.integers(1, 6)),
    st.builds(lambda b, w: {"action": "appearance", "block": b, "appearance": {"window": w}}, st.integers(1, 6),
              st.sampled_from(["arched", "none"])),
    st.sampled_from([{"action": "undo"}, {"action": "redo"}]))


@settings(FUZZ, max_examples=25)
@given(blocks=st.lists(entry_strategy, min_size=1, max_size=6))
def test_sketch_action_sequences_run(tmp_path, blocks):
    from buildingsketch.engine.io.sketch import run_entries

    p = tmp_path / "s.json"
    p.write_text(json.dumps({"blocks": blocks}))
    eng = Engine(Config(generation_worker=False), registry=FUZZ_REGISTRY, recognizer=ToyRecognizer())
    try:
        run_entries(eng, _parse_sketch(str(p)))
        eng.digest()
        assert not eng.errors, eng.errors
        assert all(r.entry <= len(blocks) for r in eng.session.rejected)
    finally:
        eng.close()
