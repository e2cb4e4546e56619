"""One sweep cell: whether it is finished, running it whole on a worker, or writing its failure down.

A cell's folder holds either a finished run (``metrics.json`` and the rest, written whole by
:func:`~gp_ctc.scenarios.run_scenario`) or only ``error.txt`` (the failure's message and
traceback). Nothing else: a run killed mid-way leaves only a hidden temporary sibling, which the
next run into the same folder removes.
"""

from __future__ import annotations

import ctypes
import os
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from ..files import write_text_atomic
from ..gp import fit_threads
from ..reproduce import check_recorded_config
from ..scenarios import run_scenario
from .spec import Cell

__all__ = ["ERROR_FILE", "CellOutcome", "finished", "run_cell"]

ERROR_FILE = "error.txt"

_MMAP_THRESHOLD = 32 * 1024 * 1024
"""glibc's largest dynamic mmap threshold [bytes] (64-bit), where its own adaptation settles."""
_malloc_set = False


def _steady_malloc() -> None:
    """Undo the Dask nanny's ``MALLOC_TRIM_THRESHOLD_=65536`` in this worker process (glibc only).

    Setting any malloc threshold turns glibc's dynamic mmap threshold off, so every array above
    128 KiB is mapped and unmapped afresh: a GP fit's repeated (n, m) temporaries then spent a
    third of a worker's CPU time in the kernel, and a UR5 cell ran about 3× slower than the same
    run alone. The thresholds are set where the dynamic ones settle (mmap 32 MiB, trim twice
    that). The embedded LocalCluster does not set the variable at all; this covers workers
    started by hand (``dask worker``).
    """
    global _malloc_set
    if _malloc_set:
        return
    _malloc_set = True
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc: nothing to undo
        return
    m_trim_threshold, m_mmap_threshold = -1, -3
    mallopt(m_mmap_threshold, _MMAP_THRESHOLD)
    mallopt(m_trim_threshold, 2 * _MMAP_THRESHOLD)


@dataclass(frozen=True)
class CellOutcome:
    """What became of one cell.

    Attributes:
        folder: The cell's folder relative to the sweep's (``Cell.folder``), as text.
        status: ``done`` (run now), ``skipped`` (finished by an earlier sweep) or ``failed``.
        seconds: Wall time of the run [s] (0 when skipped).
        message: The failure's one-line message, or "".
    """

    folder: str
    status: str
    seconds: float = 0.0
    message: str = ""


def finished(cell: Cell, root: Path) -> bool:
    """Whether the cell's folder holds a finished run of exactly this cell's config."""
    folder = root / cell.folder
    if not (folder / "metrics.json").is_file():
        return False
    try:
        check_recorded_config(folder, cell.scenario, cell.config)
    except InputError:
        return False
    return True


def run_cell(cell: Cell, root: str) -> CellOutcome:
    """Run one cell into ``root/<cell.folder>`` as ``gp-ctc run`` would (a worker's task).

    The sweep submits only unfinished cells (:func:`finished`). The cell's fits run their
    outputs one at a time (:func:`~gp_ctc.gp.fit_threads`): each cell has one core, and the
    sweep's parallelism is its cells. A failure of any kind (a diverging
    run, a fit that fails, a bad URDF) writes ``error.txt`` in the cell's folder and is returned,
    not raised, so the sweep goes on.
    """
    if os.environ.get("MALLOC_TRIM_THRESHOLD_"):
        _steady_malloc()
    folder = Path(root) / cell.folder
    (folder / ERROR_FILE).unlink(missing_ok=True)  # an earlier failure's note: this is a new try
    start = time.perf_counter()
    try:
        with fit_threads(1):  # one core per cell: the sweep runs cells side by side
            run_scenario(cell.scenario, cell.config, folder)
    except Exception as exc:  # noqa: BLE001  any failure of one cell is that cell's, not the sweep's
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        if not isinstance(exc, InputError):
            message = f"{type(exc).__name__}: {message}"
        write_text_atomic(folder / ERROR_FILE,
                          message + "\n\n" + "".join(traceback.format_exception(exc)))
        return CellOutcome(str(cell.folder), "failed", time.perf_counter() - start, message)
    return CellOutcome(str(cell.folder), "done", time.perf_counter() - start)
