"""A results folder (a study's, a design search's): its lock, one writer at a time, and the
check that it takes files before anything is computed."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from .._io import check_output_folder
from ..exceptions import OutputError, StudyError


def check_results_folder(out: Path, subfolders: Sequence[str], what: str = "study") -> None:
    """Create a results folder and check that it takes files, before anything is computed: the
    folder itself (:func:`bipedknee._io.check_output_folder`) and each of its ``subfolders``,
    which must not be a file or a symbolic link (a results folder writes only inside itself).

    Args:
        out: The folder.
        subfolders: The sub-folders it writes into.
        what: What writes it, for the error (``"study"``, ``"design"``).

    Raises:
        StudyError: The folder or a sub-folder cannot be written as such.
    """
    try:
        check_output_folder(out)
    except OutputError as exc:
        raise StudyError(f"output folder {exc.reason}", out) from exc
    for name in subfolders:
        sub = out / name
        if sub.is_symlink() or (os.path.lexists(sub) and not sub.is_dir()):
            raise StudyError(
                f"{name} is not a folder of its own (a file or a symbolic link); a {what} folder "
                "writes only inside itself: move it away or use another --out folder",
                out,
            )


class FolderLock:
    """The lock of a results folder: a file (``study.lock``, ``design.lock``) with the holder's
    pid, locked with ``flock`` where the platform has it (the kernel releases it when its holder
    dies, however it dies: a stale file from a dead process is taken over), else by the pid's
    liveness alone.

    Args:
        out: The folder.
        name: The lock file's name in it.
        what: What writes the folder, for the error (``"study"``, ``"design search"``).
    """

    def __init__(self, out: Path, name: str, what: str = "study"):
        self.path = out / name
        self.what = what
        self.fd: int | None = None
        self.stale: int | None = None  # pid of a dead holder whose lock was taken over

    def acquire(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows
            fcntl = None
        for _ in range(10):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                holder = _read_pid(fd)
                if fcntl is not None:
                    try:
                        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    except OSError:
                        raise self._busy(holder) from None
                    try:
                        same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
                    except FileNotFoundError:
                        same = False
                    if not same:  # released and removed by its holder meanwhile: lock anew
                        os.close(fd)
                        continue
                elif holder not in (None, os.getpid()) and _alive(holder):  # pragma: no cover
                    raise self._busy(holder)
                if holder not in (None, os.getpid()) and (fcntl is not None or not _alive(holder)):
                    self.stale = holder  # its holder ended without releasing it
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
            except BaseException:
                os.close(fd)
                raise
            self.fd = fd
            return
        raise self._busy(None)  # pragma: no cover - ten races in a row

    def _busy(self, holder: int | None) -> StudyError:
        who = f"process {holder}" if holder else "another process"
        return StudyError(
            f"another {self.what} ({who}) is writing into this folder; wait for it to finish, or "
            "use another --out folder",
            self.path.parent,
        )

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)
        except OSError:  # pragma: no cover - the folder became read-only
            pass
        os.close(self.fd)
        self.fd = None


def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 64, 0).decode("ascii", "replace").strip()
    except (OSError, AttributeError):  # pragma: no cover - no pread
        return None
    return int(text) if text.isdigit() else None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - someone else's process
        return True
    except OSError:  # pragma: no cover - e.g. Windows
        return False
    return True
