"""Online learning: the residual GPs learn from measurements while the controller runs."""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import math
from collections import deque
from collections.abc import Iterator

import numpy as np
from threadpoolctl import threadpool_limits

from ..arms.pairs import ArmPair
from ..errors import InputError
from ..gp import UPDATE_STAGES, start_worker
from ..progress import Progress
from ..scenarios import RunConfig, Scenario, ScenarioResult, timed_simulation
from ..sim.estimation import FixedLagSmoother
from ..sim.sensors import Measurement
from ..sim.simulation import Rollout, tracking_metrics
from .error_bound import bound_summary, rollout_error_bound
from .offline import gp_block
from .options import LearningOptions, residual_prior
from .residual import GPResidual

__all__ = ["SPREADS", "SPREAD_PERIODS", "online_result"]

SPREADS = ("off", "joints", "stages")
"""Values of ``LearningOptions.online_spread``."""

SPREAD_PERIODS = 4
"""Spread learning work: the backlog is cleared over this many sampling periods
(``online_update_every`` steps each). One work item per step is then enough until the backlog
exceeds 4 × 5 = 20 items (a refactorisation's stages with the next samples queued behind it),
and a backlog that outgrows the horizon still gets ever more items per step, so it stays
bounded (docs/gp-notes.md, round 6)."""


