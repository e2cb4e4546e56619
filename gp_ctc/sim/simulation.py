"""Closed-loop simulation: a controller at a fixed rate with zero-order hold, the plant by RK4."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ..arms.robot import RobotModel
from ..errors import InputError, NumericalError
from ..files import atomic_output
from ..trajectory import Trajectory
from .estimation import DEFAULT_JERK_PSD, KalmanStateEstimator
from .plant import Plant, as_plant
from .sensors import Measurement, Sensors

__all__ = ["DivergenceError", "Rollout", "simulate", "tracking_metrics"]

ROLLOUT_FORMAT = 1
_OPTIONAL = ("gp_std", "gp_mean", "q_meas", "tau_meas", "dq_est")
_CHECK_EVERY = 100  # steps between divergence checks
_BLOW_UP = 1e6  # |q| or |q̇| beyond this counts as divergence


class DivergenceError(NumericalError):
    """The simulated state became non-finite or blew up."""


@dataclass
class Rollout:
    """One closed-loop run, sampled at the control instants t_k = k·dt, k = 0..N.

    Attributes:
        t: Times [s], shape (N+1,).
        q, dq, ddq: True positions [rad], velocities [rad/s], accelerations [rad/s^2] (the
            plant's acceleration under the held torque at t_k), each (N+1, nv).
        u: Applied torques [N m], (N+1, nv); the last one is computed but not applied.
        q_des, dq_des, ddq_des: Desired motion, each (N+1, nv).
        step_ns: Time of the robot computer's work inside each control period [ns], shape
            (N+1,): state estimation, control (GP prediction included) and the ``on_step``
            hook (learning); not the simulation of the sensors (noise, quantisation) or of
            the plant.
        gp_std: Std of the learned residual torque at each step [N m], (N+1, nv), or None
            (recorded after the step; for a residual that does not learn during the run,
            predicted in one batch at the end).
        gp_mean: Mean of the learned residual torque added at each step [N m], or None.
        q_meas: Encoder positions the sensors reported [rad], (N+1, nv), or None (ideal
            sensing: the true q).
        tau_meas: Torques the sensors reported [N m], (N+1, nv), or None (ideal: u).
        dq_est: Velocity estimate the controller used [rad/s], (N+1, nv), or None (ideal: dq).
        meta: Free-form description (robot, scenario, ...), JSON-serialisable.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    u: np.ndarray
    q_des: np.ndarray
    dq_des: np.ndarray
    ddq_des: np.ndarray
    step_ns: np.ndarray
    gp_std: np.ndarray | None = None
    gp_mean: np.ndarray | None = None
    q_meas: np.ndarray | None = None
    tau_meas: np.ndarray | None = None
    dq_est: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    @property
    def error(self) -> np.ndarray:
        """Tracking error e = q_des − q [rad], shape (N+1, nv)."""
        return self.q_des - self.q

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return float(self.t[1] - self.t[0]) if self.t.shape[0] > 1 else 0.0

    def save(self, path: str | os.PathLike) -> Path:
        """Write the rollout to a compressed ``.npz`` (atomically, no pickle)."""
        path = Path(path)
        arrays = {
            f.name: getattr(self, f.name)
            for f in fields(self)
            if f.name != "meta" and getattr(self, f.name) is not None
        }
        arrays["meta_json"] = np.array(json.dumps(self.meta))
        arrays["format_version"] = np.array(ROLLOUT_FORMAT)
        with atomic_output(path) as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Rollout:
        """Read a rollout written by :meth:`save`; every field is checked (shapes, finiteness,
        format version) and an error names the file and the field
        (:func:`~gp_ctc.sim.rollout_file.load_rollout`)."""
        from .rollout_file import load_rollout

        return load_rollout(path)


def simulate(
    plant: RobotModel | Plant,
    controller: Callable[..., np.ndarray],
    trajectory: Trajectory,
    duration: float | None = None,
    dt: float = 1e-3,
    substeps: int = 1,
    q0: np.ndarray | None = None,
    dq0: np.ndarray | None = None,
    on_step: Callable[[int, Measurement], None] | None = None,
    sensors: Sensors | None = None,
    jerk_psd: float = DEFAULT_JERK_PSD,
) -> Rollout:
    """Run a controller on a plant in closed loop.

    At each control instant t_k the controller reads the state and the desired motion and
    returns a torque, held constant (zero-order hold) while the plant is advanced over
    [t_k, t_k + dt] (a bare RobotModel: ``substeps`` fixed RK4 steps of ABA, see
    :class:`~gp_ctc.sim.plant.RigidBodyPlant`).

    Args:
        plant: The arm that moves ("real" model): a :class:`~gp_ctc.sim.plant.Plant`, or a
            RobotModel for its rigid-body dynamics.
        controller: ``controller(q, dq, q_des, dq_des, ddq_des) -> u``, arrays of shape (nv,);
            if it has a ``residual``, its ``last_mean`` and ``last_std`` are recorded.
        trajectory: Desired motion; held at its end after its duration.
        duration: Simulated time [s]; the trajectory's duration if None.
        dt: Control period [s].
        substeps: RK4 steps per control period of a bare RobotModel (a Plant has its own).
        q0, dq0: Initial state; the trajectory's start (at rest) if None.
        on_step: Called as ``on_step(k, measurement)`` after each control step with what the
            sensors reported (a :class:`~gp_ctc.sim.sensors.Measurement`; e.g. to learn online);
            None for nothing. Its time counts in the step time.
        sensors: What the robot measures; None or ``ideal``: the controller sees the true
            state. ``encoder``: the controller sees a Kalman estimate (q̂, q̂̇) from the
            quantised positions (:class:`~gp_ctc.sim.estimation.KalmanStateEstimator`).
        jerk_psd: The Kalman filter's jerk spectral density [rad²/s⁵] (encoder sensing).

    Returns:
        The Rollout, N + 1 = round(duration / dt) + 1 samples including both ends.

    Raises:
        DivergenceError: when the state becomes non-finite or blows up, naming the step.
    """
    duration = trajectory.duration if duration is None else float(duration)
    if not (dt > 0 and duration > 0 and substeps >= 1):
        raise InputError(f"need dt > 0, duration > 0, substeps >= 1; got {dt}, {duration}, {substeps}")
    if trajectory.nv != plant.nv:
        raise InputError(f"trajectory has {trajectory.nv} joints, plant '{plant.name}' {plant.nv}")
    n = int(round(duration / dt))
    t = np.arange(n + 1) * dt
    q_des, dq_des, ddq_des = trajectory.sample(t)
    nv = plant.nv
    Q, DQ, DDQ, U = (np.empty((n + 1, nv)) for _ in range(4))
    step_ns = np.empty(n + 1, dtype=np.int64)
    residual = getattr(controller, "residual", None)
    learned = residual is not None
    std, mean = (np.zeros((n + 1, nv)), np.zeros((n + 1, nv))) if learned else (None, None)
    # a residual nothing changes during the run gets its stds in one batch at the end
    batch_std = learned and on_step is None and hasattr(residual, "predict") and hasattr(
        controller, "last_query")
    queries = np.zeros((3, n + 1, nv)) if batch_std else None
    q = q_des[0].copy() if q0 is None else np.array(q0, dtype=np.float64)
    v = np.zeros(nv) if dq0 is None else np.array(dq0, dtype=np.float64)
    plant = as_plant(plant, substeps)
    plant.reset(q, v)
    sensors = sensors or Sensors()
    reader = sensors.reader()
    estimator = None
    if not sensors.ideal:
        estimator = KalmanStateEstimator(nv, dt, sensors.position_std(), jerk_psd)
        estimator.reset(q, v)
        Z, TAU, DQ_EST = (np.empty((n + 1, nv)) for _ in range(3))
    clock = time.perf_counter_ns
    for k in range(n + 1):
        Q[k], DQ[k] = q, v
        if estimator is None:
            t0 = clock()
            q_seen, v_seen = q, v
        else:
            Z[k] = z = reader.positions(q)  # the simulated encoders: not the robot's work
            t0 = clock()
            q_seen, v_seen = estimator.update(z)
            DQ_EST[k] = v_seen
        u = controller(q_seen, v_seen, q_des[k], dq_des[k], ddq_des[k])
        step = clock() - t0
        U[k] = u
        if learned:
            mean[k] = controller.last_mean  # type: ignore[attr-defined]
            if batch_std:
                queries[:, k] = controller.last_query  # type: ignore[attr-defined]
            else:
                std[k] = controller.last_std  # type: ignore[attr-defined]
        a = plant.step(u, dt) if k < n else plant.acceleration(u)
        DDQ[k] = a
        if estimator is not None:
            TAU[k] = tau = reader.torques(plant.applied_torque)  # the simulated torque sensors
            t1 = clock()
            if on_step is not None:
                on_step(k, Measurement(t[k], z, tau))
        else:
            t1 = clock()
            if on_step is not None:
                on_step(k, Measurement(t[k], q, plant.applied_torque, v, a))
        step_ns[k] = step + clock() - t1
        if k == n:
            break
        q, v = plant.q, plant.dq
        if k % _CHECK_EVERY == 0 or k == n - 1:
            _check_finite(q, v, k, t, Q[: k + 1], DQ[: k + 1])
    if batch_std:
        std = residual.predict(*queries)[1]
    sensed = {} if estimator is None else {"q_meas": Z, "tau_meas": TAU, "dq_est": DQ_EST}
    return Rollout(t, Q, DQ, DDQ, U, q_des, dq_des, ddq_des, step_ns, std, mean, **sensed,
                   meta={"dt": dt, **sensors.settings()})


def _check_finite(q, v, k: int, t: np.ndarray, past_q: np.ndarray, past_dq: np.ndarray) -> None:
    """Raise DivergenceError naming the first bad step if the state is non-finite or huge."""
    if not (np.isfinite(q).all() and np.isfinite(v).all()):
        bad = "non-finite"
    elif max(np.abs(q).max(), np.abs(v).max()) > _BLOW_UP:
        bad = "blown-up"
    else:
        return
    ok = np.isfinite(past_q).all(1) & np.isfinite(past_dq).all(1)
    ok &= (np.abs(past_q).max(1) <= _BLOW_UP) & (np.abs(past_dq).max(1) <= _BLOW_UP)
    if not ok.all():
        k = int(np.argmin(ok)) - 1
        q, v = past_q[k + 1], past_dq[k + 1]
    raise DivergenceError(
        f"simulation diverged: {bad} state after control step {k} (t = {t[k]:.3f} s); "
        f"q = {q}, dq = {v}"
    )


def tracking_metrics(rollout: Rollout) -> dict[str, list[float]]:
    """RMS, max and final absolute tracking error per joint [rad] over the whole run."""
    e = rollout.error
    return {
        "rms_error": np.sqrt(np.mean(e**2, axis=0)).tolist(),
        "max_error": np.abs(e).max(axis=0).tolist(),
        "final_error": np.abs(e[-1]).tolist(),
    }
