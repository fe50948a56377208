"""The results folder a sweep writes: a new one under ``results/``, an empty one it is given, or
the folder of an interrupted sweep to resume.

Every check of the folder is made before anything is written, and again under its lock, so of two
fresh sweeps given one folder one goes on and the other stops in one line. The messages name the
options of ``nmpcbench run`` that chose the folder (``--out``, ``--resume``).
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

from benchmarks.store.folder import ResultsFolder
from solvers.errors import ConfigError

RESULTS_ROOT = Path("results")  # where a sweep without --out writes, relative to the working dir


def open_for_run(out: str | None, *, resume: bool, root: Path = RESULTS_ROOT) -> ResultsFolder:
    """The folder a sweep writes, created if new and locked (the caller releases it).

    Args:
        out: the folder given (``--out``), or None for a new one under ``root`` named by the time.
        resume: finish the interrupted sweep in ``out`` (``--resume``).

    Raises:
        ConfigError: ``--resume`` without a folder, an empty name, a path that is not a folder or
            cannot be used, a fresh ``out`` that is not empty.
        ResultsError: the folder to resume is not a results folder, or another process writes it.
    """
    if resume:
        if not out:
            raise ConfigError("--resume needs --out DIR (the folder of the interrupted sweep)")
        folder = ResultsFolder(out)
        folder.read_meta()  # raises when it is not a results folder
        folder.acquire()
        return folder
    if out is not None and not out.strip():
        raise ConfigError("--out needs a folder name, got an empty one")
    if out:
        return _fresh(Path(out))
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    path, i = root / stamp, 1
    while True:
        try:
            path.mkdir(parents=True)
            break
        except FileExistsError:
            path, i = root / f"{stamp}-{i}", i + 1
        except OSError as e:
            raise ConfigError(f"{path}: cannot create the results folder ({e.strerror})") from None
    folder = ResultsFolder(path)
    _acquire(folder)
    return folder


def _fresh(out: Path) -> ResultsFolder:
    """``--out`` for a new sweep: a folder that does not exist or is empty, created and locked."""
    not_empty = ConfigError(f"--out {out} exists and is not empty: use --resume, or another --out")
    folder = ResultsFolder(out)
    try:
        if out.exists() and not out.is_dir():
            raise ConfigError(f"--out {out} is not a folder")
        if not folder.is_empty():
            raise not_empty
    except OSError as e:
        raise ConfigError(f"--out {out}: cannot use it ({e.strerror or e})") from None
    _acquire(folder)  # created and locked first: of two fresh runs on it, one goes on
    if not folder.is_empty():
        folder.release()
        raise not_empty
    return folder


def _acquire(folder: ResultsFolder) -> None:
    """:meth:`ResultsFolder.acquire`, a folder that cannot be created or locked named as
    ``--out``."""
    try:
        folder.acquire()
    except ConfigError as e:
        raise ConfigError(f"--out {e}") from None
