"""How the report prints numbers, parameter values and tables (Markdown pipe tables).

Every figure of the report passes through one of these, so the same quantity is printed the same
way in every section; a missing or non-finite value prints as a dash.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

DASH = "—"
NOT_RECORDED = "not recorded"
#: What an interval prints as where the run has none (timed once, or a folder without the columns).
NO_INTERVAL = "no interval"

#: (low, high) ends of a 95% interval, or None where the run has none.
Interval = tuple[float, float] | None


def num(value: Any) -> float | None:
    """``value`` as a finite float, or None (missing, NaN, infinite or not a number)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def fmt_sig(value: Any, digits: int = 3) -> str:
    """``value`` to ``digits`` significant figures, without exponent for ordinary magnitudes."""
    v = num(value)
    if v is None:
        return DASH
    if v == 0:
        return "0"
    if 1e-4 <= abs(v) < 10**digits:
        decimals = max(digits - 1 - math.floor(math.log10(abs(v))), 0)
        return f"{v:.{decimals}f}"
    if abs(v) >= 10**digits and abs(v) < 1e7:
        return f"{v:.0f}"
    return f"{v:.{digits - 1}e}"


def fmt_rms(value: Any) -> str:
    """An RMS error with the paper's four decimals (two significant figures below 1e-3)."""
    v = num(value)
    if v is None:
        return DASH
    return f"{v:.4f}" if abs(v) >= 1e-3 or v == 0 else fmt_sig(v, 2)


def fmt_paper_rms(value: Any) -> str:
    """An RMS error of the paper, with the four decimals the paper prints."""
    v = num(value)
    return DASH if v is None else f"{v:.4f}"


def fmt_ratio(value: Any) -> str:
    """A time ratio to one decimal."""
    v = num(value)
    return DASH if v is None else f"{v:.1f}"


def interval_of(row: Any, lo: str, hi: str) -> Interval:
    """The interval in columns ``lo`` and ``hi`` of a summary row (a mapping); None where either is
    absent or not finite (a folder without the columns, or a run timed once)."""
    if row is None:
        return None
    ends = (num(row.get(lo)), num(row.get(hi)))
    return None if ends[0] is None or ends[1] is None else (ends[0], ends[1])


def fmt_ms_ci(seconds: Any, ci: Interval, unit: str = "") -> str:
    """Seconds as milliseconds with their 95% interval: ``0.0123 [0.0120, 0.0127]``, or
    ``0.0123 (no interval)``; ``unit`` follows the point (``" ms"`` in a sentence)."""
    point = fmt_ms(seconds)
    if point == DASH:
        return DASH
    if ci is None:
        return f"{point}{unit} ({NO_INTERVAL})"
    return f"{point}{unit} [{fmt_ms(ci[0])}, {fmt_ms(ci[1])}]"


def _ratio_decimals(value: float) -> int:
    """One decimal from 1 up, two significant figures below (0.21, 0.021)."""
    if abs(value) >= 1 or value == 0:
        return 1
    return max(1 - math.floor(math.log10(abs(value))), 1)


def fmt_ratio_ci(value: Any, ci: Interval) -> str:
    """A time ratio with its 95% interval, the ends to the point's decimals: ``48.5× [45.1, 52.0]``,
    ``0.21× [0.19, 0.24]``, or ``48.5× (no interval)``."""
    v = num(value)
    if v is None:
        return DASH
    d = _ratio_decimals(v)
    if ci is None:
        return f"{v:.{d}f}× ({NO_INTERVAL})"
    return f"{v:.{d}f}× [{ci[0]:.{d}f}, {ci[1]:.{d}f}]"


def fmt_factor(value: float) -> str:
    """A factor between two ratios: ``2.7×``, ``0.45×``."""
    return f"{value:.{_ratio_decimals(value)}f}×"


def fmt_ms(seconds: Any) -> str:
    """Seconds printed as milliseconds, three significant figures."""
    v = num(seconds)
    return DASH if v is None else fmt_sig(v * 1e3)


def fmt_pct(fraction: Any) -> str:
    """A fraction printed as a percentage, two significant figures."""
    v = num(fraction)
    return DASH if v is None else fmt_sig(v * 100.0, 2) + "%"


def fmt_int(value: Any) -> str:
    """A count."""
    v = num(value)
    return DASH if v is None else str(int(v))


def truncated(value: Any) -> str:
    """A ratio truncated to a whole number, as the paper prints its ratios."""
    v = num(value)
    return DASH if v is None else str(math.floor(v))


#: Entries of a list printed in full; a longer list is cut after them, with its length.
LIST_SHOWN = 12


def fmt_value(value: Any) -> str:
    """A parameter value (a JSON value) as readable text: lists in brackets, dicts as k=v pairs."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        shown = [fmt_value(v) for v in value[:LIST_SHOWN]]
        if len(value) > LIST_SHOWN:  # a solver's per-constraint flags: hundreds of entries
            shown.append(f"... ({len(value)} values)")
        return "[" + ", ".join(shown) + "]"
    if isinstance(value, dict):
        return "; ".join(f"{k}={fmt_value(v)}" for k, v in value.items()) or "{}"
    return str(value)


def escaped(text: Any) -> str:
    """Text as one printable line: a newline or other control character is shown escaped
    (``\\n``), so a value from a scenario file can never break or fake the report's lines."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode() for c in str(text))


def _cell(text: Any) -> str:
    return escaped(text).replace("|", "\\|")


def md_table(
    title: str, header: Sequence[str], rows: Iterable[Sequence[Any]], note: str | None = None
) -> list[str]:
    """A pipe table preceded by its one-line bold title (so two reports diff cleanly) and, if
    given, a one-line ``note`` under the title (what the table's brackets are)."""
    lines = [f"**{title}**", ""] + ([note, ""] if note else [])
    lines.append("| " + " | ".join(_cell(h) for h in header) + " |")
    lines.append("|" + "|".join(" --- " for _ in header) + "|")
    for r in rows:
        lines.append("| " + " | ".join(_cell(c) for c in r) + " |")
    lines.append("")
    return lines


def bullets(items: Iterable[str]) -> list[str]:
    """A bullet list followed by its blank line."""
    return [f"- {i}" for i in items] + [""]
