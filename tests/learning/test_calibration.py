"""The GPs' std calibrated on held-out logs (gp_ctc.learning.calibration)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gp_ctc.errors import InputError
from gp_ctc.learning.calibration import (
    TARGET_COVERAGE,
    TOLERANCE_Z,
    calibrate,
    scale_thresholds,
    scales,
    std_scale,
)
from gp_ctc.learning.dataset import ResidualData, random_training_trajectories, residual_dataset
from gp_ctc.learning.diagnostics import held_out_log_check
from gp_ctc.learning.residual import GPResidual


def test_a_threshold_is_where_the_sample_enters_the_band():
    rng = np.random.default_rng(0)
    err, std = rng.normal(size=(200, 3)) * [1.0, 3.0, 0.1], rng.uniform(0.1, 2.0, (200, 3))
    noise_var = np.array([0.2, 0.5, 0.01])
    kappa = scale_thresholds(err, std, noise_var)
    band = lambda k: 2.0 * np.sqrt(k**2 * std**2 + noise_var)  # noqa: E731
    assert np.all(np.abs(err) <= band(kappa) * (1 + 1e-12))
    outside = kappa > 0
    assert np.all(np.abs(err[outside]) > band(kappa * (1 - 1e-6))[outside])
    assert np.all(np.abs(err[~outside]) <= 2.0 * np.sqrt(np.broadcast_to(noise_var, err.shape)[~outside]))
    zero_std = scale_thresholds(np.array([[0.1, 5.0]]), np.zeros((1, 2)), np.array([1.0, 1.0]))
    assert zero_std.tolist() == [[0.0, np.inf]]


def test_the_scale_recovers_a_std_that_is_off_by_a_factor():
    """Errors of latent std 2.5 σ (plus the noise): κ ≈ 2.5 either way round, and on fresh
    errors the calibrated band holds about 95 % while the fitted one holds far less."""
    rng = np.random.default_rng(1)
    n, noise_var = 4000, np.array([0.3])
    std = rng.uniform(0.5, 2.0, (n, 1))
    err = lambda: rng.normal(size=(n, 1)) * np.sqrt(6.25 * std**2 + noise_var)  # noqa: E731
    kappa = std_scale(scale_thresholds(err(), std, noise_var))
    assert kappa[0] == pytest.approx(2.5, rel=0.08)
    fresh = err()
    inside = np.abs(fresh) <= 2.0 * np.sqrt(kappa**2 * std**2 + noise_var)
    assert abs(inside.mean() - TARGET_COVERAGE) < 0.015
    assert np.mean(np.abs(fresh) <= 2.0 * np.sqrt(std**2 + noise_var)) < 0.7
    too_wide = std_scale(scale_thresholds(rng.normal(size=(n, 1)) * 0.2 * std, std, np.zeros(1)))
    assert too_wide[0] == pytest.approx(0.2, rel=0.08)


def test_a_band_at_the_target_is_left_as_fitted_and_noise_alone_does_not_zero_it():
    n = 1000
    k = int(round(TARGET_COVERAGE * n))
    at_target = np.concatenate([np.linspace(0.0, 0.9, k), np.linspace(1.1, 3.0, n - k)])[:, None]
    assert std_scale(at_target)[0] == 1.0
    # 97 % inside by the noise alone: no factor reaches 95 %; the largest with 97 % is kept
    noise_held = np.concatenate([np.zeros(970), np.linspace(0.3, 5.0, 30)])[:, None]
    kappa = std_scale(noise_held)[0]
    assert 0.29 < kappa < 0.3
    # a zero std where the errors are: no factor helps, the std stays as fitted
    assert std_scale(np.full((10, 1), np.inf))[0] == 1.0


def test_a_noise_wider_than_the_errors_is_narrowed_and_one_that_fits_is_not():
    """Uniform errors of RMS σ_n: the noise alone holds 100 % of them at ±2σ_n, so no κ can
    narrow the band to 95 %; λ does, to where a uniform's 95 % quantile lies (0.95·√3/2 σ_n),
    with κσ held. Gaussian errors of variance σ² + σ_n²: κ alone suffices and λ stays 1."""
    rng = np.random.default_rng(2)
    n, noise_var = 4000, np.array([0.5, 0.5])
    std = np.full((n, 2), 0.05)
    uniform = rng.uniform(-1.0, 1.0, n) * np.sqrt(3 * noise_var[0])
    gaussian = rng.normal(size=n) * np.sqrt(0.05**2 + noise_var[1])
    err = np.column_stack([uniform, gaussian])
    kappa, lam = scales(err, std, noise_var)
    assert lam[1] == 1.0 and kappa[1] == 1.0, (kappa, lam)
    # a latent std of 1 where the errors' latent part has 0.1: κ narrows the band to the
    # tolerance's edge, and λ stays exactly 1
    wide = rng.normal(size=(n, 1)) * np.sqrt(0.1**2 + 0.001)
    k3, l3 = scales(wide, np.ones((n, 1)), np.array([0.001]))
    assert 0.05 < k3[0] < 0.2 and l3[0] == 1.0, (k3, l3)
    assert kappa[0] <= 1.0
    expected = TARGET_COVERAGE * np.sqrt(3.0) / 2.0
    assert lam[0] == pytest.approx(expected, abs=0.02), lam
    inside = np.abs(err) <= 2.0 * np.sqrt(np.square(kappa * std) + lam**2 * noise_var)
    tolerance = TOLERANCE_Z * np.sqrt(TARGET_COVERAGE * (1 - TARGET_COVERAGE) / n) + 1.0 / n
    assert np.all(np.abs(inside.mean(axis=0) - TARGET_COVERAGE) <= tolerance), inside.mean(axis=0)


@pytest.fixture(scope="module")
def fitted(nominal_2r, real_2r):
    """A 2R fit and three held-out motions, ``motion`` recorded as logs record it."""
    rng = np.random.default_rng(4)
    lo, hi = np.array([-2.0, -2.0]), np.array([2.0, 2.0])
    trajs = random_training_trajectories(rng, lo, hi, 7, 1.0)
    train = residual_dataset(nominal_2r, real_2r, trajs[:4], rng, 0.01, noise_std=0.05)
    parts = []
    for i, traj in enumerate(trajs[4:]):
        part = residual_dataset(nominal_2r, real_2r, [traj], rng, 0.01, noise_std=0.05)
        part.motion = np.full(len(part), i)
        parts.append(part)
    return train, ResidualData.concatenate(parts)


def _residual(train):
    return GPResidual(2, "periodic", 15, seed=0).fit(train)


def test_calibrate_scales_the_std_and_checks_motion_by_motion(fitted):
    train, held = fitted
    residual = _residual(train)
    before = held_out_log_check(residual, held)["coverage_2sigma"]
    mean0, std0 = residual.predict(held.q, held.dq, held.ddq)
    report = calibrate(residual, held)
    kappa = np.array(report["scale"])
    assert report["motions"] == 3
    assert report["coverage_2sigma_before"] == pytest.approx(before)
    mean1, std1 = residual.predict(held.q, held.dq, held.ddq)
    np.testing.assert_array_equal(mean1, mean0)
    np.testing.assert_allclose(std1, std0 * kappa, rtol=1e-12)
    after = held_out_log_check(residual, held)["coverage_2sigma"]
    tolerance = (TOLERANCE_Z * np.sqrt(TARGET_COVERAGE * (1 - TARGET_COVERAGE) / len(held))
                 + 1.0 / len(held))
    assert kappa[1] > 1.0, kappa  # this fit's joint-2 band is too narrow
    assert all(abs(c - TARGET_COVERAGE) <= tolerance for c in after), (after, kappa)
    for c, k in zip(before, kappa, strict=True):  # moved exactly where it was off the target
        assert (abs(c - TARGET_COVERAGE) > tolerance - 1.0 / len(held)) == (k != 1.0), (before, kappa)
    # leave-one-motion-out, recomputed directly
    X = residual.inputs(held.q, held.dq, held.ddq)
    for j, gp in enumerate(residual.gps):
        m, s = gp.predict(X, return_std=True)
        err, nv = held.y[:, j] - m - residual.offset[j], gp.params_["noise_var"]
        inside = []
        for motion in range(3):
            this = held.motion == motion
            k = std_scale(scale_thresholds(err[~this, None], s[~this, None], np.array([nv])))[0]
            inside.append(np.abs(err[this]) <= 2.0 * np.sqrt(k**2 * s[this] ** 2 + nv))
        assert report["coverage_2sigma"][j] == pytest.approx(np.mean(np.concatenate(inside)))
    state = (held.q[5], held.dq[5], held.ddq[5])
    residual.calibrate_std(np.ones(2))
    fitted_std = residual.predict_step(*state)[1]
    residual.calibrate_std(kappa)
    np.testing.assert_allclose(residual.predict_step(*state)[1], fitted_std * kappa, rtol=1e-12)
    calibrate(residual, held)  # again: the same factors (calibrated from the fitted std)
    np.testing.assert_array_equal(residual.std_scale, kappa)


def test_one_motion_is_not_checkable_and_changes_nothing(fitted):
    train, held = fitted
    residual = _residual(train)
    one = ResidualData(held.q, held.dq, held.ddq, held.y, held.y_clean, held.noise_std,
                       np.zeros(len(held), dtype=int))
    assert calibrate(residual, one) == {"motions": 1, "scale": None, "noise_scale": None,
                                        "coverage_2sigma": None, "coverage_2sigma_before": None}
    assert calibrate(residual, ResidualData(held.q, held.dq, held.ddq, held.y, held.y_clean,
                                            held.noise_std))["scale"] is None
    assert residual.std_scale.tolist() == [1.0, 1.0]


def test_the_noise_factor_enters_the_predictive_band_and_never_the_controller(fitted):
    train, held = fitted
    residual = _residual(train)
    state = (held.q[5], held.dq[5], held.ddq[5])
    mean0, std0 = residual.predict_step(*state)
    before = held_out_log_check(residual, held)["coverage_2sigma"]
    residual.calibrate_std(np.ones(2), np.array([0.5, 1.0]))
    np.testing.assert_array_equal(residual.predict_step(*state)[1], std0)
    np.testing.assert_array_equal(residual.predict_step(*state)[0], mean0)
    after = held_out_log_check(residual, held)["coverage_2sigma"]
    assert after[0] < before[0] and after[1] == before[1], (before, after)
    _, std = residual.own_basis(held.q, held.dq, held.ddq)
    err = residual.own_basis_targets(held) - residual.own_basis(held.q, held.dq, held.ddq)[0]
    noise = residual.gps[0].params_["noise_var"] * 0.25
    assert after[0] == pytest.approx(np.mean(np.abs(err[:, 0]) <= 2 * np.sqrt(std[:, 0] ** 2 + noise)))


def test_the_scale_is_saved_and_a_bad_one_is_refused(fitted, tmp_path):
    train, held = fitted
    residual = _residual(train)
    calibrate(residual, held)
    residual.calibrate_std(residual.std_scale, np.array([0.7, 1.0]))
    residual.save(tmp_path / "m")
    back = GPResidual.load(tmp_path / "m")
    np.testing.assert_array_equal(back.std_scale, residual.std_scale)
    np.testing.assert_array_equal(back.noise_scale, [0.7, 1.0])
    assert held_out_log_check(back, held) == held_out_log_check(residual, held)
    np.testing.assert_array_equal(back.predict(held.q, held.dq, held.ddq)[1],
                                  residual.predict(held.q, held.dq, held.ddq)[1])
    meta_path = tmp_path / "m" / "residual.json"
    meta = json.loads(meta_path.read_text())
    for bad in ([1.0], [1.0, -0.5], [1.0, "x"]):
        meta["std_scale"] = bad
        meta_path.write_text(json.dumps(meta))
        with pytest.raises(InputError, match="residual.json.*std_scale"):
            GPResidual.load(tmp_path / "m")
    meta["std_scale"] = [1.0, 1.0]
    for bad in ([1.0, "x"], [0.5], [1.0, -2.0], None):
        meta["noise_scale"] = bad
        meta_path.write_text(json.dumps(meta))
        with pytest.raises(InputError, match="residual.json.*noise_scale"):
            GPResidual.load(tmp_path / "m")
    del meta["noise_scale"]  # a file from before the noise factor: unscaled
    meta_path.write_text(json.dumps(meta))
    assert GPResidual.load(tmp_path / "m").noise_scale.tolist() == [1.0, 1.0]
    with pytest.raises(InputError, match="std scale"):
        residual.calibrate_std(np.array([1.0, np.nan]))
    with pytest.raises(InputError, match="noise scale"):
        residual.calibrate_std(np.ones(2), np.array([1.0, -1.0]))
