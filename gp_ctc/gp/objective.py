"""DTC and VFE (Titsias) log marginal likelihoods with analytic gradients in O(n m^2)."""

from __future__ import annotations

import numpy as np

from .kernel import rbf, rbf_grad_contract, rbf_input_grad
from .linalg import solve_lower, solve_lower_t
from .posterior import Factors, column_blocks, posterior_factors

__all__ = [
    "OBJECTIVES",
    "objective_and_grad",
    "objective_and_input_grad",
    "objective_from_factors",
    "objective_value",
]

OBJECTIVES = ("vfe", "dtc")
_LOG_2PI = float(np.log(2.0 * np.pi))


def objective_value(
    X: np.ndarray, y: np.ndarray, Xa: np.ndarray, params: dict, kind: str = "vfe"
) -> float:
    """Objective (higher is better) at fixed hyperparameters and active set.

    ``dtc = log N(y | 0, Q + s2 I)`` with ``Q = V^T V`` via the matrix-determinant lemma:
    ``-0.5 [(n - m) log s2 + 2 sum log diag L_M + (y.y - beta.beta) / s2 + n log 2 pi]``;
    ``vfe = dtc - trace(K - Q) / (2 s2)``.

    Args:
        X: Inputs, shape (n, d).
        y: Targets, shape (n,).
        Xa: Active inputs, shape (m, d).
        params: Hyperparameter dict.
        kind: ``"vfe"`` or ``"dtc"``.

    Returns:
        The objective value.
    """
    f = posterior_factors(X, y, Xa, params)
    return _value(f, y, params["signal_var"], params["noise_var"], kind)


def _trace_q(f: Factors, sn2: float) -> float:
    """``trace(V^T V) = trace(L_M L_M^T) - m s2``."""
    return float(np.einsum("ij,ij->", f.LM, f.LM)) - len(f.LM) * sn2


def objective_from_factors(f: Factors, y: np.ndarray, params: dict, kind: str = "vfe") -> float:
    """:func:`objective_value` from factors already computed for the same data and set."""
    return _value(f, y, params["signal_var"], params["noise_var"], kind)


def _value(f: Factors, y: np.ndarray, sf2: float, sn2: float, kind: str) -> float:
    """Objective from the Nystrom factors (see :func:`objective_value`)."""
    m, n = f.V.shape
    quad = (float(y @ y) - float(f.beta @ f.beta)) / sn2
    logdet = (n - m) * np.log(sn2) + 2.0 * np.sum(np.log(np.diag(f.LM)))
    val = -0.5 * (logdet + quad + n * _LOG_2PI)
    if kind == "vfe":
        val -= (n * sf2 - _trace_q(f, sn2)) / (2.0 * sn2)
    return float(val)


def objective_and_grad(
    theta: np.ndarray, X: np.ndarray, y: np.ndarray, Xa: np.ndarray, kind: str = "vfe"
) -> tuple[float, np.ndarray]:
    """Objective and its gradient w.r.t. ``theta = [log l (d), log s, log s2]``.

    With ``W~ = a a^T - Sigma^-1 (+ I / s2 for VFE)`` and ``a = Sigma^-1 y = (y - mu) / s2``,
    the derivatives w.r.t. the kernel blocks are ``G_uf = K_I^-1 K_{I,.} W~ =
    L^-T [(V a) a^T - M^-1 V (+ V / s2)]`` and ``G_uu = -0.5 G_uf K_{.,I} K_I^-1``, assembled
    from m x m pieces and one m x n product (never an n x n matrix).

    Args:
        theta: Log-hyperparameters, shape (d + 2,).
        X: Inputs, shape (n, d).
        y: Targets, shape (n,).
        Xa: Active inputs (held fixed), shape (m, d).
        kind: ``"vfe"`` or ``"dtc"``.

    Returns:
        ``(value, gradient)``, gradient of shape (d + 2,).
    """
    value, grad, _ = _objective_parts(theta, X, y, Xa, kind, inputs=False)
    return value, grad


