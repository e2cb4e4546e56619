"""One sparse GP per joint behind the controller's residual interface; fit, update, save, load."""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..gp import MultiOutputSparseGP, OnlineOptions, SparseGP
from .basis import BASES, AccelerationBasis
from .dataset import POINT_MAPS, ResidualData, features
from .joint_settings import checked_scale, gp_settings, per_joint, staggered
from .rigid_body_mean import RigidBodyMean

__all__ = ["GPResidual", "held_out_nmse"]

class GPResidual:
    """Learned torque residual Δu(q, q̇, q̈) [N m]: one independent SparseGP per joint.

    The controller calls :meth:`predict_step` at (q, q̇, v), v the commanded acceleration;
    learning goes through :meth:`fit` (offline) or :meth:`update` (online, one sample). The GPs
    form a :class:`~gp_ctc.gp.MultiOutputSparseGP` (``model``; ``gps`` are its per-joint models).

    Args:
        nv: Number of joints.
        feature: Input map, ``raw`` ([q, q̇, q̈]) or ``periodic`` ([sin q, cos q, q̇, q̈]).
        n_active: Active-set size m per joint.
        params: Initial (or, with ``optimize=False``, fixed) hyperparameters: one dict for every
            joint, a list of one dict per joint, or None to initialise from the data.
        param_bounds: Hyperparameter bounds (SparseGP ``param_bounds``), likewise per joint.
        prior_mean: A :class:`~gp_ctc.learning.rigid_body_mean.RigidBodyMean` under the GPs:
            :meth:`fit` fits it first and the GPs learn what it leaves. None: the GPs alone
            (the report's model).
        basis: ``torque`` (the GPs learn Δu [N m], the report's) or ``acceleration`` (they learn
            M̂(q)⁻¹ Δu [rad/s²], mapped back through M̂(q); :mod:`gp_ctc.learning.basis`).
        arm: The nominal :class:`~gp_ctc.arms.robot.RobotModel`; needed for the acceleration
            basis.
        gp_kwargs: Further SparseGP arguments (selection, objective, optimize, seed,
            blas_threads, ``fitting=FitOptions(...)``, ``online=OnlineOptions(...)``); fields of
            :class:`~gp_ctc.gp.FitOptions` and :class:`~gp_ctc.gp.OnlineOptions` (em_starts,
            maxiter, window, reoptimize_every, reoptimize, ...) may also be given one by one.
            Seed s gives joint j the seed s + j.

    Notes:
        With ``reoptimize="background"`` or ``"deferred"`` the joints' schedules are staggered:
        joint j gets ``schedule_offset = j * reoptimize_every // nv``, so no two joints submit,
        apply a re-optimisation or refactorise in the same update (each application is an
        O(w m^2) refactorisation inside the control step). ``inline`` keeps every joint on the
        same schedule, as before.
    """

    def __init__(
        self,
        nv: int,
        feature: str = "periodic",
        n_active: int = 50,
        params: dict | list[dict] | None = None,
        param_bounds: dict | list[dict] | None = None,
        prior_mean: RigidBodyMean | None = None,
        basis: str = "torque",
        arm=None,
        **gp_kwargs,
    ) -> None:
        features(feature, np.zeros((1, nv)), np.zeros((1, nv)), np.zeros((1, nv)))  # validates
        self.nv, self.feature, self.n_active = int(nv), feature, int(n_active)
        self.prior_mean = prior_mean
        if basis not in BASES:
            raise InputError(f"unknown residual basis {basis!r}; choose from {BASES}")
        self.basis = basis
        self._basis = AccelerationBasis(arm) if basis == "acceleration" else None
        settings = gp_settings(gp_kwargs)
        seed = settings.pop("seed", 0)
        params, param_bounds = per_joint("params", params, nv), per_joint(
            "param_bounds", param_bounds, nv)
        online = settings.pop("online", None) or OnlineOptions()
        self.model = MultiOutputSparseGP(models=[
            SparseGP(n_active=self.n_active, params=params[j], param_bounds=param_bounds[j],
                     seed=None if seed is None else seed + j, online=staggered(online, j, nv),
                     **settings)
            for j in range(self.nv)
        ])
        self.fit_seconds = 0.0
        self._map = POINT_MAPS[feature]  # one-point feature map of the control step
        self.offset = np.zeros(self.nv)  # per-joint mean of the fitted targets [N m]
        self._has_data = False
        self.applied = np.ones(self.nv, dtype=bool)  # False: the GP's mean is left out (leave_out)
        self.std_scale = np.ones(self.nv)  # factor on each GP's own-basis std (calibrate_std)
        self.noise_scale = np.ones(self.nv)  # factor on each GP's noise std in predictive bands
        self._calibrated = False

    @property
    def gps(self) -> list[SparseGP]:
        """The per-joint GPs (owned by ``model``: learn through :meth:`fit` and :meth:`update`)."""
        return self.model.models_

    # ------------------------------------------------------------------ learning
    def inputs(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """GP inputs of states, shape (n, d) for inputs of shape (n, nv)."""
        return features(self.feature, q, dq, ddq)

    def fit(self, data: ResidualData) -> GPResidual:
        """Fit every joint's GP offline (active-set selection and hyperparameters).

        The ``prior_mean`` model, if any, is fitted first and the GPs learn what it leaves.
        The GPs have a zero prior mean, so each joint's targets are centred first; the mean is
        kept in ``offset`` and added back to every prediction.
        """
        if data.y.shape[1] != self.nv:
            raise InputError(f"data has {data.y.shape[1]} joints, the residual model {self.nv}")
        X = data.inputs(self.feature)
        start = time.perf_counter()
        if self.prior_mean is not None:
            self.prior_mean.fit(data)
        y = self.own_basis_targets(data)
        self.offset = y.mean(axis=0)
        # column-contiguous targets: each GP's fit depends on the summation order of its dot
        # products, and the per-joint fits have always seen contiguous vectors
        self.model.fit(X, np.asfortranarray(y - self.offset))
        self.fit_seconds = time.perf_counter() - start
        self._has_data = True
        return self

    def update(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, y: np.ndarray,
               joints: Sequence[int] | None = None, finish: bool = True) -> int:
        """Online: learn one measured sample; returns how many joints' GPs took it as active.

        Args:
            q, dq, ddq: Measured state, each (nv,).
            y: Measured residual torque u_applied − ID_nominal(q, q̇, q̈) [N m], (nv,).
            joints: Update only these joints' GPs (None: all). The GPs are independent, so a
                sample's updates may be spread over several calls (control steps), each with
                some of the joints, and give the same models.
            finish: False does only the first stage of each of these GPs' updates
                (:meth:`SparseGP.update <gp_ctc.gp.SparseGP.update>`); :meth:`finish_update`
                does the others (and counts the insertions).
        """
        x, y = self.learning_sample(q, dq, ddq, y)
        if joints is None and finish:
            self._has_data = True
            return int(self.model.update(x, y).sum())
        joints = range(self.nv) if joints is None else joints
        return sum(self.update_joint(j, x, y[j], finish) for j in joints)

    def start_online(self) -> None:
        """Set up every joint's online state before a control loop starts (the first update
        otherwise does it, ~0.8 ms inside one control step)."""
        d = self._map(np.zeros(self.nv), np.zeros(self.nv), np.zeros(self.nv)).shape[0]
        for gp in self.gps:
            gp.start_online(d)

    def learning_sample(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray,
                        y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What the GPs learn from one measured sample (arguments as :meth:`update`'s): the
        input x (d,) and the per-joint targets (nv,) after the prior mean, the basis and the
        offset, for :meth:`update_joint` (a control loop forms them once per sample)."""
        x = self._map(q, dq, ddq)
        y = np.asarray(y, dtype=np.float64)
        if self.prior_mean is not None:
            y = y - self.prior_mean.predict_one(q, dq, ddq)
        if self._basis is not None:
            y = self._basis.target_one(q, y)
        return x, y - self.offset

    def update_joint(self, joint: int, x: np.ndarray, target: float, finish: bool = True) -> int:
        """One joint's GP learns the sample ``(x, target)`` of :meth:`learning_sample`
        (``finish`` as :meth:`update`'s); returns 1 if it took the sample as active."""
        inserted = int(self.model.update_output(joint, x, target, finish))
        if not self._has_data:
            self._has_data = all(gp.d_ is not None for gp in self.gps)
        return inserted

    def finish_update(self, joints: Sequence[int] | None = None, stages: int | None = None) -> int:
        """The next ``stages`` stages (None: all) of these joints' unfinished GP updates (None:
        all joints); returns how many of them took their sample as active."""
        joints = range(self.nv) if joints is None else joints
        return sum(int(self.model.finish_output(j, stages)) for j in joints)

    def update_pending(self, joint: int) -> bool:
        """Whether this joint's GP has an unfinished update (``update(..., finish=False)``)."""
        return self.model.output_pending(joint)

    # ------------------------------------------------------------------ prediction
    def leave_out(self, gps: Sequence[int]) -> None:
        """Stop applying these GPs' means (indices into :attr:`gps`): their own-basis mean
        becomes 0 and their std sqrt(σ² + μ²), the error of leaving μ out if the GP is right.
        The prior mean, if any, stays."""
        for j in gps:
            if not 0 <= int(j) < self.nv:
                raise InputError(f"no GP {j}: the residual has {self.nv}")
            self.applied[int(j)] = False

    def calibrate_std(self, scale: np.ndarray, noise_scale: np.ndarray | None = None) -> None:
        """Multiply each GP's own-basis latent std (after :meth:`leave_out`'s) by ``scale``
        (nv,), and the noise std of its predictive band by ``noise_scale`` (nv,; None: ones),
        all finite and ≥ 0 (:mod:`~gp_ctc.learning.calibration`); ones undo it. Only the
        latent std reaches the controller; the noise factor enters the predictive bands alone
        (:func:`~gp_ctc.learning.diagnostics.noise_variances`)."""
        self.std_scale = checked_scale(scale, self.nv, "a std scale")
        self.noise_scale = checked_scale(np.ones(self.nv) if noise_scale is None else noise_scale,
                                         self.nv, "a noise scale")
        self._calibrated = bool(np.any(self.std_scale != 1.0))

    def _gated(self, mean: np.ndarray, std: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
        """Own-basis mean and std with the left-out GPs' means removed, then the std calibrated
        (new arrays only where either applies)."""
        if not self.applied.all():
            out = ~self.applied
            if std is not None:
                std = np.where(out, np.hypot(std, mean), std)
            mean = np.where(out, 0.0, mean)
        if std is not None and self._calibrated:
            std = std * self.std_scale
        return mean, std

    def predict_step(
        self, q: np.ndarray, dq: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Mean and latent std [N m], each (nv,), at one state (q, q̇) and acceleration v; with a
        prior mean, its parameters' variance is added to the GPs'.

        Before any data (online learning not started) the GPs add nothing: the correction is
        the prior mean's, if any, else zero, and the std is zero.
        """
        if not self._has_data:
            mean, std = np.zeros(self.nv), np.zeros(self.nv)
        else:  # all joints in one stacked evaluation, rebuilt after each fit or update
            mean, std = self.own_basis_step(q, dq, v)
            if self._basis is not None:
                mean, std = self._basis.mean_one(q, mean), self._basis.std_one(q, std)
        if self.prior_mean is not None:
            mean, std = self.prior_mean.add_one(mean, std, q, dq, v)
        return mean, std

    def predict_mean_step(self, q: np.ndarray, dq: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The mean of :meth:`predict_step` alone [N m], (nv,): what the control law needs, at
        about half the cost (no variance)."""
        if not self._has_data:
            mean = np.zeros(self.nv)
        else:
            mean = self.model.predict_mean_point(self._map(q, dq, v))
            mean += self.offset
            mean, _ = self._gated(mean, None)
            if self._basis is not None:
                mean = self._basis.mean_one(q, mean)
        if self.prior_mean is not None:
            mean += self.prior_mean.predict_one(q, dq, v)
        return mean

    def predict(
        self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Mean and latent std [N m] for batches of states (n, nv); each result (n, nv)."""
        mean, std = self.own_basis(q, dq, ddq)
        if self._basis is not None:
            mean, std = self._basis.torques(q, mean, std)
        if self.prior_mean is not None:
            mean, std = self.prior_mean.add(mean, std, q, dq, ddq)
        return mean, std

    def own_basis_step(self, q: np.ndarray, dq: np.ndarray, v: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
        """The GPs' mean (with the offset) and latent std in their own basis, (nv,) each: N m
        in the torque basis, rad/s² in the acceleration basis; no prior mean, no mapping; the
        left-out GPs' means removed."""
        mean, std = self.model.point_predictor().predict(self._map(q, dq, v))
        mean += self.offset
        return self._gated(mean, std)

    def own_basis(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`own_basis_step` for batches of states (n, nv); each result (n, nv)."""
        mean, std = self.model.predict(self.inputs(q, dq, ddq), return_std=True)
        mean += self.offset
        return self._gated(mean, std)

    def own_basis_targets(self, data: ResidualData) -> np.ndarray:
        """What the GPs learn from ``data``'s measured residuals, (n, nv): after the (fitted)
        prior mean and in the GPs' basis (N m or rad/s²), the offset not yet removed."""
        y = data.y
        if self.prior_mean is not None:
            y = y - self.prior_mean.predict(data.q, data.dq, data.ddq)
        return y if self._basis is None else self._basis.targets(data.q, y)

    def test_nmse(self, data: ResidualData) -> list[float]:
        """Normalised mean squared error per joint on held-out data (noise-free targets)."""
        return held_out_nmse(self, data)

    def reoptimization_summary(self) -> dict:
        """The joints' online re-optimisations: ``mode``, ``delay``, counts (``count`` applied,
        ``submitted``, ``failed``, ``skipped``, ``cancelled``, ``pending``: ``submitted`` is
        ``count + failed + cancelled + pending``), job wall times ``seconds_median``
        and ``seconds_max`` [s] (None before any), and per joint the updates by which each
        applied result was late (``late``) and the failure messages (``errors``)."""
        stats = [gp.reoptimizations_ for gp in self.gps]
        seconds = [t for st in stats for t in st.seconds]
        return {
            "mode": self.gps[0].online.reoptimize,
            "delay": self.gps[0].online.reoptimize_delay,
            **{key: sum(getattr(st, key) for st in stats)
               for key in ("submitted", "failed", "skipped", "cancelled")},
            "count": sum(st.applied for st in stats),
            "pending": sum(gp.reoptimization_pending for gp in self.gps),
            "seconds_median": float(np.median(seconds)) if seconds else None,
            "seconds_max": float(np.max(seconds)) if seconds else None,
            "late": [st.late for st in stats],
            "errors": [st.errors for st in stats],
        }

    @property
    def n_active_per_joint(self) -> list[int]:
        """Current active-set size of each joint's GP."""
        sizes = []
        for gp in self.gps:
            try:
                sizes.append(len(gp.active_))
            except RuntimeError:
                sizes.append(0)
        return sizes

    # ------------------------------------------------------------------ files
    def save(self, folder: str | os.PathLike) -> Path:
        """Write ``residual.json`` and one ``gp_<j>.npz`` per joint into ``folder``
        (:func:`~gp_ctc.learning.residual_file.save_residual`)."""
        from .residual_file import save_residual

        return save_residual(self, folder)

    @classmethod
    def load(cls, folder: str | os.PathLike, model=None) -> GPResidual:
        """Read a residual model written by :meth:`save`, checking it first; errors name the
        file and the field (:func:`~gp_ctc.learning.residual_file.load_residual`).

        Args:
            folder: What :meth:`save` wrote.
            model: The nominal :class:`~gp_ctc.arms.robot.RobotModel`; needed only when the file
                holds a rigid-body prior mean or an acceleration-basis model.
        """
        from .residual_file import load_residual

        return load_residual(folder, model)


def held_out_nmse(residual, data: ResidualData) -> list[float]:
    """Normalised mean squared error per joint of ``residual.predict`` on held-out data
    (noise-free targets)."""
    mean, _ = residual.predict(data.q, data.dq, data.ddq)
    err = np.mean((mean - data.y_clean) ** 2, axis=0)
    return (err / np.maximum(np.var(data.y_clean, axis=0), 1e-300)).tolist()
