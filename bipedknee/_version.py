"""The package's version, read from its installed metadata (pyproject.toml is its one source)."""

from __future__ import annotations


def installed_version() -> str:
    """The version of the installed distribution (``"0+unknown"`` from a never-installed tree)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("bipedknee")
    except PackageNotFoundError:  # imported from a source tree that was never installed
        return "0+unknown"


#: Version of the package.
__version__ = installed_version()
