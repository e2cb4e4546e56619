"""The posterior's tracking-error bound: its impulse response, its filter, and a closed loop
whose residual error the posterior covers by construction."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from gp_ctc.arms.pairs import reference_trajectory
from gp_ctc.errors import InputError
from gp_ctc.learning.error_bound import acceleration_bound, impulse_response, tracking_error_bound
from gp_ctc.sim.control import ComputedTorque
from gp_ctc.sim.simulation import simulate


@pytest.mark.parametrize("kp, kd", [(1000.0, 100.0), (400.0, 40.0), (100.0, 4.0)])
def test_impulse_response_against_scipy(kp, kd):
    """Overdamped (the default gains), critically damped and underdamped: h(t) equals scipy's
    impulse response of 1 / (s² + kd s + kp), and ∫h = 1 / kp."""
    t = np.linspace(0.0, 20.0, 200001)
    _, ref = signal.impulse(([1.0], [1.0, kd, kp]), T=t)
    h = impulse_response(kp, kd, t)
    np.testing.assert_allclose(h, ref, atol=1e-9 * np.max(np.abs(ref)) + 1e-12)
    assert np.trapezoid(h, t) == pytest.approx(1.0 / kp, rel=1e-6)


def test_bound_is_the_response_to_the_worst_disturbance(nominal_2r, rng):
    """At a fixed q, the disturbance d = |M̂⁻¹| β σ (every term the same sign) drives the error
    to exactly the bound: the bound equals scipy's simulation of the error dynamics (lsim of
    that d, zero initial error) up to the rectangle rule's O(dt) error."""
    n, dt = 3001, 1e-3
    t = np.arange(n) * dt
    q = np.tile([0.3, -0.7], (n, 1))
    std = np.abs(np.column_stack([np.sin(3 * t), np.cos(5 * t)])) + 0.1 * rng.random((n, 2))
    kp, kd = np.array([1000.0, 400.0]), np.array([100.0, 40.0])
    bound = tracking_error_bound(nominal_2r, t, q, std, kp, kd, beta=2.0)
    d = 2.0 * np.abs(np.linalg.inv(nominal_2r.mass_matrix(q[0]))) @ std.T
    for i in range(2):
        _, e, _ = signal.lsim(([1.0], [1.0, kd[i], kp[i]]), d[i], t)
        np.testing.assert_allclose(bound[:, i], e, rtol=0.0, atol=0.01 * np.max(e))
    np.testing.assert_allclose(acceleration_bound(nominal_2r, q, std, 2.0), d.T)


class _CoveringResidual:
    """A residual that knows the truth and errs by a known fraction of it: mean (1 − ε) Δ at
    the query (q, q̇, v), β std = 1.5 ε |Δ| there. The margin covers the error at the state the
    arm is in: q̈ − v = −ε M̂⁻¹ Δ moves Δ by (M − M̂) M̂⁻¹ ε Δ, and with a margin of 1.1 the 2R's
    joint 2 leaves the bound from t = 1.3 s (14 % of the samples)."""

    def __init__(self, nominal, real, eps, beta):
        self.nominal, self.real, self.eps, self.beta = nominal, real, eps, beta

    def predict_step(self, q, dq, v):
        delta = self.real.inverse_dynamics(q, dq, v) - self.nominal.inverse_dynamics(q, dq, v)
        return (1 - self.eps) * delta, (1.5 * self.eps * np.abs(delta) + 1e-6) / self.beta


def test_closed_loop_error_stays_inside_the_bound(nominal_2r, real_2r):
    """The 2R on its real plant, exact state, a residual whose std covers its error: the
    measured error lies inside the bound (the bound is for the continuous loop: 1 % for the
    zero-order hold's O(dt) part), and the bound is not vacuous: its RMS within 2.5× of the
    error's (1.8× and 1.4× measured)."""
    ctl = ComputedTorque(nominal_2r, residual=_CoveringResidual(nominal_2r, real_2r, 0.3, 2.0),
                         gp_query="measured")
    traj = reference_trajectory(nominal_2r)
    rollout = simulate(real_2r, ctl, traj, duration=2.0)
    bound = tracking_error_bound(nominal_2r, rollout.t, rollout.q, rollout.gp_std, ctl.kp, ctl.kd)
    err = np.abs(rollout.q_des - rollout.q)
    inside = np.mean(err <= bound * 1.01 + 1e-9, axis=0)
    assert np.all(inside == 1.0), inside
    ratio = np.sqrt(np.mean(bound**2, axis=0) / np.mean(err**2, axis=0))
    assert np.all(ratio < 2.5), ratio


def test_bad_input_is_named(nominal_2r):
    t, q = np.arange(5) * 1e-3, np.zeros((5, 2))
    with pytest.raises(InputError, match="kp > 0 and kd > 0"):
        impulse_response(0.0, 10.0, t)
    with pytest.raises(InputError, match="finite and non-negative"):
        acceleration_bound(nominal_2r, q, np.full((5, 2), np.nan))
    with pytest.raises(InputError, match=r"must both be \(N, 2\)"):
        acceleration_bound(nominal_2r, q, np.zeros((5, 3)))
    with pytest.raises(InputError, match="uniformly spaced"):
        tracking_error_bound(nominal_2r, np.array([0, 1e-3, 3e-3, 4e-3, 5e-3]), q, np.zeros((5, 2)),
                             np.ones(2), np.ones(2))
