"""File-system helpers: atomic writes, paths kept inside a folder, output checks and rescue.

Study folders and gait files are data from others: a path read from a study folder is resolved
inside that folder (:func:`inside`), never followed elsewhere. An output is checked before the work
that produces it (:func:`check_output_file`, :func:`check_output_folder`), and a result whose final
write fails anyway is written next to its destination or to the cache folder
(:func:`write_or_rescue`), with an error that says where.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path, PurePosixPath
from typing import Any

from ._cache import cache_dir
from ._lifetime import critical
from .exceptions import InvalidInput, OutputError

__all__ = [
    "atomic_write_bytes",
    "atomic_write_text",
    "check_output_file",
    "check_output_folder",
    "describe_os_error",
    "file_sha256",
    "inside",
    "read_json",
    "remove_temporary_files",
    "write_or_rescue",
]

#: Bytes written (and removed again) by the check of an output's folder: a full disk is found
#: before the work, not after it. About a gait file's size (60 kB) rounded up.
PROBE_BYTES = 64 * 1024

#: Largest JSON file of a results folder read as a row, a manifest or ``best_design.json``
#: [bytes]: bipedknee writes them at a few kB (``study.json`` with its 100 recorded runs about
#: 100 kB); a bigger one is not such a file and would only exhaust memory.
MAX_JSON_BYTES = 16 * 1024 * 1024

#: Largest ``table.json`` read [bytes]: a design table of ``MAX_DESIGNS`` (65 536) rows of about
#: 70 columns is about 150 MB as indented JSON.
MAX_TABLE_BYTES = 256 * 1024 * 1024


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write a text file atomically (UTF-8, see :func:`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write a file atomically: a temporary file in the same folder, flushed, then renamed.

    Readers see the old file or the new one, never a part; the file gets the usual permissions
    (0666 less the umask; ``mkstemp`` would leave 0600). A Ctrl-C or SIGTERM handled by the
    command line waits until the file is complete (:class:`._lifetime.critical`); a temporary
    file is removed if the write fails.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with critical():
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
            with os.fdopen(fd, "wb") as handle:
                handle.write(data)
                handle.flush()
                os.fsync(handle.fileno())
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise


def remove_temporary_files(folder: str | os.PathLike) -> list[Path]:
    """Remove the temporary files an interrupted :func:`atomic_write_bytes` left in ``folder``
    (``.NAME.XXXX.tmp``, regular files only). Call it only while no one else writes there."""
    removed = []
    for path in Path(folder).glob(".*.tmp"):
        if path.is_file() and not path.is_symlink():
            path.unlink(missing_ok=True)
            removed.append(path)
    return removed


def file_sha256(path: str | os.PathLike) -> str:
    """SHA-256 of a file's bytes (hex)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def inside(folder: str | os.PathLike, relative: Any, name: str = "path") -> Path:
    """The path ``folder / relative``, refused unless it stays inside ``folder``.

    ``relative`` must be a relative POSIX path (as stored in a study folder's files) without
    ``..``, drive letters or backslashes; after symbolic links are resolved it must still lie in
    ``folder``.

    Args:
        folder: The folder the path was read from.
        relative: The stored path.
        name: What the path is, for the error message.

    Returns:
        ``folder / relative`` (not resolved).

    Raises:
        InvalidInput: Anything else (an absolute path, ``../``, a link that leads out).
    """
    expected = f"a relative path inside {os.fspath(folder)!r} (no '..', not absolute)"
    if not isinstance(relative, str) or not relative or "\\" in relative or "\0" in relative:
        raise InvalidInput(name, relative, expected)
    pure = PurePosixPath(relative)
    if pure.is_absolute() or ".." in pure.parts or ":" in pure.parts[0]:
        raise InvalidInput(name, relative, expected)
    base = Path(folder)
    path = base.joinpath(*pure.parts)
    real, real_base = os.path.realpath(path), os.path.realpath(base)
    if os.path.commonpath([real, real_base]) != real_base or real == real_base:
        raise InvalidInput(name, relative, expected)
    return path


def read_json(path: str | os.PathLike, limit: int = MAX_JSON_BYTES) -> Any:
    """The JSON document of a file from others (a folder's row, manifest or table), read as data.

    Args:
        path: The file.
        limit: Largest size read [bytes]; a bigger file is refused before it is read.

    Returns:
        The document (any JSON type: the caller checks it).

    Raises:
        OSError: The file cannot be read.
        ValueError: Not a regular file, bigger than ``limit``, not UTF-8, not JSON, or nested deeper than Python's
            parser goes (its RecursionError): every way a file can be corrupt is one ValueError
            (``json.JSONDecodeError`` and ``UnicodeDecodeError`` are ValueErrors too), which the
            readers of folder files already treat as a corrupt file.
    """
    info = os.stat(path)
    if not stat.S_ISREG(info.st_mode):  # a FIFO or a device would block or never end
        raise ValueError("not a regular file")
    if info.st_size > limit:
        raise ValueError(f"{info.st_size} bytes, more than such a file holds ({limit})")
    with open(path, "rb") as handle:
        data = handle.read(info.st_size + 1)  # +1: a file that grew since is refused
    if len(data) > info.st_size:
        raise ValueError("the file changed while it was read")
    try:
        return json.loads(data.decode("utf-8"))
    except RecursionError:
        raise ValueError("JSON nested too deeply to be read") from None


