"""A run's configuration (RunConfig) and the bounds of its flags: what every scenario is run with."""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .arms.pairs import ArmPair, training_box
from .errors import InputError
from .sim.control import DEFAULT_GP_QUERY, ComputedTorque, default_gains
from .sim.effects import EFFECTS_NAMES, PlantEffects, load_effects
from .sim.plant import Plant, make_plant
from .sim.sensors import SENSING, Sensors, default_torque_noise

if TYPE_CHECKING:
    from .scenarios import Scenario

__all__ = ["MAX_ACTIVE_POINTS", "MAX_DURATION", "MIN_CONTROL_PERIODS", "RunConfig", "check_active_points",
           "check_seed"]

MAX_DURATION = 600.0
"""Longest simulated run [s] (``--duration``): 600 000 control periods at 1 kHz."""
MIN_CONTROL_PERIODS = 10
"""Shortest run, in control periods (``--duration`` >= 10 dt: 10 ms at 1 kHz)."""
MAX_ACTIVE_POINTS = 2000
"""Largest GP active set (``--active-points``): a fit costs O(n m^2) per joint, minutes beyond."""


def check_active_points(m: object, flag: str = "--active-points") -> int:
    """``m`` if it is an integer in [1, :data:`MAX_ACTIVE_POINTS`]; else an :class:`InputError`
    naming ``flag``."""
    if isinstance(m, bool) or not isinstance(m, numbers.Integral) or not 1 <= m <= MAX_ACTIVE_POINTS:
        raise InputError(f"{flag} must be an integer in [1, {MAX_ACTIVE_POINTS}] "
                         f"(MAX_ACTIVE_POINTS), got {m!r}")
    return int(m)


