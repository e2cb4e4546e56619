"""RobotModel: a Pinocchio model of an arm with its rigid-body dynamics terms."""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .urdf_tools import URDFError, validate_urdf

__all__ = ["ArmSource", "RobotModel", "example_robot_source"]

# example-robot-data arms and the joints locked to make them fixed-base arms.
_EXAMPLE_ARMS: dict[str, tuple[str, tuple[str, ...]]] = {
    "ur5": ("ur5", ()),
    "ur10": ("ur10", ()),
    "ur3": ("ur3", ()),
    "panda": ("panda", ("panda_finger_joint1", "panda_finger_joint2")),
    "iiwa": ("iiwa", ()),
}


@dataclass(frozen=True)
class ArmSource:
    """Where an arm comes from: a URDF, the folders its meshes live in, joints to lock.

    Attributes:
        urdf: URDF file.
        package_dirs: Parents of the package folders ``package://`` names refer to.
        locked_joints: Joint names fixed at their reference position (e.g. Panda fingers).
        reference_q: The arm's reference configuration of its moving (unlocked) joints [rad],
            e.g. the SRDF pose example-robot-data ships (the Panda's "ready" pose), or None.
        training_box: (lower, upper) joint box [rad] of the training motions, or None for the
            default box around ``reference_q`` (see ``arms.training_box``).
        reference_motion: (start, goal) [rad] of the arm's rest-to-rest reference run, or None
            for the default run through the training box (see ``arms.reference_trajectory``).
    """

    urdf: Path
    package_dirs: tuple[Path, ...] = ()
    locked_joints: tuple[str, ...] = ()
    reference_q: tuple[float, ...] | None = None
    training_box: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    reference_motion: tuple[tuple[float, ...], tuple[float, ...]] | None = None

    def normalized(self) -> ArmSource:
        """This source with paths as Path and joint vectors as tuples of floats (any sequence
        or array is accepted on construction); a ValueError names the file and field."""

        def vec(field, v):
            if v is None:
                return None
            try:
                return tuple(float(x) for x in np.asarray(v, dtype=np.float64).ravel())
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{self.urdf}: {field} is not a vector of numbers: {v!r}") from exc

        def pair(field, p):
            return None if p is None else (vec(field, p[0]), vec(field, p[1]))

        if self.training_box is not None and len(self.training_box) != 2:
            raise ValueError(f"{self.urdf}: training_box must be (lower, upper)")
        if self.reference_motion is not None and len(self.reference_motion) != 2:
            raise ValueError(f"{self.urdf}: reference_motion must be (start, goal)")
        return ArmSource(Path(self.urdf), tuple(Path(p) for p in self.package_dirs),
                         tuple(self.locked_joints), vec("reference_q", self.reference_q),
                         pair("training_box", self.training_box),
                         pair("reference_motion", self.reference_motion))

    def to_dict(self) -> dict:
        """JSON-serialisable form (paths as strings, vectors as lists); :meth:`from_dict` inverts."""
        src = self.normalized()
        fields = {f.name: getattr(src, f.name) for f in dataclasses.fields(src)}
        return json.loads(json.dumps(fields, default=str))

    @classmethod
    def from_dict(cls, d: dict, where: str = "arm source") -> ArmSource:
        """The source :meth:`to_dict` wrote; ``where`` names the file in errors."""
        if not isinstance(d, dict) or "urdf" not in d:
            raise ValueError(f"{where}: an arm source needs a 'urdf' entry, got {d!r}")
        unknown = sorted(set(d) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(f"{where}: unknown arm source fields {unknown}")
        return cls(**d).normalized()

    def check(self, joint_names: Sequence[str], lower: np.ndarray, upper: np.ndarray) -> None:
        """Raise a ValueError naming the file, field (and joint) of a joint vector that has the
        wrong size, lies outside the limits [lower, upper] [rad], or of a box not lower < upper.
        """
        nv = len(joint_names)
        vectors = [("reference_q", self.reference_q)]
        vectors += [("training_box", v) for v in self.training_box or ()]
        vectors += [("reference_motion", v) for v in self.reference_motion or ()]
        for field, v in vectors:
            if v is None:
                continue
            if len(v) != nv:
                raise ValueError(f"{self.urdf}: {field} has {len(v)} entries, the arm {nv} joints")
            off = np.flatnonzero((np.asarray(v) < lower - 1e-9) | (np.asarray(v) > upper + 1e-9))
            if off.size:
                j = int(off[0])
                raise ValueError(
                    f"{self.urdf}: {field} puts joint '{joint_names[j]}' at {v[j]:.4g} rad, "
                    f"outside its limits [{lower[j]:.4g}, {upper[j]:.4g}]")
        if self.training_box is not None and not np.all(
                np.less(self.training_box[0], self.training_box[1])):
            raise ValueError(f"{self.urdf}: training_box needs lower < upper, got "
                             f"{self.training_box}")


def example_robot_source(name: str) -> ArmSource:
    """ArmSource of an example-robot-data arm (``ur5``, ``panda`` with its fingers locked, ...)."""
    key = name.lower()
    if key not in _EXAMPLE_ARMS:
        raise ValueError(f"unknown example-robot-data arm '{name}'; known: {sorted(_EXAMPLE_ARMS)}")
    from example_robot_data.robots_loader import ROBOTS

    loader = ROBOTS[_EXAMPLE_ARMS[key][0]]()
    locked = _EXAMPLE_ARMS[key][1]
    full = loader.robot.model
    reference = [
        float(loader.robot.q0[full.joints[j].idx_q])
        for j in range(1, full.njoints) if full.names[j] not in locked
    ]
    return ArmSource(
        urdf=Path(loader.df_path).resolve(),
        # URDFs name meshes as package://example-robot-data/robots/...: the parent of the
        # package folder is two levels above the loader's model path.
        package_dirs=(Path(loader.model_path).resolve().parent.parent,),
        locked_joints=locked,
        reference_q=tuple(reference),
    )


def _as_vector(name: str, value: np.ndarray, n: int) -> np.ndarray:
    """Return ``value`` as a float64 vector of length n, or raise a ValueError naming it."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} has non-finite entries: {arr}")
    return arr


class RobotModel:
    """An n-DOF arm: Pinocchio model, data and visual geometry, with M, c, g and dynamics.

    The methods check shapes and return fresh arrays; they share one ``pin.Data``, so one
    RobotModel must not be used from several threads at once.

    Args:
        model: Pinocchio model.
        visual_model: Visual geometry (used by replays), or None.
        name: Human-readable name.
        source: Where the model came from, if from a URDF.
    """

    def __init__(
        self,
        model: pin.Model,
        visual_model: pin.GeometryModel | None = None,
        name: str = "",
        source: ArmSource | None = None,
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.visual_model = visual_model
        self.name = name or model.name
        self.source = source

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        urdf: str | os.PathLike,
        package_dirs: Sequence[str | os.PathLike] = (),
        locked_joints: Sequence[str] = (),
        name: str = "",
        validate: bool = True,
        reference_q: Sequence[float] | None = None,
    ) -> RobotModel:
        """Load an arm from a URDF file.

        Args:
            urdf: URDF file.
            package_dirs: Parents of the package folders that ``package://`` names refer to.
            locked_joints: Joints to fix at the neutral/reference configuration.
            name: Name of the arm; defaults to the URDF's robot name.
            validate: Check the file first (inertials, meshes) for clear errors.
            reference_q: The arm's reference configuration [rad], shape (nv,), if known.
        """
        return cls.from_source(ArmSource(urdf, package_dirs, locked_joints, reference_q), name,
                               validate)

    @classmethod
    def from_source(cls, source: ArmSource, name: str = "", validate: bool = True) -> RobotModel:
        """Load an arm from an :class:`ArmSource` (URDF, mesh folders, locked joints, defaults).

        Args:
            source: Where the arm comes from; its joint vectors must match the arm's nv.
            name: Name of the arm; defaults to the URDF's robot name.
            validate: Check the file first (inertials, meshes) for clear errors.
        """
        source = source.normalized()
        if validate:
            validate_urdf(source.urdf, source.package_dirs)
        dirs = [str(p) for p in source.package_dirs]
        try:
            model = pin.buildModelFromUrdf(str(source.urdf))
            visual = pin.buildGeomFromUrdf(
                model, str(source.urdf), pin.GeometryType.VISUAL, package_dirs=dirs
            )
        except Exception as exc:  # Pinocchio raises ValueError / RuntimeError / std::exception
            raise URDFError(f"{source.urdf}: Pinocchio cannot load it: {exc}") from exc
        if source.locked_joints:
            model, visual = cls._lock(model, visual, source.locked_joints, source.urdf)
        source.check(list(model.names)[1:], np.array(model.lowerPositionLimit),
                     np.array(model.upperPositionLimit))
        return cls(model, visual, name=name or model.name, source=source)

    @classmethod
    def from_example_robot_data(cls, name: str) -> RobotModel:
        """Load an example-robot-data arm by name (``ur5``, ``panda`` with fingers locked)."""
        return cls.from_source(example_robot_source(name), name=name.lower())

    @staticmethod
    def _lock(model, visual, joints: Sequence[str], urdf: Path):
        unknown = [j for j in joints if not model.existJointName(j)]
        if unknown:
            raise URDFError(f"{urdf}: cannot lock unknown joints {unknown}")
        ids = [model.getJointId(j) for j in joints]
        q_ref = pin.neutral(model)
        model, (visual,) = pin.buildReducedModel(model, [visual], ids, q_ref)
        return model, visual

    # ------------------------------------------------------------------ properties
    @property
    def nq(self) -> int:
        """Number of configuration variables."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Number of velocity variables (joints)."""
        return self.model.nv

    @property
    def joint_names(self) -> list[str]:
        """Names of the moving joints, in velocity order."""
        return [self.model.names[i] for i in range(1, self.model.njoints)]

    @property
    def reference_configuration(self) -> np.ndarray | None:
        """The arm's reference configuration [rad], shape (nv,), or None if its source has none."""
        ref = None if self.source is None else self.source.reference_q
        return None if ref is None else np.array(ref)

    @property
    def lower_limits(self) -> np.ndarray:
        """Lower position limits [rad], shape (nq,)."""
        return np.array(self.model.lowerPositionLimit)

    @property
    def upper_limits(self) -> np.ndarray:
        """Upper position limits [rad], shape (nq,)."""
        return np.array(self.model.upperPositionLimit)

    @property
    def velocity_limits(self) -> np.ndarray:
        """Velocity limits [rad/s], shape (nv,)."""
        return np.array(self.model.velocityLimit)

    def total_mass(self) -> float:
        """Sum of link masses [kg]."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    # ------------------------------------------------------------------ dynamics
    def _state(self, q, dq=None):
        q = _as_vector("q", q, self.nq)
        return q if dq is None else (q, _as_vector("dq", dq, self.nv))

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia M(q) (CRBA) [kg m^2], shape (nv, nv), symmetric."""
        return pin.crba(self.model, self.data, self._state(q)).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques g(q) [N m], shape (nv,)."""
        return pin.computeGeneralizedGravity(self.model, self.data, self._state(q)).copy()

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Coriolis and centrifugal torques c(q, q̇) = C(q, q̇) q̇ [N m], shape (nv,)."""
        q, dq = self._state(q, dq)
        nle = pin.nonLinearEffects(self.model, self.data, q, dq)
        return nle - pin.computeGeneralizedGravity(self.model, self.data, q)

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """τ = M(q) q̈ + c(q, q̇) + g(q) (RNEA) [N m], shape (nv,)."""
        q, dq = self._state(q, dq)
        return pin.rnea(self.model, self.data, q, dq, _as_vector("ddq", ddq, self.nv)).copy()

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ solving M(q) q̈ + c(q, q̇) + g(q) = τ (ABA) [rad/s^2], shape (nv,)."""
        q, dq = self._state(q, dq)
        return pin.aba(self.model, self.data, q, dq, _as_vector("tau", tau, self.nv)).copy()

    def inverse_dynamics_batch(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """RNEA over a batch: inputs (n, nq), (n, nv), (n, nv); returns τ of shape (n, nv)."""
        q, dq, ddq = (np.asarray(a, dtype=np.float64) for a in (q, dq, ddq))
        n = q.shape[0] if q.ndim == 2 else -1
        for label, arr, width in (("q", q, self.nq), ("dq", dq, self.nv), ("ddq", ddq, self.nv)):
            if arr.ndim != 2 or arr.shape != (n, width):
                raise ValueError(f"{label} must have shape (n, {width}) with one n, got {arr.shape}")
        out = np.empty((n, self.nv))
        model, data = self.model, self.data
        for i in range(n):
            out[i] = pin.rnea(model, data, q[i], dq[i], ddq[i])
        return out

    # ------------------------------------------------------------------ energy, kinematics
    def kinetic_energy(self, q: np.ndarray, dq: np.ndarray) -> float:
        """½ q̇ᵀ M(q) q̇ [J]."""
        q, dq = self._state(q, dq)
        return float(pin.computeKineticEnergy(self.model, self.data, q, dq))

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy [J] (zero at the base frame's height)."""
        return float(pin.computePotentialEnergy(self.model, self.data, self._state(q)))

    def frame_position(self, q: np.ndarray, frame: str) -> np.ndarray:
        """World position of a frame [m], shape (3,)."""
        if not self.model.existFrame(frame):
            names = [f.name for f in self.model.frames]
            raise ValueError(f"no frame '{frame}' in model '{self.name}'; frames: {names}")
        pin.framesForwardKinematics(self.model, self.data, self._state(q))
        return self.data.oMf[self.model.getFrameId(frame)].translation.copy()

    def tip_frame(self) -> str:
        """Name of the last frame of the kinematic chain (``ee`` on the 2R arm)."""
        if self.model.existFrame("ee"):
            return "ee"
        return self.model.frames[len(self.model.frames) - 1].name

    def reach(self) -> float:
        """Distance from the first joint to the tip in the neutral configuration [m]."""
        q0 = pin.neutral(self.model)
        pin.framesForwardKinematics(self.model, self.data, q0)
        base = self.data.oMi[1].translation
        tip = self.data.oMf[self.model.getFrameId(self.tip_frame())].translation
        return float(np.linalg.norm(tip - base))

    def __repr__(self) -> str:
        return f"RobotModel(name={self.name!r}, nq={self.nq}, nv={self.nv})"
