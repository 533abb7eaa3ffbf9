"""File input and output: bounded reads of input files, atomic writes, output sets.

Reading (:func:`read_text`, :func:`read_toml_text`): only regular files (not a FIFO, a
directory or a device, also not behind a symlink), at most :data:`MAX_REFERENCE_BYTES`
(64 MiB) for data files and :data:`MAX_SCENARIO_BYTES` (1 MiB) for scenario files, UTF-8
with or without a byte-order mark. Anything else is a :class:`exoctl.ConfigError` naming
the file (and the line, for text that is not UTF-8 or TOML nested too deeply, by
brackets or by the parts of a dotted key); only a missing or unreadable file is an
:class:`OSError`.

Writing: a temporary file in the destination directory, then ``os.replace``
(:func:`atomic_write`). A reader (or a crash) never sees a half-written output file: the
destination either keeps its old content or gets the complete new one.
:class:`OutputSet` does the same for a whole directory of outputs.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import os
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from exoctl._validate import config_error, shown

__all__ = [
    "MAX_REFERENCE_BYTES",
    "MAX_SCENARIO_BYTES",
    "MAX_TOML_NESTING",
    "OutputSet",
    "atomic_save",
    "atomic_write",
    "atomic_writer",
    "file_path",
    "listed",
    "read_bytes",
    "read_text",
    "read_toml_text",
    "resolve_input",
    "resolve_path",
]

#: Largest reference data file read, bytes (a 10 min trial of 40 columns at 100 Hz in
#: OpenSim's text format is about 40 MB).
MAX_REFERENCE_BYTES = 64 * 2**20
#: Largest scenario file read, bytes (a scenario is a few kB).
MAX_SCENARIO_BYTES = 2**20
#: Deepest nesting of arrays and inline tables accepted in a scenario file, and most dots
#: in one key; a scenario needs 2 and 1. Python's TOML parser recurses per bracket level
#: (it would hit the recursion limit) and copies the key path per dotted part (quadratic
#: memory: 50,000 parts take about 10 GB).
MAX_TOML_NESTING = 32

_BOM = b"\xef\xbb\xbf"


def _kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def _name_error(path: object) -> ValueError | None:
    """The error for a file name no file can have (a NUL character), or None."""
    text = os.fsdecode(path) if isinstance(path, (str, bytes, os.PathLike)) else ""
    if "\0" in text:
        return config_error(f"{shown(text)}: a file name cannot contain a NUL character")
    return None


def file_path(value: object, what: str = "path") -> Path:
    """`value` as a :class:`Path`: a str or ``os.PathLike`` without a NUL character.

    Raises
    ------
    ConfigError
        For another type (bytes, a number) or a NUL in the name; the message names
        `what`.
    """
    if isinstance(value, bytes) or not isinstance(value, (str, os.PathLike)):
        raise config_error(f"{what} must be a str or a pathlib.Path, got {shown(value)}")
    bad = _name_error(value)
    if bad is not None:
        raise bad
    return Path(value)


def resolve_path(path: Path) -> Path:
    """``path.resolve()``, with a symlink loop an :class:`OSError` (ELOOP) naming `path`.

    Python 3.11/3.12 raise ``RuntimeError("Symlink loop ...")`` there, which is no
    file error; the callers report OSErrors (reading: exit 2, writing: exit 1).

    Raises
    ------
    ConfigError
        If the name holds a NUL character.
    OSError
        ELOOP for a symlink loop.
    """
    bad = _name_error(path)
    if bad is not None:
        raise bad
    try:
        return path.resolve()
    except RuntimeError:
        raise OSError(errno.ELOOP, "symlink loop", str(path)) from None


def resolve_input(path: Path) -> Path:
    """:func:`resolve_path` of a file to read: a symlink loop is a wrong file name, so a
    :class:`exoctl.ConfigError` (as :func:`read_bytes` reports it), not an OSError.

    Raises
    ------
    ConfigError
        For a symlink loop or a NUL character in the name.
    """
    try:
        return resolve_path(path)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise _loop_error(path) from None
        raise


def _loop_error(path: Path) -> ValueError:
    return config_error(f"{path}: a symlink loop, not a file")


def read_bytes(path: Path, max_bytes: int) -> bytes:
    """Read a regular file of at most `max_bytes` bytes.

    Parameters
    ----------
    path : Path
        The file; a symlink is followed, and its target must be a regular file.
    max_bytes : int
        Size cap.

    Returns
    -------
    bytes

    Raises
    ------
    ConfigError
        If `path` is not a regular file or is larger than `max_bytes`.
    OSError
        If it does not exist or cannot be opened.
    """
    # O_NONBLOCK: opening a FIFO must not wait for a writer; it has no effect on the
    # regular files read below. The type is checked on the open descriptor (fstat), so
    # the file cannot be swapped between the check and the read.
    bad = _name_error(path)
    if bad is not None:
        raise bad
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            # The input names a symlink that leads back to itself: a wrong file name.
            raise _loop_error(path) from None
        raise
    try:
        info = os.fstat(fd)
    except BaseException:
        os.close(fd)
        raise
    if not stat.S_ISREG(info.st_mode):
        os.close(fd)
        raise config_error(f"{path}: {_kind(info.st_mode)}, not a regular file")
    with os.fdopen(fd, "rb") as f:
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise config_error(
            f"{path}: larger than {max_bytes} bytes ({max_bytes // 2**20} MiB), the limit "
            "for this kind of file"
        )
    return data


def read_text(path: str | Path, max_bytes: int = MAX_REFERENCE_BYTES) -> str:
    """Read a regular text file in UTF-8 (a leading byte-order mark is dropped).

    Parameters
    ----------
    path : str or Path
        The file.
    max_bytes : int
        Size cap (default :data:`MAX_REFERENCE_BYTES`).

    Returns
    -------
    str

    Raises
    ------
    ConfigError
        If the file is not a regular file, is too large, or is not UTF-8 (the message
        gives the line and column of the first bad byte).
    OSError
        If it does not exist or cannot be opened.
    """
    path = Path(path)
    data = read_bytes(path, max_bytes)
    if data.startswith(_BOM):
        data = data[len(_BOM) :]
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise config_error(
            f"{path}: line {line}: not UTF-8 text (byte 0x{data[exc.start]:02x} at "
            f"column {column}); save the file as UTF-8"
        ) from None


def read_toml_text(path: str | Path) -> str:
    """Read a scenario file (:func:`read_text` with :data:`MAX_SCENARIO_BYTES`).

    Also refuses arrays and inline tables nested deeper than :data:`MAX_TOML_NESTING`,
    and keys of more than that many dotted parts, naming the line, before the TOML
    parser would hit Python's recursion limit or take gigabytes.

    Parameters
    ----------
    path : str or Path
        The TOML file.

    Returns
    -------
    str

    Raises
    ------
    ConfigError
        As :func:`read_text`, or for too deep nesting.
    OSError
        If the file does not exist or cannot be opened.
    """
    text = read_text(path, MAX_SCENARIO_BYTES)
    check_toml_nesting(text, str(path))
    return text


def check_toml_nesting(text: str, source: str) -> None:
    """Refuse TOML nested deeper than :data:`MAX_TOML_NESTING` before it is parsed.

    Two kinds of nesting are counted: arrays and inline tables (``[``, ``{``), and the
    parts of a dotted key or table header (``a.b.c``: each part is a table level).

    Parameters
    ----------
    text : str
        The document.
    source : str
        Its name, for the message.

    Raises
    ------
    ConfigError
        Naming `source` and the line where the nesting is too deep.
    """
    problem = _too_deep(text, MAX_TOML_NESTING)
    if problem is None:
        return
    line, kind = problem
    if kind == "dotted":
        # Python's TOML parser copies the key path per part: 50,000 parts (a 100 kB
        # file) take about 10 GB before any check of ours could see the document.
        what = f"a key with more than {MAX_TOML_NESTING} dotted parts"
    else:
        what = f"arrays or inline tables nested deeper than {MAX_TOML_NESTING} levels"
    raise config_error(f"{source}: line {line}: {what}")


#: Characters that can continue a dotted key (bare-key characters, the dots and the
#: blanks TOML allows around them); anything else outside a string ends the key.
_KEY_CHARS = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-. \t")


def _too_deep(text: str, limit: int) -> tuple[int, str] | None:
    """The first line where nesting exceeds `limit`, outside strings and comments.

    Returns ``(line, "nesting")`` where ``[``/``{`` nesting exceeds `limit` (a table
    header, ``[a]`` or ``[[a]]``, counts too, at most 2 levels), ``(line, "dotted")``
    where a dotted key has more than `limit` parts, or None. A number has at most one dot
    (``1.5``, a time's fraction), so only keys reach a dotted count above 1; quoted key
    parts (``"a"."b"``) keep the key going.
    """
    depth = 0
    dots = 0
    line = 1
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c == "\n":
            line += 1
            dots = 0
        elif c == "#":
            end = text.find("\n", i)
            i = n if end < 0 else end
            continue
        elif c in "\"'":
            quote = c * 3 if text.startswith(c * 3, i) else c
            j = i + len(quote)
            while j < n and not text.startswith(quote, j):
                # Basic strings escape with a backslash; a single-line string ends at the
                # line's end even if unterminated (the parser reports that).
                if len(quote) == 1 and text[j] == "\n":
                    break
                j += 2 if c == '"' and text[j] == "\\" else 1
            line += text.count("\n", i, j)
            i = j if j < n and text[j] == "\n" else j + len(quote)
            continue
        elif c == ".":
            dots += 1
            if dots >= limit:  # `limit` dots: `limit` + 1 parts
                return line, "dotted"
        elif c not in _KEY_CHARS:
            dots = 0
            if c in "[{":
                depth += 1
                if depth > limit:
                    return line, "nesting"
            elif c in "]}":
                depth = max(depth - 1, 0)
        i += 1
    return None


@contextlib.contextmanager
def atomic_writer(path: Path, *, binary: bool = False) -> Iterator[IO[Any]]:
    """Open a temporary file next to `path`; on success rename it onto `path`.

    Parameters
    ----------
    path : Path
        Destination file. Its directory must exist (else an OSError naming `path` and
        saying so); an existing `path` must be a regular file (or a symlink, which is
        replaced), else ConfigError.
    binary : bool
        Open in binary mode instead of UTF-8 text mode.

    Yields
    ------
    file object
        Write the content to it. If the block raises, the temporary file is removed and
        `path` is left untouched.
    """
    path = file_path(path)
    # The rename would replace whatever is at `path`: as root, a device such as /dev/null
    # would be deleted, and a directory gives an error naming the temporary file.
    with contextlib.suppress(FileNotFoundError):
        mode = os.lstat(path).st_mode
        if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
            raise config_error(f"{path}: {_kind(mode)}, not a regular file; name a file to write")
    try:
        # The prefix is cut so that a target name near the 255-byte limit still leaves
        # room for the temporary file's (the target's own length is the rename's to judge).
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name[:100]}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        # The error names the hidden temporary file (.x.sto.orn00yin.tmp); name the target.
        if isinstance(exc, FileNotFoundError) or not path.parent.is_dir():
            reason = f"its folder {str(path.parent)!r} does not exist"
        else:
            reason = exc.strerror or str(exc)
        raise type(exc)(exc.errno, reason, str(path)) from None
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


class OutputSet:
    """A directory of outputs written whole or not at all.

    Files are written into a temporary sibling directory (:attr:`path`);
    :meth:`commit` renames it onto the target. Until then the target is untouched, and
    if the block ends without :meth:`commit` (an error, Ctrl-C) the temporary directory
    is removed. A lock file beside the target (``.NAME.lock``, held with ``flock`` for
    the whole block and removed after it) makes a second writer of the same target fail
    at once instead of mixing its files with the first one's.

    Parameters
    ----------
    target : Path
        The output directory. Its parent is created if missing.
    force : bool
        Replace a target that already holds files (only if every entry is one that
        `ours` accepts; files of any other kind are never deleted).
    ours : callable
        ``ours(name)`` is True for a file name this program writes.

    Raises
    ------
    OSError
        When built: the target has no name (``""``, ``"."``, ``"/"``). On entering:
        the target is not a directory, holds files (without
        `force`) or files that are not `ours`, or another process holds its lock; also
        any error creating the parent or the temporary directory. On :meth:`commit`:
        the same target checks and rename errors.
    """

    def __init__(self, target: Path, *, force: bool, ours: Callable[[str], bool]) -> None:
        # Path("") is Path("."): the current directory, which has no name of its own
        # to stage and lock beside (and usually holds other files).
        if not str(target).strip() or Path(target).name in ("", ".", ".."):
            raise OSError(
                errno.EINVAL, "an output directory needs a name of its own", repr(str(target))
            )
        self.target = Path(target)
        self.force = force
        self.ours = ours
        self._lock_path = self.target.parent / f".{self.target.name}.lock"
        self._lock_fd: int | None = None
        self._path: Path | None = None

    @property
    def path(self) -> Path:
        """The temporary directory to write into (valid inside the ``with`` block)."""
        if self._path is None:
            raise RuntimeError("OutputSet.path is used outside its with block")
        return self._path

    def __enter__(self) -> OutputSet:
        self.target.parent.mkdir(parents=True, exist_ok=True)
        self._lock_fd = self._acquire()
        try:
            self._check_target()
            self._path = Path(
                tempfile.mkdtemp(
                    prefix=f".{self.target.name}.", suffix=".tmp", dir=self.target.parent
                )
            )
        except BaseException:
            self._release()
            raise
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        try:
            if self._path is not None:
                shutil.rmtree(self._path, ignore_errors=True)
                self._path = None
        finally:
            self._release()

    def commit(self) -> None:
        """Put the temporary directory in place as the target, in one rename.

        An existing empty target is replaced atomically; with `force`, a target holding
        an earlier run's files is first renamed aside and deleted after the swap, so the
        target is, at every moment, the old set, absent, or the new set.
        """
        staged = self.path
        old = self._check_target()
        os.chmod(staged, 0o777 & ~_umask())
        if old:
            aside = Path(
                tempfile.mkdtemp(prefix=f".{self.target.name}.", suffix=".old", dir=staged.parent)
            )
            os.replace(self.target, aside)  # onto the empty directory just made
            os.rename(staged, self.target)
            shutil.rmtree(aside, ignore_errors=True)
        else:
            os.replace(staged, self.target)  # also onto an empty existing directory
        self._path = None

    def _check_target(self) -> bool:
        """Refuse a target that cannot be replaced; return True if it holds files."""
        target = self.target
        if target.is_symlink() or (target.exists() and not target.is_dir()):
            raise OSError(
                errno.ENOTDIR, "it exists and is not a directory (or is a symlink)", str(target)
            )
        if not target.exists():
            return False
        names = sorted(os.listdir(target))
        if not names:
            return False
        foreign = [n for n in names if not (self.ours(n) and (target / n).is_file())]
        if foreign:
            raise OSError(
                errno.EEXIST,
                "it holds files this program does not write (" + listed(foreign) + "); "
                "not replacing it, even with --force; choose another --out",
                str(target),
            )
        if not self.force:
            raise OSError(
                errno.EEXIST,
                "it already holds another run's files (" + listed(names) + "); "
                "use --force to replace them, or choose another --out",
                str(target),
            )
        return True

    def hold_lock(self) -> None:
        """Take the output's lock alone, without staging a new set: for a directory that
        is filled in place and resumed (a study's); :meth:`release_lock` gives it back.

        Raises
        ------
        OSError
            EBUSY if another exoctl command holds it.
        """
        self._lock_fd = self._acquire()

    def release_lock(self) -> None:
        """Give back the lock of :meth:`hold_lock` (nothing if it is not held)."""
        self._release()

    def _acquire(self) -> int:
        import fcntl  # POSIX only; imported here so that reading files needs no fcntl

        for _ in range(10):
            fd = os.open(self._lock_path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0))
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 32).decode("ascii", "replace").strip() or "?"
                os.close(fd)
                raise OSError(
                    errno.EBUSY,
                    f"another exoctl command (pid {holder}) is writing it; wait for it to "
                    "finish or choose another --out",
                    str(self.target),
                ) from None
            # The previous holder removes the lock file before releasing it: if the
            # name no longer refers to the file locked here, lock the new one instead.
            try:
                same = os.stat(self._lock_path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode("ascii"))
                return fd
            os.close(fd)
        raise OSError(errno.EBUSY, "its lock file keeps changing", str(self._lock_path))

    def _release(self) -> None:
        if self._lock_fd is None:
            return
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self._lock_path)
        os.close(self._lock_fd)
        self._lock_fd = None


def listed(names: Sequence[str], limit: int = 4) -> str:
    """The first `limit` names, comma-separated, and how many more there are."""
    shown = ", ".join(names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


@functools.cache
def _umask() -> int:
    # mkstemp creates files with mode 0600; outputs get the mode open() would give them.
    # os.umask can only be read by setting it, so do that once and restore it at once.
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
