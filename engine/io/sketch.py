"""Headless runs: replay a recording or hand-frame file, build a model from a sketch file."""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field

import msgspec
import numpy as np

from buildingsketch.engine.io import schemas
from buildingsketch.engine.io.atomic import checked_size
from buildingsketch.engine.config import Config
from buildingsketch.engine.input.frames import InputFrame
from buildingsketch.engine.input.handframes import InputFileError, read_handframes
from buildingsketch.engine.io.recording import open_recording
from buildingsketch.components import Primitive
from buildingsketch.engine.world import Engine, library_versions

MAX_SKETCH_FILE = 64 << 20


@dataclass
class RunResult:
    engine: Engine
    warnings: list[str] = field(default_factory=list)
    recorded_digest: str | None = None
    recorded_blocks: int | None = None  # blocks the recording's footer says it built
    same_libraries: bool = True  # the libraries that shape results are the recorded versions

    def failures(self, expect_digest: bool = False) -> list[str]:
        """Why this run did not do what it should, one line each (empty when it did)."""
        out = []
        errs = self.engine.session.plugin_errors
        if errs:
            out.append(f"{len(errs)} generator error(s), first: {errs[0]}")
        built = len(self.engine.blocks())
        if self.recorded_blocks is not None and built < self.recorded_blocks:
            out.append(f"built {built} of the {self.recorded_blocks} blocks the recording says it should")
        if expect_digest and self.same_libraries and self.recorded_digest:
            now = self.engine.digest()
            if now != self.recorded_digest:
                out.append(f"digest {now[:16]}... differs from the recorded {self.recorded_digest[:16]}...")
        return out


def replay(path, config: Config | None = None, registry=None, recognizer=None) -> RunResult:
    """Re-run every system on a recording's (or .jsonl file's) frames."""
    path = os.fspath(path)
    if path.endswith(".jsonl"):
        # a bad line is an error, not a warning: the whole file is checked first, then streamed
        # into the engine frame by frame (reading twice costs less than holding every frame)
        if not sum(1 for _ in read_handframes(path)):
            raise InputFileError(f"{path}: no frames")
        eng = Engine(config or Config(), registry=registry, recognizer=recognizer)
        try:
            eng.run(read_handframes(path))
        except InputFileError:  # the file changed between the two reads
            eng.close()
            raise
        return RunResult(eng)
    # frames are streamed into the engine as they are read; the reader's warnings (a truncated
    # tail, a bad frame) are complete once they run out, and come first as before
    rec = open_recording(path)
    with rec:
        cfg = config or Config.from_dict(rec.header.get("config"))
        eng = Engine(cfg, registry=registry, recognizer=recognizer)
        warnings = []
        want_plugins = rec.header.get("plugins") or {}
        have = eng.registry.versions()
        for name, ver in sorted(want_plugins.items()):
            if have.get(name) != ver:
                warnings.append(f"recorded with plug-in {name} {ver}, replaying with {have.get(name, 'none')}")
        want_models = rec.header.get("models") or {}
        if want_models and "error" not in want_models:
            try:
                have_models = eng.recognizer.model_hashes()
            except Exception as e:
                have_models = {"error": str(e)}
            for name, h in sorted(want_models.items()):
                if have_models.get(name) != h:
                    warnings.append(f"recorded with model {name} {str(h)[:12]}, replaying with "
                                    f"{str(have_models.get(name, 'none'))[:12]}: results may differ")
        libs_same = True
        want_libs = rec.header.get("libraries")
        if isinstance(want_libs, dict):
            have_libs = library_versions()
            for name, ver in sorted(want_libs.items()):
                if have_libs.get(name) != ver:
                    libs_same = False
                    warnings.append(f"recorded with {name} {ver}, replaying with {have_libs.get(name, 'none')}: "
                                    f"geometry and digest may differ")
        eng.run(rec.frames())
    warnings = rec.warnings + warnings
    blocks = (rec.footer or {}).get("blocks")
    return RunResult(eng, warnings, rec.digest, blocks if isinstance(blocks, int) and not isinstance(blocks, bool) else None,
                     libs_same)


def _parse_sketch(path: str) -> list[dict]:
    """The entries of a sketch file (interfaces.md), checked against schemas.SketchDoc: a strokes
    entry -> {"strokes": [float32 (N, 3)], "appearance": dict | None}; an action entry ->
    {"action": name, and its "block", "by", "yaw_deg" or "appearance"}."""
    checked_size(path, MAX_SKETCH_FILE, "sketch files", InputFileError)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise InputFileError(f"{path}: cannot read ({e.strerror})") from None
    try:
        doc = schemas.SKETCH_DECODER.decode(data)
    except RecursionError:
        raise InputFileError(f"{path}: {schemas.NESTED}") from None
    except msgspec.ValidationError as e:
        if " - at " not in str(e) or str(e).endswith("- at `$.blocks`"):  # the document's own shape
            raise InputFileError(f"{path}: expected an object with a 'blocks' list") from None
        why = schemas.problem(e)
        m = re.match(r"(blocks\[\d+\]\.strokes\[\d+\])\S*: (.*)", why)
        if m:  # the same wording for any flaw inside one stroke
            why = f"{m.group(1)} is not a list of [x, y, z] points ({why})"
        raise InputFileError(f"{path}: {why}") from None
    except msgspec.DecodeError as e:
        raise InputFileError(f"{path}: not JSON ({_json_problem(data, str(e))})") from None
    entries = []
    for i, b in enumerate(doc.blocks):
        why = schemas.sketch_entry_problem(i, b)
        if why:
            raise InputFileError(f"{path}: {why}")
        app = msgspec.to_builtins(b.appearance) if b.appearance is not None else None
        if b.action is None:
            entries.append({"strokes": [np.asarray(st, dtype=np.float32) for st in b.strokes], "appearance": app})
            continue
        entry: dict = {"action": b.action}
        for k, v in (("block", b.block), ("by", b.by), ("yaw_deg", b.yaw_deg), ("appearance", app)):
            if v is not None:
                entry[k] = list(v) if k == "by" else v
        entries.append(entry)
    return entries


