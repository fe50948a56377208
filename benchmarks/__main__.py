"""``python -m benchmarks`` is the ``nmpcbench`` command."""

from benchmarks.cli import main

if __name__ == "__main__":  # importing this module (a tool, a worker process) runs nothing
    raise SystemExit(main())
