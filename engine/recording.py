"""Session recordings (`.bsrec`): a msgpack stream, written incrementally. Format: docs/recording-format.md.

    {"format": "buildingsketch-recording", "version": [1, 0], "header": {...}}
    ["F", frame]        one per input frame (InputFrame.to_record())
    ...
    ["E", {"frames": n, "digest": "..."}]   footer, written on a clean close

The writer flushes at least once a second, so a crash loses at most the last second. A file
without a footer is a truncated recording: it replays up to its last whole frame, with a warning.
Reading has size limits and only ever builds plain msgpack types (no ext types, no objects).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Any, Iterator

import msgpack

from buildingsketch.engine.atomic import checked_size
from buildingsketch.engine.input.frames import FrameError, InputFrame

FORMAT = "buildingsketch-recording"
VERSION = (1, 0)
MAX_OBJECT = 4 << 20  # no single record is larger than 4 MiB
FLUSH_SECONDS = 1.0
FLUSH_FRAMES = 90


class RecordingError(ValueError):
    """A one-line reason a file cannot be replayed."""


class RecordingWriter:
    def __init__(self, path, header: dict[str, Any]):
        self.path = os.fspath(path)
        os.makedirs(os.path.dirname(os.path.abspath(self.path)), exist_ok=True)
        self._f = open(self.path, "wb")
        self._packer = msgpack.Packer(use_bin_type=True)
        self.frames = 0
        self._unflushed = 0
        self._last_flush = time.monotonic()  # wall clock for I/O only, never for simulation
        self._f.write(self._packer.pack({"format": FORMAT, "version": list(VERSION), "header": header}))
        self._flush()

    def _flush(self) -> None:
        self._f.flush()
        os.fsync(self._f.fileno())
        self._unflushed = 0
        self._last_flush = time.monotonic()

    def write_frame(self, frame: InputFrame) -> None:
        self._f.write(self._packer.pack(["F", frame.to_record()]))
        self.frames += 1
        self._unflushed += 1
        if self._unflushed >= FLUSH_FRAMES or time.monotonic() - self._last_flush >= FLUSH_SECONDS:
            self._flush()

    def close(self, digest: str | None = None, digest_exact: str | None = None, blocks: int | None = None) -> None:
        if self._f.closed:
            return
        footer = {"frames": self.frames, "digest": digest}
        if digest_exact is not None:  # same-machine bit-exactness
            footer["digest_exact"] = digest_exact
        if blocks is not None:  # a replay that builds fewer blocks than this failed
            footer["blocks"] = int(blocks)
        self._f.write(self._packer.pack(["E", footer]))
        self._flush()
        self._f.close()


@dataclass
class Recording:
    header: dict[str, Any]
    frames: list[InputFrame]
    footer: dict[str, Any] | None
    warnings: list[str] = field(default_factory=list)

    @property
    def digest(self) -> str | None:
        return (self.footer or {}).get("digest")


def _unpacker() -> msgpack.Unpacker:
    return msgpack.Unpacker(raw=False, strict_map_key=True, max_buffer_size=MAX_OBJECT * 2,
                            max_str_len=MAX_OBJECT, max_bin_len=MAX_OBJECT, max_array_len=100_000,
                            max_map_len=10_000, max_ext_len=0, use_list=True)


def _objects(path: str, warnings: list[str]) -> Iterator[Any]:
    up = _unpacker()
    with open(path, "rb") as f:
        while True:
            chunk = f.read(1 << 16)
            if not chunk:
                break
            up.feed(chunk)
            while True:
                try:
                    yield up.unpack()
                except msgpack.OutOfData:
                    break
                except (msgpack.ExtraData, msgpack.FormatError, msgpack.StackError, ValueError, TypeError) as e:
                    warnings.append(f"corrupt data after byte {up.tell()}: {type(e).__name__}; stopped there")
                    return
    # bytes left in the buffer that never formed a whole object: a cut-off last record
    if up.tell() < os.path.getsize(path):
        warnings.append(f"file ends inside a record (at byte {up.tell()} of {os.path.getsize(path)})")


def read_recording(path, max_bytes: int = 2 << 30) -> Recording:
    path = os.fspath(path)
    checked_size(path, max_bytes, "recordings", RecordingError)
    warnings: list[str] = []
    objs = _objects(path, warnings)
    first = next(objs, None)
    if not isinstance(first, dict) or first.get("format") != FORMAT:
        raise RecordingError(f"{path}: not a buildingsketch recording")
    version = first.get("version")
    if (not isinstance(version, list) or len(version) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in version)):
        raise RecordingError(f"{path}: recording has no valid format version")
    if version[0] > VERSION[0]:
        raise RecordingError(f"{path}: recording format {version[0]}.{version[1]} is newer than this engine reads "
                             f"({VERSION[0]}.x); upgrade buildingsketch")
    header = first.get("header")
    if not isinstance(header, dict):
        raise RecordingError(f"{path}: recording header is missing")
    frames: list[InputFrame] = []
    footer = None
    last_t = None
    for obj in objs:
        if not (isinstance(obj, list) and len(obj) == 2 and obj[0] in ("F", "E")):
            warnings.append(f"unexpected record after frame {len(frames)}; stopped there")
            break
        if obj[0] == "E":
            footer = obj[1] if isinstance(obj[1], dict) else {}
            break
        try:
            fr = InputFrame.from_record(obj[1])
        except FrameError as e:
            warnings.append(f"bad frame {len(frames)}: {e}; stopped there")
            break
        if last_t is not None and fr.t <= last_t:
            warnings.append(f"frame {len(frames)} goes back in time; stopped there")
            break
        last_t = fr.t
        frames.append(fr)
    if footer is None:
        warnings.append(f"recording is truncated: replaying its {len(frames)} whole frames")
    elif footer.get("frames") != len(frames):
        warnings.append(f"footer says {footer.get('frames')} frames, file has {len(frames)}")
    return Recording(header, frames, footer, warnings)
