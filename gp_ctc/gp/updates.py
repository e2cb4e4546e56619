"""Online learning methods of :class:`~gp_ctc.gp.SparseGP`: update, re-optimisation schedule."""

from __future__ import annotations

import copy
import itertools
import math
from collections.abc import Generator

import numpy as np

from ..errors import InputError, NumericalError
from . import hyper
from ._checks import check_point
from .background import ReoptimizeJob, ReoptimizeStats
from .fitting import search_bounds
from .online import Pushed, insertion_due, insertion_work, online_add
from .online_state import empty_state, refactor, refactor_work, refresh_alpha, state_from_data

__all__ = ["REFACTOR_CHUNK", "UPDATE_STAGES", "OnlineUpdates"]

UPDATE_STAGES = 1
"""Stages of an ordinary :meth:`SparseGP.update <gp_ctc.gp.SparseGP.update>`: the point's
prediction error, its entry into the window (the oldest point out) and the active-set decision,
in one (:func:`~gp_ctc.gp.online.online_add`, one compiled call for the O(m²) factor work). An
insertion, a deletion, a re-optimisation's submission and each :data:`REFACTOR_CHUNK` window
points of a refactorisation add one or two each."""

REFACTOR_CHUNK = 25
"""Window points per stage of a staged refactorisation (their kernel columns, triangular solves
and share of M, one compiled call: ~35 µs in the control loop for 50 active points of 8
inputs)."""


