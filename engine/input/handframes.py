"""Hand-frame files (`.jsonl`, one frame per line; interfaces.md) -> InputFrames.

Limits: 64 MiB per file, 1 MiB per line. Each line is checked against engine/io/schemas.py's
FrameSchema (types, sizes) before it becomes a frame. Errors name the file and line and say what
is wrong. Blank lines are skipped. Times must increase.

Lines are parsed with the standard json module, which (unlike strict JSON) accepts NaN: trackers
write it for lost joints, and the input system treats those as dropouts.
"""
from __future__ import annotations

import json
import os
from typing import Iterator

import msgspec

from buildingsketch.engine.io import schemas
from buildingsketch.engine.io.atomic import checked_size
from buildingsketch.engine.input.frames import FrameError, InputFrame

MAX_FILE = 64 << 20
MAX_LINE = 1 << 20


class InputFileError(ValueError):
    """A one-line, user-facing description of what is wrong with an input file."""


def read_handframes(path) -> Iterator[InputFrame]:
    path = os.fspath(path)
    checked_size(path, MAX_FILE, "hand-frame files", InputFileError)
    last_t = None
    try:
        f = open(path, "rb")
    except OSError as e:
        raise InputFileError(f"{path}: cannot read ({e.strerror})") from None
    with f:
        for n, line in enumerate(_lines(f, path), 1):
            if len(line) > MAX_LINE:
                raise InputFileError(f"{path}:{n}: line longer than {MAX_LINE} bytes")
            if not line.strip():
                continue
            try:
                d = json.loads(line)
                schemas.check_frame(d)
                frame = InputFrame.from_record(d)
            except UnicodeDecodeError:
                raise InputFileError(f"{path}:{n}: not UTF-8 text") from None
            except json.JSONDecodeError as e:
                raise InputFileError(f"{path}:{n}: not JSON ({e.msg})") from None
            except RecursionError:
                raise InputFileError(f"{path}:{n}: {schemas.NESTED}") from None
            except msgspec.ValidationError as e:
                raise InputFileError(f"{path}:{n}: {schemas.problem(e)}") from None
            except FrameError as e:
                raise InputFileError(f"{path}:{n}: {e}") from None
            except ValueError as e:  # e.g. an integer over Python's 4300-digit limit
                raise InputFileError(f"{path}:{n}: not JSON ({e})") from None
            if last_t is not None and frame.t <= last_t:
                raise InputFileError(f"{path}:{n}: time {frame.t} does not increase (previous {last_t})")
            last_t = frame.t
            yield frame


def _lines(f, path: str) -> Iterator[bytes]:
    try:
        yield from f
    except OSError as e:  # the disk or the network share failed half way
        raise InputFileError(f"{path}: cannot read ({e.strerror})") from None
