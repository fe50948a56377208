"""A report written aside and swapped in whole: an interrupted report leaves the previous one.

``report.md``, ``report.pdf`` and ``figures/`` are written into ``DIR/.report-tmp-<pid>/``; only
when all three are there does :func:`swap_in` put them in place (the old ``figures/`` moved aside
into the temporary folder, the new one renamed in, the two files replaced, the temporary folder
deleted).
A report killed before that leaves the previous report as it was, and a stray temporary folder,
which the next report removes (:func:`remove_stale`).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

#: The files of a report, in its results folder.
REPORT_MD = "report.md"
REPORT_PDF = "report.pdf"
FIGURES_DIR = "figures"
TMP_PREFIX = ".report-tmp-"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale(folder: Path) -> None:
    """Delete the temporary folders of reports of ``folder`` that were killed (their process is
    gone); one of a report still running is left alone."""
    for tmp in folder.glob(TMP_PREFIX + "*"):
        pid = tmp.name.removeprefix(TMP_PREFIX)
        if not pid.isdigit() or int(pid) == os.getpid() or not _alive(int(pid)):
            shutil.rmtree(tmp, ignore_errors=True)


@contextmanager
def aside(folder: Path) -> Iterator[Path]:
    """A new, empty temporary folder inside ``folder``, deleted on leaving (whatever happened)."""
    remove_stale(folder)
    tmp = folder / f"{TMP_PREFIX}{os.getpid()}"
    tmp.mkdir()
    try:
        yield tmp
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def swap_in(tmp: Path, folder: Path) -> None:
    """Put the report written in ``tmp`` in place of the one in ``folder``."""
    figures = folder / FIGURES_DIR
    if figures.exists():
        figures.rename(tmp / f"{FIGURES_DIR}.old")
    (tmp / FIGURES_DIR).rename(figures)
    os.replace(tmp / REPORT_PDF, folder / REPORT_PDF)
    os.replace(tmp / REPORT_MD, folder / REPORT_MD)
