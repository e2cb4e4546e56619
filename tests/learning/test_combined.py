"""Both bases combined by their posteriors (gp_ctc/learning/combined.py): the Gaussian product
against a dense reference and its limits, and the residual against its members."""

from __future__ import annotations

import numpy as np
import pytest

from gp_ctc.errors import InputError
from gp_ctc.learning.combined import CombinedResidual, combine_bases

__all__: list[str] = []


def _spd(n: int, cond: float, seed: int) -> np.ndarray:
    Q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(n, n)))
    return Q @ np.diag(np.geomspace(1.0, cond, n)) @ Q.T


@pytest.mark.parametrize("cond", [1.0, 30.0, 1e4])
def test_combination_is_the_product_of_the_two_gaussians_in_torque_space(cond):
    """Against the dense formula in torque space: with S_t = diag(σ_t²) and the acceleration
    estimate's torque covariance S_a = M̂ diag(σ_z²) M̂, the product has covariance
    (S_t⁻¹ + S_a⁻¹)⁻¹ and mean that times (S_t⁻¹ μ_t + S_a⁻¹ M̂ μ_z)."""
    rng = np.random.default_rng(int(cond))
    n = 5
    M = _spd(n, cond, 1)
    mt, st = rng.normal(size=n), rng.uniform(0.1, 1.0, n)
    mz, sz = rng.normal(size=n), rng.uniform(0.1, 1.0, n)
    St, Sa = np.diag(st**2), M @ np.diag(sz**2) @ M
    cov = np.linalg.inv(np.linalg.inv(St) + np.linalg.inv(Sa))
    A, B = cov @ np.linalg.inv(St), cov @ np.linalg.inv(Sa)  # the two estimates' weights
    want = A @ mt + B @ (M @ mz)
    mean, std = combine_bases(M, mt, st, mz, sz)
    np.testing.assert_allclose(A + B, np.eye(n), atol=1e-8)
    np.testing.assert_allclose(mean, want, rtol=1e-7, atol=1e-9 * np.abs(want).max())
    # the std: the two weighted parts' stds added, not the independent product's
    parts = np.sqrt(np.diag(A @ St @ A.T)) + np.sqrt(np.diag(B @ Sa @ B.T))
    np.testing.assert_allclose(std, parts, rtol=1e-7)
    assert np.all(std >= np.sqrt(np.diag(cov)) * (1 - 1e-12))


def test_an_uninformative_basis_leaves_the_other():
    """σ_z → ∞ gives the torque estimate; σ_t → ∞ the acceleration estimate mapped through M̂."""
    M = _spd(3, 50.0, 2)
    mt, st, mz, sz = np.array([1.0, -2.0, 0.5]), np.array([0.1, 0.2, 0.3]), np.array([3.0, 1.0, -1.0]), \
        np.array([0.2, 0.1, 0.4])
    mean, std = combine_bases(M, mt, st, mz, 1e8 * sz)
    np.testing.assert_allclose(mean, mt, rtol=1e-6)
    np.testing.assert_allclose(std, st, rtol=1e-5)
    mean, std = combine_bases(M, mt, 1e8 * st, mz, sz)
    np.testing.assert_allclose(mean, M @ mz, rtol=1e-6)
    np.testing.assert_allclose(std, np.sqrt(np.square(M) @ np.square(sz)), rtol=1e-5)


def test_one_joint_is_the_inverse_variance_weighted_mean():
    M = np.array([[2.0]])
    mean, std = combine_bases(M, np.array([1.0]), np.array([0.5]), np.array([1.0]), np.array([0.5]))
    # the acceleration estimate 1 rad/s² is 2 N m with std 1 N m: weights 4/5 and 1/5
    assert mean[0] == pytest.approx((4 * 1.0 + 1 * 2.0) / 5)
    assert std[0] == pytest.approx(0.8 * 0.5 + 0.2 * 1.0)


def test_combined_residual_combines_its_members_and_reports_both(arms, small_data):
    """predict_step and predict are combine_bases of the members' own-basis predictions at
    M̂(q); gps and n_active_per_joint list the torque GPs, then the acceleration GPs."""
    nominal = arms.nominal
    res = CombinedResidual(2, "periodic", 15, nominal, seed=0).fit(small_data)
    q, dq, v = small_data.q[:4], small_data.dq[:4], small_data.ddq[:4]
    mean, std = res.predict(q, dq, v)
    mt, st = res.torque.own_basis(q, dq, v)
    mz, sz = res.acceleration.own_basis(q, dq, v)
    for k in range(4):
        want = combine_bases(nominal.mass_matrix(q[k]), mt[k], st[k], mz[k], sz[k])
        np.testing.assert_allclose(mean[k], want[0], rtol=1e-12)
        np.testing.assert_allclose(std[k], want[1], rtol=1e-12)
        m1, s1 = res.predict_step(q[k], dq[k], v[k])
        np.testing.assert_allclose(m1, mean[k], rtol=1e-5, atol=1e-6 * np.abs(mean[k]).max())
        np.testing.assert_allclose(s1, std[k], rtol=1e-4)
    assert len(res.gps) == 4 and res.n_active_per_joint == [15, 15, 15, 15]
    assert res.fit_seconds == res.torque.fit_seconds + res.acceleration.fit_seconds > 0
    assert len(res.test_nmse(small_data)) == 2
    with pytest.raises(InputError, match="needs the nominal arm"):
        CombinedResidual(2, "periodic", 15, None)
