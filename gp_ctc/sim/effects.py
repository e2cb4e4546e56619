"""What a real arm has beyond its URDF: joint friction, rotor inertia, payload, actuator limits and lag."""

from __future__ import annotations

import dataclasses
import os
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..arms.robot import RobotModel
from ..errors import InputError

__all__ = ["DEFAULT_SMOOTHING", "EFFECTS_NAMES", "FULL_EFFECTS_ARMS", "Payload", "PlantEffects",
           "full_effects", "load_effects"]

DEFAULT_SMOOTHING = 0.02  # ε of the smooth friction model [rad/s]
FULL_EFFECTS_ARMS = ("planar-2r", "ur5", "panda")
_VECTORS = ("viscous", "coulomb", "stribeck", "stribeck_velocity", "smoothing", "armature")


@dataclass(frozen=True)
class Payload:
    """A rigid load fixed to a frame of the arm (an object in the gripper, a tool).

    Attributes:
        frame: Name of the Pinocchio frame it is fixed to (the 2R's ``ee``, UR5's ``tool0``).
        mass: Mass [kg], >= 0.
        com: Centre of mass in the frame's coordinates [m], (3,).
        inertia: Rotational inertia about the COM in the frame's axes [kg m²], as URDF's
            (ixx, ixy, ixz, iyy, iyz, izz); positive semi-definite.
    """

    frame: str
    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, ...] = (0.0,) * 6

    def matrix(self) -> np.ndarray:
        """The inertia about the COM [kg m²], (3, 3)."""
        xx, xy, xz, yy, yz, zz = self.inertia
        return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])

    def spatial(self) -> pin.Inertia:
        """The payload as a Pinocchio inertia in the frame's coordinates."""
        return pin.Inertia(float(self.mass), np.array(self.com, dtype=float), self.matrix())


