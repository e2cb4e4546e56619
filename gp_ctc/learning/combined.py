"""Both bases at once: torque-basis and acceleration-basis GPs, combined by their posteriors.

Computed torque makes the tracking error a filter of the drive d = M̂(q)⁻¹ (Δ − μ)
(:mod:`gp_ctc.learning.error_bound`). The torque-basis GPs estimate the drive as
z_t = M̂⁻¹ μ_t, with covariance M̂⁻¹ diag(σ_t²) M̂⁻¹: where M̂ is badly conditioned that is wide
along the directions M̂⁻¹ stretches. The acceleration-basis GPs estimate it directly,
z_a = μ_z, with covariance diag(σ_z²). Two Gaussian estimates of one quantity: their product is

    z = P⁻¹ (M̂ diag(σ_t⁻²) μ_t + diag(σ_z⁻²) μ_z),   P = M̂ diag(σ_t⁻²) M̂ + diag(σ_z⁻²),

and the correction the controller applies is M̂ z. Along the directions where the torque GPs'
errors are amplified, the acceleration GPs take over; where M̂ is benign, the (usually more
accurate) torque GPs keep it. The two were fitted on the same data, so their errors are not
independent and the product's covariance M̂ P⁻¹ M̂ would be too narrow (its ±2σ band covered
63–70 % of the 2R's held-out residuals): the reported std is the sum of the two weighted parts'
stds, a bound whatever their correlation. docs/uncertainty.md has the measurements.
"""

from __future__ import annotations

import numpy as np

from ..arms.robot import RobotModel
from ..errors import InputError
from .dataset import ResidualData
from .residual import GPResidual, held_out_nmse
from .rigid_body_mean import RigidBodyMean

__all__ = ["CombinedResidual", "combine_bases"]

_MIN_STD = 1e-12
"""Floor of a GP's std [N m or rad/s²] before it is inverted (a std of zero would be an
infinitely certain estimate)."""


def combine_bases(M: np.ndarray, mean_t: np.ndarray, std_t: np.ndarray, mean_z: np.ndarray,
                  std_z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The torque correction and its std from a torque-basis and an acceleration-basis estimate.

    Args:
        M: The nominal mass matrix M̂(q), (nv, nv), symmetric positive definite.
        mean_t, std_t: The torque-basis GPs' mean and latent std [N m], (nv,).
        mean_z, std_z: The acceleration-basis GPs' mean and latent std [rad/s²], (nv,).

    Returns:
        ``(M̂ z, std)`` [N m], each (nv,): with H = P⁻¹ M̂, z's two parts' torque covariances are
        Hᵀ P_t H and Hᵀ P_z H (P_t = M̂ diag(σ_t⁻²) M̂, P_z = diag(σ_z⁻²)), and std is the sum of
        their diagonals' square roots.
    """
    wt = 1.0 / np.square(np.maximum(std_t, _MIN_STD))
    wz = 1.0 / np.square(np.maximum(std_z, _MIN_STD))
    P = M @ (wt[:, None] * M)
    P.flat[:: len(wz) + 1] += wz
    C = np.linalg.cholesky(P)
    z = np.linalg.solve(C.T, np.linalg.solve(C, M @ (wt * mean_t) + wz * mean_z))
    H = np.linalg.solve(C.T, np.linalg.solve(C, M))  # P⁻¹ M̂
    part_t = np.sqrt(wt)[:, None] * (M @ H)  # its columns' squared norms: diag(Hᵀ P_t H)
    part_z = np.sqrt(wz)[:, None] * H
    return M @ z, np.sqrt(np.einsum("ij,ij->j", part_t, part_t)) + np.sqrt(
        np.einsum("ij,ij->j", part_z, part_z))


class CombinedResidual:
    """Per-joint GPs in both bases, fitted on the same data, combined by :func:`combine_bases`
    at every query (``residual_basis = "combined"``; offline fits only).

    The controller's residual interface (``predict_step``, ``predict``) and what the run
    reports (``gps``, ``n_active_per_joint``: the torque GPs', then the acceleration GPs';
    ``fit_seconds`` of both fits).

    Args:
        nv: Number of joints.
        feature: GP input map, as :class:`~gp_ctc.learning.residual.GPResidual`'s.
        n_active: Active points per GP.
        arm: The nominal model, whose M̂(q) both the basis and the combination use.
        prior_mean: A rigid-body prior mean both bases' GPs are residuals of, or None.
        **gp_kwargs: As :class:`~gp_ctc.learning.residual.GPResidual`'s.
    """

    def __init__(self, nv: int, feature: str, n_active: int, arm: RobotModel,
                 prior_mean: RigidBodyMean | None = None, **gp_kwargs) -> None:
        if arm is None:
            raise InputError("the combined residual needs the nominal arm (its mass matrix)")
        self.nv, self.feature, self.basis = int(nv), feature, "combined"
        self.prior_mean = prior_mean
        self.torque = GPResidual(nv, feature, n_active, basis="torque", arm=arm,
                                 prior_mean=prior_mean, **gp_kwargs)
        self.acceleration = GPResidual(nv, feature, n_active, basis="acceleration", arm=arm,
                                       prior_mean=prior_mean, **gp_kwargs)
        self._arm = arm

    def fit(self, data: ResidualData) -> CombinedResidual:
        """Fit both bases' GPs on the same data."""
        self.torque.fit(data)
        self.acceleration.fit(data)
        return self

    @property
    def gps(self) -> list:
        """The torque-basis GPs, then the acceleration-basis GPs."""
        return self.torque.gps + self.acceleration.gps

    @property
    def n_active_per_joint(self) -> list[int]:
        """Active points of the torque-basis GPs, then of the acceleration-basis GPs."""
        return self.torque.n_active_per_joint + self.acceleration.n_active_per_joint

    @property
    def fit_seconds(self) -> float:
        """Wall time of both fits [s]."""
        return self.torque.fit_seconds + self.acceleration.fit_seconds

    def predict_step(self, q: np.ndarray, dq: np.ndarray, v: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Combined mean and latent std [N m], (nv,) each, at one query (q, q̇, v)."""
        mean, std = combine_bases(self._arm.mass_matrix(q), *self.torque.own_basis_step(q, dq, v),
                                  *self.acceleration.own_basis_step(q, dq, v))
        if self.prior_mean is not None:
            mean, std = self.prior_mean.add_one(mean, std, q, dq, v)
        return mean, std

    def predict(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """Combined mean and latent std [N m] for batches of states (n, nv); each (n, nv)."""
        mt, st = self.torque.own_basis(q, dq, ddq)
        mz, sz = self.acceleration.own_basis(q, dq, ddq)
        mean, std = np.empty_like(mt), np.empty_like(st)
        for k, qk in enumerate(np.asarray(q, dtype=np.float64)):
            mean[k], std[k] = combine_bases(self._arm.mass_matrix(qk), mt[k], st[k], mz[k], sz[k])
        if self.prior_mean is not None:
            mean, std = self.prior_mean.add(mean, std, q, dq, ddq)
        return mean, std

    def test_nmse(self, data: ResidualData) -> list[float]:
        """Normalised mean squared error per joint on held-out data (noise-free targets)."""
        return held_out_nmse(self, data)
