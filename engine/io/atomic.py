"""File helpers: atomic writes (a sibling temp file, fsync, rename over the target) and the
size check every reader of untrusted files does first."""
from __future__ import annotations

import os
import stat
import tempfile


def write_atomic(path, data: bytes) -> None:
    path = os.fspath(path)
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=d)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # mkstemp makes 0600; the target gets the usual mode
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def checked_size(path: str, limit: int, what: str, error: type[Exception]) -> int:
    """The file's size, or `error` with a one-line reason (unreadable, not a regular file, or
    over `limit`)."""
    try:
        st = os.stat(path)
    except OSError as e:
        raise error(f"{path}: cannot read ({e.strerror})") from None
    except ValueError:  # a NUL byte in the name
        raise error(f"{path!r}: not a valid file name") from None
    if not stat.S_ISREG(st.st_mode):  # a directory, FIFO or device: no size to trust, may never end
        raise error(f"{path}: not a regular file")
    size = st.st_size
    if size > limit:
        shown = f"{limit >> 20} MiB" if limit >= 1 << 20 else f"{limit} byte"
        raise error(f"{path}: {size} bytes is over the {shown} limit for {what}")
    return size
