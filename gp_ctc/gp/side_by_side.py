"""Independent sparse GPs on the same inputs fitted side by side: in forked processes, or in
threads.

A fit's time is in BLAS products and NumPy kernels, which release the GIL, but also in the
small products of its pilots and the L-BFGS-B loop between them, which hold it. Two threads
fitting the Panda's seven joints (23,356 samples, m = 100) took 19.4 s where two forked
processes took 16.2 s and one process 28.9 s, the models the same to the last bit either way
(docs/gp-notes.md, round 13). So the fits run in processes where forking is cheap and silent:
on Linux up to Python 3.11 (a forked child inherits the data and the imported package; a
spawned one would import the package again, ~4 s; from Python 3.12 on, forking a process that
has other threads, as OpenBLAS's, raises a DeprecationWarning), outside daemonic processes.
Elsewhere they run in threads.
"""

from __future__ import annotations

import multiprocessing
import sys
import warnings
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np

from ._threads import blas_limit
from .sparse import SparseGP
from .state import SparseGPState

__all__ = ["SIDE_BY_SIDE", "fit_side_by_side", "forked_processes_available"]

SIDE_BY_SIDE = ("processes", "threads")
"""Values of ``how``: fits in forked processes, or in threads of this process."""

_WORK: list = []  # (models, X, Y, active) of the fits being forked: the children inherit it


def forked_processes_available() -> bool:
    """Whether fits side by side default to forked processes here: Linux, Python < 3.12, and
    not inside a daemonic process (which may not have children)."""
    return (sys.platform.startswith("linux") and sys.version_info < (3, 12)
            and not multiprocessing.current_process().daemon)


def fit_side_by_side(models: Sequence[SparseGP], X: np.ndarray, Y: np.ndarray,
                     active: np.ndarray | None, workers: int, how: str | None = None) -> None:
    """Fit ``models[k]`` on ``X`` (n, d) and ``Y[:, k]`` (n, p), ``workers`` at a time.

    Each model keeps its own seed and BLAS runs one thread in every fit, so the models equal
    the one-by-one fits to the last bit whatever ``how`` and the order. Warnings a fit raises
    in a child process are raised again here, in the order of the models.

    Args:
        models: The models, one per column of ``Y``; fitted in place.
        X: Inputs, shape (n, d), validated.
        Y: Targets, shape (n, p).
        active: Active indices shared by every model, shape (m,), or None.
        workers: Fits at a time (>= 2).
        how: ``"processes"``, ``"threads"``, or None: processes where
            :func:`forked_processes_available`, else threads.
    """
    if how is None:
        how = "processes" if forked_processes_available() else "threads"
    if how == "threads":
        with blas_limit(1), ThreadPoolExecutor(workers) as pool:
            list(pool.map(lambda k: models[k].fit(X, Y[:, k], active), range(len(models))))
        return
    _WORK.append((models, X, Y, active))
    try:
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
            outcomes = list(pool.map(_fit_in_child, range(len(models))))
    finally:
        _WORK.pop()
    for model, (state, caught) in zip(models, outcomes, strict=True):
        for message, category in caught:
            warnings.warn(message, category, stacklevel=3)
        model.load_state(state)


def _fit_in_child(k: int) -> tuple[SparseGPState, list[tuple[str, type[Warning]]]]:
    """In a forked child: fit model ``k`` of the inherited work; its state and its warnings."""
    models, X, Y, active = _WORK[-1]
    with warnings.catch_warnings(record=True) as caught:  # the fit limits BLAS itself
        warnings.simplefilter("always")
        model = models[k].fit(X, Y[:, k], active)
    return model.state(), [(str(w.message), w.category) for w in caught]
