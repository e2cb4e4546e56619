"""Shared fixtures: the 2R arms and the example-robot-data arms, loaded once per session."""

from __future__ import annotations

import numpy as np
import pytest

from gp_ctc.planar_2r import NOMINAL_URDF, REAL_URDF
from gp_ctc.robot import RobotModel


@pytest.fixture(scope="session")
def nominal_2r() -> RobotModel:
    return RobotModel.from_urdf(NOMINAL_URDF)


@pytest.fixture(scope="session")
def real_2r() -> RobotModel:
    return RobotModel.from_urdf(REAL_URDF)


@pytest.fixture(scope="session")
def ur5() -> RobotModel:
    return RobotModel.from_example_robot_data("ur5")


@pytest.fixture(scope="session")
def panda() -> RobotModel:
    return RobotModel.from_example_robot_data("panda")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
