"""Multi-output sparse GP: one independent :class:`SparseGP` per output column, shared inputs."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from ._checks import check_point, check_X
from ._threads import core_share
from .means import MeanStack
from .predictor import PointPredictor
from .side_by_side import SIDE_BY_SIDE, fit_side_by_side
from .sparse import SparseGP

__all__ = ["MultiOutputSparseGP"]


class MultiOutputSparseGP:
    """Independent sparse GPs, one per column of ``Y`` (n, p), on the same inputs.

    Every output has its own active set and hyperparameters. The outputs are either made from
    shared settings, ``MultiOutputSparseGP(**kwargs)`` with the :class:`SparseGP` keywords
    (``params``, if given, applies to each output; p is fixed by each fit, or by the first
    update), or given, ``MultiOutputSparseGP(models=[...])`` (per-output settings such as
    seeds, hyperparameters or bounds; p is the number of models). :meth:`predict_one` evaluates
    every output with one stacked :class:`~gp_ctc.gp.predictor.PointPredictor`; update the
    outputs through this object (not through ``models_``) so that it is rebuilt.

    Args:
        models: The per-output models, or None to make them from ``kwargs``.
        **kwargs: Shared :class:`SparseGP` arguments (only without ``models``).

    Raises:
        InputError: On bad arguments, or both ``models`` and ``kwargs``.
    """

    def __init__(self, models: Sequence[SparseGP] | None = None, **kwargs) -> None:
        if models is not None:
            if kwargs or not models or not all(isinstance(g, SparseGP) for g in models):
                raise InputError("MultiOutputSparseGP takes either a non-empty list of SparseGP "
                                 "models or SparseGP keyword arguments, not both")
            self.settings: dict | None = None
            self.models_: list[SparseGP] = list(models)
        else:
            self.settings = SparseGP(**kwargs).settings  # validates the arguments once, early
            self.models_ = []
        self._predictor: PointPredictor | None = None
        self._means: MeanStack | None = None
        self._stale: set[int] = set()  # outputs changed since the mean stack last saw them

    def _changed(self, k: int | None = None) -> None:
        """Output ``k`` (None: every output) has changed: the predictors must see it."""
        self._predictor = None
        if k is None:
            self._means = None
        else:
            self._stale.add(k)

    def _outputs(self, p: int) -> list[SparseGP]:
        """Models for p outputs: fresh ones from the shared settings, or the given ones."""
        if self.settings is not None:
            return [SparseGP(**self.settings) for _ in range(p)]
        if p != len(self.models_):
            raise InputError(f"y has {p} outputs, the model {len(self.models_)}")
        return self.models_

    @staticmethod
    def _as_2d(Y, n: int | None = None) -> np.ndarray:
        """Targets as (n, p) float64."""
        Y = np.asarray(Y, dtype=float)
        if Y.ndim == 1:
            Y = Y[:, None]
        if Y.ndim != 2 or (n is not None and Y.shape[0] != n):
            raise InputError(f"y has shape {Y.shape}, expected ({n}, p)")
        return Y

    def fit(self, X, Y, active=None, workers: int | None = None,
            how: str | None = None) -> MultiOutputSparseGP:
        """Fit one model per output; ``active`` (optional) is shared by every output.

        The outputs are independent, so they are fitted side by side, ``workers`` at a time,
        in forked processes or in threads (:func:`~gp_ctc.gp.side_by_side.fit_side_by_side`).
        Each model keeps its own seed, so the fits equal the one-by-one ones to the last bit
        whatever the order.

        Args:
            X: Inputs, shape (n, d).
            Y: Targets, shape (n, p) (or (n,) for p = 1).
            active: Optional active indices into X, shape (m,).
            workers: Fits at a time; None: one per core (or the
                :func:`~gp_ctc.gp.fit_threads` in force), at most p. One when a model may use
                several BLAS threads itself (``blas_threads`` other than 1).
            how: ``"processes"`` or ``"threads"``; None: forked processes where
                :func:`~gp_ctc.gp.side_by_side.forked_processes_available`, else threads.

        Returns:
            self.
        """
        if how is not None and how not in SIDE_BY_SIDE:
            raise InputError(f"how must be one of {SIDE_BY_SIDE} or None, got {how!r}")
        X = check_X(X)
        Y = self._as_2d(Y, len(X))
        models = self._outputs(Y.shape[1])
        workers = _fit_workers(workers, models)
        if workers == 1:
            for k, model in enumerate(models):
                model.fit(X, Y[:, k], active)
        else:
            fit_side_by_side(models, X, Y, active, workers, how)
        self.models_ = models
        self._changed()
        return self

    def _check(self) -> None:
        """Raise if there are no per-output models."""
        if not self.models_:
            raise RuntimeError("MultiOutputSparseGP is not fitted: call fit(X, Y) or "
                               "update(x, y) first")

    @property
    def n_outputs_(self) -> int:
        """Number of outputs p."""
        return len(self.models_)

    def predict(self, Xs, return_std: bool = False):
        """Means (and latent stds), each of shape (ns, p)."""
        self._check()
        outs = [g.predict(Xs, return_std=True) if return_std else g.predict(Xs)
                for g in self.models_]
        if not return_std:
            return np.column_stack(outs)
        return np.column_stack([o[0] for o in outs]), np.column_stack([o[1] for o in outs])

    def point_predictor(self) -> PointPredictor:
        """The stacked single-point predictor of every output (built after each fit or update:
        with triangular inverses when no output has been updated online, else with solves).

        Its ``predict(x)`` takes an unchecked float64 ``x`` of shape (d,): the control-loop path.
        """
        self._check()
        if self._predictor is None:
            self._predictor = PointPredictor([g.posterior_ for g in self.models_],
                                             all(g.n_updates_ == 0 for g in self.models_))
        return self._predictor

    def predict_mean_point(self, x: np.ndarray) -> np.ndarray:
        """Means alone, shape (p,), at an unchecked float64 ``x`` of shape (d,): the control
        law's path (a :class:`~gp_ctc.gp.means.MeanStack`; an online update of one output
        refreshes that output's row only)."""
        self._check()
        means = self._means
        if means is None:
            means = self._means = MeanStack([g.mean_terms_ for g in self.models_])
            self._stale.clear()
        while self._stale:
            k = self._stale.pop()
            means.refresh(k, *self.models_[k].mean_terms_)
        return means(x)

    def predict_one(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Mean and latent std at one input ``x`` (d,), each of shape (p,)."""
        pred = self.point_predictor()
        return pred.predict(check_point(x, pred.d))

    def update(self, x, y) -> np.ndarray:
        """Online update of every output with one point; ``y`` has shape (p,).

        On a never-fitted model from shared settings the first call fixes p. Returns a (p,)
        bool array telling which outputs inserted the point into their active set.
        """
        yv = np.atleast_1d(np.asarray(y, dtype=float))
        if yv.ndim != 1:
            raise InputError(f"y has shape {np.shape(y)}, expected (p,)")
        if not self.models_:
            self.models_ = self._outputs(len(yv))
        if len(yv) != len(self.models_):
            raise InputError(f"y has shape {yv.shape}, expected ({len(self.models_)},)")
        self._changed()
        return np.array([g.update(x, yk) for g, yk in zip(self.models_, yv, strict=True)])

    def update_output(self, k: int, x, y, finish: bool = True) -> bool:
        """Online update of output ``k`` alone with one point; returns whether it was inserted.

        The outputs are independent, so updating every output with the same point, one call
        each in any order (spread over several control steps, say), gives the models
        :meth:`update` gives; ``finish=False`` splits the output's update into stages as
        :meth:`SparseGP.update` does (:meth:`finish_output` does the others).
        """
        self._output(k)
        self._changed(k)
        return self.models_[k].update(x, y, finish)

    def finish_output(self, k: int, stages: int | None = None) -> bool:
        """The next ``stages`` stages (None: all) of output ``k``'s unfinished update; returns
        whether its point was inserted (:meth:`SparseGP.finish_update`)."""
        self._output(k)
        self._changed(k)
        return self.models_[k].finish_update(stages)

    def output_pending(self, k: int) -> bool:
        """Whether output ``k`` has an unfinished update (:attr:`SparseGP.update_pending_`)."""
        self._output(k)
        return self.models_[k].update_pending_

    def _output(self, k: int) -> None:
        """Raise unless output ``k`` exists."""
        self._check()
        if not 0 <= k < len(self.models_):
            raise InputError(f"output {k} does not exist: the model has {len(self.models_)}")

    @property
    def params_(self) -> list[dict]:
        """Hyperparameters of each output."""
        self._check()
        return [g.params_ for g in self.models_]

    @property
    def active_(self) -> list[np.ndarray]:
        """Active indices of each output."""
        self._check()
        return [g.active_ for g in self.models_]

    def log_marginal_likelihood(self) -> float:
        """Sum over the independent outputs of their objectives."""
        self._check()
        return float(sum(g.log_marginal_likelihood() for g in self.models_))

    def save(self, path) -> None:
        """Write the model to a versioned ``.npz`` file (written whole or not at all)."""
        from .io import save_model

        save_model(self, path)

    @classmethod
    def load(cls, path) -> MultiOutputSparseGP:
        """Read a model written by :meth:`save`.

        Raises:
            InputError: If the file cannot be read or holds another kind of model.
        """
        from .io import load_model

        model = load_model(path)
        if not isinstance(model, cls):
            raise InputError(f"{path}: holds a {type(model).__name__}, not a {cls.__name__}")
        return model


def _fit_workers(workers: int | None, models: Sequence[SparseGP]) -> int:
    """Fits at a time for ``models`` side by side (see :meth:`MultiOutputSparseGP.fit`)."""
    if workers is not None and (int(workers) != workers or workers < 1):
        raise InputError(f"workers must be a positive integer or None, got {workers!r}")
    if any(g.blas_threads != 1 for g in models):
        return 1
    limit = core_share() if workers is None else int(workers)
    return min(len(models), limit)
