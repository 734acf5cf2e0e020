"""Recordings: incremental writing, exact replay, truncated and garbage files, limits."""
from __future__ import annotations


import msgpack
import pytest

from buildingsketch.engine.input.synth import SessionScript
from buildingsketch.engine.io.recording import FORMAT, RecordingError, read_recording
from buildingsketch.engine.io.sketch import replay
from conftest import ToyRecognizer, square


def record(make_engine, path, n_blocks=2):
    sc = SessionScript()
    for i in range(n_blocks):
        sc.generate([square(cx=0.3 * i)], appearance={"floor_height": 3.0 + i})
    eng = make_engine()
    eng.start_recording(path)
    for f in sc.frames:
        eng.step(f)
    eng.stop_recording()
    return eng, sc


def test_replay_reproduces_digest(make_engine, toy_registry, tmp_path):
    path = tmp_path / "s.bsrec"
    eng, sc = record(make_engine, path)
    rec = read_recording(path)
    assert rec.warnings == []
    assert len(rec.frames) == len(sc.frames)
    assert rec.digest == eng.digest()
    r1 = replay(path, registry=toy_registry, recognizer=ToyRecognizer())
    r2 = replay(path, registry=toy_registry, recognizer=ToyRecognizer())
    try:
        assert r1.engine.digest() == r2.engine.digest() == rec.digest
        assert len(r1.engine.blocks()) == 2
        assert r1.warnings == []
        assert rec.header["plugins"] == {"toybox": "tests 1", "toyboom": "tests 1"}
        assert rec.header["config"]["tick_hz"] == 90.0
    finally:
        r1.engine.close()
        r2.engine.close()


def test_recording_is_flushed_while_running(make_engine, tmp_path):
    path = tmp_path / "live.bsrec"
    sc = SessionScript().generate([square()])
    sc.idle(200)
    eng = make_engine()
    eng.start_recording(path)
    for f in sc.frames:
        eng.step(f)
    # not closed: what a crash would leave on disk is readable up to the last flush
    rec = read_recording(path)
    assert len(rec.frames) >= len(sc.frames) - 90
    assert any("truncated" in w for w in rec.warnings)
    eng.stop_recording()


def test_truncated_file_replays_whole_frames(make_engine, toy_registry, tmp_path):
    path = tmp_path / "s.bsrec"
    record(make_engine, path)
    data = path.read_bytes()
    cut = tmp_path / "cut.bsrec"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    rec = read_recording(cut)
    assert 0 < len(rec.frames)
    assert any("truncated" in w for w in rec.warnings)
    res = replay(cut, registry=toy_registry, recognizer=ToyRecognizer())
    try:
        assert any("truncated" in w for w in res.warnings)
        assert len(res.engine.blocks()) >= 1
    finally:
        res.engine.close()


@pytest.mark.parametrize("content, message", [
    (b"", "not a buildingsketch recording"),
    (b"\x00\x01garbage" * 100, "not a buildingsketch recording"),
    (msgpack.packb({"format": "something-else"}), "not a buildingsketch recording"),
    (msgpack.packb({"format": FORMAT, "version": [2, 0], "header": {}}), "newer"),
    (msgpack.packb({"format": FORMAT, "version": "1", "header": {}}), "format version"),
    (msgpack.packb([1, 2, 3]), "not a buildingsketch recording"),
])
def test_bad_files_are_refused_with_one_line(tmp_path, content, message):
    p = tmp_path / "bad.bsrec"
    p.write_bytes(content)
    with pytest.raises(RecordingError) as ei:
        read_recording(p)
    assert message in str(ei.value)
    assert "\n" not in str(ei.value)


def test_garbage_after_header_stops_with_warning(make_engine, tmp_path):
    path = tmp_path / "s.bsrec"
    record(make_engine, path, n_blocks=1)
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 20] = b"\xc1" * 20  # 0xc1 is never valid msgpack
    path.write_bytes(bytes(data))
    rec = read_recording(path)
    assert rec.warnings
    assert len(rec.frames) > 0


