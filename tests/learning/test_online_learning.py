"""Online learning off the control thread: staggered joint schedules, spread per-joint updates,
the re-optimisation report of gp-online (gp_ctc/learning/online.py, residual.py)."""

from __future__ import annotations

import multiprocessing

import numpy as np
import pytest

from gp_ctc.arms.pairs import load_arm_pair
from gp_ctc.errors import InputError
from gp_ctc.gp import OnlineOptions
from gp_ctc.gp import worker as wk
from gp_ctc.learning.online import SPREAD_PERIODS, _OnlineLearner
from gp_ctc.learning.options import LearningOptions, residual_prior
from gp_ctc.learning.residual import GPResidual
from gp_ctc.scenarios import RunConfig, run_scenario
from gp_ctc.sim.sensors import Measurement

__all__: list[str] = []


@pytest.fixture(scope="module")
def arms():
    return load_arm_pair()


@pytest.fixture
def no_worker_left():
    """Stop the shared worker after the test and check that no process is left."""
    yield
    wk.shutdown_worker()
    assert multiprocessing.active_children() == []


def _residual(arms, mode: str, every: int = 40, **kw) -> GPResidual:
    params, bounds = residual_prior(arms, "periodic", LearningOptions())
    return GPResidual(2, "periodic", 20, params=params, param_bounds=bounds, objective="dtc",
                      window=100, reoptimize_every=every, novelty_threshold=0.1,
                      reoptimize=mode, reoptimize_delay=6, **kw)


def _samples(n: int, seed: int = 0):
    """Smooth joint motions and a residual torque that depends on them, (n, 2) each."""
    t = np.arange(n) * 0.005
    rng = np.random.default_rng(seed)
    q = np.column_stack([np.sin(1.3 * t), 0.7 * np.cos(0.9 * t)]) + 0.01 * rng.standard_normal((n, 2))
    dq = np.gradient(q, t, axis=0)
    ddq = np.gradient(dq, t, axis=0)
    y = np.column_stack([0.3 * np.sin(q[:, 0]) + 0.05 * ddq[:, 1], 0.2 * np.cos(q[:, 1]) * dq[:, 0]])
    return q, dq, ddq, y


def test_joint_schedules_are_staggered_off_the_control_thread(arms):
    """Background / deferred: joint j's periodic work is offset by j * every // nv updates;
    inline keeps the joints together (its results are unchanged); a given offset is kept."""
    assert [g.online.schedule_offset for g in _residual(arms, "background", 200).gps] == [0, 100]
    assert [g.online.schedule_offset for g in _residual(arms, "deferred", 50).gps] == [0, 25]
    assert [g.online.schedule_offset for g in _residual(arms, "inline", 200).gps] == [0, 0]
    given = _residual(arms, "deferred", 200, online=OnlineOptions(schedule_offset=7))
    assert [g.online.schedule_offset for g in given.gps] == [7, 7]


