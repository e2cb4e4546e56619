"""Where an arm comes from (ArmSource): a URDF, its mesh folders, locked joints, and its motions as data."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["EXAMPLE_ARMS", "ArmSource", "LearningDefaults", "example_robot_source"]

# example-robot-data arms: the loader class (by class name: example-robot-data 5.0's ``ROBOTS``
# table maps "ur3" to the UR5's loader) and the joints locked to make them fixed-base arms
# (grippers and fingers).
_EXAMPLE_ARMS: dict[str, tuple[str, tuple[str, ...]]] = {
    "ur3": ("UR3Loader", ()),
    "ur5": ("UR5Loader", ()),
    "ur10": ("UR10Loader", ()),
    "panda": ("PandaLoader", ("panda_finger_joint1", "panda_finger_joint2")),
    "xarm7": ("xArm7Loader", ()),
    "z1": ("Z1Loader", ("jointGripper",)),
    "so101": ("SO101Loader", ("gripper",)),
    "kinova": ("KinovaLoader", ()),
    "bravo7": ("Bravo7NoEndEffectorLoader", ()),
    "talos-arm": ("TalosArmLoader", ("gripper_left_joint",)),
}
EXAMPLE_ARMS: tuple[str, ...] = tuple(_EXAMPLE_ARMS)
"""Names of the example-robot-data arms ``--robot`` takes."""


@dataclass(frozen=True)
class LearningDefaults:
    """An arm's defaults for the learning scenarios (``LearningOptions`` settings left as None).

    The generic values suit 6- and 7-DOF arms whose joints stay within a turn; an arm with
    other needs (the 2R, whose first joint sweeps 4π at Table 3's speed) declares its own
    on its :class:`ArmSource`. docs/design-choices.md has the measurements behind them.

    Attributes:
        feature: GP input map, ``periodic``, ``raw`` or ``auto`` (periodic when a joint's
            training range exceeds 2π).
        trajectories_per_joint: Random training trajectories per joint (4 segments each).
        crossing_time: No joint of a random training motion moves faster on average than
            crossing its training-box range in this many seconds [s].
        em_starts: Offline fits: multi-start pilots that each run the full EM fit.
        test_trajectories: Held-out random motions (the test nMSE, the held-out-log check
            and the std calibration, which holds out one motion at a time). Six: with three,
            a factor from two motions did not foresee the third on SO-101 joint 1
            (docs/uncertainty.md).
    """

    feature: str = "auto"
    trajectories_per_joint: int = 8
    crossing_time: float = 2.5
    em_starts: int = 1
    test_trajectories: int = 6

    def __post_init__(self) -> None:
        if (self.trajectories_per_joint < 1 or self.em_starts < 1 or self.test_trajectories < 1
                or not self.crossing_time > 0):
            raise InputError(f"learning defaults need trajectories_per_joint >= 1, em_starts >= 1, "
                             f"test_trajectories >= 1 and crossing_time > 0 s, got {self}")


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
        learning: The arm's defaults for the learning scenarios.
    """

    urdf: Path
    package_dirs: tuple[Path, ...] = ()
    locked_joints: tuple[str, ...] = ()
    reference_q: tuple[float, ...] | None = None
    training_box: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    reference_motion: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    learning: LearningDefaults = LearningDefaults()

    def normalized(self) -> ArmSource:
        """This source with paths as Path and joint vectors as tuples of floats (any sequence
        or array is accepted on construction); a ValueError names the file and field."""

        def vec(field, v):
            if v is None:
                return None
            try:
                return tuple(float(x) for x in np.asarray(v, dtype=np.float64).ravel())
            except (TypeError, ValueError) as exc:
                raise InputError(f"{self.urdf}: {field} is not a vector of numbers: {v!r}") from exc

        def pair(field, p):
            return None if p is None else (vec(field, p[0]), vec(field, p[1]))

        if self.training_box is not None and len(self.training_box) != 2:
            raise InputError(f"{self.urdf}: training_box must be (lower, upper)")
        if self.reference_motion is not None and len(self.reference_motion) != 2:
            raise InputError(f"{self.urdf}: reference_motion must be (start, goal)")
        return ArmSource(Path(self.urdf), tuple(Path(p) for p in self.package_dirs),
                         tuple(self.locked_joints), vec("reference_q", self.reference_q),
                         pair("training_box", self.training_box),
                         pair("reference_motion", self.reference_motion), self._learning())

    def _learning(self) -> LearningDefaults:
        if isinstance(self.learning, LearningDefaults):
            return self.learning
        if not isinstance(self.learning, dict):
            raise InputError(f"{self.urdf}: learning must be a table of learning defaults, "
                             f"got {self.learning!r}")
        known = {f.name for f in dataclasses.fields(LearningDefaults)}
        unknown = sorted(set(self.learning) - known)
        if unknown:
            raise InputError(f"{self.urdf}: unknown learning defaults {unknown}; known: {sorted(known)}")
        return LearningDefaults(**self.learning)

    def to_dict(self) -> dict:
        """JSON-serialisable form (paths as strings, vectors as lists); :meth:`from_dict` inverts."""
        src = self.normalized()
        fields = {f.name: getattr(src, f.name) for f in dataclasses.fields(src)}
        fields["learning"] = dataclasses.asdict(src.learning)
        return json.loads(json.dumps(fields, default=str))

    @classmethod
    def from_dict(cls, d: dict, where: str = "arm source") -> ArmSource:
        """The source :meth:`to_dict` wrote; ``where`` names the file in errors."""
        if not isinstance(d, dict) or "urdf" not in d:
            raise InputError(f"{where}: an arm source needs a 'urdf' entry, got {d!r}")
        unknown = sorted(set(d) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise InputError(f"{where}: unknown arm source fields {unknown}")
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
                raise InputError(f"{self.urdf}: {field} has {len(v)} entries, the arm {nv} joints")
            off = np.flatnonzero((np.asarray(v) < lower - 1e-9) | (np.asarray(v) > upper + 1e-9))
            if off.size:
                j = int(off[0])
                raise InputError(
                    f"{self.urdf}: {field} puts joint '{joint_names[j]}' at {v[j]:.4g} rad, "
                    f"outside its limits [{lower[j]:.4g}, {upper[j]:.4g}]")
        if self.training_box is not None and not np.all(
                np.less(self.training_box[0], self.training_box[1])):
            raise InputError(f"{self.urdf}: training_box needs lower < upper, got "
                             f"{self.training_box}")


def _wrapped_into(angle: float, lower: float, upper: float) -> float:
    """``angle`` [rad] shifted by whole turns into [lower, upper] when it lies outside and a
    shift lands inside (the Kinova's SRDF puts joint 3 at −π/2, its URDF limits are
    [0.33, 5.95]: the same physical angle as 3π/2); otherwise ``angle`` unchanged."""
    if lower <= angle <= upper:
        return angle
    shifted = angle + 2 * np.pi * np.ceil((lower - angle) / (2 * np.pi))
    return float(shifted) if shifted <= upper else angle


def example_robot_source(name: str) -> ArmSource:
    """ArmSource of an example-robot-data arm (``ur5``, ``panda`` with its fingers locked, ...;
    ``EXAMPLE_ARMS`` lists them). The reference posture is the loader's (its SRDF pose, or
    zero), a continuous joint's angle read from its (cos, sin) pair."""
    key = name.lower()
    if key not in _EXAMPLE_ARMS:
        raise InputError(f"unknown example-robot-data arm '{name}'; known: {sorted(_EXAMPLE_ARMS)}")
    from example_robot_data import robots_loader

    class_name, locked = _EXAMPLE_ARMS[key]
    loader = getattr(robots_loader, class_name)()
    full, q0 = loader.robot.model, np.asarray(loader.robot.q0, dtype=np.float64)
    reference = []
    for j in range(1, full.njoints):
        joint = full.joints[j]
        if full.names[j] in locked or full.names[j] == "root_joint":  # a loader's free flyer
            continue
        q = q0[joint.idx_q:joint.idx_q + joint.nq]
        if joint.nq == 2:
            reference.append(float(np.arctan2(q[1], q[0])))
        else:
            lo, hi = full.lowerPositionLimit[joint.idx_q], full.upperPositionLimit[joint.idx_q]
            reference.append(_wrapped_into(float(q[0]), lo, hi))
    return ArmSource(
        urdf=Path(loader.df_path).resolve(),
        # URDFs name meshes as package://example-robot-data/robots/...: the parent of the
        # package folder is two levels above the loader's model path.
        package_dirs=(Path(loader.model_path).resolve().parent.parent,),
        locked_joints=locked,
        reference_q=tuple(reference),
    )
