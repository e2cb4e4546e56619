"""Re-optimisation off the calling thread: deferred and background results against the same
parameters applied by hand, the worker process's life, failures, staged updates."""

from __future__ import annotations

import multiprocessing
import os
import signal
import subprocess
import sys
import textwrap
import time
import warnings

import numpy as np
import pytest
from gp_reference import smooth_data

from gp_ctc.errors import InputError, NumericalError
from gp_ctc.gp import UPDATE_STAGES, OnlineOptions, SparseGP, hyper
from gp_ctc.gp import background as bg
from gp_ctc.gp import worker as wk

__all__: list[str] = []

D = 3
P = {"lengthscales": np.full(D, 1.5), "signal_var": 1.0, "noise_var": 0.05}
BOUNDS = {"lengthscales": (0.3, 6.0), "signal_var": (0.05, 10.0), "noise_var": (1e-3, 0.5)}
EVERY, DELAY, N = 40, 7, 130  # re-optimisations fall due at updates 40, 80, 120


def _model(mode: str = "inline", every: int = EVERY, **online) -> SparseGP:
    opts = OnlineOptions(window=60, reoptimize_every=every, reoptimize=mode,
                         reoptimize_delay=DELAY, novelty_threshold=0.1, refactor_every=25,
                         **online)
    return SparseGP(n_active=12, params=P, param_bounds=BOUNDS, online=opts,
                    objective="dtc", seed=0)


@pytest.fixture(scope="module")
def data():
    X, y = smooth_data(N + 20, D, 7)
    return X, y, X[N:]


@pytest.fixture
def fresh_worker():
    """A worker of this test's own, stopped afterwards."""
    wk.shutdown_worker()
    yield
    wk.shutdown_worker()


_REAL_JOB = bg.reoptimize_job


def _failing_job(job):  # importable by the worker: jobs are pickled by reference
    raise NumericalError("injected failure")


def _slow_job(job):
    time.sleep(2.0)
    return _REAL_JOB(job)


def _run(gp: SparseGP, X, y, Xs, wait: bool = False) -> list[np.ndarray]:
    """Predictions at Xs after each update."""
    out = []
    for x, t in zip(X[:N], y[:N], strict=True):
        if wait:
            assert gp.wait_reoptimization(timeout=60)
        gp.update(x, t)
        out.append(np.concatenate(gp.predict(Xs, return_std=True)))
    return out


def test_deferred_equals_the_same_parameters_applied_by_hand(data):
    """Deferred: the job starts from the state at update 40 and its result is swapped in at
    update 47, exactly what a model without re-optimisation gets from set_params there."""
    X, y, Xs = data
    deferred = _model("deferred")
    by_hand = _model(every=0)
    hand_params = []
    for n, (x, t) in enumerate(zip(X[:N], y[:N], strict=True), start=1):
        deferred.update(x, t)
        by_hand.update(x, t)
        if n % EVERY == 0:  # the job: a pure function of the window, active set and params
            Xw, yw = by_hand.window_
            params, _ = hyper.optimize_params(Xw, yw, by_hand.active_X_, by_hand.params_, "dtc",
                                              deferred.fitting.maxiter,
                                              hyper.user_log_bounds(BOUNDS, D))
            hand_params.append(params)
        if n > EVERY and n % EVERY == DELAY:
            by_hand.set_params(hand_params[-1])
        for a, b in zip(deferred.predict(Xs, return_std=True), by_hand.predict(Xs, return_std=True),
                        strict=True):
            np.testing.assert_array_equal(a, b)
        if EVERY < n < EVERY + DELAY:  # the old parameters until the result is applied
            np.testing.assert_array_equal(deferred.params_["lengthscales"], P["lengthscales"])
    stats = deferred.reoptimizations_
    assert (stats.submitted, stats.applied, stats.failed, stats.late) == (3, 3, 0, [0, 0, 0])
    assert not np.array_equal(deferred.params_["lengthscales"], P["lengthscales"])


def test_deferred_with_no_delay_is_inline(data):
    """A delay of 0 applies the result in the update that is due: the inline results."""
    X, y, Xs = data
    inline = _run(_model("inline"), X, y, Xs)
    gp = _model("deferred")
    gp.online = OnlineOptions(**{**gp.online.__dict__, "reoptimize_delay": 0})
    gp._reset()
    for a, b in zip(inline, _run(gp, X, y, Xs), strict=True):
        np.testing.assert_array_equal(a, b)