def test_ext_types_and_oversize_are_not_built(tmp_path):
    p = tmp_path / "ext.bsrec"
    hdr = msgpack.packb({"format": FORMAT, "version": [1, 0], "header": {}})
    p.write_bytes(hdr + msgpack.packb(["F", msgpack.ExtType(42, b"x" * 10)]))
    rec = read_recording(p)
    assert rec.frames == [] and rec.warnings
    big = tmp_path / "big.bsrec"
    big.write_bytes(b"\0" * 2048)
    with pytest.raises(RecordingError):
        read_recording(big, max_bytes=1024)


def test_missing_file_error(tmp_path):
    with pytest.raises(RecordingError) as ei:
        read_recording(tmp_path / "nope.bsrec")
    assert "nope.bsrec" in str(ei.value)


def test_replay_streams_frames_into_the_engine_as_they_are_read(make_engine, toy_registry, tmp_path, monkeypatch):
    from buildingsketch.engine.io import sketch as runner
    from buildingsketch.engine.world import Engine

    path = tmp_path / "s.bsrec"
    _, sc = record(make_engine, path, n_blocks=1)
    streams, read_at_step = [], []
    real_open, real_step = runner.open_recording, Engine.step

    def spy_open(p, *a, **kw):
        streams.append(real_open(p, *a, **kw))
        return streams[-1]

    def spy_step(self, frame):
        read_at_step.append(streams[-1].count)  # frames the reader had produced when this one ran
        return real_step(self, frame)

    monkeypatch.setattr(runner, "open_recording", spy_open)
    monkeypatch.setattr(runner, "read_recording", None, raising=False)  # replay must not load it whole
    monkeypatch.setattr(Engine, "step", spy_step)
    res = replay(path, registry=toy_registry, recognizer=ToyRecognizer())
    try:
        assert read_at_step == list(range(1, len(sc.frames) + 1))  # one frame read per step, never ahead
        assert res.warnings == [] and res.recorded_digest == res.engine.digest()
    finally:
        res.engine.close()


def test_truncated_stream_warnings_are_complete_after_the_replay(make_engine, toy_registry, tmp_path):
    path = tmp_path / "s.bsrec"
    record(make_engine, path, n_blocks=1)
    data = path.read_bytes()
    cut = tmp_path / "cut.bsrec"
    cut.write_bytes(data[: len(data) - 7])  # the footer and part of the last frame gone
    whole = read_recording(cut)
    res = replay(cut, registry=toy_registry, recognizer=ToyRecognizer())
    try:
        assert res.engine.session.frame_index + 1 == len(whole.frames)
        assert res.warnings[:len(whole.warnings)] == whole.warnings
        assert any("file ends inside a record" in w for w in res.warnings)
        assert any(f"replaying its {len(whole.frames)} whole frames" in w for w in res.warnings)
    finally:
        res.engine.close()


def test_handframe_replay_checks_the_whole_file_then_streams_it(make_engine, toy_registry, tmp_path, monkeypatch):
    import json

    from buildingsketch.engine.io import sketch as runner
    from buildingsketch.engine.input.handframes import InputFileError
    from buildingsketch.engine.world import Engine

    sc = SessionScript().generate([square()])
    path = tmp_path / "h.jsonl"
    path.write_text("".join(json.dumps(f.to_record()) + "\n" for f in sc.frames))
    passes, read_at_step = [], []
    real_read, real_step = runner.read_handframes, Engine.step

    def spy_read(p):
        passes.append(0)
        for f in real_read(p):
            passes[-1] += 1
            yield f

    def spy_step(self, frame):
        read_at_step.append(passes[-1])
        return real_step(self, frame)

    monkeypatch.setattr(runner, "read_handframes", spy_read)
    monkeypatch.setattr(Engine, "step", spy_step)
    res = replay(path, registry=toy_registry, recognizer=ToyRecognizer())
    try:
        assert len(passes) == 2 and passes[0] == len(sc.frames)  # checked whole, before any step
        assert read_at_step == list(range(1, len(sc.frames) + 1))  # then one frame read per step
        assert len(res.engine.blocks()) == 1
    finally:
        res.engine.close()
    # a bad last line is an error before the engine has run anything
    with path.open("a") as f:
        f.write('{"t": "late"}\n')
    read_at_step.clear()
    with pytest.raises(InputFileError) as ei:
        replay(path, registry=toy_registry, recognizer=ToyRecognizer())
    assert f":{len(sc.frames) + 1}: t: expected float, got str" in str(ei.value) and read_at_step == []
