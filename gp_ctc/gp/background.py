"""Hyperparameter re-optimisation off the control thread: the job, its schedule, its statistics."""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import NamedTuple

import numpy as np

from ..errors import NumericalError
from . import hyper
from ._threads import blas_limit
from .worker import Worker, shared_worker

__all__ = ["ReoptimizeJob", "ReoptimizeStats", "Reoptimizer", "reoptimize_job"]

_KEEP_ERRORS = 5  # messages of failed jobs kept per model


@dataclass(frozen=True)
class ReoptimizeJob:
    """Everything one re-optimisation needs: a pure function of these arrays and settings.

    Attributes:
        X: Window inputs, shape (k, d).
        y: Window targets, shape (k,).
        Xa: Active inputs, shape (m, d) (fixed during the optimisation).
        params: Starting hyperparameters ``{"lengthscales" (d,), "signal_var", "noise_var"}``.
        objective: ``"vfe"`` or ``"dtc"``.
        maxiter: L-BFGS-B iteration limit.
        bounds: Log-space bounds, d + 2 pairs (:func:`~gp_ctc.gp.fitting.search_bounds`).
        blas_threads: BLAS threads inside the job (None = leave the BLAS library alone).
    """

    X: np.ndarray
    y: np.ndarray
    Xa: np.ndarray
    params: dict
    objective: str
    maxiter: int
    bounds: list
    blas_threads: int | None = 1


def reoptimize_job(job: ReoptimizeJob) -> tuple[dict, float]:
    """Run one re-optimisation (in the worker process, or in the caller's for ``inline`` and
    ``deferred``).

    Returns:
        ``(params, seconds)``: the optimised hyperparameters and the job's wall time [s].

    Raises:
        NumericalError: If the optimisation fails or returns non-finite hyperparameters.
    """
    start = time.perf_counter()
    with blas_limit(job.blas_threads):
        params, _ = hyper.optimize_params(job.X, job.y, job.Xa, job.params, job.objective,
                                          job.maxiter, job.bounds)
    values = np.r_[params["lengthscales"], params["signal_var"], params["noise_var"]]
    if not (np.all(np.isfinite(values)) and np.all(values > 0.0)):
        raise NumericalError(f"re-optimisation returned invalid hyperparameters {params}")
    return params, time.perf_counter() - start


def _flat(run: Callable[[ReoptimizeJob], tuple[dict, float]],
          job: ReoptimizeJob) -> tuple[list[float], float]:
    """``run(job)`` (:func:`reoptimize_job`) in the worker, the hyperparameters as plain floats
    ``[*lengthscales, signal_var, noise_var]``: the control thread unpickles that reply in
    ~7 µs (~40 µs with an array, out of cache: the step that receives it)."""
    params, seconds = run(job)
    values = [*np.asarray(params["lengthscales"], float).tolist(), float(params["signal_var"]),
              float(params["noise_var"])]
    return values, seconds


def _unflat(values: list[float]) -> dict:
    """The hyperparameters :func:`_flat` flattened."""
    return {"lengthscales": np.array(values[:-2]), "signal_var": values[-2],
            "noise_var": values[-1]}


# ---------------------------------------------------------------------------- the schedule
@dataclass
class ReoptimizeStats:
    """What the re-optimisations of one model did (``SparseGP.reoptimizations_``).

    Attributes:
        mode: ``inline``, ``background`` or ``deferred``.
        submitted: Jobs started.
        applied: Results swapped in.
        failed: Jobs that raised (or whose result could not be applied, or were cancelled);
            the model kept its hyperparameters.
        skipped: Re-optimisations that fell due while another was pending.
        cancelled: Jobs dropped before their application (:meth:`Reoptimizer.cancel`).
        seconds: Wall time of each finished job [s] (in the worker for ``background``).
        late: Per applied result, the updates between its planned application (submission +
            ``reoptimize_delay``) and the update that applied it (always 0 unless
            ``background``).
        errors: Messages of the last few failures.
    """

    mode: str
    submitted: int = 0
    applied: int = 0
    failed: int = 0
    skipped: int = 0
    cancelled: int = 0
    seconds: list[float] = field(default_factory=list)
    late: list[int] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)


class _WorkerError(RuntimeError):
    """A job failed in the worker (the message names the worker's exception)."""


class _Pending(NamedTuple):
    """A submitted job: its planned update, and its worker and id (background) or its outcome
    (deferred)."""

    due: int
    worker: Worker | None
    job_id: int
    outcome: tuple[dict, float] | Exception | None