class OnlineUpdates:
    """The online half of :class:`~gp_ctc.gp.SparseGP` (a mixin on its attributes).

    An update is a generator of stages (``self._work``): :meth:`update` runs the first,
    :meth:`finish_update` the others, so that a control loop can bound its work per step.
    """

    def update(self, x, y, finish: bool = True) -> bool:
        """Online update with one point (works on fitted and never-fitted models).

        The point joins the window of the ``online.window`` most recent points; it becomes
        active when ``|y - mu(x)| > insert_threshold * sqrt(noise_var)`` (or the set is empty);
        above the ``n_active`` budget the active point with the smallest eq.-28 score
        ``|delta_i alpha_i|`` (``delta_i = |y_i - mu(x_i)|``) is deleted. Every
        ``reoptimize_every`` updates the hyperparameters are re-optimised on the window, in this
        update or off the calling thread (``online.reoptimize``; :attr:`reoptimizations_`).

        Args:
            x: Input, shape (d,).
            y: Target (scalar).
            finish: False does only the first of the update's stages (the point's entry into
                the window with the active-set decision: all of an ordinary update) and leaves
                the others to :meth:`finish_update`, so that a control loop can spread one
                update over several steps: an insertion, a deletion, a re-optimisation's
                submission, and a refactorisation (applying a re-optimisation, or the periodic
                one) in stages of :data:`REFACTOR_CHUNK` window points; each up to ~0.1 ms
                (:attr:`update_pending_` says whether any are left). In between the model is
                a consistent one of the data so far; the finished model is the same up to
                rounding. The next :meth:`update` (and :meth:`set_params`, :meth:`state`)
                finishes a pending one first.

        Returns:
            True if the point was inserted into the active set (False while unfinished).
        """
        if self.d_ is None:
            self.d_ = int(np.asarray(x).reshape(-1).shape[0])
        x = check_point(x, self.d_)
        y = float(y)
        if not math.isfinite(y):
            raise InputError("y contains NaN or inf")
        self.finish_update()
        if self._online is None:
            self._start_online()
        st, opts = self._online, self.online
        pushed = online_add(st, x, y, self._n_seen)  # the first stage, without generators
        self._n_seen += 1
        self._n_updates += 1
        self._predictor = None
        l_row = insertion_due(st, pushed, opts.insert_threshold, opts.novelty_threshold)
        refresh_alpha(st)
        if l_row is None and not self._reoptimize_due() and not self._scheduled(opts.refactor_every):
            return False  # an ordinary update: nothing left to do
        self._work = self._later_work(pushed, l_row, staged=not finish)
        return self.finish_update() if finish else False

    def start_online(self, d: int) -> None:
        """Set up the online state now, for inputs of size ``d``, so that the first
        :meth:`update` costs what any other does (a control loop calls this before it starts;
        :meth:`update` otherwise does it on the first point). Nothing changes if it is set up
        already."""
        if self.d_ is None:
            self.d_ = int(d)
        elif int(d) != self.d_:
            raise InputError(f"start_online: inputs of size {d}, the model has {self.d_}")
        self.finish_update()
        if self._online is None:
            self._start_online()

    def finish_update(self, stages: int | None = None) -> bool:
        """Do the next ``stages`` stages (None: all) of an ``update(x, y, finish=False)``;
        returns whether the point was inserted (False until the last stage, or when no update
        is unfinished)."""
        work = self._work
        if work is None:
            return False
        self._predictor = None
        try:
            for _ in itertools.repeat(None) if stages is None else range(stages):
                next(work)
        except StopIteration as stop:
            self._work = None
            return bool(stop.value)
        except BaseException:
            self._work = None
            raise
        return False

    @property
    def update_pending_(self) -> bool:
        """Whether an ``update(x, y, finish=False)`` has stages left."""
        return self._work is not None

    def _later_work(self, pushed: Pushed, l_row: np.ndarray | None,
                    staged: bool) -> Generator[None, None, bool]:
        """An update's stages after the first: the insertion (and deletion) if one was decided,
        a re-optimisation's work when due, a periodic refactorisation; returns whether the
        point was inserted."""
        st, opts = self._online, self.online
        inserted = False
        if l_row is not None:
            inserted = yield from insertion_work(st, pushed, l_row, self._budget, opts.min_cond_var,
                                                 REFACTOR_CHUNK if staged else None)
        rebuilt = (yield from self._reoptimize_work(staged)) if self._reoptimize_due() else False
        if not rebuilt and self._scheduled(opts.refactor_every):
            yield from self._refactor_work(None, staged)
        return inserted

    def _refactor_work(self, params: dict | None, staged: bool) -> Generator[None, None, None]:
        """A refactorisation, in stages if ``staged`` (starting with a stage of its own)."""
        if staged:
            yield
        yield from refactor_work(self._online, params, REFACTOR_CHUNK if staged else None)

    @property
    def _budget(self) -> int:
        """The most active points an online model keeps: ``n_active``, or the window's size."""
        return self.online.window if self.n_active is None else self.n_active

    def _scheduled(self, every: int) -> bool:
        """Whether periodic work every ``every`` updates (0 = never) falls on this update."""
        return bool(every) and self._n_updates % every == self.online.schedule_offset % every

    def _start_online(self) -> None:
        """Online state from the fitted model's last window of data, or from nothing."""
        window = self.online.window
        if self.param_bounds is not None:  # converted here, not in a later (timed) update
            self._user_bounds = search_bounds(np.zeros((1, self.d_)), np.zeros(1), self.param_bounds)
        if self._post is not None:
            Xt, yt = self._tail
            self._online = state_from_data(Xt, yt, self._post.Xa, self._active_y, self._active,
                                           self.params_, window)
            return
        if self.params is not None:
            self.params_ = hyper.check_params(self.params, self.d_)
        else:
            self.params_ = hyper.default_params(self.d_)
            self._auto_params = True
        self._online = empty_state(self.d_, self.params_, window, capacity=self._budget + 1)

    def _reoptimize_due(self) -> bool:
        """Whether :meth:`_reoptimize_work` has anything to do on this update (a cheap test that
        spares the ordinary update its generators)."""
        return (self._reopt.pending or self._auto_params
                or (self.optimize and self._scheduled(self.online.reoptimize_every)))

    def _reoptimize_work(self, staged: bool) -> Generator[None, None, bool]:
        """Apply a finished re-optimisation, initialise (auto mode) or re-optimise when due;
        returns whether the factors were rebuilt."""
        st, reopt = self._online, self._reopt
        rebuilt = reopt.mode != "inline" and (yield from self._apply_due_work(staged))
        due = self.optimize and self._scheduled(self.online.reoptimize_every)
        auto = self._auto_params and st.count >= self.online.min_auto_points
        if not due and not auto:
            return rebuilt
        if staged:
            yield  # the job's set-up (the window's copy, the bounds) in a stage of its own
        Xw, yw = self.window_
        params = hyper.init_params(Xw, yw) if auto else self.params_
        self._auto_params = False
        job = None
        if self.optimize and len(st.ya):
            job = ReoptimizeJob(Xw, yw, st.Xa.copy(), params, self.objective, self.fitting.maxiter,
                                self._search_bounds(Xw, yw), self.blas_threads)
        if reopt.mode == "inline" or auto:
            if reopt.mode == "inline" and job is not None:
                params = reopt.run_inline(job)
            self.params_ = params
            refactor(st, params)
            rebuilt = True
        if reopt.mode != "inline" and job is not None:
            if staged:
                yield  # pickling the job (the window) in a stage of its own
            reopt.submit(self._n_updates, job, send=not staged)
            if staged:
                yield  # and sending it to the worker in another
                reopt.send()
            rebuilt = (yield from self._apply_due_work(staged)) or rebuilt  # delay 0
        return rebuilt

    def _apply_due_work(self, staged: bool) -> Generator[None, None, bool]:
        """Swap in a finished re-optimisation that is due (its refactorisation in stages if
        ``staged``); returns whether it was applied. A result that cannot be applied is
        counted as a failure and changes nothing."""
        reopt = self._reopt
        due = reopt.take_due(self._n_updates)
        if due is None:
            return False
        params, planned = due
        try:
            params = hyper.check_params(params, self.d_)
            yield from self._refactor_work(params, staged)
        except (NumericalError, InputError) as exc:
            reopt.failed(exc)
            return False
        self.params_, self._auto_params = params, False
        self._predictor = None
        reopt.applied(self._n_updates, planned)
        return True

    def _search_bounds(self, Xw: np.ndarray, yw: np.ndarray) -> list[tuple[float, float]]:
        """The optimisation bounds for the window (user bounds converted once: ~0.1 ms)."""
        if self.param_bounds is None:
            return search_bounds(Xw, yw, None)
        if self._user_bounds is None:
            self._user_bounds = search_bounds(Xw, yw, self.param_bounds)
        return self._user_bounds

    def set_params(self, params: dict) -> None:
        """Replace the hyperparameters of an online model and refactorise its statistics on the
        current window and active set (what applying a re-optimisation does).

        Args:
            params: ``{"lengthscales" (d,), "signal_var", "noise_var"}``.

        Raises:
            InputError: On bad ``params``.
            NumericalError: If the factorisation fails (the model then keeps its parameters).
        """
        self.finish_update()
        if self._online is None:
            if self.d_ is None:
                raise RuntimeError("SparseGP has no data: call fit(X, y) or update(x, y) first")
            self._start_online()
        params = hyper.check_params(params, self.d_)
        refactor(self._online, params)  # leaves the state as it was if it fails
        self.params_, self._auto_params = params, False
        self._predictor = None

    @property
    def reoptimizations_(self) -> ReoptimizeStats:
        """What the online re-optimisations did since the last fit (a copy)."""
        return copy.deepcopy(self._reopt.stats)

    @property
    def reoptimization_pending(self) -> bool:
        """Whether a ``background`` / ``deferred`` re-optimisation awaits its application."""
        return self._reopt.pending

    def wait_reoptimization(self, timeout: float | None = None) -> bool:
        """Block until a ``background`` re-optimisation is done in the worker (tests, the end of
        a run); the next due update applies it. Returns whether none is still running."""
        return self._reopt.wait(timeout)

    def cancel_reoptimization(self) -> None:
        """Drop a pending re-optimisation (a job already running in the worker finishes there,
        unused); :meth:`fit` does this too."""
        self._reopt.cancel()

    @property
    def window_(self) -> tuple[np.ndarray, np.ndarray]:
        """The data online statistics are over, oldest first: ``(X (k, d), y (k,))`` (copies).

        After updates the window; after a fit, the fit's last ``online.window`` points (where
        the first update's window starts)."""
        st = self._online
        if st is None:
            if self._tail is None:
                raise RuntimeError("SparseGP is not fitted: no data yet")
            return self._tail[0].copy(), self._tail[1].copy()
        order = (np.arange(st.count) + (st.head - st.count)) % len(st.yw)
        return st.Xw[order], st.yw[order]  # fancy indexing copies

