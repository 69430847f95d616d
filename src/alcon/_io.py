"""File I/O with one-line refusals: atomic output, so a reader never sees a half-written file, and
a checked read.

A file is written to a temporary name in its own folder (same file system), flushed and fsynced,
then renamed over the final name with :func:`os.replace`, which is atomic on POSIX and Windows; the
folder is fsynced too where the platform allows, so the rename survives a power cut. A process
killed at any point leaves either the old file or the new one, never a mix; at worst a stray
``.NAME.*.tmp`` is left beside it, which every reader ignores.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from importlib.resources.abc import Traversable
from pathlib import Path

from alcon.errors import AlconError


def _umask() -> int:
    # Reading the umask means setting it; a restrictive value in between is the safe direction.
    mask = os.umask(0o077)
    os.umask(mask)
    return mask


def _fsync_dir(path: Path) -> None:
    """Make a rename in ``path`` durable (a no-op where folders cannot be opened, e.g. Windows)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_files(files: Sequence[tuple[str | Path, bytes]]) -> None:
    """Write several files so that a reader sees all the old ones or all the new ones.

    Every payload goes to a temporary file beside its target first; only when all are written are
    they renamed into place, so a failure while writing (a full disk, a Ctrl-C) changes nothing.
    Files get the permissions an ordinary ``open(path, "w")`` would give (``0o666`` less the
    umask), not :func:`tempfile.mkstemp`'s private ``0o600``. A folder that cannot take the files
    is an :class:`AlconError` naming it; any other ``OSError`` propagates.
    """
    temps: list[tuple[Path, Path]] = []
    try:
        for target, data in files:
            path = Path(target)
            try:
                fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
            except OSError as err:
                raise AlconError(f"cannot write here ({err.strerror})", path.parent) from None
            temps.append((Path(name), path))
            with os.fdopen(fd, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            try:
                os.chmod(name, 0o666 & ~_umask())
            except OSError:
                pass
        for tmp, path in temps:
            os.replace(tmp, path)
    finally:
        for tmp, _ in temps:
            tmp.unlink(missing_ok=True)
    for folder in dict.fromkeys(path.parent for _, path in temps):
        _fsync_dir(folder)


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, then rename it over ``path``."""
    atomic_write_files([(path, data)])


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def read_bytes(path: Path | Traversable, what: str) -> bytes:
    """The bytes of ``path`` (a file or a package resource); a missing or unreadable file is one :class:`AlconError` naming ``what``."""
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise AlconError(f"{what} not found", source=str(path)) from None
    except OSError as err:
        raise AlconError(f"unreadable {what} ({err})", source=str(path)) from None


def ensure_writable_dir(path: str | Path) -> Path:
    """Create ``path`` if needed and check that files can be created in it."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise AlconError("output directory is not writable (it exists and is not a directory)", path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=path, prefix=".alcon-probe-")
        probe.close()
    except OSError as err:
        raise AlconError(f"output directory is not writable ({err.strerror or err.__class__.__name__})", path) from None
    return path
