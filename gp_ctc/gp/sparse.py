"""Sparse GP regression model (projected process / DTC posterior, VFE or DTC objective)."""

from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import numpy as np
from scipy.linalg import lapack

from . import hyper
from ._checks import check_active, check_point, check_X, check_Xy
from ._threads import blas_limit
from .objective import OBJECTIVES, objective_from_factors, objective_value
from .online import OnlineState, empty_state, online_step, refactor, state_from_data, state_posterior
from .posterior import Posterior, posterior_factors, posterior_from_factors, predict_posterior
from .selection import SELECTIONS, greedy_max_error, random_active

__all__ = ["SparseGP"]


PILOT_POINTS = 2000
"""Multi-start: size of the random subset each start's pilot optimisation runs on."""
PILOT_ITERS = 15
"""Multi-start: L-BFGS-B iterations of each start's pilot optimisation."""


class _PointCache(NamedTuple):
    """Precomputed arrays for :meth:`SparseGP.predict_one` (m active points).

    ``P`` (inverse mode) holds ``signal_var * [alpha^T; L^-1; noise_std * L_A^-1]`` so one
    matrix-vector product gives the mean and both variance terms; in solve mode (right after an
    update, when building the inverses would cost more than it saves) ``P`` is None and two
    LAPACK triangular solves on the transposed (Fortran-ordered) factors are used instead.
    """

    Za: np.ndarray  # (m, d) active inputs divided by the lengthscales
    inv_ls: np.ndarray  # (d,)
    P: np.ndarray | None  # (2m + 1, m) or None (solve mode)
    m: int
    signal_var: float
    noise_var: float
    alpha: np.ndarray  # (m,)
    LT: np.ndarray  # (m, m) L^T, Fortran-ordered view
    LAT: np.ndarray  # (m, m) L_A^T, Fortran-ordered view


_UPGRADE_AFTER = 4  # predict_one calls in solve mode before the inverses are built


