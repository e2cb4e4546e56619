"""Offline learning: fit the residual GPs on recorded data, then control with and without them."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..arms.pairs import ArmPair, training_box
from ..errors import InputError
from ..progress import Progress
from ..scenarios import RunConfig, Scenario, ScenarioResult, timed_simulation
from ..sim.logs import SensorLog
from ..sim.simulation import Rollout, simulate
from ..trajectory import Trajectory
from .calibration import calibrate
from .combined import CombinedResidual
from .dataset import ResidualData, random_training_trajectories, residual_dataset
from .diagnostics import held_out_log_check, leave_out_unhelpful
from .error_bound import bound_summary, rollout_error_bound
from .options import LearningOptions
from .residual import GPResidual
from .rigid_body_mean import prior_mean_named
from .targets import estimate_states, residual_data_from_logs, smooth_torques

__all__ = ["gp_block", "offline_result"]


def _datasets(scenario: Scenario, arms: ArmPair, config: RunConfig, opts: LearningOptions,
              extra: list[Trajectory], progress: Progress):
    """Training data (random trajectories + ``extra``), held-out test data (model-difference
    targets at the held-out motions' exact states), and, for data from logs, the held-out
    motions' logs made into residual data as the training logs are, and the target estimates'
    errors against the simulator's true states (else None, None)."""
    rng = np.random.default_rng(config.seed)
    lo, hi = training_box(arms.nominal)
    train = random_training_trajectories(rng, lo, hi, opts.n_trajectories, opts.crossing_time)
    test = random_training_trajectories(rng, lo, hi, opts.n_test_trajectories, opts.crossing_time)
    errors = held_logs = None
    if opts.training_data == "model":
        data = residual_dataset(arms.nominal, arms.real, train + extra, rng, opts.sample_dt,
                                relative_noise=opts.relative_noise, effects=config.effects_for(arms))
    else:
        progress(scenario.name, f"recording {len(train + extra) + len(test)} runs of the nominal "
                                f"controller ({len(test)} held out)")
        logs, errors = _record_logs(scenario, arms, config, opts, train + extra)
        data = residual_data_from_logs(arms.nominal, logs, _sample_every(opts, config),
                                       opts.half_window)
        # the held-out motions logged too, on sensor streams of their own (the training data
        # and everything drawn after them stay as they were)
        test_logs, _ = _record_logs(scenario, arms, config, opts, test, first_stream=len(logs) + 1)
        held_logs = residual_data_from_logs(arms.nominal, test_logs, _sample_every(opts, config),
                                            opts.half_window)
    held_out = residual_dataset(arms.nominal, arms.real, test, rng, 0.05, data.noise_std,
                                effects=config.effects_for(arms))
    return data, held_out, held_logs, errors


def _sample_every(opts: LearningOptions, config: RunConfig) -> int:
    every = int(round(opts.sample_dt / config.dt))
    if every < 1:
        raise InputError(f"sample_dt {opts.sample_dt} s is shorter than the control period {config.dt} s")
    return every


def _record_logs(scenario: Scenario, arms: ArmPair, config: RunConfig, opts: LearningOptions,
                 trajectories: list[Trajectory], first_stream: int = 1) -> tuple[list[SensorLog], dict]:
    """Run the nominal controller on the real plant along each motion, as a robot would, and
    keep what its sensors reported; run i draws its sensor noise from stream ``first_stream + i``.

    Also returns the RMS errors of the estimated q̇ [rad/s] and q̈ [rad/s²] against the
    simulator's truth: q̈ against the exact acceleration (``ddq_rms_error``, which includes the
    within-period variation no smoother follows) and against the exact acceleration through
    the same filter (``ddq_rms_error_filtered``: what the encoder's quantisation costs).
    """
    names, L = arms.nominal.joint_names, opts.half_window
    logs, sums, count = [], np.zeros((3, arms.nominal.nv)), 0
    for i, traj in enumerate(trajectories, start=first_stream):
        rollout = simulate(config.plant_for(arms), config.controller(arms.nominal), traj, dt=config.dt,
                           sensors=config.sensors_for(scenario, arms, i))
        log = SensorLog.from_rollout(rollout, names)
        logs.append(log)
        _, dq, ddq = estimate_states(log, L)
        inner = slice(L, len(log) - L)
        sums += [np.sum((dq - rollout.dq)[inner] ** 2, axis=0),
                 np.sum((ddq - rollout.ddq)[inner] ** 2, axis=0),
                 np.sum((ddq - smooth_torques(rollout.ddq, L))[inner] ** 2, axis=0)]
        count += dq[inner].shape[0]
    rms = np.sqrt(sums / count)
    errors = {"dq_rms_error": rms[0].tolist(), "ddq_rms_error": rms[1].tolist(),
              "ddq_rms_error_filtered": rms[2].tolist()}
    return logs, errors


def _coverage(residual: GPResidual | CombinedResidual, test: ResidualData) -> list[float]:
    """Per joint, the fraction of held-out true residuals inside the GP's mean ± 2 latent std
    (a calibrated posterior gives about 95 %)."""
    mean, std = residual.predict(test.q, test.dq, test.ddq)
    return np.mean(np.abs(test.y_clean - mean) <= 2.0 * std, axis=0).tolist()


def gp_block(residual: GPResidual | CombinedResidual, rollout: Rollout, n_train: int, selection: str,
             test: ResidualData | None, opts: LearningOptions) -> dict:
    """The ``gp`` block of metrics.json: sizes, fit time, test nMSE, mean std, hyperparameters."""
    return {
        "n_train": n_train,
        "n_active": residual.n_active_per_joint,
        "selection": selection,
        "fit_seconds": residual.fit_seconds,
        "test_nmse": residual.test_nmse(test) if test is not None else None,
        "test_coverage_2sigma": _coverage(residual, test) if test is not None else None,
        "mean_std": rollout.gp_std.mean(axis=0).tolist(),
        "feature": residual.feature,
        "objective": opts.objective,
        "options": dataclasses.asdict(opts),
        "params": [
            {k: np.asarray(v).tolist() for k, v in gp.params_.items()} for gp in residual.gps
        ],
    }


def offline_result(
    scenario: Scenario, arms: ArmPair, config: RunConfig, progress: Progress
) -> ScenarioResult:
    """Fit on offline data, then run the scenario's trajectory with and without the GP.

    The scenario declares the trajectory, whether the training data contain it
    (``include_test_trajectory``) and the active-set ``selection``.
    """
    sensors = config.sensors_for(scenario, arms)
    opts = LearningOptions.from_config(config).resolved(arms, sensors.kind)
    label, selection = scenario.name, scenario.selection
    trajectory = scenario.trajectory_for(arms.nominal, config.seed)
    extra = [trajectory] if scenario.include_test_trajectory else []
    progress(label, "generating residual data")
    data, test, held_logs, errors = _datasets(scenario, arms, config, opts, extra, progress)
    progress(label, f"fitting {arms.nominal.nv} GPs on {len(data)} samples, m = {config.active_points}")
    settings = {"selection": selection, "objective": opts.objective, "em_starts": opts.em_starts,
                "prior_mean": prior_mean_named(opts.prior_mean, arms.nominal), "seed": config.seed}
    if opts.residual_basis == "combined":
        residual = CombinedResidual(arms.nominal.nv, opts.feature, config.active_points,
                                    arms.nominal, **settings).fit(data)
    else:
        residual = GPResidual(arms.nominal.nv, opts.feature, config.active_points,
                              basis=opts.residual_basis, arm=arms.nominal, **settings).fit(data)
    progress(label, f"fitted in {residual.fit_seconds:.1f} s; simulating with and without the GP")
    check = None if held_logs is None else held_out_log_check(residual, held_logs)
    left_out = [] if check is None else leave_out_unhelpful(residual, check)
    fitted_coverage = _coverage(residual, test)  # the latent band as fitted, before calibration
    calibration = (calibrate(residual, held_logs) if held_logs is not None and opts.calibrate_std
                   else None)
    plant = config.plant_for(arms)
    baseline, _ = timed_simulation(plant, config.controller(arms.nominal), trajectory, config,
                                   sensors=sensors)
    controller = config.controller(arms.nominal, residual, opts.gp_query)
    rollout, seconds = timed_simulation(plant, controller, trajectory, config, sensors=sensors)
    bound = rollout_error_bound(arms.nominal, rollout, controller.kp, controller.kd)
    gp = gp_block(residual, rollout, len(data), selection, test, opts)
    gp["noise_std"] = np.asarray(data.noise_std).tolist()
    gp["target_estimation"] = errors
    gp["held_out_logs"] = check
    gp["left_out"] = left_out
    gp["calibration"] = calibration
    gp["test_coverage_2sigma_fitted"] = fitted_coverage
    gp["error_bound"] = bound_summary(rollout, bound)
    return ScenarioResult(rollout, seconds, baseline=baseline, gp=gp, error_bound=bound)