def test_background_on_time_equals_deferred_and_never_optimises_here(data, monkeypatch):
    """With the worker waited for, background gives the deferred results bit for bit, and the
    optimiser never runs in this process."""
    X, y, Xs = data
    expected = _run(_model("deferred"), X, y, Xs)

    def not_here(*args, **kwargs):
        raise AssertionError("the optimiser ran in the control process")

    monkeypatch.setattr(hyper, "optimize_params", not_here)
    gp = _model("background")
    got = _run(gp, X, y, Xs, wait=True)
    for a, b in zip(expected, got, strict=True):
        np.testing.assert_array_equal(a, b)
    stats = gp.reoptimizations_
    assert (stats.submitted, stats.applied, stats.failed, stats.late) == (3, 3, 0, [0, 0, 0])
    assert len(stats.seconds) == 3 and all(s > 0 for s in stats.seconds)


def test_background_applies_a_late_result_at_the_first_update_after_it_is_done(
        data, monkeypatch, fresh_worker):
    """A result not ready when due (the job sleeps 2 s: far longer than these updates) is
    applied by the first update after the worker is done, and reported that late."""
    X, y, _ = data
    monkeypatch.setattr(bg, "reoptimize_job", _slow_job)
    gp = _model("background")
    wk.start_worker()
    late = 5
    for n, (x, t) in enumerate(zip(X[:N], y[:N], strict=True), start=1):
        if n == EVERY + DELAY + late:
            assert gp.reoptimizations_.applied == 0 and gp.reoptimization_pending
            assert gp.wait_reoptimization(timeout=60)
        gp.update(x, t)
        if n == EVERY + DELAY + late:
            break
    stats = gp.reoptimizations_
    assert (stats.applied, stats.late) == (1, [late])


def test_a_failing_job_keeps_the_parameters_and_is_counted(data, monkeypatch, fresh_worker):
    """A job that raises (here a NumericalError inside it, in this process and in the worker)
    leaves the hyperparameters; the loop goes on, the failure is counted, warned once."""
    X, y, Xs = data
    monkeypatch.setattr(bg, "reoptimize_job", _failing_job)
    for mode, wait in (("deferred", False), ("background", True)):
        gp = _model(mode)
        with pytest.warns(RuntimeWarning, match="re-optimisation failed") as caught:
            out = _run(gp, X, y, Xs, wait=wait)
        assert len([w for w in caught if "re-optimisation" in str(w.message)]) == 1
        stats = gp.reoptimizations_
        assert (stats.submitted, stats.applied, stats.failed) == (3, 0, 3), mode
        assert "NumericalError: injected failure" in stats.errors[-1]
        np.testing.assert_array_equal(gp.params_["lengthscales"], P["lengthscales"])
        assert np.all(np.isfinite(out[-1]))


def test_a_dead_worker_fails_its_job_and_a_new_one_takes_over(data, monkeypatch, fresh_worker):
    """Killing the worker while it runs a job costs that re-optimisation (counted), not the
    loop; the next one gets a new worker."""
    X, y, _ = data
    monkeypatch.setattr(bg, "reoptimize_job", _slow_job)
    gp = _model("background")
    for n, (x, t) in enumerate(zip(X[:N], y[:N], strict=True), start=1):
        if n == EVERY + 1:  # the first job sleeps in the worker
            worker = wk.shared_worker()
            os.kill(worker.process.pid, signal.SIGKILL)
            worker.process.join(10)
            monkeypatch.setattr(bg, "reoptimize_job", _REAL_JOB)
        elif n > EVERY + 1:
            gp.wait_reoptimization(timeout=60)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            gp.update(x, t)
    stats = gp.reoptimizations_
    assert (stats.submitted, stats.failed, stats.applied) == (3, 1, 2), stats
    assert "stopped" in stats.errors[0]
    assert wk.shared_worker() is not worker


def test_the_worker_is_shut_down_and_leaves_no_process(fresh_worker):
    """start_worker starts one process; shutdown_worker stops and reaps it."""
    pid = wk.start_worker()
    os.kill(pid, 0)  # alive
    assert [p.pid for p in multiprocessing.active_children()] == [pid]
    wk.shutdown_worker()
    assert multiprocessing.active_children() == []
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_a_script_exiting_with_work_pending_leaves_no_process(tmp_path):
    """At exit the worker is stopped: a script that never shuts it down leaves nothing behind
    (and, without a __main__ guard, is not run again by the worker)."""
    script = tmp_path / "loop.py"
    script.write_text(textwrap.dedent("""
        import numpy as np
        from gp_ctc.gp import OnlineOptions, SparseGP
        from gp_ctc.gp.worker import shared_worker
        gp = SparseGP(n_active=5, params=dict(lengthscales=np.ones(2), signal_var=1.0,
                                              noise_var=0.1),
                      online=OnlineOptions(reoptimize_every=5, reoptimize="background"))
        rng = np.random.default_rng(0)
        for x in rng.uniform(-1, 1, (12, 2)):
            gp.update(x, float(np.sin(x[0])))
        print("worker", shared_worker().process.pid, flush=True)
    """))
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = [line for line in proc.stdout.splitlines() if line.startswith("worker")]
    assert len(lines) == 1, proc.stdout  # printed once: the worker did not re-run the script
    pid = int(lines[0].split()[1])
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and os.path.exists(f"/proc/{pid}"):
        time.sleep(0.05)
    assert not os.path.exists(f"/proc/{pid}")


