"""The scenario registry (scenarios as data) and the one driver that runs any of them.

Each :class:`Scenario` declares what it needs and accepts: its kind, its trajectory, its plant,
its active-set selection, whether it fits offline, which run options it takes and which runs
``gp-ctc reproduce`` makes of it. ``gp-ctc list``, ``gp-ctc run``, the scripts in ``scripts/``
and ``reproduce`` all read :data:`SCENARIOS`; there is no second list.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .arms.pairs import ArmPair, load_arm_pair, reference_trajectory, training_box, unseen_trajectory
from .errors import InputError
from .files import run_folder, write_text_atomic
from .progress import QUIET, Progress
from .report.plots import plot_tracking
from .run_config import (
    MAX_ACTIVE_POINTS,
    MAX_DURATION,
    MIN_CONTROL_PERIODS,
    RunConfig,
    check_active_points,
    check_seed,
)
from .sim.logs import SensorLog
from .sim.sensors import SENSING
from .sim.simulation import Rollout, simulate, tracking_metrics
from .trajectory import Trajectory, random_trajectory

__all__ = [
    "MAX_ACTIVE_POINTS",
    "MAX_DURATION",
    "MIN_CONTROL_PERIODS",
    "SCENARIOS",
    "RunConfig",
    "Scenario",
    "ScenarioResult",
    "check_active_points",
    "check_seed",
    "get_scenario",
    "is_run_folder",
    "run_scenario",
    "timed_simulation",
    "write_json",
]

@dataclass
class ScenarioResult:
    """What a scenario hands to the driver.

    Attributes:
        rollout: The run to report.
        sim_seconds: Wall time of the closed-loop simulation alone [s].
        baseline: The same trajectory under the nominal model alone (GP scenarios).
        gp: The ``gp`` block of metrics.json, or None.
        error_bound: The posterior's bound on |q_d − q| along the run [rad], (N+1, nv), or None
            (drawn in tracking.png; its summary is in ``gp``).
    """

    rollout: Rollout
    sim_seconds: float
    baseline: Rollout | None = None
    gp: dict | None = None
    error_bound: np.ndarray | None = None


KINDS = ("nominal", "offline", "online")
TRAJECTORIES = ("reference", "unseen", "random")
RANDOM_SEGMENTS = 10
"""Segments of a ``random`` scenario motion (5-10 s on the 2R at its training speed)."""


@dataclass(frozen=True)
class Scenario:
    """A named experiment, as data.

    Attributes:
        name: Command-line name, e.g. ``gp-offline-known``.
        description: One line for ``gp-ctc list`` and the report page.
        kind: ``nominal`` (the nominal model alone), ``offline`` (GPs fitted on recorded data
            before the run) or ``online`` (GPs learning during the run).
        runner: ``module:function`` of the run function,
            ``fn(scenario, arms, config, progress) -> ScenarioResult``; imported when run.
        trajectory: ``reference`` (Table 3 on the 2R, see ``arms.reference_trajectory``),
            ``unseen`` (a motion no training set contains, ``arms.unseen_trajectory``) or
            ``random`` (a seeded random motion through the training box at the arm's training
            speed, e.g. to log data for ``gp-ctc fit``).
        plant: ``real`` (the perturbed arm) or ``nominal`` (no mismatch).
        selection: Active-set selection of the GPs (``max_error``, ``random``), or None.
        include_test_trajectory: Offline: the training data contain the trajectory run.
        options: Run options beyond the common ones it accepts (``prior_mean``).
        sensing: Default sensors, ``encoder`` (what a robot measures) or ``ideal``.
        reproduce: Active-set sizes ``gp-ctc reproduce`` runs it at; ``(None,)``: once, no GP.
    """

    name: str
    description: str
    kind: str
    runner: str
    trajectory: str = "reference"
    plant: str = "real"
    selection: str | None = None
    include_test_trajectory: bool = False
    options: tuple[str, ...] = ()
    sensing: str = "encoder"
    reproduce: tuple[int | None, ...] = (None,)

    def __post_init__(self) -> None:
        if self.kind not in KINDS or self.trajectory not in TRAJECTORIES:
            raise InputError(f"scenario '{self.name}': kind must be one of {KINDS} and trajectory "
                             f"one of {TRAJECTORIES}, got {self.kind!r}, {self.trajectory!r}")
        if self.plant not in ("real", "nominal") or self.sensing not in SENSING:
            raise InputError(f"scenario '{self.name}': plant must be 'real' or 'nominal' and "
                             f"sensing one of {SENSING}")

    @property
    def uses_gp(self) -> bool:
        """Whether the controller carries a learned residual (and the run reports a baseline)."""
        return self.kind != "nominal"

    @property
    def fits_offline(self) -> bool:
        """Whether the GPs are fitted on recorded data before the run."""
        return self.kind == "offline"

    def trajectory_for(self, arm, seed: int = 0) -> Trajectory:
        """The trajectory this scenario runs on ``arm`` (a :class:`~gp_ctc.arms.robot.RobotModel`);
        ``seed`` draws the ``random`` one."""
        if self.trajectory == "reference":
            return reference_trajectory(arm)
        if self.trajectory == "unseen":
            return unseen_trajectory(arm)
        lo, hi = training_box(arm)
        crossing = arm.source.learning.crossing_time if arm.source is not None else 2.5
        rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
        return random_trajectory(rng, lo, hi, n_segments=RANDOM_SEGMENTS, segment_duration=(0.5, 0.5),
                                 velocity_scale=1.0, speed=(hi - lo) / crossing)

    def run(self, arms: ArmPair, config: RunConfig, progress: Progress) -> ScenarioResult:
        """Run the experiment on ``arms`` (no files written; see :func:`run_scenario`)."""
        module, _, function = self.runner.partition(":")
        return getattr(importlib.import_module(module), function)(self, arms, config, progress)


_NOMINAL = "gp_ctc.learning.saved:nominal_or_saved_result"
_OFFLINE = "gp_ctc.learning.offline:offline_result"
_GP_SIZES = (10, 50)

SCENARIOS: dict[str, Scenario] = {s.name: s for s in (
    Scenario("fl-ideal", "Computed torque with the nominal model on the nominal plant (no mismatch)",
             "nominal", _NOMINAL, plant="nominal", sensing="ideal", options=("residual",)),
    Scenario("fl-mismatch", "Computed torque with the nominal model on the real (perturbed) plant",
             "nominal", _NOMINAL, sensing="ideal", options=("residual",)),
    Scenario("fl-random", "Computed torque with the nominal model on the real plant along a seeded "
             "random motion (e.g. to log data for gp-ctc fit)", "nominal", _NOMINAL,
             trajectory="random", sensing="encoder", options=("residual",), reproduce=()),
    Scenario("gp-offline-known", "GP trained offline on data containing the reference trajectory",
             "offline", _OFFLINE, selection="max_error", include_test_trajectory=True,
             options=("prior_mean",), reproduce=_GP_SIZES),
    Scenario("gp-offline-unknown", "GP trained offline on data without the (unseen) test trajectory",
             "offline", _OFFLINE, trajectory="unseen", selection="max_error",
             options=("prior_mean",), reproduce=_GP_SIZES),
    Scenario("gp-offline-random", "As gp-offline-known, with a random active set of the same size",
             "offline", _OFFLINE, selection="random", include_test_trajectory=True,
             options=("prior_mean",), reproduce=_GP_SIZES),
    Scenario("gp-online", "GP learnt online from measured torques and motion, starting with no data",
             "online", "gp_ctc.learning.online:online_result", selection="max_error",
             reproduce=_GP_SIZES),
)}
"""Every scenario, by name, in the order ``gp-ctc list`` and ``reproduce`` show them."""


def get_scenario(name: str) -> Scenario:
    """The registered scenario ``name``; an :class:`InputError` lists the known ones."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise InputError(f"unknown scenario '{name}'; known: {', '.join(SCENARIOS)}") from None


