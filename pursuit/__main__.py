"""``python -m pursuit``: see :mod:`pursuit.cli`."""

from .cli import main

raise SystemExit(main())
