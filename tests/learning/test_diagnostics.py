"""The held-out log check: each GP's own-basis targets, mean and predictive band (noise included)."""

from __future__ import annotations

import numpy as np
import pytest

from gp_ctc.errors import InputError
from gp_ctc.learning.dataset import random_training_trajectories, residual_dataset
from gp_ctc.learning.diagnostics import held_out_log_check, leave_out_unhelpful
from gp_ctc.learning.residual import GPResidual


@pytest.fixture(scope="module")
def data(nominal_2r, real_2r):
    rng = np.random.default_rng(3)
    lo, hi = np.array([-2.0, -2.0]), np.array([2.0, 2.0])
    trajs = random_training_trajectories(rng, lo, hi, 6, 1.0)
    train = residual_dataset(nominal_2r, real_2r, trajs[:4], rng, 0.01, noise_std=0.2)
    test = residual_dataset(nominal_2r, real_2r, trajs[4:], rng, 0.01, noise_std=0.2)
    return train, test


@pytest.mark.parametrize("basis", ["torque", "acceleration"])
def test_the_check_is_the_own_basis_predictive_band(data, nominal_2r, basis):
    """Against a direct computation: targets in the GPs' basis (M̂⁻¹ y in the acceleration basis),
    the band 2 sqrt(σ² + σ_n²)."""
    train, test = data
    residual = GPResidual(2, "periodic", 10, basis=basis, arm=nominal_2r, seed=0).fit(train)
    check = held_out_log_check(residual, test)
    targets = test.y if basis == "torque" else np.array(
        [np.linalg.solve(nominal_2r.mass_matrix(q), y) for q, y in zip(test.q, test.y, strict=True)])
    X = residual.inputs(test.q, test.dq, test.ddq)
    for j, gp in enumerate(residual.gps):
        mean, std = gp.predict(X, return_std=True)
        err = targets[:, j] - (mean + residual.offset[j])
        band = 2.0 * np.sqrt(std**2 + gp.params_["noise_var"])
        assert check["coverage_2sigma"][j] == pytest.approx(np.mean(np.abs(err) <= band))
        assert check["nmse"][j] == pytest.approx(np.mean(err**2) / np.var(targets[:, j]))
        assert check["error_ratio"][j] == pytest.approx(np.mean(err**2) / np.mean(targets[:, j] ** 2))
        d = err**2 - targets[:, j] ** 2
        assert check["harm_z"][j] == pytest.approx(d.mean() / (d.std() / np.sqrt(len(d))))
    assert check["n"] == len(test)


def test_where_the_noise_dominates_the_band_covers_about_95_percent(data):
    """Joint 2's held-out error is mostly the added Gaussian noise (nMSE ~0.02 against the noisy
    targets, ~0.002 against the clean ones): the predictive band, carried by the fitted noise
    variance, covers about 95 %; the latent band alone covers far less. (Joint 1's error is
    mostly the mean's, on motions outside the training ones: its band covers ~87 %.)"""
    train, test = data
    residual = GPResidual(2, "periodic", 30, seed=0).fit(train)
    coverage = held_out_log_check(residual, test)["coverage_2sigma"]
    assert 0.90 <= coverage[1] <= 0.99, coverage
    mean, std = residual.predict(test.q, test.dq, test.ddq)
    latent_only = np.mean(np.abs(test.y - mean) <= 2.0 * std, axis=0)
    assert latent_only[1] < 0.8, latent_only


def test_the_gate_leaves_out_a_gp_that_does_not_help_and_says_so(data, tmp_path):
    """A GP whose mean makes the held-out targets significantly worse (z > 3) is left out: its
    mean no longer reaches the controller (0 in its basis), its std becomes sqrt(σ² + μ²); the
    others are untouched, and the choice survives save and load."""
    train, test = data
    residual = GPResidual(2, "periodic", 10, seed=0).fit(train)
    q, dq, ddq = test.q[:40], test.dq[:40], test.ddq[:40]
    mean0, std0 = residual.predict(q, dq, ddq)
    check = held_out_log_check(residual, test)
    assert max(check["error_ratio"]) < 1.0 and max(check["harm_z"]) < 0
    assert leave_out_unhelpful(residual, check) == [] and residual.applied.all()
    forged = dict(check, harm_z=[check["harm_z"][0], 3.5])
    left = leave_out_unhelpful(residual, forged)
    assert left == [{"gp": 1, "basis": "torque", "joint": 1, "error_ratio": check["error_ratio"][1],
                     "harm_z": 3.5}]
    mean, std = residual.predict(q, dq, ddq)
    assert np.array_equal(mean[:, 0], mean0[:, 0]) and np.array_equal(std[:, 0], std0[:, 0])
    assert not mean[:, 1].any() and np.allclose(std[:, 1], np.hypot(std0[:, 1], mean0[:, 1]))
    step, step_std = residual.predict_step(q[3], dq[3], ddq[3])
    assert step[1] == 0.0 and step_std[1] == pytest.approx(std[3, 1])
    assert residual.predict_mean_step(q[3], dq[3], ddq[3])[1] == 0.0
    back = GPResidual.load(residual.save(tmp_path / "m"))
    assert back.applied.tolist() == [True, False]
    with pytest.raises(InputError, match="no GP 2"):
        residual.leave_out([2])
