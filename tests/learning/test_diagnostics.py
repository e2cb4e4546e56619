"""The held-out log check: each GP's own-basis targets, mean and predictive band (noise included)."""

from __future__ import annotations

import numpy as np
import pytest

from gp_ctc.learning.dataset import random_training_trajectories, residual_dataset
from gp_ctc.learning.diagnostics import held_out_log_check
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
