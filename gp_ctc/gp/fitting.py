"""Batch fitting: multi-start pilots, then EM alternation of active-set selection and hyperparameters."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..errors import NumericalError
from . import hyper
from .objective import objective_from_factors, objective_value
from .options import FitOptions
from .posterior import Factors, posterior_factors
from .selection import greedy_max_error, random_active

__all__ = [
    "PILOT_ITERS",
    "PILOT_MAX_ACTIVE",
    "PILOT_POINTS",
    "REFINE_START_CAP",
    "SCREEN_MIN_ACTIVE",
    "FitResult",
    "em_fit",
    "fit_active_set",
    "optimization_subset",
    "pilot_starts",
    "search_bounds",
    "select_active",
]

PILOT_POINTS = 2000
"""Multi-start: size of the random subset each start's pilot optimisation runs on."""
PILOT_ITERS = 15
"""Multi-start: L-BFGS-B iterations of each start's pilot optimisation."""
PILOT_MAX_ACTIVE = 100
"""Multi-start: largest random active set a pilot uses (m above it is capped: a pilot only
ranks the starts, and its cost grows as m²)."""
SCREEN_MIN_ACTIVE = 50
"""EM screening (``FitOptions.em_screen``) applies from this many active points on. With fewer,
the optimum hyperparameters move with the set, and a selection that lowers the objective at the
old ones is often lifted above the best by its optimisation: on the 2R at m = 10 (seed 0), the
new sets lowered it by 145–11,089 and their optimisations ended 25–1,270 above the best in three
of five rounds; screened, one joint's fit stopped early and tracked 7× worse than the nominal
model (docs/gp-notes.md). At m = 50 the same runs were the same with or without it, and the
rounds it saves are cheap below it (their cost grows as m²)."""
REFINE_START_CAP = 2.0
"""Refinement's first stage bounds each lengthscale by this many times its input's standard
deviation. On the synthetic d = 6 benchmark (DTC, m = 50) a cap of 2 or 5 led, once released,
to DTC objectives 8,387 and 8,303 on all the data, against 7,064 with no capped stage
(docs/gp-notes.md, round 16)."""


class FitResult(NamedTuple):
    """Outcome of :func:`fit_active_set` (m active points out of n)."""

    active: np.ndarray  # (m,) indices into X, insertion order
    params: dict  # fitted hyperparameters
    factors: Factors  # Nystrom factors on all the data for these inputs and hyperparameters
    value: float  # the objective on all the data (higher is better)
    inputs: np.ndarray  # (m, d) the active inputs: X[active], or where refinement moved them


def search_bounds(X: np.ndarray, y: np.ndarray, param_bounds: dict | None) -> list[tuple[float, float]]:
    """Log-space optimisation bounds: the user's ``param_bounds`` (natural units), or derived from
    the data (:func:`hyper.log_bounds`) when None."""
    if param_bounds is None:
        return hyper.log_bounds(X, y)
    return hyper.user_log_bounds(param_bounds, X.shape[1])


