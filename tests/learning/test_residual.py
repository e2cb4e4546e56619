"""The GP residual model: fit, one-step prediction, saving (gp_ctc/learning/residual.py)."""

from __future__ import annotations

import numpy as np
import pytest

from gp_ctc.errors import InputError
from gp_ctc.learning.residual import GPResidual


def test_residual_model_save_load_round_trip(small_data, tmp_path):
    """A saved residual model predicts exactly as the original."""
    res = GPResidual(2, "periodic", 10).fit(small_data)
    back = GPResidual.load(res.save(tmp_path / "res"))
    q, dq, ddq = small_data.q[:50], small_data.dq[:50], small_data.ddq[:50]
    for a, b in zip(res.predict(q, dq, ddq), back.predict(q, dq, ddq), strict=True):
        assert np.array_equal(a, b)
    step = [res.predict_step(q[3], dq[3], ddq[3]), back.predict_step(q[3], dq[3], ddq[3])]
    assert np.array_equal(step[0][0], step[1][0])
    (tmp_path / "res" / "residual.json").write_text("{}")
    with pytest.raises(ValueError, match="residual.json: format None"):
        GPResidual.load(tmp_path / "res")


def test_predict_step_matches_batch_predict(small_data):
    """The controller's one-point path equals the batch predictor."""
    res = GPResidual(2, "raw", 10).fit(small_data)
    mean, std = res.predict(small_data.q[:5], small_data.dq[:5], small_data.ddq[:5])
    for k in range(5):
        m, s = res.predict_step(small_data.q[k], small_data.dq[k], small_data.ddq[k])
        assert np.allclose(m, mean[k], rtol=1e-6, atol=1e-8)
        assert np.allclose(s, std[k], rtol=1e-4, atol=1e-6)


def test_unlearnt_online_model_gives_no_correction():
    """Before any data the residual adds nothing."""
    mean, std = GPResidual(2).predict_step(np.zeros(2), np.zeros(2), np.zeros(2))
    assert np.array_equal(mean, np.zeros(2)) and np.array_equal(std, np.zeros(2))


def test_targets_are_centred_so_a_constant_offset_is_learnt_exactly(small_data):
    """Adding a constant to every target shifts the predictions by exactly that constant."""
    import copy

    shifted = copy.copy(small_data)
    shifted.y = small_data.y + np.array([100.0, -3.0])
    a = GPResidual(2, "periodic", 10).fit(small_data)
    b = GPResidual(2, "periodic", 10).fit(shifted)
    q, dq, ddq = np.full(2, 40.0), np.full(2, 9.0), np.full(2, -30.0)  # far from the data
    (ma, _), (mb, _) = a.predict_step(q, dq, ddq), b.predict_step(q, dq, ddq)
    # Without centring the far-away prediction would revert to 0, off by the whole shift; the
    # optimiser sees targets that differ in rounding only, so its optima agree to ~1e-4 N m.
    assert np.allclose(mb - ma, [100.0, -3.0], rtol=0, atol=1e-3)


def test_the_mean_alone_equals_predict_step_s_mean(small_data):
    """predict_mean_step (the control law's path, no variance) gives predict_step's mean, in
    both predictor modes (after a fit: triangular inverses; after an online update: solves)."""
    res = GPResidual(2, "periodic", 12, seed=0).fit(small_data)
    k = [3, 7, 11]
    for _ in range(2):
        for i in k:
            q, dq, ddq = small_data.q[i], small_data.dq[i], small_data.ddq[i]
            np.testing.assert_allclose(res.predict_mean_step(q, dq, ddq), res.predict_step(q, dq, ddq)[0],
                                       rtol=1e-8, atol=1e-10)  # summation order, alpha's size
        res.update(small_data.q[0], small_data.dq[0], small_data.ddq[0], small_data.y[0])


def test_a_run_records_the_same_std_in_one_batch_as_step_by_step(small_data, arms):
    """With a residual that does not learn during the run, the simulator predicts the recorded
    stds in one batch at the end; they equal those read step by step (as when an on_step hook
    may change the residual), and the run itself is the same."""
    from gp_ctc import ComputedTorque, reference_trajectory, simulate

    res = GPResidual(2, "periodic", 12, seed=0).fit(small_data)
    traj = reference_trajectory(arms.nominal)
    batch = simulate(arms.real, ComputedTorque(arms.nominal, residual=res), traj, duration=0.3)
    steps = simulate(arms.real, ComputedTorque(arms.nominal, residual=res), traj, duration=0.3,
                     on_step=lambda k, m: None)
    np.testing.assert_array_equal(batch.q, steps.q)
    # two formulas for the variance (a difference of near-equal terms): agreement to ~1e-8
    np.testing.assert_allclose(batch.gp_std, steps.gp_std, rtol=1e-6, atol=1e-9)
    assert batch.gp_std.shape == (301, 2) and np.all(batch.gp_std > 0)