def test_updates_spread_over_joints_and_stages_give_the_same_models(arms):
    """A sample learned joint by joint and stage by stage (as the spread learner does) leaves
    the GPs of update() (up to the rounding of refactorisations in chunks); before every joint
    has data the correction is zero."""
    q, dq, ddq, y = _samples(260)
    whole, spread = _residual(arms, "deferred"), _residual(arms, "deferred")
    for i in range(len(y)):
        n_whole = whole.update(q[i], dq[i], ddq[i], y[i])
        n_spread = spread.update(q[i], dq[i], ddq[i], y[i], joints=[0], finish=False)
        if i == 0:  # joint 1 has not seen anything yet
            assert np.array_equal(spread.predict_step(q[i], dq[i], ddq[i])[0], np.zeros(2))
        while spread.update_pending(0):
            n_spread += spread.finish_update([0], stages=1)
        n_spread += spread.update(q[i], dq[i], ddq[i], y[i], joints=[1], finish=False)
        n_spread += spread.finish_update([1])
        assert n_spread == n_whole and not spread.update_pending(1)
        for a, b in zip(whole.predict_step(q[i], dq[i], ddq[i]),
                        spread.predict_step(q[i], dq[i], ddq[i]), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    summary = spread.reoptimization_summary()
    assert summary["mode"] == "deferred" and summary["count"] == 12 and summary["failed"] == 0
    assert summary["late"] == [[0] * 6, [0] * 6] and summary["seconds_max"] > 0


class _CountingResidual:
    """Wraps a GPResidual and records which (joint, stage) work each call does."""

    def __init__(self, residual: GPResidual) -> None:
        self.residual, self.calls = residual, []

    def update(self, q, dq, ddq, y, joints=None, finish=True):
        self.calls.append(("update", tuple(range(2)) if joints is None else tuple(joints), finish))
        return self.residual.update(q, dq, ddq, y, joints, finish)

    def learning_sample(self, q, dq, ddq, y):
        return self.residual.learning_sample(q, dq, ddq, y)

    def update_joint(self, joint, x, target, finish=True):
        self.calls.append(("update", (joint,), finish))
        return self.residual.update_joint(joint, x, target, finish)

    def finish_update(self, joints=None, stages=None):
        self.calls.append(("finish", tuple(joints), stages))
        return self.residual.finish_update(joints, stages)

    def update_pending(self, joint):
        return self.residual.update_pending(joint)


@pytest.mark.parametrize("spread", ["joints", "stages"])
def test_the_spread_learner_bounds_the_work_per_step_and_learns_the_same(arms, spread):
    """Spread, each control step does ⌈backlog / (SPREAD_PERIODS · every)⌉ work items (a joint's
    update, or one stage of it). Here (random targets, a small budget) nearly every sample is
    inserted and another point deleted, ~7 stages per update: ~14 items every five steps,
    done two to four per step, never all in one; the backlog settles (it does not grow) near
    SPREAD_PERIODS samples' work, where ⌈backlog / horizon⌉ items a step meet the demand, within
    SPREAD_PERIODS + 2 samples (with the sample coming and the one being formed); and the GPs
    equal, up
    to rounding, those of the learner that does everything in the sample's step (the same
    updates in the same order, only later)."""
    opts = LearningOptions()
    n = 400
    q, dq, ddq, y = _samples(n, 1)
    tau = y + np.array([arms.nominal.inverse_dynamics(q[i], dq[i], ddq[i]) for i in range(n)])
    plain_res, spread_res = _residual(arms, "deferred"), _residual(arms, "deferred")
    counting = _CountingResidual(spread_res)
    plain = _OnlineLearner(arms, plain_res, opts, 0, 1e-3)
    spreading = _OnlineLearner(arms, counting, opts, 0, 1e-3, spread=spread)
    plain.noise[:] = spreading.noise[:] = 0.0  # the same samples for both
    longest, busy_steps, queued = 0, 0, []
    for k in range(n):
        m = Measurement(k * 1e-3, q[k], tau[k], dq[k], ddq[k])
        before = len(counting.calls)
        plain(k, m)
        spreading(k, m)
        done = len(counting.calls) - before
        assert done <= (1 if spread == "joints" else 4)
        busy_steps += done == 4
        longest = max(longest, len(spreading._queue))
        queued.append(len(spreading._queue))
    spreading.flush()
    assert longest <= 2 * (SPREAD_PERIODS + 2)  # two joints' updates per sample
    settled = np.mean(queued[n // 4 : n // 2])  # it does not grow: within a sample's updates
    assert np.mean(queued[3 * n // 4 :]) <= settled + 2
    staged = [c for c in counting.calls if c[0] == "finish"]
    assert (len(staged) > 0) == (spread == "stages")  # insertions and deletions in stages
    assert spreading.updates == plain.updates == 80 and spreading.inserted == plain.inserted > 0
    assert spreading.items == len(counting.calls)
    assert busy_steps < 0.2 * n
    for a, b in zip(plain_res.predict_step(q[-1], dq[-1], ddq[-1]),
                    spread_res.predict_step(q[-1], dq[-1], ddq[-1]), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


def test_gp_online_reports_its_re_optimisations(tmp_path, no_worker_left):
    """gp-online's metrics hold the re-optimisation mode, counts, job times and lateness; the
    deferred mode is reproducible."""
    options = {"online_reoptimize": "deferred", "online_reoptimize_every": 30}
    config = RunConfig(duration=1.0, replay=False, options=options)
    first = run_scenario("gp-online", config, tmp_path / "a")
    again = run_scenario("gp-online", config, tmp_path / "b")
    block = first["gp"]["online"]["reoptimize"]
    assert block["mode"] == "deferred" and block["delay"] == 50
    assert block["count"] + block["cancelled"] == block["submitted"] > 0 and block["failed"] == 0
    assert all(late == 0 for joint in block["late"] for late in joint)
    assert block["seconds_median"] > 0
    assert first["tracking"] == again["tracking"]


def test_gp_online_in_the_background(tmp_path, no_worker_left):
    """The background mode runs its jobs in the worker and accounts for every one of them."""
    options = {"online_reoptimize_every": 30}
    metrics = run_scenario("gp-online", RunConfig(duration=1.0, replay=False, options=options),
                           tmp_path)
    block = metrics["gp"]["online"]["reoptimize"]
    assert block["mode"] == "background" and block["submitted"] > 0
    assert block["count"] + block["failed"] + block["cancelled"] == block["submitted"]
    assert block["pending"] == 0  # what was left was cancelled at the end
    assert np.isfinite(metrics["tracking"]["rms_error"]).all()


@pytest.mark.parametrize(("options", "match"), [
    ({"online_spread": "all"}, "unknown online_spread 'all'"),
    ({"online_reoptimize": "thread"}, "reoptimize must be one of"),
])
def test_bad_online_options_are_input_errors(tmp_path, options, match):
    with pytest.raises(InputError, match=match):
        run_scenario("gp-online", RunConfig(duration=0.2, replay=False, options=options), tmp_path)
