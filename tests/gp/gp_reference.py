"""Shared dense reference computations for the gp tests (independent of gp_ctc.gp)."""

from __future__ import annotations

import numpy as np

__all__ = ["dense_exact", "dense_kernel", "dense_objectives", "dense_pp", "smooth_data"]


def dense_kernel(A, B, ls, sf2):
    """ARD-RBF by direct differences, shape (len(A), len(B))."""
    diff = (A[:, None, :] - B[None, :, :]) / ls
    return sf2 * np.exp(-0.5 * np.sum(diff**2, axis=-1))


def dense_exact(X, y, Xs, p):
    """Exact GP mean and latent variance via a dense (K + s2 I) solve."""
    ls, sf2, sn2 = p["lengthscales"], p["signal_var"], p["noise_var"]
    K = dense_kernel(X, X, ls, sf2) + sn2 * np.eye(len(X))
    Ks = dense_kernel(X, Xs, ls, sf2)
    mean = Ks.T @ np.linalg.solve(K, y)
    var = sf2 - np.sum(Ks * np.linalg.solve(K, Ks), axis=0)
    return mean, var


def dense_pp(X, y, Xa, Xs, p):
    """Projected-process mean and variance with dense matrices (naive formulas)."""
    ls, sf2, sn2 = p["lengthscales"], p["signal_var"], p["noise_var"]
    Kuu = dense_kernel(Xa, Xa, ls, sf2)
    Kuf = dense_kernel(Xa, X, ls, sf2)
    Kus = dense_kernel(Xa, Xs, ls, sf2)
    A = sn2 * Kuu + Kuf @ Kuf.T
    mean = Kus.T @ np.linalg.solve(A, Kuf @ y)
    var = sf2 - np.sum(Kus * np.linalg.solve(Kuu, Kus), 0) + sn2 * np.sum(
        Kus * np.linalg.solve(A, Kus), 0)
    return mean, var


def dense_objectives(X, y, Xa, p):
    """(dtc, vfe) from dense Q = K_fu K_uu^-1 K_uf: log N(y | 0, Q + s2 I) and the bound."""
    ls, sf2, sn2 = p["lengthscales"], p["signal_var"], p["noise_var"]
    Kuu = dense_kernel(Xa, Xa, ls, sf2)
    Kuf = dense_kernel(Xa, X, ls, sf2)
    Q = Kuf.T @ np.linalg.solve(Kuu, Kuf)
    S = Q + sn2 * np.eye(len(X))
    _, logdet = np.linalg.slogdet(S)
    dtc = -0.5 * (logdet + y @ np.linalg.solve(S, y) + len(X) * np.log(2 * np.pi))
    vfe = dtc - (len(X) * sf2 - np.trace(Q)) / (2 * sn2)
    return dtc, vfe


def smooth_data(n, d, seed, noise=0.1):
    """Inputs uniform on [-2, 2]^d and a smooth target with Gaussian noise."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, (n, d))
    return X, target(X) + noise * rng.standard_normal(n)


def target(X):
    """A smooth test function of any input dimension."""
    w = np.linspace(1.0, 0.4, X.shape[1])
    return np.sin(X @ w) + 0.5 * np.cos(1.3 * X[:, 0]) * np.tanh(X[:, -1])
