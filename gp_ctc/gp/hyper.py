"""Hyperparameter handling: validation, data-driven initialisation, bounds, L-BFGS-B fitting."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize

from ..errors import InputError
from .objective import objective_and_grad, objective_and_input_grad

__all__ = [
    "ABS_NOISE_FLOOR",
    "check_params",
    "default_params",
    "init_candidates",
    "init_params",
    "log_bounds",
    "lengthscales_capped",
    "optimize_params",
    "pack",
    "refine_inputs",
    "user_log_bounds",
    "unpack",
]

ABS_NOISE_FLOOR = 1e-10
"""Absolute lower bound on the noise variance (besides ``1e-6 * var(y)``)."""


def pack(params: dict) -> np.ndarray:
    """Log-parameter vector ``[log l (d), log s, log s2]`` of shape (d + 2,)."""
    return np.log(np.r_[params["lengthscales"], params["signal_var"], params["noise_var"]])


def unpack(theta: np.ndarray, d: int) -> dict:
    """Inverse of :func:`pack` for ``d`` input dimensions."""
    e = np.exp(np.asarray(theta, float))
    return {"lengthscales": e[:d].copy(), "signal_var": float(e[d]), "noise_var": float(e[d + 1])}


def check_params(params: dict, d: int) -> dict:
    """Validated copy of a user-given hyperparameter dict for ``d``-dimensional inputs.

    Raises:
        InputError: On missing keys, wrong lengthscale shape or non-positive/non-finite values.
    """
    missing = {"lengthscales", "signal_var", "noise_var"} - set(params)
    if missing:
        raise InputError(f"params is missing {sorted(missing)}")
    ls = np.atleast_1d(np.asarray(params["lengthscales"], dtype=float))
    if ls.shape == (1,) and d != 1:
        ls = np.full(d, ls[0])
    if ls.shape != (d,):
        raise InputError(f"params['lengthscales'] has shape {ls.shape}, expected ({d},)")
    out = {"lengthscales": ls.copy(), "signal_var": float(params["signal_var"]),
           "noise_var": float(params["noise_var"])}
    # plain floats: this checks each re-optimisation's result inside a control step
    values = [*ls.tolist(), out["signal_var"], out["noise_var"]]
    if not all(v > 0.0 and math.isfinite(v) for v in values):
        raise InputError(f"params must be finite and positive, got {params}")
    return out


def default_params(d: int, y_scale: float = 1.0) -> dict:
    """Unit lengthscales, signal variance ``y_scale``, noise ``0.01 * y_scale`` (no data yet)."""
    return {"lengthscales": np.ones(d), "signal_var": y_scale, "noise_var": 0.01 * y_scale}


def _y_var(y: np.ndarray) -> float:
    """Variance of the targets, falling back to their mean square or 1 when degenerate."""
    v = float(np.var(y)) if len(y) > 1 else 0.0
    if v <= 0.0:
        v = float(np.mean(y * y)) if len(y) else 0.0
    return v if v > 0.0 else 1.0


def _spread(X: np.ndarray) -> np.ndarray:
    """Per-dimension standard deviation of the inputs, 1 where a dimension is constant."""
    s = X.std(axis=0) if len(X) > 1 else np.ones(X.shape[1])
    return np.where(s > 0.0, s, 1.0)


def init_params(X: np.ndarray, y: np.ndarray) -> dict:
    """Data-driven start: lengthscales = sqrt(d) * input std (a smooth start that keeps the
    VFE trace penalty from dominating), signal = var(y), noise = 0.1 var(y)."""
    vy = _y_var(y)
    ls = np.sqrt(X.shape[1]) * _spread(X)
    return {"lengthscales": ls, "signal_var": vy, "noise_var": 0.1 * vy}


def init_candidates(X: np.ndarray, y: np.ndarray) -> list[dict]:
    """Starts for a multi-start fit: :func:`init_params`' lengthscales times 0.5, 1 and 2, each
    with noise 1 %, 10 % and 50 % of var(y) (the signal variance taking the rest).

    One start is not enough: when the true noise is far above the assumed one, max-error
    selection picks noise outliers and the optimiser slides into the all-noise optimum (signal
    variance -> 0); a start near the true noise level avoids it.
    """
    vy, base = _y_var(y), init_params(X, y)["lengthscales"]
    return [{"lengthscales": c * base, "signal_var": (1.0 - f) * vy, "noise_var": f * vy}
            for c in (0.5, 1.0, 2.0) for f in (0.01, 0.1, 0.5)]


def log_bounds(X: np.ndarray, y: np.ndarray) -> list[tuple[float, float]]:
    """L-BFGS-B bounds in log space: lengthscales within 1e-3..1e3 of the input spread,
    signal variance 1e-6..1e4 of var(y), noise variance from ``max(1e-6 var(y), 1e-10)`` to
    ``10 var(y)``.

    The signal-variance cap is far above var(y) because that is how an RBF kernel represents a
    function that is nearly linear over the data (long lengthscale l, slope ~ sqrt(signal_var) /
    l); a prior std at most 100x the data std still keeps the factors well conditioned (jitter
    is added if not). See docs/gp-notes.md for the case that set the cap."""
    s, vy = _spread(X), _y_var(y)
    b = [(float(np.log(1e-3 * si)), float(np.log(1e3 * si))) for si in s]
    b.append((float(np.log(1e-6 * vy)), float(np.log(1e4 * vy))))
    b.append((float(np.log(max(1e-6 * vy, ABS_NOISE_FLOOR))), float(np.log(10.0 * vy))))
    return b


def lengthscales_capped(bounds: list[tuple[float, float]], X: np.ndarray, factor: float
                        ) -> list[tuple[float, float]]:
    """``bounds`` (log space, d lengthscales first) with each lengthscale's upper bound lowered
    to ``factor`` times its input's standard deviation in ``X`` (n, d), never below the lower
    bound; the variances' bounds unchanged."""
    d = X.shape[1]
    caps = np.log(factor * _spread(X))
    capped = [(lo, float(max(lo, min(hi, c)))) for (lo, hi), c in zip(bounds[:d], caps, strict=True)]
    return capped + list(bounds[d:])