def timed_simulation(plant, controller, trajectory: Trajectory, config: RunConfig, **kw):
    """simulate() with this run's rate and duration (``kw``: sensors, on_step, ...); returns
    (rollout, wall seconds)."""
    start = time.perf_counter()
    rollout = simulate(plant, controller, trajectory, duration=config.duration, dt=config.dt,
                       substeps=config.substeps or 1, **kw)
    return rollout, time.perf_counter() - start


def nominal_model_result(
    scenario: Scenario, arms: ArmPair, config: RunConfig, progress: Progress
) -> ScenarioResult:
    """The scenario's trajectory under the nominal model alone, on the scenario's plant."""
    traj = scenario.trajectory_for(arms.nominal, config.seed)
    plant = config.plant_for(arms, real=scenario.plant == "real")
    progress(scenario.name, f"simulating {traj.duration:.1f} s on the {scenario.plant} {arms.name}")
    rollout, seconds = timed_simulation(plant, config.controller(arms.nominal), traj, config,
                                        sensors=config.sensors_for(scenario, arms))
    return ScenarioResult(rollout, seconds)


def write_json(path: str | os.PathLike, payload: dict) -> Path:
    """Write JSON whole or not at all (temporary file, then rename)."""
    return write_text_atomic(path, json.dumps(payload, indent=2, allow_nan=False) + "\n")


