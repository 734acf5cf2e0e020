"""Session recordings (`.bsrec`): a msgpack stream, written incrementally. Format: docs/recording-format.md.

    {"format": "buildingsketch-recording", "version": [1, 0], "header": {...}}
    ["F", frame]        one per input frame (InputFrame.to_record())
    ...
    ["E", {"frames": n, "digest": "..."}]   footer, written on a clean close

The writer flushes at least once a second, so a crash loses at most the last second. A file
without a footer is a truncated recording: it replays up to its last whole frame, with a warning.
Reading has size limits and only ever builds plain msgpack types (no ext types, no objects);
the header, each frame and the footer are checked against engine/io/schemas.py before use, and
`open_recording` streams the frames to a replay one at a time.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Any, Iterator

import msgpack
import msgspec

from buildingsketch.engine.io import schemas
from buildingsketch.engine.io.atomic import checked_size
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
    end = 0  # where the last whole object ended (tell() moves into a cut-off one)
    try:
        f = open(path, "rb")
    except OSError as e:
        raise RecordingError(f"{path}: cannot read ({e.strerror})") from None
    with f:
        while True:
            try:
                chunk = f.read(1 << 16)
            except OSError as e:  # the disk failed half way: replay what was read
                if not end:
                    raise RecordingError(f"{path}: cannot read ({e.strerror})") from None
                warnings.append(f"read error after byte {end} ({e.strerror}); stopped there")
                return
            if not chunk:
                break
            try:
                up.feed(chunk)
            except msgpack.BufferFull:  # one record over the limit: no recorder writes those
                warnings.append(f"a record at byte {up.tell()} is over {MAX_OBJECT >> 20} MiB; stopped there")
                return
            while True:
                try:
                    obj = up.unpack()
                except msgpack.OutOfData:
                    break
                except (msgpack.ExtraData, msgpack.FormatError, msgpack.StackError, ValueError, TypeError) as e:
                    warnings.append(f"corrupt data after byte {end}: {type(e).__name__}; stopped there")
                    return
                end = up.tell()
                yield obj
    # bytes left over that never formed a whole object: a cut-off last record
    size = os.path.getsize(path)
    if end < size:
        warnings.append(f"file ends inside a record (at byte {end} of {size})")


class RecordingStream:
    """An open recording whose frames are read while they are replayed, never all at once.

    The start record (format, version, header with its config) is checked on open, against
    engine/io/schemas.py. `frames()` yields each valid frame once; `footer` and `warnings` are
    complete when it is exhausted (a truncated or corrupt tail ends the frames with a warning,
    as a crash of the recorder leaves it)."""

    def __init__(self, path: str, header: dict[str, Any], objs: Iterator[Any], warnings: list[str]):
        self.path, self.header, self._objs, self.warnings = path, header, objs, warnings
        self.footer: dict[str, Any] | None = None
        self.count = 0  # frames yielded so far
        self._started = False

    @property
    def digest(self) -> str | None:
        return (self.footer or {}).get("digest")

    def frames(self) -> Iterator[InputFrame]:
        if self._started:
            raise RuntimeError("a RecordingStream's frames can be read once")
        self._started = True
        last_t = None
        done = False
        for obj in self._objs:
            if not (isinstance(obj, list) and len(obj) == 2 and obj[0] in ("F", "E")):
                self.warnings.append(f"unexpected record after frame {self.count}; stopped there")
                break
            if obj[0] == "E":
                self.footer = self._footer(obj[1])
                done = True
                break
            try:
                schemas.check_frame(obj[1])
                fr = InputFrame.from_record(obj[1])
            except msgspec.ValidationError as e:
                self.warnings.append(f"bad frame {self.count}: {schemas.problem(e)}; stopped there")
                break
            except FrameError as e:
                self.warnings.append(f"bad frame {self.count}: {e}; stopped there")
                break
            if last_t is not None and fr.t <= last_t:
                self.warnings.append(f"frame {self.count} goes back in time; stopped there")
                break
            last_t = fr.t
            self.count += 1
            yield fr
        self.close()
        if not done:
            self.warnings.append(f"recording is truncated: replaying its {self.count} whole frames")
        elif self.footer.get("frames") != self.count:
            self.warnings.append(f"footer says {self.footer.get('frames')} frames, file has {self.count}")

    def _footer(self, d: Any) -> dict[str, Any]:
        try:
            msgspec.convert(d, schemas.RecordingFooter, strict=True)
            return dict(d)  # as written: keys a newer writer adds are kept
        except msgspec.ValidationError as e:
            self.warnings.append(f"footer is malformed ({schemas.problem(e)}); ignored")
            return {}

    def close(self) -> None:
        self._objs.close()  # closes the file, also when a replay stops half way

    def __enter__(self) -> "RecordingStream":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_recording(path, max_bytes: int = 2 << 30) -> RecordingStream:
    """Check a recording's start record and header; its frames are then read by `frames()`."""
    path = os.fspath(path)
    checked_size(path, max_bytes, "recordings", RecordingError)
    warnings: list[str] = []
    objs = _objects(path, warnings)
    try:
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
        try:
            msgspec.convert(header, schemas.RecordingHeader, strict=True)
        except msgspec.ValidationError as e:
            raise RecordingError(f"{path}: {schemas.problem(e, 'header')}") from None
        try:
            header = {**header, "config": schemas.validate_config(header.get("config"))}
        except msgspec.ValidationError as e:
            raise RecordingError(f"{path}: {schemas.problem(e, 'header.config')}") from None
    except BaseException:
        objs.close()
        raise
    return RecordingStream(path, header, objs, warnings)


def read_recording(path, max_bytes: int = 2 << 30) -> Recording:
    """The whole recording in memory (tools and tests; replay streams with open_recording)."""
    with open_recording(path, max_bytes) as rec:
        frames = list(rec.frames())
    return Recording(rec.header, frames, rec.footer, rec.warnings)
