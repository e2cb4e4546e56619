"""The residual's acceleration basis: GPs on z = M̂(q)⁻¹ Δu, mapped back as M̂(q) μ_z.

Computed torque turns a torque residual's error ε into the error dynamics' drive M̂(q)⁻¹ ε
(:mod:`gp_ctc.learning.error_bound`). Independent per-joint GPs make independent errors, and
where M̂ is badly conditioned (joints about nearly the same axis: the xArm7's 1, 3, 5 and 7 at
its zero posture) M̂⁻¹ turns small independent torque errors into large accelerations, while
the physical residual, whose joints' parts hang together, had a small M̂⁻¹ Δu there. In the
acceleration basis the GPs learn the drive itself, z = M̂⁻¹ Δu [rad/s²], and a GP's error is
the tracking loop's drive on its own joint alone. docs/uncertainty.md has the measurements.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..arms.robot import RobotModel
from ..errors import InputError

__all__ = ["BASES", "AccelerationBasis"]

BASES = ("torque", "acceleration")
"""Values of ``residual_basis``: the GPs learn Δu [N m] (the report's) or M̂⁻¹ Δu [rad/s²]."""


class AccelerationBasis:
    """Maps torque residuals to the acceleration basis and the GPs' predictions back.

    Args:
        model: The controller's (nominal) model, whose M̂(q) the loop inverts.
    """

    def __init__(self, model: RobotModel) -> None:
        if model is None:
            raise InputError("the acceleration basis needs the nominal arm (its mass matrix)")
        self.model = model
        self._pin_model, self._pin_data = model.model, pin.Data(model.model)

    def _mass(self, q: np.ndarray) -> np.ndarray:
        return pin.crba(self._pin_model, self._pin_data, q)

    def targets(self, q: np.ndarray, y: np.ndarray) -> np.ndarray:
        """z = M̂(q)⁻¹ y [rad/s²], (n, nv), for positions q [rad] and torques y [N m], (n, nv)."""
        q, y = np.asarray(q, dtype=np.float64), np.asarray(y, dtype=np.float64)
        if q.shape != y.shape or q.ndim != 2 or q.shape[1] != self.model.nv:
            raise InputError(f"q and y must both be (n, {self.model.nv}), got {q.shape} and {y.shape}")
        out = np.empty_like(y)
        for k, (qk, yk) in enumerate(zip(q, y, strict=True)):
            out[k] = np.linalg.solve(self._mass(qk), yk)
        return out

    def target_one(self, q: np.ndarray, y: np.ndarray) -> np.ndarray:
        """z = M̂(q)⁻¹ y [rad/s²], (nv,), for one sample."""
        return np.linalg.solve(self._mass(q), y)

    def mean_one(self, q: np.ndarray, mean: np.ndarray) -> np.ndarray:
        """The torque M̂(q) μ_z [N m], (nv,), of an acceleration-basis mean μ_z [rad/s²]."""
        return self._mass(q) @ mean

    def std_one(self, q: np.ndarray, std: np.ndarray) -> np.ndarray:
        """The torque std [N m], (nv,), of independent per-joint acceleration stds σ_z:
        sqrt(Σ_k M̂_jk² σ_k²)."""
        return np.sqrt(np.square(self._mass(q)) @ np.square(std))

    def torques(self, q: np.ndarray, mean: np.ndarray, std: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`mean_one` and :meth:`std_one` for batches (n, nv)."""
        out_mean, out_std = np.empty_like(mean), np.empty_like(std)
        for k, qk in enumerate(q):
            m = self._mass(qk)
            out_mean[k], out_std[k] = m @ mean[k], np.sqrt(np.square(m) @ np.square(std[k]))
        return out_mean, out_std
