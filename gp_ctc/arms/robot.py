"""RobotModel: a Pinocchio model of an arm with its rigid-body dynamics terms."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import InputError
from .sources import ArmSource, example_robot_source
from .urdf_tools import URDFError, continuous_as_revolute, validate_urdf

__all__ = ["RobotModel"]


def _as_vector(name: str, value: np.ndarray, n: int) -> np.ndarray:
    """Return ``value`` as a float64 vector of length n, or raise a ValueError naming it."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (n,):
        raise InputError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise InputError(f"{name} has non-finite entries: {arr}")
    return arr


# Pinocchio joint models (shortname prefixes) by the URDF type they come from: floating and
# planar joints are not joints of a fixed-base arm (continuous ones are loaded as revolute,
# urdf_tools.continuous_as_revolute).
_UNSUPPORTED = (
    ("FreeFlyer", "floating", "a fixed-base arm has no floating joint: make it 'fixed'"),
    ("Planar", "planar", "a fixed-base arm has no planar joint: make it 'fixed' or use revolute "
                         "and prismatic joints"),
)


def _check_joint_types(model: pin.Model, urdf: Path) -> None:
    """Raise URDFError naming the file and the first joint that is not a one-coordinate joint
    (revolute or prismatic; continuous ones are loaded as revolute): floating, planar, spherical, ..."""
    for j in range(1, model.njoints):
        joint, name = model.joints[j], model.names[j]
        if joint.nq == joint.nv == 1:
            continue
        short = joint.shortname().removeprefix("JointModel")
        kind, why = next(((t, r) for prefix, t, r in _UNSUPPORTED if short.startswith(prefix)),
                         (short, "gp_ctc supports revolute, prismatic and fixed joints"))
        raise URDFError(f"{urdf}: joint '{name}' is a {kind} joint (nq={joint.nq}, "
                        f"nv={joint.nv}): {why}")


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
        # the URDF's own folder last: Pinocchio looks for relative mesh names under the package
        # dirs only (validate_urdf resolves them against the URDF's folder)
        dirs = [str(p) for p in source.package_dirs] + [str(Path(source.urdf).resolve().parent)]
        try:
            xml = continuous_as_revolute(source.urdf)
            model = (pin.buildModelFromUrdf(str(source.urdf)) if xml is None else
                     pin.buildModelFromXML(xml))
            visual = pin.buildGeomFromUrdf(
                model, str(source.urdf), pin.GeometryType.VISUAL, package_dirs=dirs
            )
        except Exception as exc:  # Pinocchio raises ValueError / RuntimeError / std::exception
            raise URDFError(f"{source.urdf}: Pinocchio cannot load it: {exc}") from exc
        if source.locked_joints:
            model, visual = cls._lock(model, visual, source.locked_joints, source.urdf)
        _check_joint_types(model, source.urdf)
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

    def inverse_dynamics_step(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """:meth:`inverse_dynamics` without the checks, for a control loop: q, q̇, q̈ must be
        finite float64 arrays of shape (nv,) (the checks cost 8 µs, the RNEA of a 2R 1 µs)."""
        return pin.rnea(self.model, self.data, q, dq, ddq).copy()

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
                raise InputError(f"{label} must have shape (n, {width}) with one n, got {arr.shape}")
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
            raise InputError(f"no frame '{frame}' in model '{self.name}'; frames: {names}")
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