class _OnlineLearner:
    """Simulator hook: learns from the measurements every few control steps.

    With ideal sensing (the report's setting) a sample is the exact state plus Gaussian noise
    (``q_noise``, ``dq_noise``, ``ddq_noise``). With encoder sensing the positions and torques go
    through a fixed-lag Savitzky–Golay smoother: the target for step k − L is formed at step k.

    With ``spread`` (``joints`` or ``stages``) the learning work is a queue of items, one
    joint's whole GP update (``joints``) or one stage of it (``stages``: the window update with
    the active-set decision, and when they occur an insertion, a deletion, a re-optimisation's
    submission, a refactorisation in chunks; ``SparseGP.update``). Each control step does
    ⌈backlog / (SPREAD_PERIODS · online_update_every)⌉ items, the backlog counting the updates
    not yet started at the mean number of items an update has taken so far: the work of one
    sample is spread over the steps after it, and an occasional long update (a
    refactorisation) spills over into the next periods instead of stalling one step. The step
    that forms a sample (smoothing, the nominal RNEA, the features) does only the work left
    from earlier samples: its own updates start at the next step. The order of the work, and so
    the models, depend only on the step count, never on the clock. The GPs end up the same (up
    to rounding); each joint learns a sample a few steps later.
    """

    def __init__(self, arms: ArmPair, residual: GPResidual, opts: LearningOptions, seed: int,
                 dt: float, spread: str = "off"):
        self.nominal, self.residual, self.opts = arms.nominal, residual, opts
        self.rng = np.random.default_rng(seed)
        self.noise = np.array([opts.q_noise, opts.dq_noise, opts.ddq_noise])
        self.smoother = FixedLagSmoother(arms.nominal.nv, dt, opts.online_half_window)
        self.updates = self.inserted = 0
        self.spread, self.staged = spread != "off", spread == "stages"
        self._queue: deque[tuple[int, tuple]] = deque()  # (joint, (x, target)) not started
        self._current: int | None = None  # the joint whose staged update is under way
        self.items = self.most_items = 0  # work items done; the most in one step
        self.step_items: list[int] = []  # work items (updates when not spread) per step
        self._started = 0  # updates started

    def __call__(self, k: int, m: Measurement) -> None:
        sample = self._sample(k, m)
        if sample is not None:
            q, dq, ddq, tau = sample
            y = tau - self.nominal.inverse_dynamics_step(q, dq, ddq)  # what the robot measures
            self.updates += 1
            if not self.spread:
                self.inserted += self.residual.update(q, dq, ddq, y)
                self.step_items.append(1)
                return
            x, targets = self.residual.learning_sample(q, dq, ddq, y)
            new_items = [(j, (x, targets[j])) for j in range(len(y))]
        else:
            new_items = None
        items = 0
        if self.spread:  # the work of earlier samples: this step's own starts at the next step
            items = -(-self._backlog() // (SPREAD_PERIODS * self.opts.online_update_every))
            for _ in range(items):
                self._do_item()
            self.most_items = max(self.most_items, items)
            if new_items is not None:
                self._queue.extend(new_items)
        self.step_items.append(items)

    def _sample(self, k: int, m: Measurement) -> tuple | None:
        """The (q, q̇, q̈, τ) to learn from at step k, if any."""
        every = self.opts.online_update_every
        if m.ddq is None:  # encoder sensing: the smoothed sample of step k - L
            return self.smoother.push(m.q, m.tau, estimate=(k - self.smoother.lag) % every == 0)
        if k % every:
            return None
        nq, ndq, nddq = self.noise[:, None] * self.rng.standard_normal((3, m.q.shape[0]))
        return m.q + nq, m.dq + ndq, m.ddq + nddq, m.tau

    def _backlog(self) -> int:
        """The work items left: the updates not started at the mean number of items an update
        has taken so far (at least ``UPDATE_STAGES``), plus one for the update under way."""
        per_update = 1.0
        if self.staged and self._started:
            per_update = max(UPDATE_STAGES, self.items / self._started)
        return math.ceil(len(self._queue) * per_update) + (self._current is not None)

    def _do_item(self) -> None:
        """One work item: the next stage of the update under way, or the next update."""
        residual, joint = self.residual, self._current
        self.items += joint is not None or bool(self._queue)
        if joint is not None:
            self.inserted += residual.finish_update([joint], stages=1)
            if not residual.update_pending(joint):
                self._current = None
        elif self._queue:
            joint, sample = self._queue.popleft()
            self._started += 1
            self.inserted += residual.update_joint(joint, *sample, finish=not self.staged)
            if self.staged and residual.update_pending(joint):
                self._current = joint

    def flush(self) -> None:
        """Do all the work left now."""
        while self._queue or self._current is not None:
            self._do_item()


def online_result(
    scenario: Scenario, arms: ArmPair, config: RunConfig, progress: Progress
) -> ScenarioResult:
    """Start with no data and learn while running the scenario's trajectory (several passes)."""
    sensors = config.sensors_for(scenario, arms)
    asked = LearningOptions.from_config(config)  # no prior mean unless one is asked for (refused)
    opts = dataclasses.replace(asked, prior_mean=asked.prior_mean or "zero").resolved(arms, sensors.kind)
    if opts.prior_mean != "zero":
        raise InputError(f"{scenario.name} learns from no data: the {opts.prior_mean} prior mean needs "
                         "an offline fit; use it with the gp-offline-* scenarios")
    if opts.residual_basis != "torque":
        raise InputError(f"{scenario.name}: the {opts.residual_basis} basis is for offline fits "
                         "(the online GPs' physically scaled hyperparameters are torques)")
    traj = scenario.trajectory_for(arms.nominal, config.seed)
    params, bounds = residual_prior(arms, opts.feature, opts)
    residual = GPResidual(
        arms.nominal.nv, opts.feature, config.active_points, objective=opts.objective,
        params=params, param_bounds=bounds, seed=config.seed, window=opts.online_window,
        reoptimize_every=opts.online_reoptimize_every, novelty_threshold=opts.online_novelty,
        reoptimize=opts.online_reoptimize, reoptimize_delay=opts.online_reoptimize_delay,
    )
    spread = opts.online_spread or ("off" if opts.online_reoptimize == "inline" else "stages")
    if spread not in SPREADS:
        raise InputError(f"unknown online_spread '{spread}'; choose from {SPREADS}")
    learner = _OnlineLearner(arms, residual, opts, config.seed, config.dt, spread)
    residual.start_online()
    if opts.online_reoptimize == "background" and opts.online_reoptimize_every:
        start_worker()  # before the loop: starting the worker process takes ~1 s
    controller = config.controller(arms.nominal, residual, opts.gp_query)
    passes, seconds, learning = [], 0.0, []
    for p in range(opts.online_passes):
        progress(scenario.name, f"pass {p + 1}/{opts.online_passes}, learning online")
        learner.smoother = FixedLagSmoother(arms.nominal.nv, config.dt, opts.online_half_window)
        plant = config.plant_for(arms)
        with _bounded_steps():
            rollout, dt = timed_simulation(plant, controller, traj, config, on_step=learner,
                                           sensors=config.sensors_for(scenario, arms, p))
        learner.flush()
        learning.append(np.array(learner.step_items) > 0)
        learner.step_items = []
        passes.append(rollout)
        seconds += dt
    for gp in residual.gps:  # a result still pending is of no use after the run
        gp.cancel_reoptimization()
    baseline, _ = timed_simulation(config.plant_for(arms), config.controller(arms.nominal), traj, config,
                                   sensors=sensors)
    rollout = _concatenate(passes)
    gp = gp_block(residual, rollout, learner.updates, "max_error", None, opts)
    gp["online"] = {
        "updates": learner.updates,
        "insertions": learner.inserted,
        "spread": spread,
        "work_items": learner.items,
        "most_items_per_step": learner.most_items,
        "step_us_p99_by_learning": _p99_by_learning(rollout.step_ns, np.concatenate(learning)),
        "rms_error_per_pass": [tracking_metrics(r)["rms_error"] for r in passes],
        "reoptimize": residual.reoptimization_summary(),
    }
    # each pass starts on the motion at rest: its bound starts from zero error
    bound = np.concatenate([rollout_error_bound(arms.nominal, r, controller.kp, controller.kd)
                            for r in passes])
    gp["error_bound"] = bound_summary(rollout, bound)
    base = baseline if opts.online_passes == 1 else _concatenate([baseline] * opts.online_passes)
    return ScenarioResult(rollout, seconds, baseline=base, gp=gp, error_bound=bound)


def _p99_by_learning(step_ns: np.ndarray, learning: np.ndarray) -> dict:
    """p99 step time [µs] of the steps that did learning work and of those that did not."""
    out = {}
    for key, mask in (("with", learning), ("without", ~learning)):
        steps = step_ns[mask] / 1e3
        out[key] = {"steps": int(mask.sum()), "p99": float(np.percentile(steps, 99)) if len(steps) else None}
    return out


@contextlib.contextmanager
def _bounded_steps() -> Iterator[None]:
    """The control loop's process settings: no cyclic garbage collection and one BLAS thread.

    The loop makes no reference cycles (a collection after a 5 s run finds none), while a
    collection of the whole process's objects inside a step took 50–90 ms (a young one
    ~1 ms); a multi-threaded BLAS product on a loaded machine waits for its second thread
    (a refactorisation took 5–9 ms instead of 0.3 ms). Both only affect timing.
    """
    gc.collect()
    enabled = gc.isenabled()
    gc.disable()
    try:
        with threadpool_limits(limits=1, user_api="blas"):
            yield
    finally:
        if enabled:
            gc.enable()


def _concatenate(rollouts: list[Rollout]) -> Rollout:
    """Passes one after another on a continuous clock."""
    if len(rollouts) == 1:
        return rollouts[0]
    fields = [f.name for f in dataclasses.fields(Rollout) if f.name not in ("t", "meta")]
    dt = rollouts[0].dt
    t = np.arange(sum(r.t.shape[0] for r in rollouts)) * dt
    parts = {f: None if getattr(rollouts[0], f) is None else
             np.concatenate([getattr(r, f) for r in rollouts]) for f in fields}
    return Rollout(t=t, **parts, meta=dict(rollouts[0].meta, passes=len(rollouts)))