def _metrics(name: str, config: RunConfig, arms: ArmPair, result: ScenarioResult, wall: float):
    rollout = result.rollout
    ctl = config.controller(arms.nominal)
    step_us = rollout.step_ns / 1e3
    sim_time = float(rollout.t[-1])
    metrics = {
        "scenario": name,
        "config": {
            **dataclasses.asdict(config),
            "robot_name": arms.name,
            "nv": arms.nominal.nv,
            "kp": ctl.kp.tolist(),
            "kd": ctl.kd.tolist(),
            "duration": sim_time,
            "real_urdf": str(arms.real_urdf),
            "perturbation": arms.perturbation,
            **config.plant_for(arms, real=get_scenario(name).plant == "real").settings,
            **config.sensors_for(get_scenario(name), arms).settings(),
        },
        "tracking": tracking_metrics(rollout),
        "gp": result.gp,
        "timing": {
            "wall_seconds": wall,
            "sim_seconds": result.sim_seconds,
            "step_us_median": float(np.median(step_us)),
            "step_us_p99": float(np.percentile(step_us, 99)),
            "step_us_max": float(step_us.max()),
            "realtime_factor": sim_time / result.sim_seconds,
        },
    }
    if rollout.dq_est is not None:
        metrics["estimation"] = {  # the controller's Kalman velocity estimate against the truth
            "dq_rms_error": np.sqrt(np.mean((rollout.dq_est - rollout.dq) ** 2, axis=0)).tolist(),
            "q_rms_error": np.sqrt(np.mean((rollout.q_meas - rollout.q) ** 2, axis=0)).tolist(),
        }
    if result.baseline is not None:
        base = tracking_metrics(result.baseline)["rms_error"]
        metrics["baseline"] = {"rms_error": base}
        rms = metrics["tracking"]["rms_error"]
        metrics["improvement"] = [b / max(r, 1e-300) for b, r in zip(base, rms, strict=True)]
    return metrics


