"""``python -m bipedknee.cli``: the ``bipedknee`` command (:func:`bipedknee.cli.main`)."""

from . import main

raise SystemExit(main())
