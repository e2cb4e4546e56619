"""fit_from_logs: MODEL_DIR with the saved residual and fit.json, written whole or not at all."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from gp_ctc.errors import InputError
from gp_ctc.learning.residual import GPResidual
from gp_ctc.learning.saved import HELD_OUT_FRACTION, fit_from_logs
from gp_ctc.sim.logs import SensorLog

DT = 1e-3
L, EVERY = 25, 20  # the 2R's learning defaults: half window 25 samples, one sample in 20 at 1 kHz
SIGMA = np.array([0.1, 0.02])  # torque noise of the synthetic logs [N m]
M = 15


def _motion(seed: int, n: int):
    """A seeded sum-of-sines motion of the 2R through its box, (t, q, q̇, q̈) at 1 kHz."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    a = rng.uniform(0.3, 0.8, size=(3, 2))
    w = 2 * np.pi * rng.uniform(0.2, 0.8, size=(3, 2))
    ph = rng.uniform(0, 2 * np.pi, size=(3, 2))
    arg = w[None] * t[:, None, None] + ph[None]
    q = np.array([2.0, 0.0]) + np.sum(a * np.sin(arg), axis=1)
    dq = np.sum(a * w * np.cos(arg), axis=1)
    ddq = -np.sum(a * w**2 * np.sin(arg), axis=1)
    return t, q, dq, ddq


def _write_log(path, seed, n, real, nominal):
    t, q, dq, ddq = _motion(seed, n)
    noise = np.random.default_rng(seed + 100).normal(size=q.shape) * SIGMA
    tau = real.inverse_dynamics_batch(q, dq, ddq) + noise
    return SensorLog(t, q, tau, nominal.joint_names).save(path)


@pytest.fixture(scope="module")
def logs(tmp_path_factory, nominal_2r, real_2r):
    folder = tmp_path_factory.mktemp("logs")
    return [_write_log(folder / "a.csv", 1, 6000, real_2r, nominal_2r),
            _write_log(folder / "b.npz", 2, 6000, real_2r, nominal_2r)]


@pytest.fixture(scope="module")
def fitted(logs, nominal_2r, tmp_path_factory):
    out = tmp_path_factory.mktemp("fit") / "model"
    return out, fit_from_logs(nominal_2r, logs, out, active_points=M, seed=3)


def _true_residual(real, nominal, q, dq, ddq):
    return real.inverse_dynamics_batch(q, dq, ddq) - nominal.inverse_dynamics_batch(q, dq, ddq)


def test_model_dir_holds_the_residual_and_fit_json(fitted, logs, nominal_2r):
    """MODEL_DIR holds residual.json, gp_<j>.npz per joint and fit.json with the samples used
    (range(L, N − L, 20) per log), the torque noise estimate and the held-out nMSE per joint."""
    out, report = fitted
    assert sorted(p.name for p in out.iterdir()) == ["fit.json", "gp_0.npz", "gp_1.npz", "residual.json"]
    saved = json.loads((out / "fit.json").read_text())
    assert saved == json.loads(json.dumps(report))
    per_log = len(range(L, 6000 - L, EVERY))
    assert saved["samples_used"] == 2 * per_log == saved["n_train"] + saved["n_held_out"]
    assert saved["n_held_out"] == round(HELD_OUT_FRACTION * saved["samples_used"])
    assert saved["sample_period"] == pytest.approx(EVERY * DT)
    assert saved["joint_names"] == nominal_2r.joint_names
    assert saved["logs"] == [str(p.resolve()) for p in logs]
    assert saved["active_points"] == M and saved["seed"] == 3
    assert np.allclose(saved["noise_std"], SIGMA, rtol=0.1)
    assert len(saved["held_out_nmse"]) == 2 and all(0 < e < 0.05 for e in saved["held_out_nmse"])


def test_saved_model_predicts_the_model_difference_on_new_motions(fitted, nominal_2r, real_2r):
    """The saved model, loaded, predicts ID_real − ID_nominal (closed-form models) on states of
    an unseen motion of the same kind with nMSE < 0.1 per joint."""
    out, _ = fitted
    model = GPResidual.load(out, model=nominal_2r)
    assert model.nv == 2 and all(1 <= m <= M for m in model.n_active_per_joint)
    _, q, dq, ddq = _motion(7, 4000)
    # keep the states inside the training motions' range, where a GP can be asked to predict
    mean, _ = model.predict(q[::10], dq[::10], ddq[::10])
    true = _true_residual(real_2r, nominal_2r, q[::10], dq[::10], ddq[::10])
    nmse = np.mean((mean - true) ** 2, axis=0) / np.var(true, axis=0)
    assert np.all(nmse < 0.1), nmse


def test_model_dir_has_the_usual_permissions(fitted):
    """MODEL_DIR gets the usual folder permissions (0777 less the umask), not a temporary
    folder's private 0700, and no temporary sibling is left next to it."""
    out, _ = fitted
    mask = os.umask(0)
    os.umask(mask)
    assert out.stat().st_mode & 0o777 == 0o777 & ~mask
    assert sorted(p.name for p in out.parent.iterdir()) == ["model"]


