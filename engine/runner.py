"""Headless runs: replay a recording or hand-frame file, build a model from a sketch file."""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import numpy as np

from buildingsketch.engine.atomic import checked_size
from buildingsketch.engine.config import Config
from buildingsketch.engine.input.frames import InputFrame
from buildingsketch.engine.input.handframes import InputFileError, read_handframes
from buildingsketch.engine.recording import read_recording
from buildingsketch.engine.world import Engine

MAX_SKETCH_FILE = 64 << 20


@dataclass
class RunResult:
    engine: Engine
    warnings: list[str] = field(default_factory=list)
    recorded_digest: str | None = None
    recorded_blocks: int | None = None  # blocks the recording's footer says it built

    def failures(self, expect_digest: bool = False) -> list[str]:
        """Why this run did not do what it should, one line each (empty when it did)."""
        out = []
        errs = self.engine.session.plugin_errors
        if errs:
            out.append(f"{len(errs)} generator error(s), first: {errs[0]}")
        built = len(self.engine.blocks())
        if self.recorded_blocks is not None and built < self.recorded_blocks:
            out.append(f"built {built} of the {self.recorded_blocks} blocks the recording says it should")
        if expect_digest and self.recorded_digest and self.recorded_digest != self.engine.digest():
            out.append(f"digest {self.engine.digest()[:16]}... differs from the recorded {self.recorded_digest[:16]}...")
        return out


def replay(path, config: Config | None = None, registry=None, recognizer=None) -> RunResult:
    """Re-run every system on a recording's (or .jsonl file's) frames."""
    path = os.fspath(path)
    if path.endswith(".jsonl"):
        frames = list(read_handframes(path))
        if not frames:
            raise InputFileError(f"{path}: no frames")
        eng = Engine(config or Config(), registry=registry, recognizer=recognizer)
        eng.run(frames)
        return RunResult(eng)
    rec = read_recording(path)
    cfg = config or Config.from_dict(rec.header.get("config"))
    eng = Engine(cfg, registry=registry, recognizer=recognizer)
    warnings = list(rec.warnings)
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
    eng.run(rec.frames)
    blocks = (rec.footer or {}).get("blocks")
    return RunResult(eng, warnings, rec.digest, blocks if isinstance(blocks, int) and not isinstance(blocks, bool) else None)


def _parse_sketch(path: str) -> list[dict]:
    checked_size(path, MAX_SKETCH_FILE, "sketch files", InputFileError)
    try:
        with open(path, "rb") as f:
            doc = json.loads(f.read())
    except OSError as e:
        raise InputFileError(f"{path}: cannot read ({e.strerror})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputFileError(f"{path}: not JSON ({getattr(e, 'msg', e)})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("blocks"), list):
        raise InputFileError(f"{path}: expected an object with a 'blocks' list")
    entries = []
    for i, b in enumerate(doc["blocks"]):
        if not isinstance(b, dict) or not isinstance(b.get("strokes"), list) or not b["strokes"]:
            raise InputFileError(f"{path}: blocks[{i}] needs a non-empty 'strokes' list")
        strokes = []
        for j, st in enumerate(b["strokes"]):
            try:
                a = np.asarray(st, dtype=np.float64)
            except (TypeError, ValueError):
                raise InputFileError(f"{path}: blocks[{i}].strokes[{j}] is not a list of [x, y, z] points") from None
            if a.ndim != 2 or a.shape[1] != 3 or len(a) == 0:
                raise InputFileError(f"{path}: blocks[{i}].strokes[{j}] is not a list of [x, y, z] points")
            if not np.isfinite(a).all():
                raise InputFileError(f"{path}: blocks[{i}].strokes[{j}] has NaN or infinite coordinates")
            strokes.append(a.astype(np.float32))
        app = b.get("appearance")
        if app is not None and not isinstance(app, dict):
            raise InputFileError(f"{path}: blocks[{i}].appearance must be an object")
        entries.append({"strokes": strokes, "appearance": app})
    return entries


def sketch(path, config: Config | None = None, registry=None, recognizer=None) -> RunResult:
    """One Generate press per entry, through the same systems as the interactive path."""
    path = os.fspath(path)
    entries = _parse_sketch(path)
    eng = Engine(config or Config(), registry=registry, recognizer=recognizer)
    run_entries(eng, entries)
    return RunResult(eng)


def run_entries(eng: Engine, entries: list[dict]) -> None:
    from buildingsketch.engine.commands import DeleteStrokes

    dt = 1.0 / eng.config.tick_hz
    t = eng.session.frame.t if eng.session.frame is not None else 0.0
    for entry in entries:
        if eng.session.pending_strokes:  # a rejected entry's strokes must not leak into the next
            with eng.active():
                eng.commands.push(DeleteStrokes(list(eng.session.pending_strokes)))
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
    eng.finish()
