"""ARD squared-exponential (RBF) kernel and its gradients w.r.t. log-parameters."""

from __future__ import annotations

import numpy as np

from .compiled import rbf_column

__all__ = ["rbf", "rbf_grad_contract", "rbf_grad_log", "rbf_input_grad", "rbf_point"]


def rbf(X1: np.ndarray, X2: np.ndarray, lengthscales: np.ndarray, signal_var: float) -> np.ndarray:
    """ARD-RBF kernel ``s * exp(-0.5 * sum_d (x_d - x'_d)^2 / l_d^2)``.

    The exponent ``log s - |a|^2/2 - |b|^2/2 + a.b`` (scaled inputs centred at the mean of
    ``X1``) comes out of one matrix product of augmented inputs; it is clipped at ``log s``
    (distance >= 0) and exponentiated in place.

    Args:
        X1: Inputs, shape (n1, d).
        X2: Inputs, shape (n2, d).
        lengthscales: Lengthscales ``l``, shape (d,).
        signal_var: Signal variance ``s``.

    Returns:
        Kernel matrix, shape (n1, n2).
    """
    centre = X1.mean(axis=0) if len(X1) else 0.0
    A = (X1 - centre) / lengthscales
    B = (X2 - centre) / lengthscales
    log_s = float(np.log(signal_var))
    Aa = np.empty((len(A), A.shape[1] + 2))
    Aa[:, :-2] = A
    Aa[:, -2] = log_s - 0.5 * np.einsum("ij,ij->i", A, A)
    Aa[:, -1] = 1.0
    Ba = np.empty((len(B), B.shape[1] + 2))
    Ba[:, :-2] = B
    Ba[:, -2] = 1.0
    Ba[:, -1] = -0.5 * np.einsum("ij,ij->i", B, B)
    K = Aa @ Ba.T
    np.minimum(K, log_s, out=K)
    np.exp(K, out=K)
    return K


def rbf_grad_log(
    X1: np.ndarray, X2: np.ndarray, lengthscales: np.ndarray, signal_var: float
) -> np.ndarray:
    """Explicit gradients of the kernel matrix w.r.t. ``[log l_1..log l_d, log s]``.

    Meant for tests and small problems; the objectives use :func:`rbf_grad_contract`.

    Args:
        X1: Inputs, shape (n1, d).
        X2: Inputs, shape (n2, d).
        lengthscales: Lengthscales, shape (d,).
        signal_var: Signal variance.

    Returns:
        Gradient tensor, shape (d + 1, n1, n2).
    """
    K = rbf(X1, X2, lengthscales, signal_var)
    diff = (X1[:, None, :] - X2[None, :, :]) / lengthscales
    grads = [K * diff[:, :, k] ** 2 for k in range(X1.shape[1])]
    grads.append(K)
    return np.stack(grads)


def rbf_grad_contract(
    H: np.ndarray, X1: np.ndarray, X2: np.ndarray, lengthscales: np.ndarray
) -> np.ndarray:
    """Contract ``H = G * K`` with the kernel's log-parameter derivatives without n1*n2*d memory.

    With ``dK/dlog l_k = K * (x_k - x'_k)^2 / l_k^2`` and ``dK/dlog s = K`` this returns
    ``[sum(G * dK/dlog l_k) for k] + [sum(G * dK/dlog s)]`` in O(n1 n2 d).

    Args:
        H: Elementwise product of the objective's gradient w.r.t. K and K, shape (n1, n2).
        X1: Inputs of the rows, shape (n1, d).
        X2: Inputs of the columns, shape (n2, d).
        lengthscales: Lengthscales, shape (d,).

    Returns:
        Gradient w.r.t. the log-lengthscales and the log signal variance, shape (d + 1,).
    """
    centre = X1.mean(axis=0) if len(X1) else 0.0
    A = (X1 - centre) / lengthscales
    B = (X2 - centre) / lengthscales
    rows, cols = H.sum(axis=1), H.sum(axis=0)
    g_ls = rows @ (A * A) + cols @ (B * B) - 2.0 * np.einsum("ij,ij->j", A, H @ B)
    return np.append(g_ls, H.sum())


def rbf_input_grad(H: np.ndarray, X1: np.ndarray, X2: np.ndarray,
                   lengthscales: np.ndarray) -> np.ndarray:
    """Contract ``H = G * K`` with the kernel's derivatives w.r.t. the row inputs ``X1``.

    With ``dK_ij/dX1_ik = -K_ij (X1_ik - X2_jk) / l_k^2`` this returns
    ``sum_j G_ij dK_ij/dX1_ik = -(sum_j H_ij X1_ik - (H X2)_ik) / l_k^2``, in O(n1 n2 d);
    arguments as :func:`rbf_grad_contract`'s. Returns the gradient w.r.t. ``X1``, (n1, d).
    """
    return (H @ X2 - H.sum(axis=1)[:, None] * X1) / lengthscales**2


def rbf_point(x: np.ndarray, X: np.ndarray, lengthscales: np.ndarray, signal_var: float) -> np.ndarray:
    """Kernel between one input ``x`` (d,) and the rows of ``X`` (m, d), shape (m,).

    Direct differences (no expansion), one compiled call
    (:func:`~gp_ctc.gp.compiled.rbf_column`): used by the single-point paths.
    """
    X = np.asarray(X, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    if X.ndim != 2 or x.shape != (X.shape[1],) or np.shape(lengthscales) != x.shape:
        raise ValueError(f"rbf_point: x {x.shape}, X {X.shape}, lengthscales {np.shape(lengthscales)}")
    out = np.empty(X.shape[0])
    rbf_column(x, X, 1.0 / np.asarray(lengthscales, dtype=np.float64), float(signal_var), out)
    return out
