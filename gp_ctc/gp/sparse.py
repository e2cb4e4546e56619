"""Sparse GP regression model (projected process / DTC posterior, VFE or DTC objective)."""

from __future__ import annotations

import copy
import math
import warnings

import numpy as np

from ..errors import InputError, NumericalError
from ._checks import check_active, check_point, check_X, check_Xy
from ._threads import blas_limit
from .background import Reoptimizer
from .fitting import fit_active_set
from .objective import OBJECTIVES, objective_value
from .online_state import OnlineState, state_posterior
from .options import FitOptions, OnlineOptions
from .posterior import Posterior, posterior_from_factors, predict_posterior
from .predictor import PointPredictor
from .selection import SELECTIONS
from .state import SparseGPState
from .updates import OnlineUpdates

__all__ = ["SparseGP"]


class SparseGP(OnlineUpdates):
    """Sparse GP regression with an ARD-RBF kernel and a projected-process posterior.

    Args:
        n_active: Active-set size m (the budget for :meth:`update` too). ``None`` means every
            training point is active in :meth:`fit` and a budget of ``online.window`` online.
            ``n_active > n`` in :meth:`fit` raises :class:`~gp_ctc.errors.InputError`.
        selection: ``"max_error"`` (greedy, eq. 27) or ``"random"``.
        objective: ``"vfe"`` (Titsias bound) or ``"dtc"`` (eq. 20).
        optimize: Fit hyperparameters by L-BFGS-B (EM alternation with the selection).
        params: Hyperparameters ``{"lengthscales", "signal_var", "noise_var"}``: initial
            values when ``optimize`` else fixed; ``None`` initialises from the data (see
            :attr:`FitOptions.multi_start`).
        seed: Seed of ``numpy.random.default_rng`` (random selection, optimisation subsets).
        param_bounds: Bounds for every hyperparameter optimisation (fit and online), as
            ``{"lengthscales": (lo, hi), "signal_var": (lo, hi), "noise_var": (lo, hi)}`` in
            natural units; None derives them from the data (:func:`hyper.log_bounds`). Prior
            knowledge here keeps re-optimisation on a short window from degenerate optima.
        fitting: Multi-start and EM settings of :meth:`fit` (default ``FitOptions()``).
        online: Settings of :meth:`update` (default ``OnlineOptions()``).
        blas_threads: BLAS threads used inside :meth:`fit`, online re-optimisation and batch
            :meth:`predict` (>= 256 points) when the optional package ``threadpoolctl`` is
            installed (``None`` = leave the BLAS library alone).

    Notes:
        The prior mean is zero (targets are not centred: subtract an offset yourself if the
        data have one). Fitted attributes: ``params_``, ``active_`` (insertion order),
        ``active_X_``, ``d_``, ``posterior_``, ``n_updates_``. :meth:`predict_one` is the
        allocation-light single-point path for control loops. Errors: bad arguments raise
        :class:`~gp_ctc.errors.InputError` (a ValueError) naming the argument; numerical
        failures raise :class:`~gp_ctc.errors.NumericalError` (a RuntimeError); using a model
        before ``fit``/``update`` raises ``RuntimeError``.
    """

    def __init__(
        self,
        n_active: int | None = 50,
        selection: str = "max_error",
        objective: str = "vfe",
        optimize: bool = True,
        params: dict | None = None,
        seed: int | None = 0,
        *,
        param_bounds: dict | None = None,
        fitting: FitOptions | None = None,
        online: OnlineOptions | None = None,
        blas_threads: int | None = 1,
    ) -> None:
        if selection not in SELECTIONS:
            raise InputError(f"selection must be one of {SELECTIONS}, got {selection!r}")
        if objective not in OBJECTIVES:
            raise InputError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
        if n_active is not None and (int(n_active) != n_active or n_active < 1):
            raise InputError(f"n_active must be a positive integer or None, got {n_active!r}")
        fitting = FitOptions() if fitting is None else fitting
        online = OnlineOptions() if online is None else online
        if not isinstance(fitting, FitOptions) or not isinstance(online, OnlineOptions):
            raise InputError(f"fitting must be a FitOptions and online an OnlineOptions, got "
                             f"{type(fitting).__name__} and {type(online).__name__}")
        self.n_active = None if n_active is None else int(n_active)
        self.selection, self.objective, self.optimize = selection, objective, bool(optimize)
        self.params, self.seed, self.param_bounds = params, seed, param_bounds
        self.fitting, self.online, self.blas_threads = fitting, online, blas_threads
        self._reset()

    @property
    def settings(self) -> dict:
        """The constructor arguments: ``SparseGP(**gp.settings)`` is an unfitted copy."""
        names = ("n_active", "selection", "objective", "optimize", "params", "seed",
                 "param_bounds", "fitting", "online", "blas_threads")
        return {name: getattr(self, name) for name in names}

    def _reset(self) -> None:
        """Forget any fitted or online state."""
        self.load_state(SparseGPState(self.settings))

    def load_state(self, st: SparseGPState) -> None:
        """Take the fitted and online state of a :meth:`state` snapshot, in place (the online
        statistics are copied). The snapshot's settings are not applied: it must come from a
        model with this one's settings; :meth:`from_state` builds a model with them.

        Raises:
            ValueError: ``st`` was made with another ``n_active``, ``selection`` or ``objective``.
        """
        for name in ("n_active", "selection", "objective"):
            if st.settings[name] != getattr(self, name):
                raise ValueError(f"load_state: the snapshot's {name}={st.settings[name]!r} is not "
                                 f"this model's {getattr(self, name)!r}; use SparseGP.from_state")
        self.d_, self.params_ = st.d, st.params
        self._n_seen, self._n_updates, self._auto_params = st.n_seen, st.n_updates, st.auto_params
        self._active, self._active_y, self._lml = st.active, st.active_y, st.objective_value
        self._post, self._tail = st.posterior, st.tail
        self._online: OnlineState | None = copy.deepcopy(st.online)
        self._predictor: PointPredictor | None = None
        self._work = None  # the stages left of an unfinished update (a generator)
        self._user_bounds: list | None = None  # param_bounds in log space, once converted
        old = getattr(self, "_reopt", None)
        if old is not None:
            old.cancel()
        self._reopt = Reoptimizer(self.online.reoptimize, self.online.reoptimize_delay)

    def state(self) -> SparseGPState:
        """A snapshot of the model (settings, fitted and online state) for saving or copying;
        an unfinished update is finished first."""
        self.finish_update()
        return SparseGPState(self.settings, self.d_, self.params_, self._n_seen, self._n_updates,
                             self._auto_params, self._active, self._active_y, self._lml,
                             self._post, self._tail, copy.deepcopy(self._online))

    @classmethod
    def from_state(cls, state: SparseGPState) -> SparseGP:
        """The model a :meth:`state` snapshot describes; predictions equal bit for bit."""
        gp = cls(**state.settings)
        gp.load_state(state)
        return gp

    # ------------------------------------------------------------------ fitting
    def fit(self, X, y, active=None) -> SparseGP:
        """Select the active set and (optionally) the hyperparameters.

        Args:
            X: Inputs, shape (n, d).
            y: Targets, shape (n,).
            active: Optional given active set (indices into X); then no selection is done.

        Returns:
            self.

        Raises:
            InputError: On bad data, ``n_active > n`` without ``active``, or bad indices.
            NumericalError: If a factorisation fails or the fitted objective is not finite.
        """
        X, y = check_Xy(X, y)
        n = len(X)
        m = n if self.n_active is None else self.n_active
        if m > n and active is None:
            raise InputError(f"n_active={m} exceeds the number of training points n={n}; "
                             "pass n_active=None to make every point active")
        given = None if active is None else check_active(active, n)
        self._reset()
        with blas_limit(self.blas_threads):
            res = fit_active_set(X, y, m, given=given, params=self.params,
                                 selection=self.selection, objective=self.objective,
                                 optimize=self.optimize, options=self.fitting,
                                 param_bounds=self.param_bounds, rng=np.random.default_rng(self.seed))
        if given is None and len(res.active) < m:  # said once, for the kept set
            warnings.warn(f"only {len(res.active)} of the requested {m} active points are "
                          "distinct enough under the fitted hyperparameters", RuntimeWarning,
                          stacklevel=2)
        window = self.online.window
        posterior = posterior_from_factors(res.factors, res.inputs, res.params)
        active_y = y[res.active].copy()
        if not np.array_equal(res.inputs, X[res.active]):
            active_y = predict_posterior(posterior, res.inputs)[0]  # refined: no data there
        self.load_state(SparseGPState(
            self.settings, X.shape[1], res.params, n, active=res.active,
            active_y=active_y, objective_value=res.value, posterior=posterior,
            tail=(X[-window:].copy(), y[-window:].copy())))
        return self

    # --------------------------------------------------------------- prediction
    @property
    def posterior_(self) -> Posterior:
        """The current predictor (batch fit, or the online state after updates; read-only)."""
        if self._online is not None:
            return state_posterior(self._online)
        if self._post is None:
            raise RuntimeError("SparseGP is not fitted: call fit(X, y) or update(x, y) first")
        return self._post

    @property
    def mean_terms_(self) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        """``(Xa (m, d), lengthscales (d,), signal_var, alpha (m,))``: the mean is
        ``k(x, Xa) @ alpha`` (shared arrays, read-only; cheaper than :attr:`posterior_` online)."""
        st = self._online
        if st is not None:
            return st.Xa, st.lengthscales, st.signal_var, st.alpha
        post = self.posterior_
        return post.Xa, post.lengthscales, post.signal_var, post.alpha

    def predict(self, Xs, return_std: bool = False):
        """Posterior mean (and std of the latent f, noise excluded) at test inputs.

        Args:
            Xs: Test inputs, shape (ns, d).
            return_std: Also return the standard deviation.

        Returns:
            ``mean`` of shape (ns,), or ``(mean, std)``.
        """
        post = self.posterior_
        Xs = check_X(Xs, "Xs", self.d_)
        with blas_limit(self.blas_threads if len(Xs) >= 256 else None):
            mean, var = predict_posterior(post, Xs, return_std)
        return (mean, np.sqrt(var)) if return_std else mean

    def predict_one(self, x) -> tuple[float, float]:
        """Mean and latent std at one input ``x`` of shape (d,), allocation-light.

        A :class:`~gp_ctc.gp.predictor.PointPredictor` built lazily: with triangular inverses
        after fit/load, with triangular solves right after an update (upgraded after a few
        calls); it agrees with :meth:`predict` to rounding error on well-conditioned problems.
        """
        pred = self._predictor
        if pred is None:
            pred = self._predictor = PointPredictor([self.posterior_], self._online is None)
        return pred.predict_single(check_point(x, self.d_))

    # -------------------------------------------------------------------- state
    @property
    def n_updates_(self) -> int:
        """Online updates since the last fit (0: predictions come from the batch fit)."""
        return self._n_updates

    @property
    def active_(self) -> np.ndarray:
        """Indices of the active points in insertion order (online points continue the
        numbering after the fitted data: the k-th point ever seen has index k - 1)."""
        if self._online is not None:
            return self._online.ids.copy()
        if self._active is None:
            raise RuntimeError("SparseGP is not fitted: no active set yet")
        return self._active.copy()

    @property
    def active_X_(self) -> np.ndarray:
        """Inputs of the active points, shape (m, d)."""
        return self.posterior_.Xa.copy()

    def log_marginal_likelihood(self) -> float:
        """Objective value (``objective``) at the fitted state; after online updates, on the
        window data with the current active set.

        Raises:
            NumericalError: If the online objective is not finite.
        """
        if self._online is not None:
            Xw, yw = self.window_
            if len(yw) == 0 or len(self._online.ya) == 0:
                raise RuntimeError("no window data yet: nothing to evaluate")
            value = objective_value(Xw, yw, self._online.Xa, self.params_, self.objective)
            if not math.isfinite(value):
                raise NumericalError(f"the {self.objective} objective on the online window is "
                                     f"{value}")
            return value
        if self._lml is None:
            raise RuntimeError("SparseGP is not fitted: call fit(X, y) first")
        return self._lml

    # ---------------------------------------------------------------------- io
    def save(self, path) -> None:
        """Write the model to a versioned ``.npz`` file (written whole or not at all)."""
        from .io import save_model

        save_model(self, path)

    @classmethod
    def load(cls, path) -> SparseGP:
        """Read a model written by :meth:`save`; predictions round-trip bit for bit.

        Raises:
            InputError: If the file cannot be read, is not such a model or has an unknown
                format version (the message names the file).
        """
        from .io import load_model

        model = load_model(path)
        if not isinstance(model, cls):
            raise InputError(f"{path}: holds a {type(model).__name__}, not a {cls.__name__}")
        return model
