"""Quintic trajectories: boundary conditions, derivatives, continuity, random sets."""

from __future__ import annotations

import numpy as np
import pytest

from gp_ctc.trajectory import QuinticSegment, Trajectory, random_trajectories


def test_segment_meets_all_boundary_conditions(rng):
    """Position, velocity and acceleration equal the requested values at both ends."""
    q0, qf, dq0, dqf, a0, af = rng.normal(size=(6, 3))
    seg = QuinticSegment(q0, qf, 2.5, dq0, dqf, a0, af)
    q, dq, ddq = seg.sample(np.array([0.0, 2.5]))
    for got, want in ((q, [q0, qf]), (dq, [dq0, dqf]), (ddq, [a0, af])):
        assert np.allclose(got, want, atol=1e-11)


def test_derivatives_match_finite_differences(rng):
    """Sampled velocity and acceleration are the time derivatives of position."""
    seg = QuinticSegment(rng.normal(size=2), rng.normal(size=2), 1.7, *rng.normal(size=(4, 2)))
    t, h = np.linspace(0.1, 1.6, 9), 1e-5
    q_p, dq_p, _ = seg.sample(t + h)
    q_m, dq_m, _ = seg.sample(t - h)
    _, dq, ddq = seg.sample(t)
    assert np.allclose((q_p - q_m) / (2 * h), dq, atol=1e-6)
    assert np.allclose((dq_p - dq_m) / (2 * h), ddq, atol=1e-5)


def test_table3_segment_is_the_standard_rest_to_rest_quintic():
    """The Table 3 trajectory is q0 + Δ(10s³ − 15s⁴ + 6s⁵) and holds after T."""
    seg = QuinticSegment([0, -np.pi / 2], [4 * np.pi, np.pi / 2], 5.0)
    t = np.linspace(0, 6, 61)
    s = np.clip(t / 5, 0, 1)[:, None]
    want = np.array([0, -np.pi / 2]) + np.array([4 * np.pi, np.pi]) * (10 * s**3 - 15 * s**4 + 6 * s**5)
    q, dq, _ = seg.sample(t)
    assert np.allclose(q, want, atol=1e-12) and np.allclose(dq[t >= 5], 0, atol=1e-12)


def test_chain_is_continuous_and_random_sets_stay_in_the_box(rng):
    """Random chains are C² at the breaks and their waypoints lie inside the box."""
    lo, hi = np.array([-1.0, -2.0]), np.array([1.0, 0.5])
    for traj in random_trajectories(rng, lo, hi, 5, n_segments=3):
        for b in traj.breaks[1:-1]:
            left, right = traj.sample(np.array([b - 1e-9])), traj.sample(np.array([b + 1e-9]))
            for x, y in zip(left, right, strict=True):
                assert np.allclose(x, y, atol=1e-6)
        for seg in traj.segments:
            assert np.all((seg.q0 >= lo) & (seg.q0 <= hi))
        _, dq, _ = traj.sample(np.array([0.0, traj.duration]))
        assert np.allclose(dq, 0)


def test_bad_inputs():
    """Mismatched lengths, non-positive durations and broken chains raise ValueError."""
    with pytest.raises(ValueError, match="qf must be a vector of length 2"):
        QuinticSegment([0, 0], [1, 2, 3], 1.0)
    with pytest.raises(ValueError, match="duration must be a positive"):
        QuinticSegment([0], [1], 0.0)
    with pytest.raises(ValueError, match="does not start where"):
        Trajectory([QuinticSegment([0], [1], 1.0), QuinticSegment([2], [3], 1.0)])
    with pytest.raises(ValueError, match="need lower < upper"):
        random_trajectories(np.random.default_rng(0), [1.0], [0.0], 1)
