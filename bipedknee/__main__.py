"""``python -m bipedknee``: the ``bipedknee`` command (:func:`bipedknee.cli.main`)."""

from .cli import main

raise SystemExit(main())
