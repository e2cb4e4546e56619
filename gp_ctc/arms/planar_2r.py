"""The seed report's planar 2R arm: its parameters, URDF files and closed-form dynamics."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import numpy as np

from .perturbation import LinkPerturbation, perturb_urdf
from .sources import ArmSource, LearningDefaults

__all__ = [
    "NOMINAL",
    "NOMINAL_SOURCE",
    "NOMINAL_URDF",
    "REAL",
    "REAL_SOURCE",
    "REAL_URDF",
    "TABLE2_CHANGES",
    "URDF_DIR",
    "RodArm2R",
    "write_real_urdf",
]

# The URDFs ship inside the package (``gp_ctc/arms/data``); ``urdf/`` at the top of the checkout
# holds identical user-facing copies (a test checks they match).
URDF_DIR = Path(str(files("gp_ctc.arms") / "data"))
NOMINAL_URDF = URDF_DIR / "planar_2r_nominal.urdf"
REAL_URDF = URDF_DIR / "planar_2r_real.urdf"


@dataclass(frozen=True)
class RodArm2R:
    """A 2R arm of uniform slender rods in a vertical plane, q = 0 horizontal, up positive.

    Attributes:
        a1, a2: Link lengths [m].
        m1, m2: Link masses [kg].
        gravity: Gravitational acceleration [m/s^2].
    """

    a1: float
    a2: float
    m1: float
    m2: float
    gravity: float = 9.81

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) [kg m^2], shape (2, 2), for q of shape (2,)."""
        a1, a2, m1, m2 = self.a1, self.a2, self.m1, self.m2
        i1, i2 = m1 * a1**2 / 12, m2 * a2**2 / 12
        c2 = np.cos(q[1])
        m22 = i2 + m2 * (a2 / 2) ** 2
        m12 = m22 + m2 * a1 * (a2 / 2) * c2
        m11 = i1 + m1 * (a1 / 2) ** 2 + m22 + m2 * (a1**2 + 2 * a1 * (a2 / 2) * c2)
        return np.array([[m11, m12], [m12, m22]])

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Coriolis and centrifugal torques c(q, q̇) [N m], shape (2,)."""
        h = self.m2 * self.a1 * (self.a2 / 2) * np.sin(q[1])
        return np.array([-h * (2 * dq[0] * dq[1] + dq[1] ** 2), h * dq[0] ** 2])

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques g(q) [N m], shape (2,); g(0) > 0 (holding the arm up)."""
        g, a1, a2, m1, m2 = self.gravity, self.a1, self.a2, self.m1, self.m2
        c1, c12 = np.cos(q[0]), np.cos(q[0] + q[1])
        return np.array(
            [(m1 * a1 / 2 + m2 * a1) * g * c1 + m2 * (a2 / 2) * g * c12, m2 * (a2 / 2) * g * c12]
        )

    @property
    def reach(self) -> float:
        """Length of the stretched arm [m]."""
        return self.a1 + self.a2


NOMINAL = RodArm2R(a1=2.0, a2=1.0, m1=1.0, m2=1.0)  # report Table 1
REAL = RodArm2R(a1=2.1, a2=0.8, m1=1.0, m2=1.16)  # report Table 2

TABLE2_CHANGES = {
    "link1": LinkPerturbation(length=REAL.a1 / NOMINAL.a1),
    "link2": LinkPerturbation(length=REAL.a2 / NOMINAL.a2, mass=REAL.m2 / NOMINAL.m2),
}


# Table 3's motion, q0 = (0, −π/2) → qf = (4π, π/2), and the training box that spans it with
# margin: q1 ∈ [−0.5, 4π + 0.5], q2 ∈ [−2, 2] [rad].
NOMINAL_SOURCE = ArmSource(
    NOMINAL_URDF,
    training_box=((-0.5, -2.0), (4 * np.pi + 0.5, 2.0)),
    reference_motion=((0.0, -np.pi / 2), (4 * np.pi, np.pi / 2)),
    # q1 sweeps 4π: sin/cos inputs; 12 training motions at the Table 3 sweep speed; one EM
    # start; three held-out motions (the figures of RESULTS.md *learning* and *sensing*).
    learning=LearningDefaults(feature="periodic", trajectories_per_joint=6, crossing_time=5.0,
                              em_starts=1, test_trajectories=3),
)
REAL_SOURCE = dataclasses.replace(NOMINAL_SOURCE, urdf=REAL_URDF)


def write_real_urdf(dst: str | Path = REAL_URDF) -> Path:
    """Write the real arm's URDF: the nominal one with Table 2's changes."""
    return perturb_urdf(NOMINAL_URDF, dst, TABLE2_CHANGES)


if __name__ == "__main__":
    print(write_real_urdf())