def user_log_bounds(bounds: dict, d: int) -> list[tuple[float, float]]:
    """Log-space bounds from ``{"lengthscales": (lo, hi), "signal_var": (lo, hi),
    "noise_var": (lo, hi)}`` in natural units (lengthscale bounds scalars or shape (d,)).

    Raises:
        InputError: On missing keys, wrong shapes or bounds that are not 0 < lo <= hi.
    """
    missing = {"lengthscales", "signal_var", "noise_var"} - set(bounds)
    if missing:
        raise InputError(f"param_bounds is missing {sorted(missing)}")
    lo_l, hi_l = (np.broadcast_to(np.asarray(b, float), (d,)) for b in bounds["lengthscales"])
    lows = np.r_[lo_l, bounds["signal_var"][0], bounds["noise_var"][0]]
    highs = np.r_[hi_l, bounds["signal_var"][1], bounds["noise_var"][1]]
    if not (np.all(np.isfinite(highs)) and np.all(lows > 0) and np.all(lows <= highs)):
        raise InputError(f"param_bounds must satisfy 0 < lo <= hi, got {bounds}")
    return [(float(a), float(b)) for a, b in zip(np.log(lows), np.log(highs), strict=True)]


def optimize_params(
    X: np.ndarray,
    y: np.ndarray,
    Xa: np.ndarray,
    params0: dict,
    kind: str = "vfe",
    maxiter: int = 100,
    bounds: list[tuple[float, float]] | None = None,
    ftol: float = 1e-6,
) -> tuple[dict, float]:
    """Maximise the objective over hyperparameters with the active inputs fixed.

    Args:
        X: Inputs, shape (n, d).
        y: Targets, shape (n,).
        Xa: Active inputs, shape (m, d).
        params0: Starting hyperparameters (clipped into the bounds).
        kind: ``"vfe"`` or ``"dtc"``.
        maxiter: L-BFGS-B iteration limit.
        bounds: Log-space bounds; default :func:`log_bounds`.
        ftol: L-BFGS-B relative objective-change tolerance.

    Returns:
        ``(params, objective value)`` at the optimum found.
    """
    d = X.shape[1]
    bounds = log_bounds(X, y) if bounds is None else bounds
    lo, hi = np.array(bounds).T
    theta0 = np.clip(pack(params0), lo, hi)

    start: list[float] = []  # the objective at theta0, L-BFGS-B's first evaluation

    def negf(theta: np.ndarray) -> tuple[float, np.ndarray]:
        val, grad = objective_and_grad(theta, X, y, Xa, kind)
        if not start and np.array_equal(theta, theta0):
            start.append(-val)
        return -val, -grad

    res = minimize(
        negf, theta0, jac=True, method="L-BFGS-B", bounds=bounds,
        options={"maxiter": maxiter, "ftol": ftol, "gtol": 1e-6},
    )
    theta = res.x
    f0 = start[0] if start else negf(theta0)[0]
    if not np.isfinite(res.fun) or res.fun > f0:
        theta, fun = theta0, f0
    else:
        fun = res.fun
    return unpack(theta, d), float(-fun)


def refine_inputs(
    X: np.ndarray,
    y: np.ndarray,
    Xa0: np.ndarray,
    params0: dict,
    kind: str,
    maxiter: int,
    bounds: list[tuple[float, float]],
) -> tuple[dict, np.ndarray, float]:
    """Maximise the objective jointly over the hyperparameters and the active inputs.

    L-BFGS-B over ``[log-hyperparameters, vec(Xa)]`` (the inputs unbounded) from ``Xa0``
    (m, d) and ``params0``, with :func:`~gp_ctc.gp.objective.objective_and_input_grad`.

    Returns:
        ``(params, Xa (m, d), objective value)`` at the best point found (the start if the
        optimiser found nothing better).
    """
    m, d = Xa0.shape
    lo, hi = np.array(bounds).T
    theta0 = np.clip(pack(params0), lo, hi)
    z0 = np.concatenate([theta0, Xa0.ravel()])
    k = len(theta0)
    start: list[float] = []

    def negf(z: np.ndarray) -> tuple[float, np.ndarray]:
        val, g_theta, g_inputs = objective_and_input_grad(z[:k], X, y, z[k:].reshape(m, d), kind)
        if not start:
            start.append(-val)
        return -val, -np.concatenate([g_theta, g_inputs.ravel()])

    res = minimize(negf, z0, jac=True, method="L-BFGS-B", bounds=list(bounds) + [(None, None)] * (m * d),
                   options={"maxiter": int(maxiter), "ftol": 1e-9, "gtol": 1e-6})
    if not np.isfinite(res.fun) or res.fun > start[0]:
        return unpack(theta0, d), Xa0.copy(), float(-start[0])
    return unpack(res.x[:k], d), res.x[k:].reshape(m, d).copy(), float(-res.fun)
