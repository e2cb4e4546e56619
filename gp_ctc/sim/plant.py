"""The simulated plant: the real arm (and its effects) integrated under a zero-order-held torque."""

from __future__ import annotations

import math
import os
from typing import Protocol

import numpy as np
import pinocchio as pin

from ..arms.robot import RobotModel
from ..errors import InputError
from .effects import PlantEffects

__all__ = ["STIFF_STEP", "EffectsPlant", "Plant", "RigidBodyPlant", "as_plant", "effort_limits",
           "make_plant", "stiff_step_limit", "substep_rule", "substeps_for"]

STIFF_STEP = 0.5  # automatic sub-steps keep h · (∂τ_f/∂q̇)/I <= this on every joint


class Plant(Protocol):
    """What the closed-loop simulator needs of a plant.

    A plant holds its state (q [rad], q̇ [rad/s], shape (nv,) each) and whatever internal state
    its actuators have; the simulator resets it, then advances it one control period at a time
    with the torque command held constant (zero-order hold).

    Attributes:
        robot: The arm that moves (its geometry draws the replay).
        name: Label for messages.
        nv: Number of joints.
        settings: JSON-serialisable description for metrics.json's config.
    """

    robot: RobotModel
    name: str
    nv: int
    settings: dict

    def reset(self, q: np.ndarray, dq: np.ndarray) -> None:
        """Start from positions q [rad] and velocities q̇ [rad/s], each (nv,); actuators in
        steady state under the first command (as if it had been held before)."""

    @property
    def q(self) -> np.ndarray:
        """Current joint positions [rad], (nv,)."""

    @property
    def dq(self) -> np.ndarray:
        """Current joint velocities [rad/s], (nv,)."""

    @property
    def applied_torque(self) -> np.ndarray:
        """Torque the actuators applied at the start of the last :meth:`step` or
        :meth:`acceleration` [N m], (nv,): what a joint-torque sensor reads at that instant."""

    def acceleration(self, u: np.ndarray) -> np.ndarray:
        """q̈ [rad/s²], (nv,), that the command u [N m] produces at the current state."""

    def step(self, u: np.ndarray, dt: float) -> np.ndarray:
        """Advance by dt [s] with the command u [N m] (nv,) held; returns q̈ [rad/s²] at the
        start of the period (what :meth:`acceleration` would have returned)."""


class RigidBodyPlant:
    """The rigid-body arm, q̈ = ABA(q, q̇, u), by fixed-step RK4 (four ABA calls a sub-step).

    Revolute and prismatic joints only (q ∈ R^nv).

    Args:
        robot: The real arm.
        substeps: RK4 steps per control period.
    """

    def __init__(self, robot: RobotModel, substeps: int = 1) -> None:
        if int(substeps) < 1:
            raise InputError(f"substeps must be >= 1, got {substeps}")
        self.robot, self.name, self.nv = robot, robot.name, robot.nv
        self.substeps = int(substeps)
        self.settings = {"plant": "pinocchio", "effects": "rigid", "integrator": "RK4, zero-order hold",
                         "substeps": self.substeps}
        self._model, self._data = robot.model, robot.data
        self._q, self._v = np.zeros(self.nv), np.zeros(self.nv)
        self._u = np.zeros(self.nv)

    def reset(self, q: np.ndarray, dq: np.ndarray) -> None:
        """Start from (q, q̇)."""
        self._q, self._v = np.array(q, dtype=np.float64), np.array(dq, dtype=np.float64)

    @property
    def q(self) -> np.ndarray:
        """Current joint positions [rad], (nv,)."""
        return self._q

    @property
    def dq(self) -> np.ndarray:
        """Current joint velocities [rad/s], (nv,)."""
        return self._v

    @property
    def applied_torque(self) -> np.ndarray:
        """The last command [N m], (nv,): a rigid arm applies it as given."""
        return self._u

    def acceleration(self, u: np.ndarray) -> np.ndarray:
        """ABA(q, q̇, u) at the current state [rad/s²]."""
        self._u = u
        return pin.aba(self._model, self._data, self._q, self._v, u)

    def step(self, u: np.ndarray, dt: float) -> np.ndarray:
        """RK4 over dt with u held; returns ABA(q, q̇, u) at the start."""
        model, data = self._model, self._data
        self._u = u
        a = pin.aba(model, data, self._q, self._v, u)
        q, v, h = self._q, self._v, dt / self.substeps
        for s in range(self.substeps):
            q, v = _rk4(model, data, q, v, u, h, a if s == 0 else None)
        self._q, self._v = q, v
        return a


