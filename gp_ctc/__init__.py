"""gp_ctc: computed-torque control that learns what the model gets wrong."""

from __future__ import annotations

from .arms.pairs import ArmPair, load_arm_pair, reference_trajectory, training_box, unseen_trajectory
from .arms.perturbation import LinkPerturbation, perturb_urdf
from .arms.robot import RobotModel
from .arms.sources import ArmSource, LearningDefaults
from .arms.urdf_tools import URDFError, validate_urdf
from .errors import GPCTCError, InputError, NumericalError
from .learning.residual import GPResidual
from .scenarios import SCENARIOS, RunConfig, Scenario, get_scenario, run_scenario
from .sim.control import ComputedTorque, default_gains
from .sim.simulation import DivergenceError, Rollout, simulate, tracking_metrics
from .trajectory import QuinticSegment, Trajectory, random_trajectories, random_trajectory

__version__ = "0.1.0"

__all__ = [
    "SCENARIOS",
    "ArmPair",
    "ArmSource",
    "ComputedTorque",
    "DivergenceError",
    "GPCTCError",
    "GPResidual",
    "InputError",
    "LearningDefaults",
    "LinkPerturbation",
    "NumericalError",
    "QuinticSegment",
    "RobotModel",
    "Rollout",
    "RunConfig",
    "Scenario",
    "Trajectory",
    "URDFError",
    "__version__",
    "default_gains",
    "get_scenario",
    "load_arm_pair",
    "perturb_urdf",
    "random_trajectories",
    "random_trajectory",
    "reference_trajectory",
    "run_scenario",
    "simulate",
    "tracking_metrics",
    "training_box",
    "unseen_trajectory",
    "validate_urdf",
]