def test_a_bad_log_fits_nothing_and_writes_nothing(logs, nominal_2r, tmp_path):
    """One log that fails a check: InputError naming it and its row; no MODEL_DIR appears, and
    an existing one is left as it was."""
    lines = logs[0].read_text().splitlines()
    fields = lines[300].split(",")
    fields[2] = "nan"  # q_joint2 on row 301 (line 1 is the header)
    lines[300] = ",".join(fields)
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    out = tmp_path / "model"
    with pytest.raises(InputError, match=rf"{bad}: row 301: column 'q_joint2' is not a finite"):
        fit_from_logs(nominal_2r, [logs[1], bad], out, active_points=M)
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv"]
    out.mkdir()
    (out / "keep.txt").write_text("old")
    with pytest.raises(InputError, match="bad.csv"):
        fit_from_logs(nominal_2r, [bad], out, active_points=M)
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_an_existing_model_dir_is_replaced_whole(logs, nominal_2r, tmp_path):
    """Fitting into an existing MODEL_DIR replaces it entirely: old files are gone, the new model
    is there, and no temporary or old sibling is left."""
    out = tmp_path / "model"
    out.mkdir()
    for name in ("stale.txt", "gp_5.npz", "fit.json"):
        (out / name).write_text("old")
    report = fit_from_logs(nominal_2r, logs[:1], out, active_points=5, seed=1)
    assert sorted(p.name for p in out.iterdir()) == ["fit.json", "gp_0.npz", "gp_1.npz", "residual.json"]
    assert json.loads((out / "fit.json").read_text())["active_points"] == 5 == report["active_points"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model"]


def test_a_model_dir_that_is_a_file_is_refused(logs, nominal_2r, tmp_path):
    """MODEL_DIR naming an existing file: InputError, the file untouched, nothing left behind."""
    out = tmp_path / "model"
    out.write_text("precious")
    with pytest.raises(InputError, match=r"--out .*model: is a file, not a folder"):
        fit_from_logs(nominal_2r, logs[:1], out, active_points=5)
    assert out.read_text() == "precious" and sorted(p.name for p in tmp_path.iterdir()) == ["model"]


def test_a_model_dir_in_use_or_not_a_model_is_refused_before_the_fit(logs, nominal_2r, tmp_path,
                                                                     monkeypatch):
    """A second fit into a MODEL_DIR whose lock is held (another fit writing it), or a folder
    holding files that are not a saved model: InputError naming --out, before any GP is
    fitted, the folder untouched."""
    import gp_ctc.learning.saved as saved
    from gp_ctc.files import folder_lock

    fits = []
    monkeypatch.setattr(saved.GPResidual, "fit", lambda self, data: fits.append(1) or self)
    out = tmp_path / "model"
    with folder_lock(out), pytest.raises(InputError, match=r"--out .*another gp_ctc run"):
        fit_from_logs(nominal_2r, logs[:1], out, active_points=5)
    foreign = tmp_path / "photos"
    foreign.mkdir()
    (foreign / "cat.jpg").write_text("meow")
    with pytest.raises(InputError, match=r"--out .*photos: the folder holds files that are not"):
        fit_from_logs(nominal_2r, logs[:1], foreign, active_points=5)
    assert not fits and [p.name for p in foreign.iterdir()] == ["cat.jpg"]


def test_too_few_samples_is_an_input_error(logs, nominal_2r, real_2r, tmp_path):
    """Logs that give fewer than 2 m samples: InputError naming the count and --active-points;
    nothing is written."""
    with pytest.raises(InputError, match=r"give 596 samples; fitting m = 400 active points needs "
                                         r"at least 800 .*--active-points"):
        fit_from_logs(nominal_2r, logs, tmp_path / "m", active_points=400)
    short = _write_log(tmp_path / "short.csv", 4, 200, real_2r, nominal_2r)  # 8 samples
    with pytest.raises(InputError, match="give 8 samples"):
        fit_from_logs(nominal_2r, [short], tmp_path / "m", active_points=1)
    assert not (tmp_path / "m").exists()


def test_the_smallest_fit_always_holds_out_enough_for_an_nmse(nominal_2r, real_2r, tmp_path):
    """With the fewest samples accepted, every seed holds out ≥ 2 samples and reports a finite
    held-out nMSE (a Bernoulli split could hold out none, or one with zero variance)."""
    log = _write_log(tmp_path / "small.csv", 5, 250, real_2r, nominal_2r)  # 10 samples
    for seed in range(8):
        report = fit_from_logs(nominal_2r, [log], tmp_path / f"m{seed}", active_points=1, seed=seed)
        assert report["samples_used"] == 10 and report["n_held_out"] >= 2
        assert all(np.isfinite(e) and e < 1e6 for e in report["held_out_nmse"])


def test_logs_at_different_rates_or_no_logs_are_refused(logs, nominal_2r, tmp_path):
    """A log sampled at another rate than the first, or no log at all: InputError."""
    slow = SensorLog.load(logs[0])
    slow.t = slow.t * 2
    path = slow.save(tmp_path / "slow.csv")
    with pytest.raises(InputError, match=rf"{path}: sampled every 0\.002 s, .*a\.csv every 0\.001 s"):
        fit_from_logs(nominal_2r, [logs[0], path], tmp_path / "m")
    with pytest.raises(InputError, match="at least one log"):
        fit_from_logs(nominal_2r, [], tmp_path / "m")
    assert not (tmp_path / "m").exists()