class EffectsPlant:
    """The real arm with what its URDF lacks (:class:`~gp_ctc.sim.effects.PlantEffects`), by RK4.

    The actuators turn the held command u into the applied torque τ = sat(z): z follows
    ż = (u − z)/T (first-order lag, solved exactly since u is held; z = u without lag) and sat
    clips at the URDF effort limits (when ``saturation``). The arm, with the rotor armature and
    the payload added to the real model, then moves by q̈ = ABA_real(q, q̇, τ − τ_f(q̇)), τ_f the
    smooth friction of :class:`~gp_ctc.sim.effects.PlantEffects`. (q, q̇) are integrated by
    fixed-step RK4, the lag evaluated at the stage times. Pinocchio 4's ABA includes
    ``model.armature`` (M + diag(armature), tested against a dense solve).

    Sub-steps: friction's slope ∂τ_f/∂q̇ peaks at q̇ = 0 at s_j = b + (F_c + F_s)/ε; on a joint
    of effective inertia I_j = 1/(M⁻¹)_jj (real model, reference pose) it damps at rate
    s_j/I_j, which RK4 integrates accurately while h · s_j/I_j <= ``STIFF_STEP`` (0.5: the
    step's amplification is then exp(−0.5) to 2.4e-4 relative; RK4 is stable to 2.79). With
    ``substeps=None`` each period of length dt is cut into ceil(dt / h_max) sub-steps.

    Args:
        robot: The real arm (rigid-body URDF).
        effects: What it has beyond the URDF; None for nothing.
        substeps: RK4 steps per control period, or None for the automatic count above.
        track_work: Accumulate ``work_applied`` = ∫ τ·q̇ dt and ``work_friction`` = ∫ τ_f·q̇ dt
            [J] by the same RK4 quadrature (for energy balances; costs a little time).
    """

    def __init__(self, robot: RobotModel, effects: PlantEffects | None = None, substeps: int | None = None,
                 track_work: bool = False) -> None:
        if substeps is not None and int(substeps) < 1:
            raise InputError(f"substeps must be >= 1, got {substeps}")
        self.robot, self.name, self.nv = robot, robot.name, robot.nv
        self.effects = (effects if effects is not None else PlantEffects.rigid()).resolve(robot)
        self.model = self.effects.real_model(robot)
        self._data = self.model.createData()
        self._friction = self.effects.friction_function() if self.effects.has_friction else None
        self.limit = effort_limits(robot)
        self._saturate = self.effects.saturation and bool(np.isfinite(self.limit).any())
        self.max_substep = stiff_step_limit(self.model, robot, self.effects)
        self._fixed = None if substeps is None else int(substeps)
        self._dt = 1e-3
        self.track_work = track_work
        self.reset(np.zeros(self.nv), np.zeros(self.nv))

    def substeps_for(self, dt: float) -> int:
        """RK4 steps in a control period of dt [s]."""
        return substeps_for(dt, self._fixed, self.max_substep)

    @property
    def settings(self) -> dict:
        """Plant, effects (label and values), integrator and sub-steps at the last period used."""
        rule = substep_rule(self._fixed)
        return {"plant": "pinocchio", "effects": self.effects.name, "integrator": "RK4, zero-order hold",
                "substeps": self.substeps_for(self._dt), "substep_rule": rule,
                "friction_model": "b v + (Fc + Fs exp(-(v/vs)^2)) tanh(v/eps)",
                "effect_values": self.effects.to_dict()}

    def reset(self, q: np.ndarray, dq: np.ndarray, torque: np.ndarray | None = None) -> None:
        """Start from (q, q̇); the lag's output z starts at ``torque`` [N m] (nv,), or at the
        first command when None. Zeroes the work integrals."""
        self._q, self._v = np.array(q, dtype=np.float64), np.array(dq, dtype=np.float64)
        self._z = None if torque is None else np.array(torque, dtype=np.float64)
        self._tau = np.zeros(self.nv)
        self.work_applied = self.work_friction = 0.0

    @property
    def q(self) -> np.ndarray:
        """Current joint positions [rad], (nv,)."""
        return self._q

    @property
    def dq(self) -> np.ndarray:
        """Current joint velocities [rad/s], (nv,)."""
        return self._v

    @property
    def applied_torque(self) -> np.ndarray:
        """sat(z) at the start of the last step or acceleration call [N m], (nv,)."""
        return self._tau

    def energy(self, q: np.ndarray | None = None, dq: np.ndarray | None = None) -> tuple[float, float]:
        """(kinetic, potential) energy [J] of the real model at (q, q̇) (default: the current
        state), the rotors' ½ Σ armature q̇² and the payload included."""
        q = self._q if q is None else np.asarray(q, dtype=np.float64)
        dq = self._v if dq is None else np.asarray(dq, dtype=np.float64)
        ke = pin.computeKineticEnergy(self.model, self._data, q, dq)
        return float(ke), float(pin.computePotentialEnergy(self.model, self._data, q))

    def _sat(self, z: np.ndarray) -> np.ndarray:
        return np.clip(z, -self.limit, self.limit) if self._saturate else z

    def _start(self, u: np.ndarray) -> np.ndarray:
        if self._z is None and self.effects.lag > 0:
            self._z = np.array(u, dtype=np.float64)
        self._tau = self._sat(self._z if self.effects.lag > 0 else u)
        return self._tau

    def _acc(self, q, v, tau):
        f = self._friction
        return pin.aba(self.model, self._data, q, v, tau if f is None else tau - f(v))

    def acceleration(self, u: np.ndarray) -> np.ndarray:
        """q̈ [rad/s²] at the current state under the command u [N m] (the lag's present output)."""
        return self._acc(self._q, self._v, self._start(u))

    def step(self, u: np.ndarray, dt: float) -> np.ndarray:
        """Advance by dt [s] with u held; returns q̈ at the start of the period."""
        self._dt = dt
        n = self.substeps_for(dt)
        h, lag = dt / n, self.effects.lag
        a = self.acceleration(u)
        q, v, z = self._q, self._v, self._z
        for s in range(n):
            if lag > 0:
                d = z - u
                taus = (self._sat(z), self._sat(u + d * math.exp(-0.5 * h / lag)))
                z = u + d * math.exp(-h / lag)
                taus += (self._sat(z),)
            else:
                taus = (self._tau,) * 3
            q, v = self._rk4(q, v, taus, h, a if s == 0 else None)
        self._q, self._v, self._z = q, v, z
        return a

    def _rk4(self, q, v, taus, h, a1=None):
        """One RK4 step with stage torques (τ(0), τ(h/2), τ(h)); the rigid arithmetic of
        :func:`_rk4` when τ is constant and there is no friction."""
        t1, t2, t4 = taus
        if a1 is None:
            a1 = self._acc(q, v, t1)
        hh = 0.5 * h
        v2 = v + hh * a1
        a2 = self._acc(q + hh * v, v2, t2)
        v3 = v + hh * a2
        a3 = self._acc(q + hh * v2, v3, t2)
        v4 = v + h * a3
        a4 = self._acc(q + h * v3, v4, t4)
        h6 = h / 6.0
        if self.track_work:
            f = self._friction or (lambda x: 0.0 * x)
            self.work_applied += h6 * float(t1 @ v + 2.0 * (t2 @ v2 + t2 @ v3) + t4 @ v4)
            self.work_friction += h6 * float(f(v) @ v + 2.0 * (f(v2) @ v2 + f(v3) @ v3) + f(v4) @ v4)
        return q + h6 * (v + 2.0 * (v2 + v3) + v4), v + h6 * (a1 + 2.0 * (a2 + a3) + a4)