def optimization_subset(
    X: np.ndarray, y: np.ndarray, max_points: int | None, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """At most ``max_points`` random rows of ``X`` (n, d) and ``y`` (n,), in their original order
    (all of them when ``max_points`` is None or not below n)."""
    if max_points is None or len(X) <= max_points:
        return X, y
    sub = np.sort(rng.choice(len(X), size=max_points, replace=False))
    return X[sub], y[sub]


def select_active(
    X: np.ndarray, y: np.ndarray, m: int, params: dict, selection: str, rng: np.random.Generator
) -> np.ndarray:
    """Active set of size m (every point when m = n) under fixed hyperparameters, shape (<= m,).

    ``"max_error"`` is the greedy eq.-27 selection and may return fewer than m points when too few
    are distinct; ``"random"`` draws m distinct indices from ``rng``.
    """
    if m == len(X):
        return np.arange(len(X), dtype=np.int64)
    if selection == "random":
        return random_active(len(X), m, rng)
    return greedy_max_error(X, y, params, m, warn=False).active


def pilot_starts(
    X: np.ndarray,
    y: np.ndarray,
    m: int,
    given: np.ndarray | None,
    objective: str,
    bounds: list[tuple[float, float]],
    count: int,
    rng: np.random.Generator,
) -> list[dict]:
    """The ``count`` best of :func:`hyper.init_candidates` after a short pilot optimisation, best
    first.

    Each start gets ``PILOT_ITERS`` L-BFGS-B iterations on one random pilot subset of at most
    ``PILOT_POINTS`` points, with the ``given`` active set or a random one of size
    min(m, ``PILOT_MAX_ACTIVE``); the starts
    whose pilots reach the highest objectives are returned with their pilot-optimised values
    (ranking by the pilots' outcome, not the starts' initial values: see docs/gp-notes.md).

    Args:
        X: Inputs, shape (n, d).
        y: Targets, shape (n,).
        m: The fit's active-set size (the random pilot set's, up to ``PILOT_MAX_ACTIVE``,
            when ``given`` is None).
        given: Active indices to use instead, shape (k,), or None.
        objective: ``"vfe"`` or ``"dtc"``.
        bounds: Log-space bounds (:func:`search_bounds`).
        count: Number of starts returned.
        rng: Random generator (the pilot subset, then the random active set).

    Returns:
        Up to ``count`` hyperparameter dicts, best first.
    """
    sub = rng.choice(len(X), size=min(PILOT_POINTS, len(X)), replace=False)
    Xp, yp = X[sub], y[sub]
    size = min(m, PILOT_MAX_ACTIVE, len(Xp))
    Xa = X[given] if given is not None else Xp[random_active(len(Xp), size, rng)]
    pilots = [hyper.optimize_params(Xp, yp, Xa, start, objective, PILOT_ITERS, bounds)
              for start in hyper.init_candidates(X, y)]
    ranked = sorted(pilots, key=lambda pilot: -pilot[1])  # stable: ties keep their order
    return [params for params, _ in ranked[:count]]


def em_fit(
    X: np.ndarray,
    y: np.ndarray,
    m: int,
    params: dict,
    *,
    selection: str,
    objective: str,
    optimize: bool,
    options: FitOptions,
    bounds: list[tuple[float, float]],
    rng: np.random.Generator,
) -> tuple[np.ndarray, dict]:
    """EM alternation from one start: select with the hyperparameters fixed, optimise them with the
    set fixed, repeat while the objective improves.

    Without ``optimize`` only the selection runs. A random selection, or every point active, is
    optimised once (selecting again would not depend on the hyperparameters). Rounds stop after
    ``options.max_em_rounds``, when the objective improves by less than
    ``options.em_tol * max(1, |F|)`` (a round that does not improve is discarded), or, with
    ``options.em_screen`` and at least :data:`SCREEN_MIN_ACTIVE` active points, when a new
    selection does not raise the objective at the current hyperparameters (before optimising
    them).

    Args:
        X: Inputs, shape (n, d).
        y: Targets, shape (n,).
        m: Active-set size.
        params: Starting hyperparameters.
        selection: ``"max_error"`` or ``"random"``.
        objective: ``"vfe"`` or ``"dtc"``.
        optimize: Optimise the hyperparameters (else only select).
        options: EM settings (rounds, tolerance, iterations, optimisation subset size).
        bounds: Log-space bounds (:func:`search_bounds`).
        rng: Random generator (random selections, the optimisation subset).

    Returns:
        ``(active indices (<= m,), hyperparameters)``.
    """
    idx = select_active(X, y, m, params, selection, rng)
    if not optimize:
        return idx, params
    Xo, yo = optimization_subset(X, y, options.max_opt_points, rng)
    params, best = hyper.optimize_params(Xo, yo, X[idx], params, objective, options.maxiter,
                                         bounds)
    if selection == "random" or m == len(X):
        return idx, params
    screen = options.em_screen and len(idx) >= SCREEN_MIN_ACTIVE
    for _ in range(options.max_em_rounds - 1):
        new_idx = select_active(X, y, m, params, selection, rng)
        if screen and objective_value(Xo, yo, X[new_idx], params, objective) <= best:
            break  # the selection step did not ascend
        new_params, val = hyper.optimize_params(Xo, yo, X[new_idx], params, objective,
                                                options.maxiter, bounds)
        improved = val - best
        if improved > 0:
            idx, params, best = new_idx, new_params, val
        if improved < options.em_tol * max(1.0, abs(best)):
            break
    return idx, params


def _refined(X: np.ndarray, y: np.ndarray, fit: FitResult, objective: str, options: FitOptions,
             bounds: list[tuple[float, float]], rng: np.random.Generator) -> FitResult:
    """``fit`` with its active inputs moved continuously (:func:`hyper.refine_inputs`, on the
    optimisation subset), if that raises the objective on all the data; else ``fit``.

    Two stages, ``options.refine_iters`` iterations between them (the first gets the odd one):
    the lengthscales first bounded by :data:`REFINE_START_CAP` times their inputs' standard
    deviations, then within ``bounds``, from where the first stage ended. Started
    where EM ended (with lengthscales often 10²–10³ times the inputs' spread), a refinement
    stays in that basin; the capped stage lets the inputs spread over the data first, and on
    the synthetic d = 6 benchmark it ends at a higher objective (docs/gp-notes.md, round 16)."""
    Xo, yo = optimization_subset(X, y, options.max_opt_points, rng)
    capped = hyper.lengthscales_capped(bounds, Xo, REFINE_START_CAP)
    params, inputs = fit.params, fit.inputs
    stages = ((capped, (options.refine_iters + 1) // 2), (bounds, options.refine_iters // 2))
    for stage_bounds, iters in stages:
        if iters:
            params, inputs, _ = hyper.refine_inputs(Xo, yo, inputs, params, objective, iters,
                                                    stage_bounds)
    try:
        factors = posterior_factors(X, y, inputs, params)
    except NumericalError:  # moved onto each other: keep the data points
        return fit
    value = objective_from_factors(factors, y, params, objective)
    return FitResult(fit.active, params, factors, value, inputs) if value > fit.value else fit


def fit_active_set(
    X: np.ndarray,
    y: np.ndarray,
    m: int,
    *,
    given: np.ndarray | None,
    params: dict | None,
    selection: str,
    objective: str,
    optimize: bool,
    options: FitOptions,
    param_bounds: dict | None,
    rng: np.random.Generator,
) -> FitResult:
    """Active set and hyperparameters for validated data ``X`` (n, d), ``y`` (n,).

    Starts: the validated user ``params`` if given; else, with ``optimize`` and
    ``options.multi_start``, the ``options.em_starts`` best :func:`pilot_starts`; else
    :func:`hyper.init_params`. Each start runs one full fit (:func:`em_fit`, or with a ``given``
    active set only the hyperparameter optimisation if ``optimize``); the fit with the highest
    objective on all the data is kept (the first on ties), then, with ``options.refine_iters``,
    its active inputs are refined (:func:`_refined`).

    Args:
        X: Inputs, shape (n, d).
        y: Targets, shape (n,).
        m: Active-set size (1 <= m <= n unless ``given``).
        given: Active indices to keep, shape (k,), or None to select.
        params: User hyperparameters (validated here), or None.
        selection: ``"max_error"`` or ``"random"``.
        objective: ``"vfe"`` or ``"dtc"``.
        optimize: Optimise the hyperparameters.
        options: Multi-start and EM settings.
        param_bounds: User bounds in natural units, or None (derived from the data).
        rng: Random generator (pilot subsets, random selections, optimisation subsets).

    Returns:
        The kept fit.

    Raises:
        NumericalError: If the kept fit's objective is not finite.
    """
    d = X.shape[1]
    if params is not None:
        starts = [hyper.check_params(params, d)]
    elif optimize and options.multi_start:
        starts = pilot_starts(X, y, m, given, objective, search_bounds(X, y, param_bounds),
                              options.em_starts, rng)
    else:
        starts = [hyper.init_params(X, y)]
    best: FitResult | None = None
    for start in starts:
        if given is None:
            idx, fitted = em_fit(X, y, m, start, selection=selection, objective=objective,
                                 optimize=optimize, options=options,
                                 bounds=search_bounds(X, y, param_bounds), rng=rng)
        else:
            idx, fitted = given, start
            if optimize:
                Xo, yo = optimization_subset(X, y, options.max_opt_points, rng)
                bounds = search_bounds(X, y, param_bounds)
                fitted, _ = hyper.optimize_params(Xo, yo, X[given], start, objective,
                                                  options.maxiter, bounds)
        factors = posterior_factors(X, y, X[idx], fitted)
        value = objective_from_factors(factors, y, fitted, objective)
        if best is None or value > best.value:
            best = FitResult(idx, fitted, factors, value, X[idx])
    if options.refine_iters and optimize:
        best = _refined(X, y, best, objective, options, search_bounds(X, y, param_bounds), rng)
    if not math.isfinite(best.value):
        raise NumericalError(f"the {objective} objective of the fitted sparse GP is {best.value}: "
                             "the data or hyperparameters are degenerate")
    return best
