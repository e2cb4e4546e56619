"""State estimation from encoder positions: a causal Kalman filter for the controller's feedback,
and Savitzky–Golay smoothing (fixed-lag online, or over a whole log) for the learning targets."""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are
from scipy.signal import savgol_coeffs, savgol_filter

from ..errors import InputError
from .filter_kernels import kalman_step, savgol_point

__all__ = [
    "DEFAULT_HALF_WINDOW",
    "DEFAULT_JERK_PSD",
    "FixedLagSmoother",
    "KalmanStateEstimator",
    "smooth_log",
]

DEFAULT_JERK_PSD = 1e2
"""Spectral density of the white jerk in the Kalman filter's constant-acceleration model
[rad²/s⁵]. It sets the filter's bandwidth; docs/sensing.md has the measured trade-off."""

DEFAULT_HALF_WINDOW = 25
"""Savitzky–Golay half window L [samples]: the learning targets are fitted over 2L + 1 samples
(51 ms at 1 kHz) and arrive L samples (25 ms) late online."""

_POLYORDER = 3


class KalmanStateEstimator:
    """Causal estimate of q, q̇ per joint from measured positions, by a steady-state Kalman filter.

    Each joint is an independent constant-acceleration model, state [q, q̇, q̈], driven by white
    jerk of spectral density ``jerk_psd``; positions are measured with white noise of std
    ``position_std`` (an encoder's quantisation step / √12 plus its noise). The gain is the
    steady-state one (discrete algebraic Riccati equation), so each update is a few vector
    operations.

    Args:
        nv: Number of joints.
        dt: Sampling period [s].
        position_std: Position measurement noise std [rad], > 0.
        jerk_psd: Jerk spectral density [rad²/s⁵], > 0.
    """

    def __init__(self, nv: int, dt: float, position_std: float, jerk_psd: float = DEFAULT_JERK_PSD):
        if not (dt > 0 and position_std > 0 and jerk_psd > 0):
            raise InputError(f"Kalman filter needs dt, position_std and jerk_psd > 0, got {dt}, "
                             f"{position_std}, {jerk_psd}")
        self.nv, self.dt = int(nv), float(dt)
        self.F = np.array([[1.0, dt, 0.5 * dt**2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        Q = jerk_psd * np.array([[dt**5 / 20, dt**4 / 8, dt**3 / 6],
                                 [dt**4 / 8, dt**3 / 3, dt**2 / 2],
                                 [dt**3 / 6, dt**2 / 2, dt]])
        H = np.array([[1.0, 0.0, 0.0]])
        R = np.array([[position_std**2]])
        P = solve_discrete_are(self.F.T, H.T, Q, R)  # predicted (a-priori) covariance
        self.gain = (P @ H.T / (H @ P @ H.T + R)).ravel()  # (3,)
        self.x = np.zeros((3, self.nv))

    def reset(self, q: np.ndarray, dq: np.ndarray | None = None) -> None:
        """Start at positions q [rad] (and velocities q̇ [rad/s], default 0), zero acceleration,
        at the time of the next measurement: the first :meth:`update` predicts onto that state."""
        x = np.zeros((3, self.nv))
        x[0] = q
        if dq is not None:
            x[1] = dq
        # update() predicts one period before it corrects, so keep the state one period earlier
        # (F⁻¹ x): a filter reset to the true state then sees no innovation at the first update.
        self.x = np.linalg.solve(self.F, x)

    def update(self, q_measured: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predict one period ahead and correct with the measured positions, (nv,).

        Returns:
            (q̂ [rad], q̂̇ [rad/s]), each (nv,), fresh arrays.
        """
        q, dq = np.empty(self.nv), np.empty(self.nv)
        kalman_step(self.F, self.gain, self.x, q_measured, q, dq)  # one compiled call
        return q, dq


def _check_window(half_window: int, dt: float) -> None:
    if int(half_window) < 2 or not dt > 0:
        raise InputError(f"Savitzky-Golay smoothing needs half_window >= 2 samples and dt > 0, "
                         f"got {half_window}, {dt}")


class FixedLagSmoother:
    """Online Savitzky–Golay smoothing: at step k, the estimate of q, q̇, q̈ at step k − L.

    A cubic is fitted by least squares to the last 2L + 1 measured positions and evaluated, with
    its first two derivatives, at the window's centre; the measured torques go through the same
    fit (its value at the centre), so a learning target (x = [q, q̇, q̈], τ) for time k − L is
    complete at step k, both sides filtered alike.

    Args:
        nv: Number of joints.
        dt: Sampling period [s].
        half_window: L [samples].
    """

    def __init__(self, nv: int, dt: float, half_window: int = DEFAULT_HALF_WINDOW) -> None:
        _check_window(half_window, dt)
        self.nv, self.lag = int(nv), int(half_window)
        width = 2 * self.lag + 1
        self.coeffs = np.stack([savgol_coeffs(width, _POLYORDER, deriv=d, delta=dt, use="dot")
                                for d in range(3)])  # (3, width)
        # each sample is written twice, at slot and slot + width, so that the last ``width``
        # samples are always one contiguous block (no re-ordering copy in the control loop)
        self._q = np.zeros((2 * width, self.nv))
        self._tau = np.zeros((2 * width, self.nv))
        self._count = 0

    def push(self, q_measured: np.ndarray, tau_measured: np.ndarray, estimate: bool = True):
        """Add the measurements of one step; return (q, q̇, q̈, τ) at k − L, or None for the
        first 2L (and whenever ``estimate`` is False: a step whose estimate is not needed
        costs two row copies).

        Returns:
            None, or a tuple of four (nv,) arrays [rad, rad/s, rad/s², N m].
        """
        width = self.coeffs.shape[1]
        slot = self._count % width
        self._q[slot] = self._q[slot + width] = q_measured
        self._tau[slot] = self._tau[slot + width] = tau_measured
        self._count += 1
        if not estimate or self._count < width:
            return None
        out = np.empty((4, self.nv))
        savgol_point(self.coeffs, self._q, self._tau, slot + 1, out)  # from the oldest sample
        return out[0], out[1], out[2], out[3]

    @property
    def count(self) -> int:
        """Steps pushed so far."""
        return self._count


def smooth_log(q: np.ndarray, dt: float, half_window: int = DEFAULT_HALF_WINDOW):
    """Non-causal Savitzky–Golay estimates of q, q̇, q̈ along a whole log of positions.

    Args:
        q: Measured positions [rad], (N, nv), N ≥ 2L + 1, sampled every dt.
        dt: Sampling period [s].
        half_window: L [samples]; the ends use polynomial fits of the first / last window.

    Returns:
        (q, q̇, q̈), each (N, nv) [rad, rad/s, rad/s²].
    """
    _check_window(half_window, dt)
    width = 2 * int(half_window) + 1
    if q.shape[0] < width:
        raise InputError(f"a log needs at least {width} samples to estimate velocities and "
                         f"accelerations, got {q.shape[0]}")
    return tuple(savgol_filter(q, width, _POLYORDER, deriv=d, delta=dt, axis=0, mode="interp")
                 for d in range(3))
