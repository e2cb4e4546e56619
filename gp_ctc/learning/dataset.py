"""Residual data sets Δu = u_real − u_nominal along trajectories, and the GP's input features."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..arms.robot import RobotModel
from ..errors import InputError
from ..gp.compiled import periodic_features
from ..sim.effects import PlantEffects
from ..trajectory import Trajectory, random_trajectories

__all__ = [
    "DEFAULT_RELATIVE_NOISE",
    "FEATURE_MAPS",
    "POINT_MAPS",
    "ResidualData",
    "features",
    "residual_dataset",
    "random_training_trajectories",
]

# Torque-measurement noise std, relative to each joint's RMS torque along the data: 1 %, the
# order of a joint-torque sensor's or a current-based estimate's noise. A sensor's noise scales
# with its range, so wrist joints (small torques) get small absolute noise. With the scenarios'
# default data (seed 0): 0.30 / 0.065 N m on the 2R; 0.51 N m at the UR5's shoulder and
# 0.0026 / 0.0003 N m at its last two joints. The RMS is taken along the data, so faster
# training motions (larger inertial torques) also mean more noise on inertia-dominated joints.
DEFAULT_RELATIVE_NOISE = 0.01


def _raw(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    return np.concatenate([q, dq, ddq], axis=-1)


def _periodic(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    return np.concatenate([np.sin(q), np.cos(q), dq, ddq], axis=-1)


FEATURE_MAPS = {"raw": _raw, "periodic": _periodic}


def _periodic_point(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """``_periodic`` of one state (each (nv,)) in one compiled call: the control step's."""
    out = np.empty(4 * len(q))
    periodic_features(np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64),
                      np.asarray(ddq, dtype=np.float64), out)
    return out


POINT_MAPS = {"raw": _raw, "periodic": _periodic_point}
"""The feature maps of one state (q, q̇, q̈ each (nv,)): the control step's path."""


def features(kind: str, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """GP inputs from joint states.

    ``raw`` is the report's x = [q, q̇, q̈] (3·nv); ``periodic`` is [sin q, cos q, q̇, q̈]
    (4·nv), under which configurations a full turn apart are the same input, so learning
    transfers across turns of a joint.

    Args:
        kind: ``raw`` or ``periodic``.
        q, dq, ddq: Positions [rad], velocities [rad/s], accelerations [rad/s^2], shape (..., nv).

    Returns:
        Features, shape (..., 3·nv) or (..., 4·nv).
    """
    if kind not in FEATURE_MAPS:
        raise InputError(f"unknown feature map '{kind}'; choose from {sorted(FEATURE_MAPS)}")
    return FEATURE_MAPS[kind](q, dq, ddq)


@dataclass
class ResidualData:
    """Samples of the torque residual.

    Attributes:
        q, dq, ddq: States [rad, rad/s, rad/s^2], each (n, nv).
        y: Measured residual torques Δu [N m], (n, nv), noise included.
        y_clean: The same without noise, (n, nv).
        noise_std: Std of the added Gaussian noise per joint [N m], shape (nv,).
        motion: Which recorded motion each sample is from, (n,) integers, or None (not recorded:
            data from a model, or a random subset of samples).
    """

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    y: np.ndarray
    y_clean: np.ndarray
    noise_std: np.ndarray
    motion: np.ndarray | None = None

    def __len__(self) -> int:
        return self.q.shape[0]

    def inputs(self, kind: str) -> np.ndarray:
        """GP inputs under a feature map, shape (n, d)."""
        return features(kind, self.q, self.dq, self.ddq)

    @classmethod
    def concatenate(cls, parts: Sequence[ResidualData]) -> ResidualData:
        """Stack several data sets (same noise level); ``motion`` is kept if every part has it."""
        if not parts:
            raise InputError("nothing to concatenate")
        stack = {k: np.concatenate([getattr(p, k) for p in parts]) for k in
                 ("q", "dq", "ddq", "y", "y_clean")}
        motion = (np.concatenate([p.motion for p in parts])
                  if all(p.motion is not None for p in parts) else None)
        return cls(**stack, noise_std=parts[0].noise_std, motion=motion)


def residual_dataset(
    nominal: RobotModel,
    real: RobotModel,
    trajectories: Sequence[Trajectory],
    rng: np.random.Generator,
    sample_dt: float = 0.01,
    noise_std: float | np.ndarray | None = None,
    relative_noise: float = DEFAULT_RELATIVE_NOISE,
    effects: PlantEffects | None = None,
) -> ResidualData:
    """Sample trajectories and compute Δu = ID_real(q, q̇, q̈) − ID_nominal(q, q̇, q̈) + noise.

    Args:
        nominal, real: The two models (same joints).
        trajectories: Motions to sample.
        rng: Random generator for the noise.
        sample_dt: Sampling period along each trajectory [s].
        noise_std: Std of Gaussian torque-measurement noise [N m], scalar or (nv,), ≥ 0; if
            None, ``relative_noise`` times each joint's RMS nominal torque along the samples.
        relative_noise: See ``noise_std``.
        effects: The real plant's effects (friction, armature, payload), part of the residual;
            None: the rigid real arm alone.
    """
    if nominal.nv != real.nv:
        raise InputError(f"nominal has {nominal.nv} joints, real {real.nv}")
    if not sample_dt > 0:
        raise InputError(f"need sample_dt > 0, got {sample_dt}")
    parts = []
    for traj in trajectories:
        t = np.arange(0.0, traj.duration + 1e-12, sample_dt)
        parts.append(traj.sample(t))
    q, dq, ddq = (np.concatenate([p[i] for p in parts]) for i in range(3))
    u_nominal = nominal.inverse_dynamics_batch(q, dq, ddq)
    if effects is None or effects.is_rigid:
        u_real = real.inverse_dynamics_batch(q, dq, ddq)
    else:
        u_real = effects.resolve(real).inverse_dynamics_batch(real, q, dq, ddq)
    clean = u_real - u_nominal
    if noise_std is None:
        noise_std = relative_noise * np.sqrt(np.mean(u_nominal**2, axis=0))
    noise = np.broadcast_to(np.asarray(noise_std, dtype=np.float64), (real.nv,)).copy()
    if not (np.isfinite(noise).all() and (noise >= 0).all()):
        raise InputError(f"noise_std must be finite and >= 0 per joint, got {noise_std}")
    y = clean + noise * rng.standard_normal(clean.shape)
    return ResidualData(q, dq, ddq, y, clean, noise)


def random_training_trajectories(
    rng: np.random.Generator,
    lower: np.ndarray,
    upper: np.ndarray,
    count: int,
    crossing_time: float = 5.0,
    n_segments: int = 4,
) -> list[Trajectory]:
    """Random quintic chains in the box, about as fast as a sweep of the box in ``crossing_time``.

    No joint moves faster on average than crossing its whole box range in ``crossing_time``
    seconds, so the data cover speeds like those of the reference runs (Table 3 sweeps q1
    through 4π in 5 s) rather than arbitrarily fast motions.
    """
    speed = (np.asarray(upper, float) - np.asarray(lower, float)) / crossing_time
    return random_trajectories(rng, lower, upper, count, n_segments=n_segments,
                               segment_duration=(0.5, 0.5), velocity_scale=1.0, speed=speed)
