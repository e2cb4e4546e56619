"""Run a sweep's cells on Dask distributed: an embedded LocalCluster, or an existing cluster.

Each cell is one Dask task (:func:`~gp_ctc.sweep.cells.run_cell`) that writes its own folder,
so the client only gathers small outcomes. With ``scheduler`` the tasks go to that cluster's
workers, which must have gp_ctc installed and see the sweep folder at the same path (a shared
file system, as the URDFs and meshes the spec names).
"""

from __future__ import annotations

import os
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from ..files import folder_lock, write_text_atomic
from ..progress import QUIET, Progress
from .cells import ERROR_FILE, CellOutcome, finished, run_cell
from .spec import SweepSpec
from .summary import write_summary

__all__ = ["SweepResult", "run_sweep"]


@dataclass(frozen=True)
class SweepResult:
    """A sweep's outcome: one :class:`~gp_ctc.sweep.cells.CellOutcome` per cell (spec order),
    the wall time [s] and the summary files written."""

    outcomes: tuple[CellOutcome, ...]
    wall_seconds: float
    index: Path

    @property
    def failed(self) -> list[CellOutcome]:
        """The cells that failed."""
        return [o for o in self.outcomes if o.status == "failed"]


def _client(workers: int | None, scheduler: str | None):
    """A Dask client: on ``scheduler``'s cluster, or on a new LocalCluster of ``workers``
    processes with one thread each (default: one per core)."""
    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            return Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError) as exc:
            raise InputError(f"--scheduler {scheduler}: cannot reach a Dask scheduler there ({exc})") from exc
    n = workers or os.cpu_count() or 1
    # the workers' environment without the nanny's MALLOC_TRIM_THRESHOLD_ (see
    # cells._steady_malloc: it made GP fits ~3x slower); the dashboard on a free port (a
    # scheduler started by hand holds the default 8787)
    with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0")
    return Client(cluster), cluster


def run_sweep(spec: SweepSpec, out: str | os.PathLike, workers: int | None = None,
              scheduler: str | None = None, progress: Progress = QUIET) -> SweepResult:
    """Run every cell of ``spec`` not already finished into ``out``, then write the summary.

    Holds ``out``'s lock for the whole sweep (a second sweep into it is refused). Finished cells
    (``metrics.json`` recording the cell's config) are skipped without a task; the others run
    as Dask tasks, the costliest first. A failed cell writes ``error.txt`` and the sweep goes on;
    a worker that dies takes its cell down as failed. ``summary.csv``, ``summary.json`` and
    ``index.html`` are rebuilt from what is on disk at the end (and were removed at the start,
    so an interrupted sweep leaves none describing cells it did not finish).

    Args:
        spec: The checked spec (:func:`~gp_ctc.sweep.spec.load_spec`).
        out: The sweep's folder.
        workers: LocalCluster worker processes (default: the number of cores); not with
            ``scheduler``.
        scheduler: Address of an existing Dask scheduler (``tcp://host:8786``), or None.
        progress: Progress lines (one per finished cell).
    """
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be >= 1, got {workers}")
    if workers is not None and scheduler is not None:
        raise InputError("--workers sizes the embedded LocalCluster; with --scheduler the cluster's "
                         "own workers run the cells (give one or the other)")
    start = time.perf_counter()
    with folder_lock(out, "--out") as root:
        root.mkdir(exist_ok=True)
        for stale in ("summary.csv", "summary.json", "index.html"):
            (root / stale).unlink(missing_ok=True)
        outcomes = {cell.folder: CellOutcome(str(cell.folder), "skipped")
                    for cell in spec.cells if finished(cell, root)}
        todo = sorted((c for c in spec.cells if c.folder not in outcomes), key=lambda c: -c.cost)
        progress("sweep", f"{len(spec.cells)} cells: {len(outcomes)} finished before, {len(todo)} to run")
        if todo:
            outcomes.update(_run(todo, root, workers, scheduler, progress, len(spec.cells) - len(todo),
                                 len(spec.cells)))
        ordered = tuple(outcomes[cell.folder] for cell in spec.cells)
        wall = time.perf_counter() - start
        index = write_summary(spec, root, ordered, wall)
    return SweepResult(ordered, wall, index)


def _run(todo, root: Path, workers, scheduler, progress: Progress, done: int, total: int) -> dict:
    from dask.distributed import as_completed

    client, cluster = _client(workers, scheduler)
    try:
        n = len(client.scheduler_info()["workers"])
        where = scheduler or f"a local cluster of {n} worker{'s' if n != 1 else ''}"
        progress("sweep", f"running {len(todo)} cells on {where}")
        run = uuid.uuid4().hex[:8]  # task keys unique to this sweep: a shared cluster may hold
        # another client's tasks for the same cells (another folder), and Dask dedupes by key
        futures = {client.submit(run_cell, cell, str(root), key=f"cell-{cell.folder}-{run}",
                                 pure=False, priority=cell.cost): cell
                   for cell in todo}
        outcomes = {}
        for future in as_completed(futures):
            cell = futures[future]
            try:
                outcome = future.result()
            except Exception as exc:  # noqa: BLE001  a dead worker, a lost connection: the cell failed
                message = f"{type(exc).__name__}: {exc}".splitlines()[0]
                write_text_atomic(root / cell.folder / ERROR_FILE, f"{message}\n\n(the task failed "
                                  "outside the run: its worker died or the cluster lost it)\n")
                outcome = CellOutcome(str(cell.folder), "failed", 0.0, message)
            outcomes[cell.folder] = outcome
            done += 1
            note = f" ({outcome.message})" if outcome.message else ""
            progress("sweep", f"{done}/{total} {outcome.folder}: {outcome.status} in "
                              f"{outcome.seconds:.0f} s{note}")
        return outcomes
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
