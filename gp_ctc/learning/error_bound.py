"""The tracking-error bound a residual's posterior gives a computed-torque loop.

With u = M̂(q) v + n̂(q, q̇) + μ and v = q̈_d + Kp e + Kd ė (e = q_d − q), the real arm
u = M̂ q̈ + n̂ + Δ turns every joint's error into a second-order system driven by the residual's
error mapped through the model's inverse mass matrix:

    ë_i + Kd_i ė_i + Kp_i e_i = d_i(t),   d = M̂(q)⁻¹ (Δ − μ).

If the posterior covers the residual, |Δ_j − μ_j| ≤ β σ_j (σ the latent std, per joint), then
|d_i| ≤ b_i = Σ_j |(M̂⁻¹)_ij| β σ_j, and from zero initial error

    |e_i(t)| ≤ ē_i(t) = ∫₀ᵗ |h_i(t − s)| b_i(s) ds,

h_i the impulse response of 1 / (s² + Kd_i s + Kp_i) (non-negative when Kd_i² ≥ 4 Kp_i, as
with the default gains, ζ ≈ 1.58: then ē_i(∞) = b_i / Kp_i for a constant b_i). This is the
per-joint, time-varying form of the ultimate bound of Beckers, Kulić & Hirche (Automatica,
2019): computed torque decouples the error dynamics, so each joint's bound is a linear filter
of the posterior std. It holds where the posterior covers the residual *at the state the arm is
in*; the controller queries the GPs at (q, q̇_d, v) instead of (q, q̇, q̈), and the estimates'
errors are not in it: the run reports how often the measured error lay inside it.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import fftconvolve

from ..arms.robot import RobotModel
from ..errors import InputError

__all__ = ["DEFAULT_BETA", "acceleration_bound", "bound_summary", "impulse_response", "rollout_error_bound",
           "tracking_error_bound"]

DEFAULT_BETA = 2.0
"""Posterior stds the residual's error is assumed within (2: about 95 % per joint and sample
for a calibrated Gaussian posterior)."""


def impulse_response(kp: float, kd: float, t: np.ndarray) -> np.ndarray:
    """h(t) of 1 / (s² + kd s + kp) at times ``t`` ≥ 0 [s]; kp > 0 [1/s²], kd > 0 [1/s]."""
    if not (kp > 0 and kd > 0):
        raise InputError(f"the error dynamics need kp > 0 and kd > 0, got kp={kp}, kd={kd}")
    disc = kd * kd - 4.0 * kp
    if disc > 1e-12 * kd * kd:  # overdamped: two real poles
        root = np.sqrt(disc)
        r1, r2 = (-kd + root) / 2.0, (-kd - root) / 2.0
        return (np.exp(r1 * t) - np.exp(r2 * t)) / (r1 - r2)
    if disc < -1e-12 * kd * kd:  # underdamped
        wd = np.sqrt(-disc) / 2.0
        return np.exp(-kd * t / 2.0) * np.sin(wd * t) / wd
    return t * np.exp(-kd * t / 2.0)  # critically damped


def acceleration_bound(model: RobotModel, q: np.ndarray, std: np.ndarray,
                       beta: float = DEFAULT_BETA) -> np.ndarray:
    """b(t) = |M̂(q)⁻¹| β σ: per joint, the largest acceleration error [rad/s²] a residual error
    within β posterior stds can cause. ``q`` [rad] and ``std`` [N m] are (N, nv); returns (N, nv)."""
    q, std = np.asarray(q, dtype=np.float64), np.asarray(std, dtype=np.float64)
    if q.shape != std.shape or q.ndim != 2 or q.shape[1] != model.nv:
        raise InputError(f"q and std must both be (N, {model.nv}), got {q.shape} and {std.shape}")
    if not np.all(np.isfinite(std)) or np.any(std < 0):
        raise InputError("the posterior std must be finite and non-negative")
    out = np.empty_like(std)
    for k in range(len(q)):
        out[k] = np.abs(np.linalg.inv(model.mass_matrix(q[k]))) @ std[k]
    return beta * out


def tracking_error_bound(model: RobotModel, t: np.ndarray, q: np.ndarray, std: np.ndarray,
                         kp: np.ndarray, kd: np.ndarray, beta: float = DEFAULT_BETA) -> np.ndarray:
    """ē(t) [rad], (N, nv): the bound on |e_i(t)| from zero initial error, for a residual whose
    error stays within β σ along the run.

    Args:
        model: The controller's (nominal) model, whose M̂(q) the loop inverts.
        t: Sample times [s], (N,), uniformly spaced from 0.
        q: Positions [rad], (N, nv), where M̂ is evaluated.
        std: The residual's latent std [N m], (N, nv), at the controller's queries.
        kp, kd: The loop's gains [1/s²], [1/s], (nv,).
        beta: Posterior stds the residual's error is assumed within.
    """
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or len(t) != len(q) or len(t) < 2:
        raise InputError(f"t must be (N,) with N = len(q) >= 2, got {t.shape} for q {np.shape(q)}")
    dt = t[1] - t[0]
    if not dt > 0 or not np.allclose(np.diff(t), dt, rtol=1e-6, atol=1e-12):
        raise InputError("t must be uniformly spaced and increasing")
    b = acceleration_bound(model, q, std, beta)
    lags = t - t[0]
    out = np.empty_like(b)
    for i in range(model.nv):
        h = np.abs(impulse_response(float(kp[i]), float(kd[i]), lags))
        out[:, i] = fftconvolve(b[:, i], h)[: len(t)] * dt
    return out


def rollout_error_bound(model: RobotModel, rollout, kp: np.ndarray, kd: np.ndarray,
                        beta: float = DEFAULT_BETA) -> np.ndarray:
    """:func:`tracking_error_bound` along a corrected run [rad], (N+1, nv): M̂ at the positions
    the robot measured, σ the residual's std the run recorded at the controller's queries."""
    if rollout.gp_std is None:
        raise InputError("the run has no residual std to bound its error with")
    q = rollout.q if rollout.q_meas is None else rollout.q_meas
    return tracking_error_bound(model, rollout.t, q, rollout.gp_std, kp, kd, beta)


def bound_summary(rollout, bound: np.ndarray, beta: float = DEFAULT_BETA) -> dict:
    """The ``error_bound`` block of metrics.json: per joint the bound's RMS and largest value
    [rad] beside the measured error's, and the fraction of samples where the error lay inside."""
    err = np.abs(rollout.q_des - rollout.q)
    return {
        "beta": beta,
        "rms": np.sqrt(np.mean(bound**2, axis=0)).tolist(),
        "max": np.max(bound, axis=0).tolist(),
        "error_rms": np.sqrt(np.mean(err**2, axis=0)).tolist(),
        "error_max": np.max(err, axis=0).tolist(),
        "inside": np.mean(err <= bound, axis=0).tolist(),
    }
