"""nmpcbench's harness: closed-loop runner, sweeps, results tables, report, timing check."""
