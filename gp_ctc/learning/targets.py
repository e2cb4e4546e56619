"""Learning targets from sensor logs: estimate q̇, q̈ from positions, then y = τ − ID_nominal."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.signal import savgol_filter

from ..arms.robot import RobotModel
from ..errors import InputError
from ..sim.estimation import DEFAULT_HALF_WINDOW, smooth_log
from ..sim.logs import SensorLog
from .dataset import ResidualData

__all__ = ["estimate_states", "residual_data_from_logs", "smooth_torques", "torque_noise_estimate"]


def estimate_states(log: SensorLog, half_window: int = DEFAULT_HALF_WINDOW):
    """Non-causal estimates (q, q̇, q̈) along a log, each (N, nv) [rad, rad/s, rad/s²].

    Savitzky–Golay fits of cubics over 2L + 1 samples: of the positions, or, when the log
    reports velocities, of the velocities (one derivative less, far less noise).
    """
    if log.dq is None:
        return smooth_log(log.q, log.dt, half_window)
    dq, ddq = _smooth_velocity(log.dq, log.dt, half_window)
    return log.q.copy(), dq, ddq


def _smooth_velocity(dq: np.ndarray, dt: float, half_window: int):
    width = 2 * int(half_window) + 1
    if dq.shape[0] < width:
        raise InputError(f"a log needs at least {width} samples, got {dq.shape[0]}")
    return (savgol_filter(dq, width, 3, deriv=0, axis=0, mode="interp"),
            savgol_filter(dq, width, 3, deriv=1, delta=dt, axis=0, mode="interp"))


def smooth_torques(tau: np.ndarray, half_window: int = DEFAULT_HALF_WINDOW) -> np.ndarray:
    """Measured torques [N m], (N, nv), through the same Savitzky–Golay filter as the positions
    (any signal sampled like them, e.g. accelerations).

    Filtering both sides of τ = M(q) q̈ + h(q, q̇) with one linear filter keeps the relation
    (to first order in the filter's window) while removing the torque noise and the step-to-step
    jitter of the command that the smoothed accelerations cannot follow — the usual practice in
    identification from joint logs.
    """
    width = 2 * int(half_window) + 1
    return savgol_filter(tau, width, 3, deriv=0, axis=0, mode="interp")


def torque_noise_estimate(tau: np.ndarray) -> np.ndarray:
    """Std of the white noise on measured torques [N m], per joint, (nv,).

    From second differences (which remove the smooth commanded torque): for white noise of std
    σ, Δ²τ has std √6 σ; the median absolute deviation makes it robust to the few steps where
    the command jumps.
    """
    d2 = np.diff(tau, n=2, axis=0)
    mad = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0)
    return 1.4826 * mad / np.sqrt(6.0)


def residual_data_from_logs(
    nominal: RobotModel,
    logs: Sequence[SensorLog],
    sample_every: int = 20,
    half_window: int = DEFAULT_HALF_WINDOW,
) -> ResidualData:
    """Residual samples y = τ̂ − ID_nominal(q̂, q̂̇, q̂̈) from logs, as a user would form them.

    q̂, q̂̇, q̂̈ are the smoothed estimates of :func:`estimate_states` and τ̂ the measured torques
    through the same filter (:func:`smooth_torques`), each torque paired with the instant it was
    commanded at (docs/sensing.md: centring the held torques on the instants measured worse).

    The first and last L samples of each log (where the smoothing window is one-sided) are
    dropped; of the rest every ``sample_every``-th sample is kept (20 at 1 kHz: the scenarios'
    0.02 s data spacing). The targets' true noise-free values are unknown: ``y_clean`` holds the
    targets themselves, ``noise_std`` the torque noise estimated from the logs, and ``motion``
    the index of each sample's log in ``logs``.

    Args:
        nominal: The controller's model.
        logs: Sensor logs of that arm (joint names checked on reading).
        sample_every: Keep one sample in this many.
        half_window: Smoothing half window L [samples].
    """
    if not logs:
        raise InputError("no logs to learn from")
    if sample_every < 1:
        raise InputError(f"sample_every must be >= 1, got {sample_every}")
    parts, noise = [], []
    for i, log in enumerate(logs):
        if log.q.shape[1] != nominal.nv:
            raise InputError(f"a log has {log.q.shape[1]} joints, the arm '{nominal.name}' {nominal.nv}")
        q, dq, ddq = estimate_states(log, half_window)
        tau = smooth_torques(log.tau, half_window)
        keep = slice(half_window, len(log) - half_window, sample_every)
        q, dq, ddq, tau = q[keep], dq[keep], ddq[keep], tau[keep]
        y = tau - nominal.inverse_dynamics_batch(q, dq, ddq)
        parts.append(ResidualData(q, dq, ddq, y, y.copy(), np.zeros(nominal.nv),
                                  np.full(len(q), i, dtype=np.int64)))
        noise.append(torque_noise_estimate(log.tau))
    data = ResidualData.concatenate(parts)
    data.noise_std = np.sqrt(np.mean(np.square(noise), axis=0))
    return data