def test_acceleration_basis_maps_through_the_mass_matrix(arms, small_data):
    """GPs on z = M̂⁻¹ Δu: the batch, one-point and mean-only predictions are M̂ μ_z (+ the
    offset in z), the std sqrt(M̂² σ_z²), equal to the inner GPs' predictions mapped by hand."""
    from gp_ctc.learning.basis import AccelerationBasis

    nominal, data = arms.nominal, small_data
    res = GPResidual(2, "periodic", 20, basis="acceleration", arm=nominal, seed=0).fit(data)
    z = AccelerationBasis(nominal).targets(data.q, data.y)
    masses = np.array([nominal.mass_matrix(q) for q in data.q])
    np.testing.assert_allclose(np.einsum("nij,nj->ni", masses, z), data.y, rtol=1e-10, atol=1e-12)
    q, dq, v = data.q[:5], data.dq[:5], data.ddq[:5]
    inner_mean, inner_std = res.model.predict(res.inputs(q, dq, v), return_std=True)
    mean, std = res.predict(q, dq, v)
    for k in range(5):
        M = masses[k]
        np.testing.assert_allclose(mean[k], M @ (inner_mean[k] + res.offset), rtol=1e-10)
        np.testing.assert_allclose(std[k], np.sqrt(M**2 @ inner_std[k] ** 2), rtol=1e-10)
        # the one-point paths are the inner GPs' one-point paths mapped by M̂, to the last bits
        x = res.inputs(q[k:k + 1], dq[k:k + 1], v[k:k + 1])[0]
        inner_m1, inner_s1 = res.model.predict_one(x)
        m1, s1 = res.predict_step(q[k], dq[k], v[k])
        np.testing.assert_allclose(m1, M @ (inner_m1 + res.offset), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(s1, np.sqrt(M**2 @ inner_s1**2), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(res.predict_mean_step(q[k], dq[k], v[k]),
                                   M @ (res.model.predict_mean_point(x) + res.offset), rtol=1e-12, atol=1e-14)
        # ... and near the batch path's: this fit's lengthscales reach 1e3 and its weights
        # alpha 1e7, so k·alpha cancels terms ~1e10 times its size and the kernel column's
        # rounding (1e-16, in another order on each path and machine) shows at ~1e-5 relative.
        # The one-point paths against the batch path to rounding: tests/gp/test_predictor.py.
        np.testing.assert_allclose(m1, mean[k], rtol=1e-3)
        np.testing.assert_allclose(s1, std[k], rtol=1e-3)
    with pytest.raises(InputError, match="needs the nominal arm"):
        GPResidual(2, "periodic", 20, basis="acceleration")
    with pytest.raises(InputError, match="unknown residual basis"):
        GPResidual(2, "periodic", 20, basis="jerk")


def test_acceleration_basis_survives_save_and_load(arms, small_data, tmp_path):
    """Saved and loaded, an acceleration-basis model predicts the same; loading it needs the arm."""
    res = GPResidual(2, "periodic", 20, basis="acceleration", arm=arms.nominal, seed=0).fit(small_data)
    res.save(tmp_path / "m")
    with pytest.raises(InputError, match="acceleration-basis model; pass the nominal arm"):
        GPResidual.load(tmp_path / "m")
    back = GPResidual.load(tmp_path / "m", model=arms.nominal)
    assert back.basis == "acceleration"
    q, dq, ddq = small_data.q[:9], small_data.dq[:9], small_data.ddq[:9]
    np.testing.assert_allclose(back.predict(q, dq, ddq)[0], res.predict(q, dq, ddq)[0], rtol=1e-12)


def test_format_1_files_load_in_the_torque_basis(small_data, tmp_path):
    """A file written before the basis existed (format 1, no 'basis') is a torque model."""
    import json

    GPResidual(2, "periodic", 20, seed=0).fit(small_data).save(tmp_path / "m")
    meta = json.loads((tmp_path / "m" / "residual.json").read_text())
    meta["format_version"] = 1
    del meta["basis"]
    (tmp_path / "m" / "residual.json").write_text(json.dumps(meta))
    assert GPResidual.load(tmp_path / "m").basis == "torque"