def effort_limits(robot: RobotModel) -> np.ndarray:
    """The URDF effort limits [N m], (nv,); inf where the URDF gives none (0 or missing)."""
    limit = np.array(robot.model.effortLimit, dtype=float)
    return np.where(np.isfinite(limit) & (limit > 0), limit, np.inf)


def substeps_for(dt: float, fixed: int | None, max_substep: float) -> int:
    """Integration steps in a control period of dt [s]: ``fixed`` if given, else enough that
    none is longer than ``max_substep`` [s] (:func:`stiff_step_limit`)."""
    if fixed is not None:
        return fixed
    return max(1, math.ceil(dt / max_substep - 1e-9)) if np.isfinite(max_substep) else 1


def substep_rule(fixed: int | None) -> str:
    """How the sub-steps were chosen, for a plant's ``settings``."""
    return "fixed" if fixed is not None else f"auto: h * slope / inertia <= {STIFF_STEP}"


def stiff_step_limit(model: pin.Model, robot: RobotModel, effects: PlantEffects) -> float:
    """Longest RK4 step [s] with h · s_j / I_j <= STIFF_STEP on every joint (inf: no friction)."""
    if not effects.has_friction:
        return math.inf
    ref = robot.reference_configuration
    q = pin.neutral(model) if ref is None else ref
    inertia = 1.0 / np.diag(np.linalg.inv(pin.crba(model, model.createData(), q)))
    rate = effects.friction_slope() / inertia
    return STIFF_STEP / float(rate.max()) if rate.max() > 0 else math.inf