@dataclass(frozen=True)
class PlantEffects:
    """The effects the plant has and the nominal model does not; every one optional.

    Joint vectors have one entry per joint, in the order of ``joints`` (or of the arm's joints
    when ``joints`` is None); a single number means the same for every joint. None: absent.

    Friction (the Pinocchio plant's smooth model), per joint::

        τ_f(q̇) = b q̇ + (F_c + F_s exp(−(q̇/v_s)²)) tanh(q̇/ε)

    Attributes:
        viscous: b, viscous friction [N m s/rad], >= 0.
        coulomb: F_c, Coulomb friction [N m], >= 0.
        stribeck: F_s, static friction in excess of Coulomb (Stribeck) [N m], >= 0.
        stribeck_velocity: v_s, the Stribeck velocity [rad/s], > 0 (default 0.05 rad/s).
        smoothing: ε, the velocity over which tanh turns the dry friction around [rad/s],
            > 0; ``DEFAULT_SMOOTHING`` (0.02 rad/s) when None.
        armature: Rotor inertia reflected to the joint (added to M's diagonal) [kg m²], >= 0.
        payload: A load fixed to a frame, or None.
        saturation: Clip the actuator torque at the URDF effort limits (``<limit effort=>``).
        lag: Time constant T of a first-order actuator lag, τ̇ = (u − τ)/T [s], >= 0 (0: none).
        joints: Joint names the vectors refer to, or None for the arm's order.
        name: Label for settings and messages (``rigid``, ``full:<arm>`` or the file).
    """

    viscous: tuple[float, ...] | None = None
    coulomb: tuple[float, ...] | None = None
    stribeck: tuple[float, ...] | None = None
    stribeck_velocity: tuple[float, ...] | None = None
    smoothing: tuple[float, ...] | None = None
    armature: tuple[float, ...] | None = None
    payload: Payload | None = None
    saturation: bool = False
    lag: float = 0.0
    joints: tuple[str, ...] | None = None
    name: str = "custom"

    def __post_init__(self) -> None:
        for key in _VECTORS:
            value = getattr(self, key)
            if value is not None:
                object.__setattr__(self, key, _vector(value, key, self.name))
        for key in ("viscous", "coulomb", "stribeck", "armature"):
            _check(getattr(self, key), key, self.name, self.joints, allow_zero=True)
        for key in ("stribeck_velocity", "smoothing"):
            _check(getattr(self, key), key, self.name, self.joints, allow_zero=False)
        if not (np.isfinite(self.lag) and self.lag >= 0):
            raise InputError(f"{self.name}: lag must be a time constant >= 0 s, got {self.lag}")
        if self.joints is not None:
            object.__setattr__(self, "joints", tuple(str(j) for j in self.joints))
        if self.payload is not None:
            _check_payload(self.payload, self.name)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def rigid(cls) -> PlantEffects:
        """No effects: the real URDF alone (the report's plant)."""
        return cls(name="rigid")

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> PlantEffects:
        """Read a plant description (docs/plant.md has the format); errors name file and key."""
        from .effects_toml import effects_fields

        return cls(**effects_fields(path))

    @classmethod
    def from_urdf(cls, urdf: str | os.PathLike, joints: Sequence[str] | None = None) -> PlantEffects:
        """Viscous (``damping``) and Coulomb (``friction``) friction from the URDF's
        ``<dynamics>`` elements of ``joints`` (default: every moving joint); a joint
        without ``<dynamics>`` gets zeros."""
        path = Path(urdf)
        try:
            root = ET.parse(path).getroot()
        except (OSError, ET.ParseError) as exc:
            raise InputError(f"{path}: cannot read the URDF: {exc}") from exc
        found = {j.get("name"): j for j in root.iter("joint") if j.get("type") != "fixed"}
        names = list(found) if joints is None else list(joints)
        missing = [n for n in names if n not in found]
        if missing:
            raise InputError(f"{path}: no moving joints {missing}; joints: {sorted(found)}")
        values = {"damping": [], "friction": []}
        for name in names:
            dyn = found[name].find("dynamics")
            for attr, out in values.items():
                text = "0" if dyn is None else dyn.get(attr, "0")
                try:
                    out.append(float(text))
                except ValueError as exc:
                    raise InputError(f"{path}: joint '{name}' <dynamics {attr}=\"{text}\"> is not a "
                                     f"number") from exc
        return cls(viscous=tuple(values["damping"]), coulomb=tuple(values["friction"]),
                   joints=tuple(names), name=f"urdf:{path}")

    # ------------------------------------------------------------------ for one arm
    @property
    def is_rigid(self) -> bool:
        """True when the plant is the rigid-body URDF (nothing, or only zeros and no limits)."""
        zero = all(v is None or not any(v) for v in (self.viscous, self.coulomb, self.stribeck,
                                                      self.armature))
        return zero and self.payload is None and not self.saturation and self.lag == 0

    @property
    def has_friction(self) -> bool:
        """True when some joint has viscous, Coulomb or Stribeck friction."""
        return any(v is not None and any(v) for v in (self.viscous, self.coulomb, self.stribeck))

    def resolve(self, robot: RobotModel) -> PlantEffects:
        """These effects for ``robot``: every vector given, of length nv in the arm's joint order,
        the payload's frame checked. Errors name the effects' source, the key and the joint."""
        names = robot.joint_names
        order = np.arange(len(names))
        if self.joints is not None:
            if sorted(self.joints) != sorted(names) or len(set(self.joints)) != len(self.joints):
                raise InputError(f"{self.name}: joints {list(self.joints)} are not the joints of "
                                 f"'{robot.name}': {names}")
            order = np.array([self.joints.index(n) for n in names])
        out = {}
        for key in _VECTORS:
            value = getattr(self, key)
            if value is None:
                value = (DEFAULT_SMOOTHING if key == "smoothing" else 0.05 if key == "stribeck_velocity"
                         else 0.0,)
            if len(value) == 1:
                value = value * len(names)
            elif len(value) != len(names):
                raise InputError(f"{self.name}: {key} has {len(value)} entries, '{robot.name}' has "
                                 f"{len(names)} joints {names}")
            else:
                value = tuple(value[i] for i in order)
            out[key] = value
        if self.payload is not None and not robot.model.existFrame(self.payload.frame):
            frames = [f.name for f in robot.model.frames]
            raise InputError(f"{self.name}: payload.frame '{self.payload.frame}' is not a frame of "
                             f"'{robot.name}'; frames: {frames}")
        return dataclasses.replace(self, **out, joints=tuple(names))

    def friction_function(self) -> Callable[[np.ndarray], np.ndarray]:
        """τ_f as a function of q̇ [rad/s], (nv,) -> [N m], (nv,), of resolved effects."""
        b, fc, fs, vs, eps = (np.array(getattr(self, k), dtype=float) for k in _VECTORS[:5])
        exp, tanh = np.exp, np.tanh
        if not fs.any():
            return lambda dq: b * dq + fc * tanh(dq / eps)
        return lambda dq: b * dq + (fc + fs * exp(-((dq / vs) ** 2))) * tanh(dq / eps)

    def friction_torque(self, dq: np.ndarray) -> np.ndarray:
        """τ_f(q̇) [N m], (nv,), of resolved effects at velocities q̇ [rad/s], (nv,)."""
        return self.friction_function()(np.asarray(dq, dtype=float))

    def friction_slope(self) -> np.ndarray:
        """The largest ∂τ_f/∂q̇ of each joint, b + (F_c + F_s)/ε at q̇ = 0 [N m s/rad], (nv,)."""
        b, fc, fs, _, eps = (np.asarray(getattr(self, k)) for k in _VECTORS[:5])
        return b + (fc + fs) / eps

    def real_model(self, robot: RobotModel) -> pin.Model:
        """A copy of the arm's Pinocchio model with the armature and the payload (resolved)."""
        model = pin.Model(robot.model)
        model.armature = np.array(self.armature, dtype=float)
        if self.payload is not None and self.payload.mass > 0:
            frame = model.frames[model.getFrameId(self.payload.frame)]
            joint = frame.parentJoint
            model.inertias[joint] = model.inertias[joint] + frame.placement.act(self.payload.spatial())
        return model

    def inverse_dynamics_batch(self, robot: RobotModel, q: np.ndarray, dq: np.ndarray,
                               ddq: np.ndarray) -> np.ndarray:
        """Torques [N m], (n, nv), the real arm with these (resolved) effects needs for states
        (n, nv) each: rigid body with armature and payload (Pinocchio's RNEA adds armature · q̈),
        plus friction; steady state, so no lag and no saturation."""
        arm = RobotModel(self.real_model(robot), name=robot.name)
        return arm.inverse_dynamics_batch(q, dq, ddq) + np.stack([self.friction_torque(v) for v in dq])

    def to_dict(self) -> dict:
        """JSON-serialisable form (for metrics.json's config)."""
        d = dataclasses.asdict(self)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