def objective_and_input_grad(
    theta: np.ndarray, X: np.ndarray, y: np.ndarray, Xa: np.ndarray, kind: str = "vfe"
) -> tuple[float, np.ndarray, np.ndarray]:
    """:func:`objective_and_grad` and the gradient w.r.t. the active inputs ``Xa`` (m, d), for
    moving them continuously (the inducing inputs of SGPR): ``G_uf`` and ``G_uu`` contracted
    with the kernel's input derivatives (``G_uu`` is symmetric, so it counts twice), another
    O(n m d).

    Returns:
        ``(value, gradient w.r.t. theta (d + 2,), gradient w.r.t. Xa (m, d))``.
    """
    return _objective_parts(theta, X, y, Xa, kind, inputs=True)


def _objective_parts(theta: np.ndarray, X: np.ndarray, y: np.ndarray, Xa: np.ndarray, kind: str,
                     inputs: bool) -> tuple[float, np.ndarray, np.ndarray | None]:
    """Value, hyperparameter gradient and (with ``inputs``) the active inputs' gradient."""
    d = X.shape[1]
    ls, sf2, sn2 = np.exp(theta[:d]), float(np.exp(theta[d])), float(np.exp(theta[d + 1]))
    f = posterior_factors(X, y, Xa, {"lengthscales": ls, "signal_var": sf2, "noise_var": sn2})
    V, LM, L = f.V, f.LM, f.L
    m, n = V.shape
    c = 1.0 if kind == "vfe" else 0.0
    value = _value(f, y, sf2, sn2, kind)

    resid = (y - V.T @ solve_lower_t(LM, f.beta)) / sn2  # a = Sigma^-1 y
    Va = V @ resid
    LMinv = solve_lower(LM, np.eye(m))
    Minv = LMinv.T @ LMinv
    B = -Minv
    B[np.diag_indices(m)] += c / sn2
    grad, grad_inputs = _uf_contractions(solve_lower_t(L, B), solve_lower_t(L, Va), resid, f,
                                         Xa, X, ls, inputs)
    P = np.outer(Va, Va) + sn2 * Minv
    P[np.diag_indices(m)] -= 1.0
    if c:
        VVt = LM @ LM.T
        VVt[np.diag_indices(m)] -= sn2
        P += VVt / sn2
    Huu = -0.5 * solve_lower_t(L, solve_lower_t(L, P).T)
    Huu *= rbf(Xa, Xa, ls, sf2)
    grad += rbf_grad_contract(Huu, Xa, Xa, ls)
    if c:
        grad[d] -= n * sf2 / (2.0 * sn2)
    d_sn2 = 0.5 * (resid @ resid - (n - m) / sn2 - np.trace(Minv))
    d_sn2 += c * (n * sf2 - _trace_q(f, sn2)) / (2.0 * sn2**2)
    if inputs:  # the VFE trace term's diagonal k(x, x) = s does not depend on Xa
        grad_inputs += 2.0 * rbf_input_grad(Huu, Xa, Xa, ls)
    return value, np.append(grad, sn2 * d_sn2), grad_inputs


def _uf_contractions(C: np.ndarray, u: np.ndarray, resid: np.ndarray, f: Factors, Xa: np.ndarray,
                     X: np.ndarray, ls: np.ndarray, inputs: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """The K_uf block's share of the gradients: ``H = (C V + u resid^T) * K_uf`` (m, n)
    contracted with the kernel's log-parameter derivatives, shape (d + 1,), and (with
    ``inputs``) its input derivatives, shape (m, d). H is formed in blocks of
    :data:`~gp_ctc.gp.posterior.BLOCK_COLUMNS`, so that its temporaries stay in cache."""
    grad = np.zeros(X.shape[1] + 1)
    grad_inputs = np.zeros_like(Xa) if inputs else None
    for s in column_blocks(f.V.shape[1]):
        H = C @ f.V[:, s]
        H += np.outer(u, resid[s])
        H *= f.Kuf[:, s]  # G_uf * K_uf
        grad += rbf_grad_contract(H, Xa, X[s], ls)
        if inputs:
            grad_inputs += rbf_input_grad(H, Xa, X[s], ls)
    return grad, grad_inputs