def _rk4(model, data, q, v, u, h, a1=None):
    """One RK4 step of q̈ = ABA(q, q̇, u) for revolute/prismatic joints (q ∈ R^nv)."""
    if a1 is None:
        a1 = pin.aba(model, data, q, v, u)
    hh = 0.5 * h
    v2 = v + hh * a1
    a2 = pin.aba(model, data, q + hh * v, v2, u)
    v3 = v + hh * a2
    a3 = pin.aba(model, data, q + hh * v2, v3, u)
    v4 = v + h * a3
    a4 = pin.aba(model, data, q + h * v3, v4, u)
    h6 = h / 6.0
    return q + h6 * (v + 2.0 * (v2 + v3) + v4), v + h6 * (a1 + 2.0 * (a2 + a3) + a4)


def as_plant(plant: RobotModel | Plant, substeps: int = 1) -> Plant:
    """A :class:`Plant` as given, or a :class:`RigidBodyPlant` of a bare RobotModel."""
    return RigidBodyPlant(plant, substeps) if isinstance(plant, RobotModel) else plant


def make_plant(robot: RobotModel, plant: str = "pinocchio",
               effects: PlantEffects | str | os.PathLike | None = None, substeps: int | None = None,
               arm: str = "") -> Plant:
    """The plant ``--plant`` and ``--effects`` name.

    Args:
        robot: The real arm.
        plant: ``pinocchio`` (:class:`RigidBodyPlant` when the effects are rigid, else
            :class:`EffectsPlant`) or ``mujoco`` (:class:`~gp_ctc.sim.mujoco_plant.MujocoPlant`).
        effects: A PlantEffects, or ``rigid`` / ``full`` / ``typical`` / a FILE.toml
            (``load_effects``; ``typical`` is scaled from ``robot``); None: rigid.
        substeps: Integration steps per control period; None: the plant's default (1 for the
            rigid plant, automatic with effects).
        arm: The arm's name for ``full`` (``planar-2r``, ``ur5``, ``panda``).
    """
    from .effects import load_effects

    effects = load_effects(effects, arm, robot)
    if plant == "pinocchio":
        if effects.is_rigid:
            return RigidBodyPlant(robot, 1 if substeps is None else substeps)
        return EffectsPlant(robot, effects, substeps)
    if plant == "mujoco":
        from .mujoco_plant import MujocoPlant

        return MujocoPlant(robot, effects, substeps)
    raise InputError(f"unknown plant '{plant}'; known: pinocchio, mujoco")