def full_effects(arm: str) -> PlantEffects:
    """The documented ``full`` effects of ``planar-2r``, ``ur5`` or ``panda`` (friction, armature,
    payload at the tool frame, saturation, lag), from gp_ctc/arms/data/effects/<arm>.toml."""
    key = arm.lower()
    if key not in FULL_EFFECTS_ARMS:
        raise InputError(f"no documented full effects for arm '{arm}'; known: {list(FULL_EFFECTS_ARMS)}; "
                         f"use --effects typical or give a FILE.toml")
    path = Path(str(files("gp_ctc.arms") / "data" / "effects" / f"{key}.toml"))
    return dataclasses.replace(PlantEffects.from_toml(path), name=f"full:{key}")


EFFECTS_NAMES = ("rigid", "full", "typical")
"""The named ``--effects`` besides a FILE.toml."""


def load_effects(spec: str | os.PathLike | PlantEffects | None, arm: str = "",
                 robot: RobotModel | None = None) -> PlantEffects:
    """``--effects`` as given: None or ``rigid``, ``full`` (the arm's documented set),
    ``typical`` (scaled from ``robot``'s URDF: :mod:`gp_ctc.sim.typical_effects`), a
    PlantEffects, or a TOML file."""
    if isinstance(spec, PlantEffects):
        return spec
    if spec is None or str(spec) == "rigid":
        return PlantEffects.rigid()
    if str(spec) == "full":
        return full_effects(arm)
    if str(spec) == "typical":
        if robot is None:
            raise InputError("typical effects are scaled from the arm's URDF: pass the robot")
        from .typical_effects import typical_effects

        return typical_effects(robot)
    if not str(spec).endswith(".toml"):
        raise InputError(f"effects must be rigid, full, typical or a FILE.toml, got '{spec}'")
    return PlantEffects.from_toml(spec)


# ---------------------------------------------------------------------------- checks
def _vector(value, key: str, where: str) -> tuple[float, ...]:
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=np.float64))
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}: {key} must be a number or a list of numbers, got {value!r}") from exc
    if arr.ndim != 1 or arr.size == 0 or not np.isfinite(arr).all():
        raise InputError(f"{where}: {key} must be a finite number or a list of them, got {value!r}")
    return tuple(float(x) for x in arr)


def _check(value, key: str, where: str, joints, allow_zero: bool) -> None:
    if value is None:
        return
    bad = [i for i, x in enumerate(value) if x < 0 or (x == 0 and not allow_zero)]
    if bad:
        i = bad[0]
        joint = f" (joint '{joints[i]}')" if joints is not None and i < len(joints) else f" (entry {i})"
        need = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{where}: {key}{joint} must be {need}, got {value[i]}")


def _check_payload(p: Payload, where: str) -> None:
    if not (np.isfinite(p.mass) and p.mass >= 0):
        raise InputError(f"{where}: payload.mass must be >= 0 kg, got {p.mass}")
    if len(p.com) != 3 or not np.isfinite(p.com).all():
        raise InputError(f"{where}: payload.com must be 3 finite numbers [m], got {p.com}")
    if len(p.inertia) != 6 or not np.isfinite(p.inertia).all():
        raise InputError(f"{where}: payload.inertia must have ixx, ixy, ixz, iyy, iyz, izz")
    if np.linalg.eigvalsh(p.matrix()).min() < -1e-12:
        raise InputError(f"{where}: payload.inertia is not positive semi-definite: {p.inertia}")
