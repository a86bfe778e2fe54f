"""`python -m pnlk` is the `pnlk` command."""

from .cli import main

raise SystemExit(main())
