"""Atomic file writes: a temporary file in the destination directory, then ``os.replace``.

A reader (or a crash) never sees a half-written output file: the destination either keeps
its old content or gets the complete new one.
"""

from __future__ import annotations

import contextlib
import functools
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_save", "atomic_write", "atomic_writer"]


@contextlib.contextmanager
def atomic_writer(path: Path, *, binary: bool = False) -> Iterator[IO[Any]]:
    """Open a temporary file next to `path`; on success rename it onto `path`.

    Parameters
    ----------
    path : Path
        Destination file. Its directory must exist.
    binary : bool
        Open in binary mode instead of UTF-8 text mode.

    Yields
    ------
    file object
        Write the content to it. If the block raises, the temporary file is removed and
        `path` is left untouched.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        if binary:
            f: IO[Any] = os.fdopen(fd, "wb")
        else:
            f = os.fdopen(fd, "w", encoding="utf-8", newline="\n")
        with f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write(path: Path, data: str | bytes) -> None:
    """Write `data` (text as UTF-8, or bytes) to `path` atomically.

    Parameters
    ----------
    path : Path
        Destination file. Its directory must exist.
    data : str or bytes
        The complete content.
    """
    with atomic_writer(path, binary=isinstance(data, bytes)) as f:
        f.write(data)


def atomic_save(path: Path, save: Callable[[IO[bytes]], None]) -> None:
    """Call ``save(file)`` on a temporary binary file, then rename it onto `path`.

    Parameters
    ----------
    path : Path
        Destination file. Its directory must exist.
    save : callable
        Writes the content to the binary file object it gets (e.g. ``fig.savefig``).
    """
    with atomic_writer(path, binary=True) as f:
        save(f)


@functools.cache
def _umask() -> int:
    # mkstemp creates files with mode 0600; outputs get the mode open() would give them.
    # os.umask can only be read by setting it, so do that once and restore it at once.
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
