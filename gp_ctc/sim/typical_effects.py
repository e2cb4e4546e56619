"""Plant effects for any arm, scaled from its URDF: ``--effects typical``.

Only the 2R, the UR5 and the Panda have a documented ``full`` set (gp_ctc/arms/data/effects).
For every other arm, ``typical`` applies one rule, the same for all, sized after the Panda's
identified friction (Gaz et al., RA-L 2019; docs/plant.md):

- Coulomb F_c = 0.175 N m · (τ_max / 1 N m)^0.2, τ_max the joint's URDF effort limit: the
  power law through the Panda's mean identified levels (0.42 N m at 87 N m, 0.29 N m at 12 N m).
  A joint without a limit (0 or missing) takes the arm's smallest positive one. Capped so that
  the dry friction F_c + F_s accelerates its joint by at most 50 rad/s² through
  (M(q_ref)⁻¹)_jj, about the largest ratio in the Panda's identified set and the UR5's chosen
  one (both on the last joint): URDF wrists of 10⁻⁴ kg m² would otherwise carry the friction
  of a 20 N m gearbox without its reflected rotor inertia.
- Stribeck excess 0.5 F_c at v_s = 0.05 rad/s; viscous b = 0.7 s/rad · F_c; tanh width
  ε = 0.02 rad/s (the values the UR5's chosen set uses).
- Rotor armature: 3 % of the diagonal of the arm's M at its reference pose (the UR5's and
  Panda's rule).
- Payload: 5 % of the arm's link mass, 5 cm along the z axis of the last joint's body frame,
  the inertia of a uniform 10 cm cube of that mass (the UR5's 1.5 kg is 7 % of its 21 kg).
- First-order actuator lag of 2 ms; no saturation. Example-robot-data's effort limits are not
  all an actuator's: the Bravo 7's 9 N m cannot hold its own arm against gravity, and the Talos
  arm's 22 N m on its first joint were demanded 7-fold along its unseen motion; clipping there
  measures the URDF, not the controller (a ``full`` set or a FILE.toml can saturate).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..arms.robot import RobotModel
from ..errors import InputError
from .effects import DEFAULT_SMOOTHING, Payload, PlantEffects

__all__ = ["typical_effects"]

COULOMB_SCALE, COULOMB_EXPONENT = 0.175, 0.2  # F_c = scale · τ_max^exponent [N m]
STRIBECK_SHARE, STRIBECK_VELOCITY = 0.5, 0.05  # F_s / F_c, v_s [rad/s]
VISCOUS_PER_COULOMB = 0.7  # b / F_c [s/rad]
ARMATURE_SHARE = 0.03  # of diag M(q_ref)
PAYLOAD_SHARE, PAYLOAD_OFFSET, PAYLOAD_CUBE = 0.05, 0.05, 0.10  # of the link mass; [m]; [m]
DRY_DECELERATION_CAP = 50.0  # (F_c + F_s) (M(q_ref)⁻¹)_jj at most [rad/s²]
LAG = 0.002  # [s]


def typical_effects(robot: RobotModel) -> PlantEffects:
    """The ``typical`` effects of ``robot`` (module docstring), named ``typical:<arm>``.

    Raises:
        InputError: The URDF gives no effort limit on any joint, or the arm has no mass.
    """
    name = f"typical:{robot.name}"
    limits = np.asarray(robot.model.effortLimit, dtype=float)
    given = np.isfinite(limits) & (limits > 0)
    if not given.any():
        raise InputError(f"{name}: the URDF gives no joint an effort limit (<limit effort=>), which "
                         "the typical friction is scaled from; give a FILE.toml instead")
    limits = np.where(given, limits, limits[given].min())
    mass_matrix = robot.mass_matrix(_reference_pose(robot))
    felt = 1.0 / np.diag(np.linalg.inv(mass_matrix))  # the inertia a torque on joint j alone meets
    coulomb = np.minimum(COULOMB_SCALE * limits ** COULOMB_EXPONENT,
                         DRY_DECELERATION_CAP * felt / (1.0 + STRIBECK_SHARE))
    mass = robot.total_mass()
    if not mass > 0:
        raise InputError(f"{name}: the arm has no mass to size a payload from")
    payload_mass = PAYLOAD_SHARE * mass
    side = PAYLOAD_CUBE ** 2 * payload_mass / 6.0
    return PlantEffects(
        viscous=tuple(VISCOUS_PER_COULOMB * coulomb), coulomb=tuple(coulomb),
        stribeck=tuple(STRIBECK_SHARE * coulomb), stribeck_velocity=(STRIBECK_VELOCITY,),
        smoothing=(DEFAULT_SMOOTHING,),
        armature=tuple(ARMATURE_SHARE * np.diag(mass_matrix)),
        payload=Payload(_last_body_frame(robot), payload_mass, (0.0, 0.0, PAYLOAD_OFFSET),
                        (side, 0.0, 0.0, side, 0.0, side)),
        saturation=False, lag=LAG, joints=tuple(robot.joint_names), name=name)


def _reference_pose(robot: RobotModel) -> np.ndarray:
    """The arm's reference configuration; else the middle of finite limits (0 elsewhere).
    (Continuous joints are loaded as revolute ones, so nq = nv.)"""
    q = robot.reference_configuration
    if q is not None:
        return np.asarray(q, dtype=float)
    lo, hi = robot.lower_limits, robot.upper_limits
    return np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)


def _last_body_frame(robot: RobotModel) -> str:
    """The body frame of the last joint's link: where a tool or a load is fixed."""
    last = robot.model.njoints - 1
    for frame in robot.model.frames:
        if frame.type == pin.FrameType.BODY and frame.parentJoint == last:
            return frame.name
    raise InputError(f"typical:{robot.name}: no body frame on the last joint to fix a payload to")
