"""``python -m hullpose``: the same command line as the ``hullpose`` script."""

from hullpose.cli import main

raise SystemExit(main())
