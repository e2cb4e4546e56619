"""Simulator and controller: energy conservation, tracking, divergence, rollout files."""

from __future__ import annotations

import numpy as np
import pytest

from gp_ctc.sim.control import ComputedTorque
from gp_ctc.sim.simulation import DivergenceError, Rollout, simulate, tracking_metrics
from gp_ctc.trajectory import QuinticSegment, Trajectory

TABLE3 = Trajectory([QuinticSegment([0, -np.pi / 2], [4 * np.pi, np.pi / 2], 5.0)])


class _ZeroTorque:
    def __call__(self, q, dq, *_):
        return np.zeros_like(q)


def _energy(robot, q, dq):
    return robot.kinetic_energy(q, dq) + robot.potential_energy(q)


@pytest.mark.parametrize("arm", ["real_2r", "ur5"])
def test_free_swing_conserves_energy(arm, request):
    """With zero torque, total energy drifts < 1e-6 of Σ m g reach over 5 s (RK4, 1 kHz)."""
    robot = request.getfixturevalue(arm)
    start = np.full(robot.nq, 0.4)
    hold = Trajectory([QuinticSegment(start, start, 5.0)])
    r = simulate(robot, _ZeroTorque(), hold, dt=1e-3)
    energy = np.array([_energy(robot, q, dq) for q, dq in zip(r.q[::50], r.dq[::50], strict=True)])
    scale = robot.total_mass() * 9.81 * robot.reach()
    assert np.abs(r.dq).max() > 1.0  # it really swung
    assert np.abs(energy - energy[0]).max() < 1e-6 * scale


def test_ideal_model_tracks_table3_to_discretisation_error(nominal_2r, real_2r):
    """Nominal model on nominal plant: tiny error; on the real plant: clearly larger."""
    ideal = tracking_metrics(simulate(nominal_2r, ComputedTorque(nominal_2r, 1000, 100), TABLE3))
    mismatch = tracking_metrics(simulate(real_2r, ComputedTorque(nominal_2r, 1000, 100), TABLE3))
    assert max(ideal["rms_error"]) < 1e-4
    assert min(np.divide(mismatch["rms_error"], ideal["rms_error"])) > 20


def test_controller_is_the_computed_torque_law(nominal_2r, rng):
    """u = M(q)(q̈d + Kp e + Kd ė) + c + g with per-joint gains."""
    ctl = ComputedTorque(nominal_2r, kp=[900.0, 400.0], kd=[60.0, 40.0])
    q, dq, qd, dqd, ddqd = rng.normal(size=(5, 2))
    v = ddqd + np.array([900.0, 400.0]) * (qd - q) + np.array([60.0, 40.0]) * (dqd - dq)
    want = nominal_2r.mass_matrix(q) @ v + nominal_2r.coriolis(q, dq) + nominal_2r.gravity(q)
    assert np.allclose(ctl.command(q, dq, qd, dqd, ddqd), want, atol=1e-10)
    with pytest.raises(ValueError, match="q_des must be a finite array of shape"):
        ctl.command(q, dq, np.zeros(3), dqd, ddqd)
    with pytest.raises(ValueError, match="kp must be finite and non-negative"):
        ComputedTorque(nominal_2r, kp=-1.0)


class _Recording:
    """A residual that returns a fixed torque and records where it was asked."""

    def __init__(self) -> None:
        self.asked: list[tuple] = []

    def predict_mean_step(self, q, dq, v):
        self.asked.append((q.copy(), dq.copy(), v.copy()))
        return np.array([0.5, -0.25])


@pytest.mark.parametrize("query", ["measured", "desired_velocity", "desired"])
def test_residual_is_added_at_its_query(nominal_2r, rng, query):
    """The residual's mean is added to the law; it is evaluated at (q, q̇, v) (``measured``),
    (q, q̇_d, v) (``desired_velocity``) or (q_d, q̇_d, q̈_d) (``desired``); an unknown value is
    an InputError naming the setting."""
    res = _Recording()
    ctl = ComputedTorque(nominal_2r, residual=res, gp_query=query)
    plain = ComputedTorque(nominal_2r)
    q, dq, qd, dqd, ddqd = rng.normal(size=(5, 2))
    u = ctl.command(q, dq, qd, dqd, ddqd)
    np.testing.assert_allclose(u - plain.command(q, dq, qd, dqd, ddqd), [0.5, -0.25], atol=1e-12)
    (q_in, dq_in, v_in), = res.asked
    v = ddqd + 1000.0 * (qd - q) + 100.0 * (dqd - dq)
    expected = {"measured": (q, dq, v), "desired_velocity": (q, dqd, v), "desired": (qd, dqd, ddqd)}
    for got, want in zip((q_in, dq_in, v_in), expected[query], strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-14)
    assert ctl.last_query is not None
    with pytest.raises(ValueError, match="gp_query must be one of"):
        ComputedTorque(nominal_2r, residual=res, gp_query="estimated")


def test_substeps_converge(real_2r, nominal_2r):
    """Halving the RK4 step changes the closed-loop result by far less than the error."""
    short = Trajectory([QuinticSegment([0, -np.pi / 2], [np.pi, 0.5], 1.0)])
    a = simulate(real_2r, ComputedTorque(nominal_2r), short, substeps=1)
    b = simulate(real_2r, ComputedTorque(nominal_2r), short, substeps=4)
    assert np.abs(a.q - b.q).max() < 1e-3 * np.abs(a.error).max()


def test_divergence_names_the_step(real_2r):
    """A torque that drives the state to infinity stops with the step in the message."""

    class Exploding:
        def __call__(self, q, dq, *_):
            return np.full(2, 1e9) * (1 + np.abs(dq))

    with pytest.raises(DivergenceError, match=r"control step \d+ \(t = "):
        simulate(real_2r, Exploding(), TABLE3)


def test_rollout_layout_and_file_round_trip(nominal_2r, real_2r, tmp_path):
    """A rollout has N+1 samples including the end and survives save/load exactly."""
    r = simulate(real_2r, ComputedTorque(nominal_2r), TABLE3, duration=0.5)
    assert r.t.shape == (501,) and r.q.shape == (501, 2) and r.t[-1] == pytest.approx(0.5)
    r.meta["scenario"] = "test"
    back = Rollout.load(r.save(tmp_path / "r.npz"))
    assert np.array_equal(back.q, r.q) and back.meta == r.meta and back.gp_std is None
    (tmp_path / "junk.npz").write_bytes(b"nope")
    with pytest.raises(ValueError, match="junk.npz: not a readable .npz rollout"):
        Rollout.load(tmp_path / "junk.npz")


def test_plant_acceleration_is_recorded(nominal_2r, real_2r):
    """ddq is the plant's acceleration under the applied torque (ABA of the real arm)."""
    r = simulate(real_2r, ComputedTorque(nominal_2r), TABLE3, duration=0.05)
    for k in (0, 17, 50):
        assert np.allclose(r.ddq[k], real_2r.forward_dynamics(r.q[k], r.dq[k], r.u[k]))
