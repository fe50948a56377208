"""``python -m benchmarks`` is the ``nmpcbench`` command."""

from benchmarks.cli import main

raise SystemExit(main())
