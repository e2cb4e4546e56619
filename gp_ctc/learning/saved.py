"""Saved residual models: fitted from a robot's logs into a folder, and run with in a scenario."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..arms.pairs import ArmPair
from ..arms.robot import RobotModel
from ..errors import InputError
from ..files import run_folder
from ..progress import QUIET, Progress
from ..scenarios import RunConfig, Scenario, ScenarioResult, nominal_model_result, timed_simulation
from ..sim.logs import SensorLog
from .calibration import calibrate
from .dataset import ResidualData
from .error_bound import bound_summary, rollout_error_bound
from .options import DEFAULT_PRIOR_MEAN, LearningOptions
from .residual import GPResidual
from .rigid_body_mean import prior_mean_named
from .targets import residual_data_from_logs

__all__ = ["HELD_OUT_FRACTION", "fit_from_logs", "nominal_or_saved_result"]

HELD_OUT_FRACTION = 0.2
"""Share of the log samples held out (seeded, at random) for the fit's nMSE."""

_MIN_HELD_OUT = 2  # fewest held-out samples: an nMSE needs a variance to normalise by
_MIN_SAMPLES = 10  # fewest samples a fit accepts (at least 8 to train, 2 to hold out)


def fit_from_logs(
    nominal: RobotModel,
    log_paths: Sequence[str | os.PathLike],
    out_dir: str | os.PathLike,
    active_points: int = 50,
    seed: int = 0,
    progress: Progress = QUIET,
    prior_mean: str = DEFAULT_PRIOR_MEAN,
    calibration_logs: Sequence[str | os.PathLike] = (),
) -> dict:
    """Fit a residual model from sensor logs and save it to ``out_dir`` with ``fit.json``.

    Every log is checked first (nothing is fitted from a log that fails a check). q̇ and q̈
    are estimated from the logged positions (non-causal Savitzky–Golay), the targets formed
    against ``nominal``, a random ``HELD_OUT_FRACTION`` of the samples held out, and one GP
    per joint fitted with the arm's learning defaults, over ``prior_mean`` (one of
    :data:`~gp_ctc.learning.rigid_body_mean.PRIOR_MEANS`, as the offline scenarios). With
    ``calibration_logs`` (logs of other motions, none of them in ``log_paths``), the GPs' std is
    calibrated on them (:func:`~gp_ctc.learning.calibration.calibrate`: each log one motion,
    each motion's coverage checked with the factor from the others) and fit.json records it
    under ``calibration``; without them the std stays as fitted. The folder is
    written whole or not at all (:func:`gp_ctc.files.run_folder`: a temporary sibling renamed
    into place, under the folder's lock, taken before the fit; a folder that holds something
    other than a saved model is refused, the leftovers of a killed fit are removed).

    Returns:
        The contents of fit.json: samples used, torque noise estimate, held-out nMSE per joint.
    """
    mean = prior_mean_named(prior_mean, nominal)  # refused before anything is read
    paths = [Path(p) for p in log_paths]
    if not paths:
        raise InputError("give at least one log file")
    logs = [SensorLog.load(p, nominal.joint_names) for p in paths]
    held_paths = [Path(p) for p in calibration_logs]
    for path in held_paths:
        if any(path.resolve() == p.resolve() for p in paths):
            raise InputError(f"{path}: a calibration log must not be a training log as well")
    held_logs = [SensorLog.load(p, nominal.joint_names) for p in held_paths]
    opts = LearningOptions().resolved(nominal, "encoder")
    dt = logs[0].dt
    for path, log in zip(paths + held_paths, logs + held_logs, strict=True):
        if abs(log.dt - dt) > 1e-3 * dt:
            raise InputError(f"{path}: sampled every {log.dt:.6g} s, {paths[0]} every {dt:.6g} s")
    every = max(1, int(round(opts.sample_dt / dt)))
    data = residual_data_from_logs(nominal, logs, every, opts.half_window)
    needed = max(2 * active_points, _MIN_SAMPLES)
    if len(data) < needed:
        raise InputError(f"the logs give {len(data)} samples; fitting m = {active_points} active "
                         f"points needs at least {needed} (log more, or lower --active-points)")
    with run_folder(Path(out_dir), _is_model_folder) as (tmp, _):  # refused before the fit
        train, held_out = _split(data, np.random.default_rng(seed))
        progress("fit", f"fitting {nominal.nv} GPs on {len(train)} samples, m = {active_points}")
        residual = GPResidual(nominal.nv, opts.feature, active_points, objective=opts.objective,
                              em_starts=opts.em_starts, seed=seed, prior_mean=mean).fit(train)
        calibration = None
        if held_logs:
            progress("fit", f"calibrating the std on {len(held_logs)} held-out logs")
            held = residual_data_from_logs(nominal, held_logs, every, opts.half_window)
            calibration = {"logs": [str(p.resolve()) for p in held_paths],
                           **calibrate(residual, held)}
        report = {
            "arm": nominal.name,
            "joint_names": nominal.joint_names,
            "logs": [str(p.resolve()) for p in paths],
            "sample_period": dt * every,
            "samples_used": len(data),
            "n_train": len(train),
            "n_held_out": len(held_out),
            "noise_std": np.asarray(data.noise_std).tolist(),
            "held_out_nmse": residual.test_nmse(held_out),
            "active_points": active_points,
            "seed": seed,
            "feature": opts.feature,
            "prior_mean": prior_mean,
            "fit_seconds": residual.fit_seconds,
            "calibration": calibration,
        }
        residual.save(tmp)
        (tmp / "fit.json").write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")
    return report