def _json_problem(data: bytes, msg: str) -> str:
    """msgspec's "JSON is malformed: invalid character (byte 29)", saying NaN where it is one
    (Python writes NaN into JSON; JSON has none)."""
    m = re.search(r"\(byte (\d+)\)", msg)
    if m:
        at = data[int(m.group(1)):int(m.group(1)) + 9]
        if at.startswith((b"NaN", b"Infinity", b"-Infinity")):
            return f"NaN or infinite number at byte {m.group(1)}; coordinates must be finite"
    return msg


def sketch(path, config: Config | None = None, registry=None, recognizer=None) -> RunResult:
    """One Generate press per entry, through the same systems as the interactive path."""
    path = os.fspath(path)
    entries = _parse_sketch(path)
    eng = Engine(config or Config(), registry=registry, recognizer=recognizer)
    run_entries(eng, entries)
    return RunResult(eng)


def run_entries(eng: Engine, entries: list[dict]) -> None:
    """Each strokes entry is one Generate press; each action entry acts on the block made by the
    entry it names (counted from 1), through the widgets' and panels' paths (engine/actions.py).
    For a script, the press number is the entry number, so `entry` in report.json and in
    rejections is the entry's position in the file."""
    from buildingsketch.engine.commands import DeleteStrokes

    dt = 1.0 / eng.config.tick_hz
    t = eng.session.frame.t if eng.session.frame is not None else 0.0
    made: dict[int, int] = {}  # entry number -> block entity
    for pos, entry in enumerate(entries, start=1):
        if "action" in entry:  # (an undone block's strokes stay pending: redo needs its stack)
            t = _run_action(eng, pos, entry, made, t, dt)
            continue
        if eng.session.pending_strokes:  # a rejected entry's strokes must not leak into the next
            with eng.active():
                eng.commands.push(DeleteStrokes(list(eng.session.pending_strokes)))
        eng.session.entry_counter = pos - 1  # the recognition system counts this press as `pos`
        known = len(eng.session.blocks)
        for st in entry["strokes"]:
            times = t + dt * np.arange(len(st))
            eng.session.injected.append((np.asarray(st, dtype=np.float32), times))
            t = float(times[-1]) + dt
        t += dt
        eng.step(InputFrame(t=t, appearance=entry.get("appearance")))
        t += dt
        eng.step(InputFrame(t=t, press="generate"))
        # let the block land (generation_latency_frames later) before the next entry is drawn,
        # so it can rest on this one
        while eng.session.in_flight or eng.session.generate_requests:
            t += dt
            eng.step(InputFrame(t=t))
        for e in eng.session.blocks[known:]:  # this entry's block, if it made one
            made[pos] = e
    eng.finish()


def _run_action(eng: Engine, pos: int, entry: dict, made: dict[int, int], t: float, dt: float) -> float:
    """One action entry; a block that does not exist (never made, rejected, or deleted) is a
    rejection of this entry, not a crash."""
    from buildingsketch.components import Rejection
    from buildingsketch.engine import actions

    kind = entry["action"]
    press = None
    if kind in ("undo", "redo"):
        press = kind
    else:
        n = entry.get("block")
        e = made.get(n)
        if e is None or not eng.component(e, Primitive).alive:
            why = "was deleted" if e is not None else "made no block"
            reason = f"{kind}: entry {n} {why}"
            eng.reject(Rejection(pos, reason, (), "action"), f"entry {pos}: {reason}")
            return t
        if kind == "move":
            actions.move_block(eng, e, by=entry.get("by", (0.0, 0.0, 0.0)))
        elif kind == "rotate":  # degrees, counter-clockwise seen from above (Transform.yaw)
            actions.move_block(eng, e, yaw=float(np.radians(entry.get("yaw_deg", 0.0))))
        elif kind == "delete":
            actions.delete_block(eng, e)
        elif kind == "appearance":
            actions.restyle_block(eng, e, entry.get("appearance") or {}, entry=pos)
    for _ in range(2):  # the press, then a frame for the systems to settle and update the trees
        t += dt
        eng.step(InputFrame(t=t, press=press))
        press = None
    return t
