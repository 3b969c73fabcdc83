"""``python -m sosbox``: the ``sosbox`` command."""

from sosbox.cli.main import main

raise SystemExit(main())