class Reoptimizer:
    """One model's re-optimisations: runs, submits and applies jobs under its mode.

    ``inline`` runs a job at once (:meth:`run_inline`, errors propagate). ``deferred`` and
    ``background`` :meth:`submit` a job at update n; :meth:`take_due` at a later update hands
    the result to the model, exactly at n + ``delay`` (``deferred``) or at the first update at
    or after it at which the worker is done (``background``; never blocking). The model applies
    a result inside one of its updates, so a reader of the model in the same thread (a control
    loop) sees either the old or the new hyperparameters, never a mix.

    Args:
        mode: ``inline``, ``background`` or ``deferred``.
        delay: Updates from submission to the planned application.
    """

    def __init__(self, mode: str, delay: int) -> None:
        self.mode, self.delay = mode, int(delay)
        self.stats = ReoptimizeStats(mode)
        self._pending: _Pending | None = None
        self._warned = False

    def __getstate__(self) -> dict:
        """Copies and pickles drop a job running in the worker (it belongs to this object)."""
        state = dict(self.__dict__)
        if self._pending is not None and self._pending.worker is not None:
            state["_pending"] = None
        return state

    @property
    def pending(self) -> bool:
        """Whether a submitted job has not been applied (or dropped) yet."""
        return self._pending is not None

    def run_inline(self, job: ReoptimizeJob) -> dict:
        """Run ``job`` now and count it as applied; returns the new hyperparameters."""
        self.stats.submitted += 1
        params, seconds = reoptimize_job(job)
        self.stats.seconds.append(seconds)
        self.stats.applied += 1
        self.stats.late.append(0)
        return params

    def submit(self, n: int, job: ReoptimizeJob, send: bool = True) -> None:
        """Start ``job`` at update ``n`` (skipped if one is pending); ``background`` with
        ``send=False`` only pickles it: :meth:`send` hands it to the worker."""
        if self._pending is not None:
            self.stats.skipped += 1
            return
        self.stats.submitted += 1
        if self.mode == "deferred":
            try:
                outcome = reoptimize_job(job)
            except Exception as exc:  # noqa: BLE001 - any failure leaves the old parameters
                outcome = exc
            self._pending = _Pending(n + self.delay, None, -1, outcome)
            return
        try:
            worker = shared_worker()
            self._pending = _Pending(n + self.delay, worker,
                                     worker.submit(partial(_flat, reoptimize_job), job, send), None)
        except Exception as exc:  # noqa: BLE001 - no worker: count it, keep learning
            self.failed(exc)

    def send(self) -> None:
        """Hand a submitted ``background`` job to the worker now (if it is idle; otherwise it
        goes when the worker has finished the jobs before it)."""
        if self._pending is not None and self._pending.worker is not None:
            self._pending.worker.pump()

    def take_due(self, n: int) -> tuple[dict, int] | None:
        """At update ``n``, a finished result that is due, as ``(params, planned update)``
        (the model then applies it and reports :meth:`applied` or :meth:`failed`); None when
        there is none (a job that failed is counted here)."""
        p = self._pending
        if p is None or n < p.due:
            return None
        outcome = p.outcome
        if p.worker is not None:
            done = p.worker.result(p.job_id)
            if done is None:
                return None
            ok, value = done
            outcome = (_unflat(value[0]), value[1]) if ok else _WorkerError(value)
        self._pending = None
        if isinstance(outcome, Exception):
            self.failed(outcome)
            return None
        params, seconds = outcome
        self.stats.seconds.append(seconds)
        return params, p.due

    def applied(self, n: int, planned: int) -> None:
        """Count a result applied at update ``n`` that was planned for update ``planned``."""
        self.stats.applied += 1
        self.stats.late.append(n - planned)

    def wait(self, timeout: float | None = None) -> bool:
        """Block until a job running in the worker is done (tests, the end of a run); the result
        is still handed out by :meth:`take_due`. Returns whether nothing is left running."""
        p = self._pending
        return p is None or p.worker is None or p.worker.wait(p.job_id, timeout)

    def cancel(self) -> None:
        """Drop a pending job (one already running finishes in the worker, unused)."""
        if self._pending is not None:
            self.stats.cancelled += 1
            if self._pending.worker is not None:
                self._pending.worker.drop(self._pending.job_id)
        self._pending = None

    def failed(self, exc: BaseException) -> None:
        """Count a failure (the model keeps its hyperparameters); warns on the first one."""
        self.stats.failed += 1
        message = str(exc) if isinstance(exc, _WorkerError) else f"{type(exc).__name__}: {exc}"
        self.stats.errors = [*self.stats.errors, message][-_KEEP_ERRORS:]
        if not self._warned:
            self._warned = True
            warnings.warn(f"{self.mode} hyperparameter re-optimisation failed ({message}); the "
                          "model keeps its hyperparameters", RuntimeWarning, stacklevel=4)
