"""Computed-torque control: feedback linearisation with a PD outer loop and an optional residual."""

from __future__ import annotations

from typing import Protocol

import numpy as np
import pinocchio as pin

from ..arms.robot import RobotModel
from ..errors import InputError

__all__ = ["DEFAULT_GP_QUERY", "GP_QUERIES", "ComputedTorque", "ResidualModel", "default_gains"]

GP_QUERIES = ("measured", "desired_velocity", "desired")
"""Where ``ComputedTorque(gp_query=...)`` evaluates the residual: at (q, q̇, v) (``measured``:
the controller's q̇, an estimate with encoder sensing, and the commanded acceleration v; the
report's setting), at (q, q̇_d, v) (``desired_velocity``) or at the desired state
(q_d, q̇_d, q̈_d) (``desired``: a pure feedforward, independent of the feedback)."""
DEFAULT_GP_QUERY = "desired_velocity"
"""The residual's query by default: (q, q̇_d, v). Measured on the full-effects UR5 and Panda, the
GPs at the estimated velocity turn its noise into torque jitter wherever they have a short
velocity lengthscale (friction near q̇ = 0); at q̇_d every joint tracked better and the 2R did not
change (docs/plant.md). ``desired`` is measured in docs/uncertainty.md."""


class ResidualModel(Protocol):
    """What the controller needs from a learned torque residual Δu = u_real − u_nominal."""

    def predict_step(
        self, q: np.ndarray, dq: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Mean and std [N m], each shape (nv,), at state (q, q̇) and commanded acceleration v.

        A model may also have ``predict_mean_step(q, dq, v)`` (the mean alone, cheaper): the
        controller then uses it and asks for the std only when ``last_std`` is read."""
        ...


def _gain(name: str, value, nv: int) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (nv,)).copy()
    if not (np.isfinite(arr).all() and (arr >= 0).all()):
        raise InputError(f"{name} must be finite and non-negative per joint, got {arr}")
    return arr


def default_gains(nv: int, kp: float = 1000.0, kd: float = 100.0) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint gains (Kp, Kd): Table 3's 1000 and 100 on every joint by default.

    Computed torque turns each joint's error into e'' + Kd e' + Kp e = 0 whatever M(q) is, so
    the same gains give every joint of any arm the same poles: ω = √Kp ≈ 31.6 rad/s and
    ζ = Kd / (2√Kp) ≈ 1.58 (overdamped). The model still matters through the residual.
    """
    return np.full(nv, float(kp)), np.full(nv, float(kd))


class ComputedTorque:
    """u = M(q) (q̈_d + Kp e + Kd ė) + c(q, q̇) + g(q) [+ residual mean], e = q_d − q.

    The model terms come from ``model`` (the nominal arm); M v + c + g is one RNEA call at
    (q, q̇, v). With a residual model its mean at the ``gp_query`` (by default (q, q̇_d, v))
    is added (kept in ``last_mean``);
    ``last_std`` gives its std there (computed when read, if the model has a mean-only
    ``predict_mean_step``).

    Args:
        model: The controller's (nominal) dynamics model.
        kp: Proportional gains [1/s^2], scalar or shape (nv,).
        kd: Derivative gains [1/s], scalar or shape (nv,).
        residual: Learned torque residual, or None.
        gp_query: Where the residual is evaluated, one of :data:`GP_QUERIES`.
    """

    def __init__(
        self, model: RobotModel, kp=1000.0, kd=100.0, residual: ResidualModel | None = None,
        gp_query: str = DEFAULT_GP_QUERY,
    ) -> None:
        if gp_query not in GP_QUERIES:
            raise InputError(f"gp_query must be one of {GP_QUERIES}, got {gp_query!r}")
        self.model = model
        self.kp = _gain("kp", kp, model.nv)
        self.kd = _gain("kd", kd, model.nv)
        self.residual = residual
        self.last_mean = np.zeros(model.nv)
        self._query: tuple | None = None  # (q, q̇, v) of the last correction, for last_std
        self._std: np.ndarray | None = np.zeros(model.nv)
        self._mean_only = hasattr(residual, "predict_mean_step")
        self._query_kind = GP_QUERIES.index(gp_query)  # 0 measured, 1 q̇_d, 2 desired state
        self._pin_model, self._pin_data = model.model, model.data

    @property
    def last_query(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q̇, q̈) [rad, rad/s, rad/s²] at which the last command was corrected (the
        ``gp_query``'s: by default (q, q̇_d, v))."""
        return self._query

    @property
    def last_std(self) -> np.ndarray:
        """The residual's std [N m], (nv,), where the last command was corrected (computed on
        first access: the control law uses only the mean, so a control step need not pay for
        the variance)."""
        if self._std is None:
            self._std = self.residual.predict_step(*self._query)[1]
        return self._std

    def __call__(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        q_des: np.ndarray,
        dq_des: np.ndarray,
        ddq_des: np.ndarray,
    ) -> np.ndarray:
        """Torque command [N m], shape (nv,), for the measured state and the desired motion.

        Hot path: no shape checks (the simulator guarantees shapes); use :meth:`command` for
        checked calls.
        """
        v = ddq_des + self.kp * (q_des - q) + self.kd * (dq_des - dq)
        u = pin.rnea(self._pin_model, self._pin_data, q, dq, v)
        if self.residual is not None:
            if self._query_kind == 1:
                dq = dq_des
            elif self._query_kind == 2:
                q, dq, v = q_des, dq_des, ddq_des
            if self._mean_only:
                self.last_mean = self.residual.predict_mean_step(q, dq, v)
                self._query, self._std = (q, dq, v), None
            else:
                self.last_mean, self._std = self.residual.predict_step(q, dq, v)
                self._query = (q, dq, v)
            u = u + self.last_mean
        return u

    def command(self, q, dq, q_des, dq_des, ddq_des) -> np.ndarray:
        """Checked version of ``__call__``: every argument must have shape (nv,)."""
        nv = self.model.nv
        args = {"q": q, "dq": dq, "q_des": q_des, "dq_des": dq_des, "ddq_des": ddq_des}
        for name, value in args.items():
            arr = np.asarray(value, dtype=np.float64)
            if arr.shape != (nv,) or not np.isfinite(arr).all():
                raise InputError(f"{name} must be a finite array of shape ({nv},), got {arr.shape}")
            args[name] = arr
        return self(**args)