def _split(data: ResidualData, rng: np.random.Generator) -> tuple[ResidualData, ResidualData]:
    """A seeded random split: round(HELD_OUT_FRACTION n) samples held out, at least two."""
    n = len(data)
    held = np.zeros(n, dtype=bool)
    held[rng.permutation(n)[:max(_MIN_HELD_OUT, int(round(HELD_OUT_FRACTION * n)))]] = True

    def take(mask):
        return ResidualData(data.q[mask], data.dq[mask], data.ddq[mask], data.y[mask],
                            data.y_clean[mask], data.noise_std)
    return take(~held), take(held)


def _is_model_folder(folder: Path) -> bool:
    """Whether ``folder`` holds a model written by :func:`fit_from_logs`."""
    return (folder / "fit.json").is_file()


def nominal_or_saved_result(
    scenario: Scenario, arms: ArmPair, config: RunConfig, progress: Progress
) -> ScenarioResult:
    """The scenario's run under the nominal model; with ``config.residual`` (a saved model's
    folder) also corrected by that model, the nominal-only run kept as the baseline."""
    if config.residual is None:
        return nominal_model_result(scenario, arms, config, progress)
    folder = Path(config.residual)
    residual = GPResidual.load(folder, model=arms.nominal)
    if residual.nv != arms.nominal.nv:
        raise InputError(f"{folder}: a model of {residual.nv} joints, the arm has {arms.nominal.nv}")
    baseline = nominal_model_result(scenario, arms, config, progress)
    traj = scenario.trajectory_for(arms.nominal, config.seed)
    plant = config.plant_for(arms, real=scenario.plant == "real")
    progress(scenario.name, f"simulating with the saved residual model {folder}")
    controller = config.controller(arms.nominal, residual, LearningOptions.from_config(config).gp_query)
    rollout, seconds = timed_simulation(plant, controller, traj, config,
                                        sensors=config.sensors_for(scenario, arms))
    bound = rollout_error_bound(arms.nominal, rollout, controller.kp, controller.kd)
    gp = {"n_train": None, "n_active": residual.n_active_per_joint, "selection": "saved",
          "fit_seconds": 0.0, "test_nmse": None, "mean_std": rollout.gp_std.mean(axis=0).tolist(),
          "feature": residual.feature, "residual": str(folder.resolve()),
          "error_bound": bound_summary(rollout, bound)}
    return ScenarioResult(rollout, seconds, baseline=baseline.rollout, gp=gp, error_bound=bound)
