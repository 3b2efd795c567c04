"""The package's one cache folder: rendered URDFs and compiled kernels.

The folder is ``$BIPEDKNEE_CACHE_DIR`` when set, else the platform's user cache folder
(``platformdirs.user_cache_dir("bipedknee")``: ``$XDG_CACHE_HOME/bipedknee`` or
``~/.cache/bipedknee`` on Linux, ``~/Library/Caches/bipedknee`` on macOS,
``%LOCALAPPDATA%\\bipedknee\\Cache`` on Windows). Nothing is ever written inside the installed
package.

When the folder cannot be written (a read-only home, a container), everything works without
it: URDFs are rendered in memory and the kernels are compiled in every process. One
:class:`CacheWarning` says so, once per process.
"""

from __future__ import annotations

import os
import tempfile
import warnings
from pathlib import Path

#: Environment variable that overrides the cache folder.
ENVIRONMENT_VARIABLE = "BIPEDKNEE_CACHE_DIR"

_unwritable: dict[Path, str] = {}
_warned = False


class CacheWarning(UserWarning):
    """The cache folder cannot be written: bipedknee works without it (slower first calls)."""


def cache_dir() -> Path:
    """The cache folder: ``$BIPEDKNEE_CACHE_DIR`` or ``platformdirs.user_cache_dir("bipedknee")``
    (which honours ``XDG_CACHE_HOME`` on Linux). It may not exist yet."""
    override = os.environ.get(ENVIRONMENT_VARIABLE)
    if override:
        return Path(override).expanduser()
    import platformdirs

    return Path(platformdirs.user_cache_dir("bipedknee", appauthor=False))


def writable_folder(path: Path) -> Path | None:
    """``path`` created if needed and checked writable (by creating a temporary file in it), or
    None when it cannot be written; the first failure of the process issues one
    :class:`CacheWarning`."""
    path = Path(path)
    if path in _unwritable:
        return None
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError as exc:
        _unwritable[path] = f"{type(exc).__name__}: {exc.strerror or exc}"
        warn_unwritable(path, _unwritable[path])
        return None
    return path


def warn_unwritable(path: Path, reason: str) -> None:
    """Issue the process's one :class:`CacheWarning` (later calls do nothing)."""
    global _warned
    if _warned:
        return
    _warned = True
    warnings.warn(
        f"bipedknee: the cache folder {path} cannot be written ({reason}); working without a "
        "cache: the evaluation kernels are compiled in every process and URDFs with arguments "
        f"are rendered each time. Set {ENVIRONMENT_VARIABLE} to a writable folder to keep them.",
        CacheWarning,
        stacklevel=3,
    )
