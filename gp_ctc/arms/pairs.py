"""Nominal/real arm pairs by name or URDF, and each arm's default reference trajectory."""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..trajectory import QuinticSegment, Trajectory
from . import planar_2r
from .perturbation import perturb_urdf, random_perturbation
from .robot import RobotModel
from .sources import ArmSource, example_robot_source
from .urdf_tools import check_same_structure

__all__ = [
    "ArmPair",
    "load_arm_pair",
    "load_nominal_arm",
    "reference_trajectory",
    "training_box",
    "unseen_trajectory",
]

PLANAR_2R = "planar-2r"


@dataclass
class ArmPair:
    """The controller's model and the arm that really moves.

    Attributes:
        name: Arm name (``planar-2r``, ``ur5``, ``panda`` or the URDF's robot name).
        nominal: Model the controller uses.
        real: Plant that is simulated.
        real_urdf: File the real arm was loaded from (a written perturbation, or the user's).
        perturbation: Description of how the real arm was made, JSON-serialisable.
    """

    name: str
    nominal: RobotModel
    real: RobotModel
    real_urdf: Path
    perturbation: dict


def load_nominal_arm(
    robot: str = PLANAR_2R,
    urdf: str | os.PathLike | ArmSource | None = None,
    package_dirs: tuple[str | os.PathLike, ...] = (),
) -> RobotModel:
    """The nominal arm alone: ``planar-2r``, an example-robot-data arm by name, or ``urdf``
    (a file with its mesh ``package_dirs``, or an :class:`ArmSource`)."""
    if urdf is None and robot == PLANAR_2R:
        source, name = planar_2r.NOMINAL_SOURCE, PLANAR_2R
    elif urdf is None:
        source, name = example_robot_source(robot), robot.lower()
    elif isinstance(urdf, ArmSource):
        if package_dirs:
            raise InputError("give package_dirs inside the ArmSource, not beside it")
        source, name = urdf, ""
    else:
        source, name = ArmSource(Path(urdf), tuple(Path(p) for p in package_dirs)), ""
    return RobotModel.from_source(source, name=name)


def load_arm_pair(
    robot: str = PLANAR_2R,
    urdf: str | os.PathLike | ArmSource | None = None,
    real_urdf: str | os.PathLike | None = None,
    package_dirs: tuple[str | os.PathLike, ...] = (),
    seed: int = 0,
    work_dir: str | os.PathLike | None = None,
) -> ArmPair:
    """Load a nominal arm and its real counterpart.

    ``planar-2r`` uses the report's two URDFs. Any other arm (an example-robot-data name, or
    ``urdf``) is perturbed unless ``real_urdf`` is given: masses, COMs and inertias of every
    moving link change by a seeded random 10–20 % (``perturbation.random_perturbation``), and
    the perturbed URDF is written to ``work_dir/real.urdf`` so it can be inspected.

    ``urdf`` may also be an :class:`ArmSource`, to give a user's arm its own training box,
    reference motion or reference pose (then ``package_dirs`` must be empty: the source has
    them); the real arm shares them.

    Raises:
        URDFError / ValueError: for a bad file, name or a real arm of another structure.
    """
    nominal = load_nominal_arm(robot, urdf, package_dirs)
    source = nominal.source
    if urdf is None and robot == PLANAR_2R:
        real_urdf = real_urdf or planar_2r.REAL_URDF
    if real_urdf is not None:
        check_same_structure(source.urdf, real_urdf)
        perturbation = {"kind": "file", "real_urdf": str(real_urdf)}
        real_path = Path(real_urdf)
    else:
        changes = random_perturbation(source.urdf, np.random.default_rng(seed))
        out = Path(work_dir) if work_dir is not None else Path.cwd()
        real_path = perturb_urdf(source.urdf, out / "real.urdf", changes)
        perturbation = {
            "kind": "random",
            "seed": seed,
            "range": [0.10, 0.20],
            "links": {k: vars(v) for k, v in changes.items()},
        }
    real = RobotModel.from_source(dataclasses.replace(source, urdf=real_path),
                                  name=f"{nominal.name} (real)")
    return ArmPair(nominal.name, nominal, real, real_path, json.loads(json.dumps(perturbation)))


def training_box(arm: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """Joint box [rad] for random training trajectories and default references, shape (nv,) each.

    An arm whose source names a box (the 2R: q1 ∈ [−0.5, 4π + 0.5], q2 ∈ [−2, 2], spanning
    the Table 3 motion with margin) uses it. Other arms: ± min(a quarter of the joint's range,
    1 rad) around the arm's reference configuration (example-robot-data's SRDF pose), shifted
    inside the limits, or around the middle of the limits when there is none (a user's URDF).
    The reference pose matters: the Panda's mid-limit pose has q2 = 0, where joints 1 and 3
    share an axis and M(q) is nearly singular along their difference, so any torque error
    there becomes a large tracking error; its "ready" pose (q2 = −π/4, q4 = −3π/4) is where
    the arm is meant to work.
    """
    if arm.source is not None and arm.source.training_box is not None:
        lo, hi = arm.source.training_box
        return np.array(lo, dtype=float), np.array(hi, dtype=float)
    lo, hi = arm.lower_limits, arm.upper_limits
    half = np.minimum(0.25 * (hi - lo), 1.0)
    ref = arm.reference_configuration
    centre = 0.5 * (lo + hi) if ref is None else np.clip(ref, lo + half, hi - half)
    return centre - half, centre + half


def reference_trajectory(arm: RobotModel, duration: float = 5.0) -> Trajectory:
    """The arm's reference run: Table 3 on the 2R, a documented default on other arms.

    An arm whose source names a reference motion (the 2R: q0 = (0, −π/2) to qf = (4π, π/2))
    runs it rest to rest, quintic over ``duration`` (5 s). Other arms: rest to rest from
    ``lo + 0.2 (hi − lo)`` to ``lo + 0.8 (hi − lo)`` of the training box of each joint,
    alternating direction from joint to joint so that the arm sweeps through its workspace,
    quintic over ``duration``.
    """
    if arm.source is not None and arm.source.reference_motion is not None:
        start, goal = arm.source.reference_motion
        return Trajectory([QuinticSegment(np.array(start), np.array(goal), duration)])
    lo, hi = training_box(arm)
    a, b = lo + 0.2 * (hi - lo), lo + 0.8 * (hi - lo)
    flip = np.arange(arm.nv) % 2 == 1
    q0, qf = np.where(flip, b, a), np.where(flip, a, b)
    return Trajectory([QuinticSegment(q0, qf, duration)])


def unseen_trajectory(arm: RobotModel, duration: float = 5.0) -> Trajectory:
    """A fixed test trajectory inside the training box that no training set contains.

    Two rest-to-rest quintic segments of ``duration / 2`` each through the box fractions
    0.7 → 0.25 → 0.6 of every even joint's range and 0.3 → 0.75 → 0.4 of every odd one's.
    On the 2R: q1 ≈ 9.0 → 2.9 → 7.6 rad (a turn and a half back and forth), q2 ≈ −0.8 → 1.0
    → −0.4 rad; as fast as the reference run.
    """
    lo, hi = training_box(arm)
    frac = np.array([0.7, 0.25, 0.6])[:, None] * np.ones(arm.nv)
    frac[:, 1::2] = 1.0 - frac[:, 1::2]
    return Trajectory.through(lo + frac * (hi - lo), [duration / 2, duration / 2])
