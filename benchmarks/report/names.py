"""The one table of solver names: how the report prints each solver, and what the paper called it.

Every section, legend and caption takes a solver's printed name from here; the paper's three
methods come first, in the paper's column order, and the rest follow sorted by name. A peer listed
here only has a printed name (the paper had no name for it); one not listed prints as its key.
"""

from __future__ import annotations

#: solver key -> (name printed in tables and legends, the paper's name for the method, or None).
NAMES: dict[str, tuple[str, str | None]] = {
    "rcprop": ("RCPROP", "NMPCPROP"),
    "ipopt": ("IPOPT (IP)", "NMPCIP"),
    "active_set": ("active set (AS)", "NMPCAS"),
    # peers, not in the paper
    "irprop": ("iRprop-", None),
    "gd": ("GD (Armijo)", None),
    "nesterov": ("Nesterov AG (Armijo)", None),
    "fatrop": ("fatrop", None),
    "alpaqa": ("alpaqa (PANOC)", None),
}

#: The paper's three methods, in the paper's column order.
PAPER_SOLVERS = tuple(s for s, (_, paper) in NAMES.items() if paper is not None)
#: The benchmarks RCPROP is compared with in the paper's claims.
BENCHMARKS = ("ipopt", "active_set")


def display_name(solver: str) -> str:
    """The solver's printed name (the paper's methods by their usual names, others as they are)."""
    return NAMES[solver][0] if solver in NAMES else solver


def paper_name(solver: str) -> str:
    """The paper's name for one of its methods (NMPCPROP, NMPCIP, NMPCAS); others as they are."""
    paper = NAMES[solver][1] if solver in NAMES else None
    return paper if paper is not None else solver


def solver_order(solvers: set[str]) -> list[str]:
    """``solvers`` in report order: the paper's three in its order, then the others by name."""
    return [s for s in PAPER_SOLVERS if s in solvers] + sorted(solvers - set(PAPER_SOLVERS))
