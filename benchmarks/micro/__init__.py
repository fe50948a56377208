"""Micro-benchmarks (pytest-benchmark, `make bench-micro`): single solves, builds, cost evaluations,
the runner against bare loops. Not part of the installed package, not collected by `make test`."""
