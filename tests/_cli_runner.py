"""Runs the ``bipedknee`` command line in this process, optionally with modules that cannot be
imported, as on a machine without them: ``python _cli_runner.py [--block MODULE]... ARGS...``.

A module is blocked with ``sys.modules[name] = None`` before bipedknee is imported, so any
``import name`` raises ImportError (the way Python reports a missing package to the code that
imports it); the runner checks that the block holds before it starts.
"""

from __future__ import annotations

import importlib
import sys


def main(argv: list[str]) -> int:
    while len(argv) >= 2 and argv[0] == "--block":
        name, argv = argv[1], argv[2:]
        sys.modules[name] = None  # type: ignore[assignment]
        try:
            importlib.import_module(name)
        except ImportError:
            pass
        else:  # pragma: no cover - the block did not hold
            raise SystemExit(f"_cli_runner: could not block {name}")
    from bipedknee.cli import main as cli

    return cli(argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