def describe_os_error(exc: OSError) -> str:
    """``strerror`` of an OS error, or its text."""
    return exc.strerror or str(exc)


def _nearest_existing(path: Path) -> Path:
    current = path
    while not os.path.lexists(current):
        parent = current.parent
        if parent == current:
            break
        current = parent
    return current


def _probe(folder: Path, size: int) -> None:
    """Write ``size`` bytes to a temporary file in ``folder``, flush them, remove the file."""
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".bipedknee-probe-", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(b"\0" * size)
            handle.flush()
            os.fsync(handle.fileno())
    finally:
        os.unlink(tmp)


def check_output_file(path: str | os.PathLike, size: int = PROBE_BYTES) -> Path:
    """Check that a file can be written at ``path`` before the work that produces it.

    The file itself is not created; missing parent folders are allowed (the write creates them)
    if the nearest existing one is a folder that takes a file of ``size`` bytes.

    Args:
        path: The output file.
        size: Bytes that must fit (a probe file of this size is written and removed) [bytes].

    Returns:
        ``path`` as a Path.

    Raises:
        InvalidInput: ``path`` is not a path.
        OutputError: A folder where the file should be, a parent that is a file, a read-only
            or full file system, no permission.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise InvalidInput("path", path, "the path of the file to write (str or os.PathLike)")
    path = Path(path)
    if os.fspath(path) == "" or path.name in ("", ".", ".."):
        raise OutputError(path, "is not a file name")
    if path.is_dir():
        raise OutputError(path, "is a folder; expected the path of a file")
    existing = _nearest_existing(path.parent)
    if not existing.is_dir():
        raise OutputError(path, f"{existing} is not a folder, so nothing can be written under it")
    try:
        _probe(existing, size)
    except OSError as exc:
        raise OutputError(path, f"cannot be written ({describe_os_error(exc)})") from exc
    return path


def check_output_folder(folder: str | os.PathLike, size: int = PROBE_BYTES) -> Path:
    """Create an output folder (with its parents) and check that it takes ``size`` bytes.

    Raises:
        InvalidInput: ``folder`` is not a path.
        OutputError: A file where the folder should be (or above it), a read-only or full file
            system, no permission.
    """
    if not isinstance(folder, (str, os.PathLike)):
        raise InvalidInput("folder", folder, "the path of a folder (str or os.PathLike)")
    folder = Path(folder)
    if os.path.lexists(folder) and not folder.is_dir():
        raise OutputError(folder, "exists and is not a folder")
    existing = _nearest_existing(folder)
    if not existing.is_dir():
        raise OutputError(folder, f"{existing} is not a folder, so nothing can be written under it")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        _probe(folder, size)
    except OSError as exc:
        raise OutputError(folder, f"cannot be written ({describe_os_error(exc)})") from exc
    return folder


def rescue_paths(path: Path) -> list[Path]:
    """Where a result goes when ``path`` cannot be written: next to it, then the cache."""
    stem, suffix = path.stem, path.suffix
    name = f"{stem}.rescued{suffix}" if stem else f"rescued{suffix}"
    return [path.parent / name, cache_dir() / "rescued" / f"{os.getpid()}-{name}"]


def write_or_rescue(path: str | os.PathLike, write: Callable[[Path], Any], what: str) -> Path:
    """Write a result with ``write(path)``; if that fails, write it next to ``path`` or to the cache.

    Args:
        path: The destination.
        write: Writes the result to the path it is given (atomically).
        what: What the result is, for the error message.

    Returns:
        ``path``, when the write succeeded.

    Raises:
        OutputError: The write failed; ``saved_to`` says where the result went instead (None if
            nowhere could take it).
    """
    path = Path(path)
    try:
        write(path)
        return path
    except OSError as exc:
        reason = f"cannot be written ({describe_os_error(exc)})"
        first = exc
    for candidate in rescue_paths(path):
        try:
            write(candidate)
        except OSError:
            continue
        raise OutputError(
            path, f"{reason}; the {what} was written to {candidate}", candidate
        ) from first
    raise OutputError(path, f"{reason}, nor anywhere else; the {what} is lost") from first