def check_seed(seed: object, flag: str = "--seed") -> int:
    """``seed`` if it is an integer >= 0; else an :class:`InputError` naming ``flag``."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise InputError(f"{flag} must be an integer >= 0, got {seed!r}")
    return int(seed)


def _check_duration(duration: object, dt: float) -> None:
    if isinstance(duration, bool) or not isinstance(duration, numbers.Real) \
            or not math.isfinite(duration) or not duration > 0:
        raise InputError(f"--duration must be a finite number of seconds > 0, got {duration!r}")
    if duration < MIN_CONTROL_PERIODS * dt * (1 - 1e-9):
        raise InputError(f"--duration {duration:g} s is shorter than {MIN_CONTROL_PERIODS} control "
                         f"periods ({MIN_CONTROL_PERIODS * dt:g} s at dt = {dt:g} s)")
    if duration > MAX_DURATION:
        raise InputError(f"--duration {duration:g} s is longer than the maximum {MAX_DURATION:g} s "
                         "(MAX_DURATION)")


@dataclass
class RunConfig:
    """Every parameter that shapes a run (recorded in metrics.json).

    Attributes:
        robot: ``planar-2r``, an example-robot-data arm (``ur5``, ``panda``), or a label.
        urdf: A user's nominal URDF (overrides ``robot``).
        real_urdf: The real arm's URDF; a seeded perturbation of the nominal if None.
        package_dirs: Parents of mesh package folders for ``urdf``.
        duration: Simulated time [s]; the reference trajectory's (5 s) if None. At least
            :data:`MIN_CONTROL_PERIODS` control periods, at most :data:`MAX_DURATION`.
        dt: Control period [s] (1 kHz).
        substeps: RK4 steps per control period; None: the plant's default (1 for the rigid
            plant, chosen from the friction's stiffness with effects).
        plant: ``pinocchio`` or ``mujoco`` (an independent engine for the real arm).
        effects: What the real arm has beyond its URDF: ``rigid`` (nothing, the report's
            setting), ``full`` (the arm's documented friction, armature, payload, saturation and
            lag; docs/plant.md) or a FILE.toml.
        kp, kd: PD gains per joint; Table 3's 1000 / 100 on every joint if None.
        seed: Seed of every random choice of the run (>= 0).
        active_points: GP active-set size m, in [1, :data:`MAX_ACTIVE_POINTS`].
        replay: Write replay.html.
        sensors: ``ideal`` or ``encoder`` (see :class:`~gp_ctc.sim.sensors.Sensors`); None:
            the scenario's default (``encoder`` for learning, ``ideal`` for ``fl-*``).
        residual: Folder of a saved residual model to correct the controller with (scenarios
            that take the ``residual`` option), or None.
        log: Write what the sensors reported during the run to this ``.csv`` or ``.npz``.
        options: Scenario-specific settings (documented by each scenario).
    """

    robot: str = "planar-2r"
    urdf: str | None = None
    real_urdf: str | None = None
    package_dirs: list[str] = field(default_factory=list)
    duration: float | None = None
    dt: float = 1e-3
    substeps: int | None = None
    plant: str = "pinocchio"
    effects: str = "rigid"
    kp: list[float] | None = None
    kd: list[float] | None = None
    seed: int = 0
    active_points: int = 50
    replay: bool = True
    sensors: str | None = None
    residual: str | None = None
    log: str | None = None
    options: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (isinstance(self.dt, numbers.Real) and math.isfinite(self.dt) and self.dt > 0) \
                or (self.substeps is not None and self.substeps < 1):
            raise InputError(f"need dt > 0 and substeps >= 1, got {self.dt}, {self.substeps}")
        if self.duration is not None:
            _check_duration(self.duration, self.dt)
        check_active_points(self.active_points)
        check_seed(self.seed)
        if self.plant not in ("pinocchio", "mujoco"):
            raise InputError(f"unknown plant '{self.plant}'; choose pinocchio or mujoco")
        if self.effects not in EFFECTS_NAMES and not str(self.effects).endswith(".toml"):
            raise InputError(f"--effects must be {', '.join(EFFECTS_NAMES)} or a FILE.toml, "
                             f"got '{self.effects}'")
        if self.sensors is not None and self.sensors not in SENSING:
            raise InputError(f"unknown sensors '{self.sensors}'; choose from {', '.join(SENSING)}")
        if self.log is not None and Path(self.log).suffix.lower() not in (".csv", ".npz"):
            raise InputError(f"--log {self.log}: a sensor log is a .csv or .npz file")
        if self.residual is not None and not (Path(self.residual) / "residual.json").is_file():
            raise InputError(f"--residual {self.residual}: no saved residual model there "
                             "(residual.json missing)")

    def resolved(self) -> RunConfig:
        """This config with every path absolute and resolved (urdf, real_urdf, package_dirs,
        residual, log and an effects FILE.toml), so what a run records names its files from any
        folder."""

        def absolute(path):
            return None if path is None else str(Path(path).expanduser().resolve())

        effects = self.effects if self.effects in EFFECTS_NAMES else absolute(self.effects)
        return dataclasses.replace(
            self, urdf=absolute(self.urdf), real_urdf=absolute(self.real_urdf),
            package_dirs=[absolute(p) for p in self.package_dirs],
            residual=absolute(self.residual), log=absolute(self.log), effects=effects)

    def plant_for(self, arms: ArmPair, real: bool = True) -> Plant:
        """A fresh plant of the real arm with this run's engine and effects, or (``real`` False)
        of the nominal arm, rigid: the nominal arm has no effects by definition."""
        if not real:
            return make_plant(arms.nominal, self.plant, "rigid", self.substeps)
        return make_plant(arms.real, self.plant, self.effects, self.substeps, arm=arms.name)

    def effects_for(self, arms: ArmPair) -> PlantEffects:
        """The real arm's effects, resolved to its joints."""
        return load_effects(self.effects, arms.name, arms.real).resolve(arms.real)

    def sensors_for(self, scenario: Scenario, arms: ArmPair, stream: int = 0) -> Sensors:
        """The sensors of a run of ``scenario``: this config's choice or the scenario's default.

        Encoder torque noise: :func:`~gp_ctc.sim.sensors.default_torque_noise` of the nominal
        arm over its training box. Each ``stream`` (one per simulated run) draws its own noise,
        seeded from ``seed`` and ``stream``.
        """
        kind = self.sensors or scenario.sensing
        if kind == "ideal":
            return Sensors()
        lo, hi = training_box(arms.nominal)
        seed = int(np.random.SeedSequence([self.seed, stream]).generate_state(1)[0])
        return Sensors("encoder", torque_noise=tuple(default_torque_noise(arms.nominal, lo, hi)),
                       seed=seed)

    def controller(self, model, residual=None,
                   gp_query: str = DEFAULT_GP_QUERY) -> ComputedTorque:
        """The computed-torque controller on ``model`` with this run's gains (a residual, if
        given, evaluated at the ``gp_query``, one of ``sim.control.GP_QUERIES``)."""
        kp_default, kd_default = default_gains(model.nv)
        kp = kp_default if self.kp is None else self.kp
        kd = kd_default if self.kd is None else self.kd
        return ComputedTorque(model, kp, kd, residual=residual, gp_query=gp_query)