class SparseGP:
    """Sparse GP regression with an ARD-RBF kernel and a projected-process posterior.

    Args:
        n_active: Active-set size m (the budget for :meth:`update` too). ``None`` means every
            training point is active in :meth:`fit` and a budget of ``window`` online.
            ``n_active > n`` in :meth:`fit` raises ``ValueError``.
        selection: ``"max_error"`` (greedy, eq. 27) or ``"random"``.
        objective: ``"vfe"`` (Titsias bound) or ``"dtc"`` (eq. 20).
        optimize: Fit hyperparameters by L-BFGS-B (EM alternation with the selection).
        params: Hyperparameters ``{"lengthscales", "signal_var", "noise_var"}``: initial
            values when ``optimize`` else fixed; ``None`` initialises from the data (see
            ``multi_start``).
        seed: Seed of ``numpy.random.default_rng`` (random selection, optimisation subsets).
        window: Online: number of most recent points kept (bounded memory); the online
            statistics are over this window.
        reoptimize_every: Online: re-optimise the hyperparameters on the window every this many
            updates (0 = never; needs ``optimize=True``).
        insert_threshold: Online: insert a point when ``|y - mu(x)| > insert_threshold *
            sqrt(noise_var)`` (the ME criterion, eq. 27).
        novelty_threshold: Online: also insert a point whose prior variance given the active set
            exceeds this fraction of ``signal_var`` (the set no longer covers the data); 0 keeps
            the pure ME criterion of the report.
        param_bounds: Bounds for every hyperparameter optimisation (fit and online), as
            ``{"lengthscales": (lo, hi), "signal_var": (lo, hi), "noise_var": (lo, hi)}`` in
            natural units; None derives them from the data (:func:`hyper.log_bounds`). Prior
            knowledge here keeps re-optimisation on a short window from degenerate optima.
        multi_start: With ``params=None`` and ``optimize``, :meth:`fit` starts from the best of
            :func:`hyper.init_candidates` (9 lengthscale/noise starts) after a short pilot
            optimisation of each on a subset; False uses :func:`hyper.init_params` alone. A
            single start can slide into the all-noise optimum when the noise is far from its
            assumed 10 %.
        em_starts: With ``multi_start``, how many of the best pilot starts each run the full
            EM fit; the one whose final objective on all the data is highest is kept. The EM
            fit's outcome is a local optimum that even last-bit changes of the targets or the
            random optimisation subset can move (measured on the Panda's base joint: final
            objective 56,268 against 57,916, test nMSE 0.30 against 0.23), so more than one
            start guards against an unlucky one, at that many times the cost.
        max_em_rounds: Maximum select/optimise rounds in :meth:`fit`.
        em_tol: Stop EM when the objective improves by less than ``em_tol * max(1, |F|)``.
        maxiter: L-BFGS-B iterations per EM round.
        max_opt_points: Optimise hyperparameters on a random subset of at most this many
            points (selection always uses all); ``None`` = all points.
        min_auto_points: Online from scratch without ``params``: unit-scale defaults are used
            until the window holds this many points, then hyperparameters are initialised from
            the window (and optimised if ``optimize``).
        refactor_every: Online: recompute the factors from scratch every this many updates
            (0 = never) to stop rounding errors of the up/downdates from accumulating; the
            amortised cost is O(w m^2 / refactor_every) per update.
        min_cond_var: Online: a point is not inserted when its conditional prior variance
            given the active set is below ``min_cond_var * signal_var`` (near-duplicates;
            keeps ``K_I`` well conditioned).
        blas_threads: BLAS threads used inside :meth:`fit`, online re-optimisation and batch
            :meth:`predict` (>= 256 points) when the optional package ``threadpoolctl`` is
            installed (``None`` = leave the BLAS library alone). One thread is the default:
            multi-threaded OpenBLAS was measured several times slower for these many
            mid-sized products on 2 cores.

    Notes:
        The prior mean is zero (targets are not centred: subtract an offset yourself if the
        data have one). Fitted attributes: ``params_``, ``active_`` (insertion order),
        ``active_X_``, ``d_``. :meth:`predict_one` is the allocation-light single-point path
        for control loops. Errors: shape/NaN/empty problems raise ``ValueError`` naming the
        argument; using a model before ``fit``/``update`` raises ``RuntimeError``.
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
        window: int = 1000,
        reoptimize_every: int = 0,
        insert_threshold: float = 2.0,
        novelty_threshold: float = 0.0,
        param_bounds: dict | None = None,
        multi_start: bool = True,
        em_starts: int = 1,
        max_em_rounds: int = 5,
        em_tol: float = 1e-4,
        maxiter: int = 100,
        max_opt_points: int | None = 20000,
        min_auto_points: int = 20,
        refactor_every: int = 1000,
        min_cond_var: float = 1e-8,
        blas_threads: int | None = 1,
    ) -> None:
        if selection not in SELECTIONS:
            raise ValueError(f"selection must be one of {SELECTIONS}, got {selection!r}")
        if objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
        if n_active is not None and (int(n_active) != n_active or n_active < 1):
            raise ValueError(f"n_active must be a positive integer or None, got {n_active!r}")
        if (window < 1 or reoptimize_every < 0 or insert_threshold < 0 or max_em_rounds < 1
                or em_starts < 1):
            raise ValueError("window >= 1, reoptimize_every >= 0, insert_threshold >= 0, "
                             "max_em_rounds >= 1 and em_starts >= 1 are required")
        self.n_active = None if n_active is None else int(n_active)
        self.selection, self.objective, self.optimize = selection, objective, bool(optimize)
        self.params, self.seed = params, seed
        self.window, self.reoptimize_every = int(window), int(reoptimize_every)
        self.insert_threshold, self.max_em_rounds = float(insert_threshold), int(max_em_rounds)
        if not 0.0 <= novelty_threshold <= 1.0:
            raise ValueError(f"novelty_threshold must be in [0, 1], got {novelty_threshold}")
        self.novelty_threshold = float(novelty_threshold)
        self.param_bounds, self.multi_start = param_bounds, bool(multi_start)
        self.em_starts = int(em_starts)
        self.em_tol, self.maxiter = float(em_tol), int(maxiter)
        self.max_opt_points, self.min_auto_points = max_opt_points, int(min_auto_points)
        self.refactor_every, self.min_cond_var = int(refactor_every), float(min_cond_var)
        self.blas_threads = blas_threads
        self._reset()

    def _reset(self) -> None:
        """Forget any fitted or online state."""
        self.params_: dict | None = None
        self._active: np.ndarray | None = None
        self._active_y: np.ndarray | None = None
        self._post: Posterior | None = None
        self._online: OnlineState | None = None
        self._lml: float | None = None
        self._tail: tuple[np.ndarray, np.ndarray] | None = None
        self._n_seen = 0
        self._n_updates = 0
        self._auto_params = False
        self._cache: _PointCache | None = None
        self._cache_calls = 0
        self.d_: int | None = None

    # ------------------------------------------------------------------ fitting
    def fit(self, X, y, active=None) -> SparseGP:
        """Select the active set and (optionally) the hyperparameters.

        Args:
            X: Inputs, shape (n, d).
            y: Targets, shape (n,).
            active: Optional given active set (indices into X); then no selection is done.

        Returns:
            self.
        """
        X, y = check_Xy(X, y)
        with blas_limit(self.blas_threads):
            return self._fit(X, y, active)

    def _fit(self, X: np.ndarray, y: np.ndarray, active) -> SparseGP:
        """:meth:`fit` on validated data."""
        n, d = X.shape
        self._reset()
        self.d_ = d
        rng = np.random.default_rng(self.seed)
        m = n if self.n_active is None else self.n_active
        if m > n and active is None:
            raise ValueError(f"n_active={m} exceeds the number of training points n={n}; "
                             "pass n_active=None to make every point active")
        given = None if active is None else check_active(active, n)
        if self.params is not None:
            starts = [hyper.check_params(self.params, d)]
        elif self.optimize and self.multi_start:
            starts = self._best_starts(X, y, m, given, rng)
        else:
            starts = [hyper.init_params(X, y)]
        best = None
        for start in starts:  # one full fit per start; the highest final objective is kept
            idx, params = self._fit_from(X, y, m, given, start, rng)
            factors = posterior_factors(X, y, X[idx], params)  # for posterior and objective
            value = objective_from_factors(factors, y, params, self.objective)
            if best is None or value > best[0]:
                best = (value, idx, params, factors)
        self._lml, idx, params, factors = best
        if given is None and len(idx) < m:  # said once, for the kept set
            warnings.warn(f"only {len(idx)} of the requested {m} active points are distinct "
                          "enough under the fitted hyperparameters", RuntimeWarning, stacklevel=3)
        self.params_ = params
        self._active, self._active_y = idx, y[idx].copy()
        self._post = posterior_from_factors(factors, X[idx], params)
        self._tail = (X[-self.window:].copy(), y[-self.window:].copy())
        self._n_seen = n
        return self

    def _fit_from(self, X, y, m, given, params, rng) -> tuple[np.ndarray, dict]:
        """Active set and hyperparameters from one start: EM with selection, or the
        ``given`` set with its hyperparameters optimised (if ``optimize``)."""
        if given is None:
            return self._select_and_optimize(X, y, m, params, rng)
        if self.optimize:
            Xo, yo = self._opt_subset(X, y, rng)
            params, _ = hyper.optimize_params(Xo, yo, X[given], params, self.objective,
                                              self.maxiter, self._bounds(X, y))
        return given, params

    def _bounds(self, X: np.ndarray, y: np.ndarray) -> list[tuple[float, float]]:
        """Log-space optimisation bounds: the user's, or derived from the data."""
        if self.param_bounds is None:
            return hyper.log_bounds(X, y)
        return hyper.user_log_bounds(self.param_bounds, X.shape[1])

    def _best_starts(self, X, y, m, given, rng) -> list[dict]:
        """The ``em_starts`` best of :func:`hyper.init_candidates` after a short pilot
        optimisation, best first.

        Each start gets ``PILOT_ITERS`` L-BFGS-B iterations on a random pilot subset of at most
        ``PILOT_POINTS`` points, with the ``given`` active set or a random one of size m; the
        starts whose pilots reach the highest objectives are returned (their pilot-optimised
        values). Scoring the starts at their initial values instead was measured to pick
        starts that end in worse optima (GP benchmark: SMSE 0.034 against 0.016).
        """
        sub = rng.choice(len(X), size=min(PILOT_POINTS, len(X)), replace=False)
        Xp, yp = X[sub], y[sub]
        Xa = X[given] if given is not None else Xp[random_active(len(Xp), min(m, len(Xp)), rng)]
        bounds = self._bounds(X, y)
        pilots = [hyper.optimize_params(Xp, yp, Xa, start, self.objective, PILOT_ITERS, bounds)
                  for start in hyper.init_candidates(X, y)]
        ranked = sorted(pilots, key=lambda pilot: -pilot[1])  # stable: ties keep their order
        return [params for params, _ in ranked[: self.em_starts]]

    def _opt_subset(self, X, y, rng) -> tuple[np.ndarray, np.ndarray]:
        """At most ``max_opt_points`` random rows for hyperparameter optimisation."""
        if self.max_opt_points is None or len(X) <= self.max_opt_points:
            return X, y
        sub = np.sort(rng.choice(len(X), size=self.max_opt_points, replace=False))
        return X[sub], y[sub]

    def _select(self, X, y, m, params, rng) -> np.ndarray:
        """Active set of size m under the given hyperparameters."""
        if m == len(X):
            return np.arange(len(X), dtype=np.int64)
        if self.selection == "random":
            return random_active(len(X), m, rng)
        return greedy_max_error(X, y, params, m, warn=False).active

    def _select_and_optimize(self, X, y, m, params, rng) -> tuple[np.ndarray, dict]:
        """EM alternation: select with fixed hyperparameters, optimise with the set fixed."""
        idx = self._select(X, y, m, params, rng)
        if not self.optimize:
            return idx, params
        Xo, yo = self._opt_subset(X, y, rng)
        bounds = self._bounds(X, y)
        params, best = hyper.optimize_params(Xo, yo, X[idx], params, self.objective,
                                             self.maxiter, bounds)
        if self.selection == "random" or m == len(X):
            return idx, params
        for _ in range(self.max_em_rounds - 1):
            new_idx = self._select(X, y, m, params, rng)
            new_params, val = hyper.optimize_params(Xo, yo, X[new_idx], params, self.objective,
                                                    self.maxiter, bounds)
            improved = val - best
            if improved > 0:
                idx, params, best = new_idx, new_params, val
            if improved < self.em_tol * max(1.0, abs(best)):
                break
        return idx, params

    # --------------------------------------------------------------- prediction
    def _posterior(self) -> Posterior:
        """Current predictor, raising if there is none."""
        if self._online is not None:
            return state_posterior(self._online)
        if self._post is None:
            raise RuntimeError("SparseGP is not fitted: call fit(X, y) or update(x, y) first")
        return self._post

    def predict(self, Xs, return_std: bool = False):
        """Posterior mean (and std of the latent f, noise excluded) at test inputs.

        Args:
            Xs: Test inputs, shape (ns, d).
            return_std: Also return the standard deviation.

        Returns:
            ``mean`` of shape (ns,), or ``(mean, std)``.
        """
        post = self._posterior()
        Xs = check_X(Xs, "Xs", self.d_)
        with blas_limit(self.blas_threads if len(Xs) >= 256 else None):
            mean, var = predict_posterior(post, Xs, return_std)
        return (mean, np.sqrt(var)) if return_std else mean

    def _build_cache(self, inverses: bool) -> _PointCache:
        """Arrays for the single-point path (see :class:`_PointCache`)."""
        post = self._posterior()
        m = len(post.alpha)
        P = None
        if inverses:
            P = np.empty((2 * m + 1, m))
            if m:
                P[0] = post.alpha
                P[1 : m + 1] = lapack.dtrtri(post.L, lower=1)[0]
                P[m + 1 :] = math.sqrt(post.noise_var) * lapack.dtrtri(post.LA, lower=1)[0]
            P *= post.signal_var
        inv_ls = 1.0 / post.lengthscales
        self._cache = _PointCache(post.Xa * inv_ls, inv_ls, P, m, post.signal_var,
                                  post.noise_var, post.alpha, post.L.T, post.LA.T)
        self._cache_calls = 0
        return self._cache

    def predict_one(self, x) -> tuple[float, float]:
        """Fast mean and latent std at one input ``x`` of shape (d,) (about 10 us at m = 50).

        Uses precomputed triangular inverses (built lazily after fit/load, and after an update
        once ``predict_one`` has been called a few times; until then two triangular solves),
        so it agrees with :meth:`predict` to rounding error on well-conditioned problems.
        """
        c = self._cache
        if c is None:
            c = self._build_cache(inverses=self._online is None)
        elif c.P is None:
            self._cache_calls += 1
            if self._cache_calls > _UPGRADE_AFTER:
                c = self._build_cache(inverses=True)
        x = check_point(x, self.d_)
        if c.m == 0:
            return 0.0, math.sqrt(c.signal_var)
        diff = c.Za - x * c.inv_ls
        e = np.exp(-0.5 * np.einsum("ij,ij->i", diff, diff))
        if c.P is not None:
            v = c.P @ e
            a, b = v[1 : c.m + 1], v[c.m + 1 :]
            mean, var = float(v[0]), c.signal_var - a @ a + b @ b
        else:
            k = c.signal_var * e
            a = lapack.dtrtrs(c.LT, k, lower=0, trans=1)[0]
            b = lapack.dtrtrs(c.LAT, k, lower=0, trans=1)[0]
            mean, var = float(k @ c.alpha), c.signal_var - a @ a + c.noise_var * (b @ b)
        return mean, math.sqrt(var) if var > 0.0 else 0.0

    # ------------------------------------------------------------------- online
    def update(self, x, y) -> bool:
        """Online update with one point (works on fitted and never-fitted models).

        The point joins the window of the ``window`` most recent points; it becomes active
        when ``|y - mu(x)| > insert_threshold * sqrt(noise_var)`` (or the set is empty); above
        the ``n_active`` budget the active point with the smallest eq.-28 score
        ``|delta_i alpha_i|`` (``delta_i = |y_i - mu(x_i)|``) is deleted. Every
        ``reoptimize_every`` updates the hyperparameters are re-optimised on the window.

        Args:
            x: Input, shape (d,).
            y: Target (scalar).

        Returns:
            True if the point was inserted into the active set.
        """
        if self.d_ is None:
            self.d_ = int(np.asarray(x).reshape(-1).shape[0])
        x = check_point(x, self.d_)
        y = float(y)
        if not math.isfinite(y):
            raise ValueError("y contains NaN or inf")
        if self._online is None:
            self._start_online()
        budget = self.window if self.n_active is None else self.n_active
        inserted = online_step(self._online, x, y, self._n_seen, budget, self.insert_threshold,
                               self.min_cond_var, self.novelty_threshold)
        self._n_seen += 1
        self._n_updates += 1
        self._cache = None
        if not self._maybe_reoptimize() and self.refactor_every and (
            self._n_updates % self.refactor_every == 0
        ):
            refactor(self._online)
        return inserted

    def _start_online(self) -> None:
        """Online state from the fitted model's last window of data, or from nothing."""
        if self._post is not None:
            Xt, yt = self._tail
            ids = self._active
            ya = self._active_y
            self._online = state_from_data(Xt, yt, self._post.Xa, ya, ids, self.params_,
                                           self.window)
            return
        if self.params is not None:
            self.params_ = hyper.check_params(self.params, self.d_)
        else:
            self.params_ = hyper.default_params(self.d_)
            self._auto_params = True
        self._online = empty_state(self.d_, self.params_, self.window)

    def _maybe_reoptimize(self) -> bool:
        """Initialise (auto mode) or re-optimise the hyperparameters on the window; returns
        whether it did (the factors are then rebuilt)."""
        st = self._online
        due = self.reoptimize_every and self._n_updates % self.reoptimize_every == 0
        auto = self._auto_params and st.count >= self.min_auto_points
        if not (due and self.optimize) and not auto:
            return False
        Xw, yw = self._window_data()
        params = hyper.init_params(Xw, yw) if auto else self.params_
        if self.optimize and len(st.ya):
            with blas_limit(self.blas_threads):
                params, _ = hyper.optimize_params(Xw, yw, st.Xa, params, self.objective,
                                                  self.maxiter, self._bounds(Xw, yw))
        self._auto_params = False
        self.params_ = params
        refactor(st, params)
        return True

    def _window_data(self) -> tuple[np.ndarray, np.ndarray]:
        """Window contents oldest first, shapes (k, d), (k,)."""
        st = self._online
        order = (np.arange(st.count) + (st.head - st.count)) % len(st.yw)
        return st.Xw[order], st.yw[order]  # fancy indexing copies

    # -------------------------------------------------------------------- state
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
        return self._posterior().Xa.copy()

    def log_marginal_likelihood(self) -> float:
        """Objective value (``objective``) at the fitted state; after online updates, on the
        window data with the current active set."""
        if self._online is not None:
            Xw, yw = self._window_data()
            if len(yw) == 0 or len(self._online.ya) == 0:
                raise RuntimeError("no window data yet: nothing to evaluate")
            return objective_value(Xw, yw, self._online.Xa, self.params_, self.objective)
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
            ValueError: If the file is not such a model or has an unknown format version.
        """
        from .io import load_model

        model = load_model(path)
        if not isinstance(model, cls):
            raise ValueError(f"{path}: holds a {type(model).__name__}, not a {cls.__name__}")
        return model