def test_staged_updates_give_the_same_model(data):
    """update(finish=False) plus finish_update one stage at a time ends in the model update()
    makes (window evictions, insertions, deletions, refactorisations in chunks and deferred
    re-optimisations included), up to rounding; in between the model predicts finite values.
    An unfinished update is finished by the next update() or by state()."""
    X, y, Xs = data
    whole, staged = _model("deferred"), _model("deferred")
    inserted, stage_counts = [], []
    for n, (x, t) in enumerate(zip(X[:N], y[:N], strict=True), start=1):
        inserted.append(whole.update(x, t))
        if n % 4:
            got, stages = staged.update(x, t, finish=False), 1
            while staged.update_pending_:
                assert np.all(np.isfinite(staged.predict(Xs, return_std=True)[1]))
                got = staged.finish_update(stages=1) or got
                stages += 1
            assert got == inserted[-1]
            stage_counts.append(stages)
        elif n % 8:
            staged.update(x, t, finish=False)  # the next update finishes it
            continue
        else:
            staged.update(x, t, finish=False)
            staged.state()
        np.testing.assert_allclose(whole.predict(Xs), staged.predict(Xs), rtol=1e-9, atol=1e-12)
    assert staged.finish_update() is False and not staged.update_pending_  # nothing left
    assert sum(inserted) > 5 and len(whole.active_) == whole.n_active  # deletions happened
    np.testing.assert_array_equal(whole.active_, staged.active_)
    assert whole.reoptimizations_.applied == staged.reoptimizations_.applied == 3
    assert min(stage_counts) == UPDATE_STAGES  # an ordinary update
    assert max(stage_counts) >= UPDATE_STAGES + 3  # a staged refactorisation: > 2 chunks more


def test_schedule_offset_moves_the_periodic_work(data):
    """Re-optimisations fall due at n % every == offset % every."""
    X, y, _ = data
    gp = _model("deferred", every=50, schedule_offset=17)
    for x, t in zip(X[:N], y[:N], strict=True):
        gp.update(x, t)
    assert gp.reoptimizations_.submitted == 3  # updates 17, 67, 117


def test_inline_mode_reports_its_re_optimisations(data):
    """Inline runs count and time theirs too (applied at once, never late)."""
    X, y, Xs = data
    gp = _model("inline")
    _run(gp, X, y, Xs)
    stats = gp.reoptimizations_
    assert (stats.mode, stats.submitted, stats.applied, stats.late) == ("inline", 3, 3, [0] * 3)
    assert not gp.reoptimization_pending


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"reoptimize": "thread"}, "reoptimize must be one of"),
    ({"reoptimize_delay": -1}, "reoptimize_delay >= 0"),
    ({"schedule_offset": -2}, "schedule_offset >= 0"),
])
def test_bad_reoptimize_options_are_input_errors(kwargs, match):
    with pytest.raises(InputError, match=f"OnlineOptions: {match}"):
        OnlineOptions(**kwargs)


def test_the_mode_is_saved_and_older_files_get_the_default(data, tmp_path):
    """The new settings round-trip through a model file; a file without them loads inline."""
    X, y, Xs = data
    gp = _model("deferred", schedule_offset=3)
    for x, t in zip(X[:50], y[:50], strict=True):
        gp.update(x, t)
    gp.save(tmp_path / "m.npz")
    back = SparseGP.load(tmp_path / "m.npz")
    assert (back.online.reoptimize, back.online.reoptimize_delay, back.online.schedule_offset) \
        == ("deferred", DELAY, 3)
    np.testing.assert_array_equal(back.predict(Xs), gp.predict(Xs))
    arrays = {k: v for k, v in np.load(tmp_path / "m.npz").items()
              if k not in ("cfg/reoptimize", "cfg/reoptimize_delay", "cfg/schedule_offset")}
    np.savez(tmp_path / "old.npz", **arrays)
    assert SparseGP.load(tmp_path / "old.npz").online.reoptimize == "inline"
