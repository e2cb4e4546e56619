"""A parametric prior mean for the torque residual: the rigid-body regressor, Δu ≈ Y(q, q̇, q̈) Δπ.

Inverse dynamics is linear in the 10 inertial parameters of every body (mass, first moments,
rotational inertia), τ = Y(q, q̇, q̈) π (Pinocchio's ``computeJointTorqueRegressor``). A real arm
whose masses, centres of mass or inertias differ from the model's has the residual
Δu = Y (π_real − π_nominal) exactly, so a least-squares Δπ under a GP (which then learns what the
rigid-body model cannot express: friction, flexibility, unmodelled payloads) is the
semi-parametric model of Nguyen-Tuong and Peters (ICRA 2010).

With ``friction=True`` the regressor gains the per-joint columns of robot identification's
standard friction model, viscous q̇ and Coulomb sign(q̇) (smoothed: tanh(q̇ / ε)), so the GPs are
left what neither explains (Stribeck, payload coupling, actuator lag).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..arms.robot import RobotModel
from ..errors import InputError, NumericalError
from .dataset import ResidualData

__all__ = ["BATCH", "COULOMB_SMOOTHING", "PRIOR_MEANS", "RigidBodyMean", "prior_mean_named"]

PRIOR_MEANS = ("zero", "rigid_body", "rigid_body+friction")
"""Names of the offline fits' prior means: none (the GPs alone), the rigid-body regressor, and
the regressor with per-joint viscous and Coulomb friction columns."""

COULOMB_SMOOTHING = 0.01
"""ε of the Coulomb column tanh(q̇ / ε) [rad/s]: sign(q̇) away from rest, smooth through it."""
BATCH = 1024
"""States whose regressors are held at once by the batch methods (fit, predict): 1024 × 7 × 84
doubles are 4.8 MB on the Panda."""


class RigidBodyMean:
    """Δu(q, q̇, q̈) = Y(q, q̇, q̈) Δπ [N m], with Δπ fitted by weighted least squares.

    Args:
        model: The nominal arm (its kinematics define Y).
        rcond: Directions of the column-scaled normal matrix with an eigenvalue below
            ``rcond`` times the largest are not identifiable from the data and stay at zero
            (the minimum-norm solution in column-scaled coordinates): many combinations of
            inertial parameters never act on the joints (rank 36 of 60 on the UR5).
        friction: Add per-joint viscous [N m s/rad] and Coulomb [N m] parameters.

    Notes:
        The fit also gives Δπ's covariance, Σ = s² (Yᵀ W Y)⁺ on the identifiable directions,
        s² the weighted residuals' unit variance (so Σ holds whatever noise the targets carry
        beyond σ). :meth:`predict_one_var` adds its variance at a state, diag(Y Σ Yᵀ), which
        the GPs' std cannot hold: the mean's error there is a function the GPs see only through
        noise. Samples are treated as independent, so with noise correlated in time Σ is a
        lower bound. ``predict_one`` costs one regressor evaluation (one Pinocchio call).
    """

    def __init__(self, model: RobotModel, rcond: float = 1e-10, friction: bool = False) -> None:
        self.model = model
        self.rcond = float(rcond)
        self.friction = bool(friction)
        self._bodies = 10 * (model.model.njoints - 1)  # the inertial parameters' columns
        self.n_params = self._bodies + (2 * model.nv if self.friction else 0)
        # Δπ: 10 per moving body in Pinocchio's order, then (friction) nv viscous, nv Coulomb
        self.delta = np.zeros(self.n_params)
        # Σ = F Fᵀ, F (n_params, identifiable directions); zero columns before a fit
        self.std_factor = np.zeros((self.n_params, 0))
        # (row, column) of the friction parameters: viscous q̇_j, then Coulomb tanh(q̇_j / ε)
        joints = np.arange(model.nv)
        self._viscous = (joints, self._bodies + joints)
        self._coulomb = (joints, self._bodies + model.nv + joints)

    def regressor(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Y at one state [SI units of τ per parameter], a fresh array of shape (nv, n_params)."""
        m = self.model
        Y = pin.computeJointTorqueRegressor(m.model, m.data, q, dq, ddq)
        if not self.friction:
            return Y
        out = np.zeros((m.nv, self.n_params))
        out[:, :Y.shape[1]] = Y
        dq = np.asarray(dq, dtype=np.float64)
        out[self._viscous] = dq
        out[self._coulomb] = np.tanh(dq / COULOMB_SMOOTHING)
        return out

    def regressors(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Y at a batch of states (n, nv) each, shape (n, nv, n_params): one Pinocchio call per
        state, the friction columns filled for all of them at once."""
        m, n = self.model, np.shape(q)[0]
        out = np.zeros((n, m.nv, self.n_params))
        for k, s in enumerate(zip(q, dq, ddq, strict=True)):
            out[k, :, :self._bodies] = pin.computeJointTorqueRegressor(m.model, m.data, *s)
        if self.friction:
            dq = np.asarray(dq, dtype=np.float64)
            out[:, self._viscous[0], self._viscous[1]] = dq
            out[:, self._coulomb[0], self._coulomb[1]] = np.tanh(dq / COULOMB_SMOOTHING)
        return out

    def _each_regressor(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray):
        """(index, Y) for each of a batch of states, the regressors built :data:`BATCH` at a time."""
        for start in range(0, np.shape(q)[0], BATCH):
            sl = slice(start, start + BATCH)
            yield from enumerate(self.regressors(q[sl], dq[sl], ddq[sl]), start=start)

    def fit(self, data: ResidualData) -> RigidBodyMean:
        """Δπ minimising Σ_i ‖(y_i − Y_i Δπ) / σ‖², σ the data's per-joint noise std.

        A joint with zero noise gets σ = 10⁻⁶ times the largest one (its torques are then
        fitted almost exactly); noise-free data on every joint weigh all joints equally.
        """
        nv = self.model.nv
        if data.y.shape[1] != nv:
            raise InputError(f"data has {data.y.shape[1]} joints, the arm {nv}")
        sigma = np.asarray(data.noise_std, dtype=np.float64)
        top = float(sigma.max()) if sigma.size else 0.0
        w2 = 1.0 / np.maximum(sigma, 1e-6 * top) ** 2 if top > 0 else np.ones(nv)
        normal = np.zeros((self.n_params, self.n_params))
        rhs = np.zeros(self.n_params)
        yy = 0.0
        # state by state, in the order of the sums before the batched regressors (2026-12-18):
        # the fits downstream move with the last bits of Δπ, so Δπ is kept bit for bit
        for k, Y in self._each_regressor(data.q, data.dq, data.ddq):
            y = data.y[k]
            wy = w2[:, None] * Y
            normal += wy.T @ Y
            rhs += wy.T @ y
            yy += float(y @ (w2 * y))
        scale = np.sqrt(np.diag(normal))
        scale[scale == 0.0] = 1.0
        vals, vecs = np.linalg.eigh(normal / np.outer(scale, scale))
        keep = vals > self.rcond * vals.max()
        proj = vecs[:, keep].T @ (rhs / scale)
        self.delta = (vecs[:, keep] @ (proj / vals[keep])) / scale
        if not np.all(np.isfinite(self.delta)):
            raise NumericalError("rigid-body mean: the least-squares fit is not finite (bad data?)")
        # weighted residual sum of squares, (y − YΔπ)ᵀW(y − YΔπ) = yᵀWy − Δπᵀ b (normal equations)
        chi2 = max(yy - float(self.delta @ rhs), 0.0)
        unit_var = chi2 / max(data.y.size - int(keep.sum()), 1)
        self.std_factor = vecs[:, keep] * np.sqrt(unit_var / vals[keep]) / scale[:, None]
        return self

    def predict_one(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Δu at one state [N m], shape (nv,)."""
        return self.regressor(q, dq, ddq) @ self.delta

    def predict_one_var(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
        """Δu and its variance from Δπ's covariance [N m, N² m²], each (nv,), at one state."""
        Y = self.regressor(q, dq, ddq)
        return Y @ self.delta, np.square(Y @ self.std_factor).sum(axis=1)

    def predict_var(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`predict_one_var` for a batch of states (n, nv); each result (n, nv)."""
        n = np.shape(q)[0]
        mean, var = np.empty((n, self.model.nv)), np.empty((n, self.model.nv))
        for k, Y in self._each_regressor(q, dq, ddq):  # as predict_one_var, bit for bit
            mean[k] = Y @ self.delta
            var[k] = np.square(Y @ self.std_factor).sum(axis=1)
        return mean, var

    def add_one(self, mean: np.ndarray, std: np.ndarray, q: np.ndarray, dq: np.ndarray,
                ddq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A residual's mean and std [N m], (nv,) each, with this mean added under them: mean in
        place, std as sqrt(std² + the parameters' variance), a new array."""
        prior, var = self.predict_one_var(q, dq, ddq)
        mean += prior
        return mean, np.sqrt(np.square(std) + var)

    def add(self, mean: np.ndarray, std: np.ndarray, q: np.ndarray, dq: np.ndarray,
            ddq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`add_one` for batches (n, nv)."""
        prior, var = self.predict_var(q, dq, ddq)
        mean += prior
        return mean, np.sqrt(np.square(std) + var)

    def predict(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Δu for a batch of states (n, nv) [N m], shape (n, nv)."""
        mean = np.empty((np.shape(q)[0], self.model.nv))
        for k, Y in self._each_regressor(q, dq, ddq):  # as predict_one, bit for bit
            mean[k] = Y @ self.delta
        return mean

    def to_dict(self) -> dict:
        """JSON-serialisable state (the model itself is not stored)."""
        return {"kind": "rigid_body", "arm": self.model.name, "nv": self.model.nv,
                "rcond": self.rcond, "friction": self.friction, "delta": self.delta.tolist(),
                "std_factor": self.std_factor.tolist()}

    @classmethod
    def from_dict(cls, d: dict, model: RobotModel, where: str = "rigid-body mean") -> RigidBodyMean:
        """Rebuild from :meth:`to_dict` for ``model``; another joint count, parameter count or
        non-finite values are an error naming ``where``."""
        mean = cls(model, d.get("rcond", 1e-10), bool(d.get("friction", False)))
        if "nv" in d and d["nv"] != model.nv:
            raise InputError(f"{where}: fitted for {d['nv']} joints ('{d.get('arm', '')}'), the arm "
                             f"'{model.name}' has {model.nv}")
        delta = np.asarray(d.get("delta", ()), dtype=np.float64)
        if delta.shape != (mean.n_params,):
            raise InputError(f"{where}: 'delta' has {delta.size} parameters, the arm "
                             f"'{model.name}' needs {mean.n_params}")
        if not np.all(np.isfinite(delta)):
            raise InputError(f"{where}: 'delta' holds non-finite values")
        mean.delta = delta
        factor = np.asarray(d.get("std_factor", np.zeros((mean.n_params, 0))), dtype=np.float64)
        if factor.ndim != 2 or factor.shape[0] != mean.n_params or not np.all(np.isfinite(factor)):
            raise InputError(f"{where}: 'std_factor' must be a finite ({mean.n_params}, k) array")
        mean.std_factor = factor
        return mean


def prior_mean_named(name: str, model: RobotModel) -> RigidBodyMean | None:
    """The unfitted prior mean ``name`` (one of :data:`PRIOR_MEANS`) for the nominal ``model``;
    None for ``zero`` (the GPs alone).

    Raises:
        InputError: If ``name`` is not one of :data:`PRIOR_MEANS`.
    """
    if name not in PRIOR_MEANS:
        raise InputError(f"unknown prior_mean '{name}'; choose from {PRIOR_MEANS}")
    return None if name == "zero" else RigidBodyMean(model, friction=name == "rigid_body+friction")
