"""The example-robot-data arms ``--robot`` names: each loads as itself, fixed-base, with its
reference posture inside its limits."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gp_ctc.arms.robot import RobotModel
from gp_ctc.arms.sources import EXAMPLE_ARMS, _wrapped_into, example_robot_source

# name: (URDF file, moving joints), read off example-robot-data 5.0's files.
EXPECTED = {
    "ur3": ("ur3_robot.urdf", 6), "ur5": ("ur5_robot.urdf", 6), "ur10": ("ur10_robot.urdf", 6),
    "panda": ("panda.urdf", 7), "xarm7": ("xarm7.urdf", 7), "z1": ("z1.urdf", 6),
    "so101": ("so101.urdf", 5), "kinova": ("kinova.urdf", 6), "bravo7": ("bravo7_no_ee.urdf", 6),
    "talos-arm": ("talos_left_arm.urdf", 6),
}


def test_every_listed_arm_is_checked_here():
    assert set(EXAMPLE_ARMS) == set(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_example_arm_loads_as_itself(name):
    """The URDF is the arm's own (example-robot-data 5.0's ROBOTS table gives the UR5's loader
    for "ur3"), every joint moves (grippers locked, no free flyer) and the reference posture
    lies inside the joint limits."""
    urdf, nv = EXPECTED[name]
    source = example_robot_source(name)
    assert Path(source.urdf).name == urdf
    arm = RobotModel.from_example_robot_data(name)
    assert arm.nv == nv == arm.model.nq == len(source.reference_q)
    q = np.array(source.reference_q)
    assert np.all(q >= arm.model.lowerPositionLimit - 1e-9)
    assert np.all(q <= arm.model.upperPositionLimit + 1e-9)


def test_ur3_is_not_the_ur5():
    """Total masses from the two URDFs: the UR3 weighs about half the UR5."""
    ur3, ur5 = (RobotModel.from_example_robot_data(n).total_mass() for n in ("ur3", "ur5"))
    assert ur3 == pytest.approx(10.63, abs=0.01) and ur5 == pytest.approx(20.99, abs=0.01)


def test_continuous_and_wrapped_reference_angles():
    """The Kinova's continuous joints give their SRDF angle back from (cos, sin) (joints 1 and
    4 at 1.5707 and 3.1415: the SRDF's angles to 4 digits), and its revolute joint 3, at −1.5707 in
    the SRDF outside [0.33, 5.95], is the same angle a turn later."""
    q = example_robot_source("kinova").reference_q
    assert q[0] == pytest.approx(1.5707) and q[3] == pytest.approx(3.1415)
    assert q[2] == pytest.approx(-1.5707 + 2 * np.pi)


@pytest.mark.parametrize("angle, lower, upper, expected", [
    (0.5, 0.0, 1.0, 0.5),                                # inside: unchanged
    (-np.pi / 2, 0.33, 5.95, 1.5 * np.pi),               # a turn up
    (7.0, -1.0, 1.0, 7.0 - 2 * np.pi),                   # a turn down
    (2.0, -0.5, 0.5, 2.0),                               # no shift lands inside: unchanged
])
def test_wrapped_into(angle, lower, upper, expected):
    assert _wrapped_into(angle, lower, upper) == pytest.approx(expected)