def is_run_folder(folder: str | os.PathLike) -> bool:
    """Whether ``folder`` holds a finished gp_ctc run: a metrics.json naming its scenario and
    config (what a run writes last). Only such a folder, or an empty one, is replaced by a run."""
    try:
        metrics = json.loads((Path(folder) / "metrics.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(metrics, dict) and "scenario" in metrics and "config" in metrics


def _check_inputs_outside(config: RunConfig, out: Path) -> None:
    """An :class:`InputError` if an input file of the run lies inside ``out``, which the run
    replaces as a whole (the input would vanish, or the record would name a removed file)."""
    inputs = [("--urdf", config.urdf), ("--real-urdf", config.real_urdf),
              ("--residual", config.residual), *(("--package-dir", p) for p in config.package_dirs)]
    for flag, path in inputs:
        if path is not None and Path(path).is_relative_to(out):
            raise InputError(f"{flag} {path} is inside --out {out}, which the run replaces as a "
                             "whole; move it out or give another --out")


def _relocated(path: str | os.PathLike, tmp: Path, out: Path) -> str:
    """``path`` with a leading ``tmp`` (the folder being written) replaced by ``out`` (where the
    folder will be once complete)."""
    path = Path(path)
    return str(out / path.relative_to(tmp)) if path.is_relative_to(tmp) else str(path)


def run_scenario(
    name: str,
    config: RunConfig,
    out_dir: str | os.PathLike,
    progress: Progress = QUIET,
) -> dict:
    """Run a registered scenario and write metrics.json, tracking.png, rollout.npz, replay.html.

    The folder is written whole (see :func:`gp_ctc.files.run_folder`): into a temporary sibling
    renamed to ``out_dir`` once complete, replacing a previous run as a whole, under a lock that
    refuses a second run into the same folder. ``out_dir`` must be absent, empty or a previous
    run (:func:`is_run_folder`). Every path recorded (metrics.json's config, the rollout's
    meta) is absolute and names the final folder, not the temporary one.

    Returns:
        The metrics dictionary written to ``out_dir/metrics.json``.

    Raises:
        InputError: bad config, an ``out_dir`` that is a file, read-only, locked by another run
            or holding something else than a gp_ctc run.
    """
    scenario = get_scenario(name)
    if config.residual is not None and "residual" not in scenario.options:
        raise InputError(f"scenario '{name}' learns its own residual model; a saved one "
                         "(residual) applies to " + ", ".join(
                             n for n, s in SCENARIOS.items() if "residual" in s.options))
    config = config.resolved()
    start = time.perf_counter()
    with run_folder(out_dir, is_run_folder) as (tmp, out):
        _check_inputs_outside(config, out)
        arms = load_arm_pair(config.robot, config.urdf, config.real_urdf,
                             tuple(config.package_dirs), config.seed, tmp)
        result = scenario.run(arms, config, progress)
        rollout = result.rollout
        if config.log is not None:  # a log asked for inside the run folder goes with it
            log = Path(config.log)
            log = tmp / log.relative_to(out) if log.is_relative_to(out) else log
            SensorLog.from_rollout(rollout, arms.nominal.joint_names).save(log)
        real_urdf = _relocated(arms.real_urdf, tmp, out)
        source = arms.real.source.to_dict()
        source.update(urdf=_relocated(source["urdf"], tmp, out),
                      package_dirs=[_relocated(p, tmp, out) for p in source["package_dirs"]])
        rollout.meta.update({  # `gp-ctc replay` reloads the arm from "arm_source"
            "scenario": name,
            "robot": arms.name,
            "real_urdf": real_urdf,
            "arm_source": source,
        })
        rollout.save(tmp / "rollout.npz")
        plot_tracking(rollout, tmp / "tracking.png", f"{name} · {arms.name}", result.baseline,
                      arms.nominal.joint_names, result.error_bound)
        if config.replay:
            from .report.replay import export_rollout_replay

            progress(name, "exporting replay.html")
            export_rollout_replay(arms.real, rollout, tmp / "replay.html",
                                  title=f"{name} · {arms.name}")
        recorded = dataclasses.replace(arms, real_urdf=Path(real_urdf))
        metrics = _metrics(name, config, recorded, result, time.perf_counter() - start)
        write_json(tmp / "metrics.json", metrics)
    progress(name, f"done: RMS error {np.round(metrics['tracking']['rms_error'], 6).tolist()} rad")
    return metrics
