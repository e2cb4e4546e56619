"""The rigid-body regressor prior mean, alone and under the GPs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gp_ctc.arms.pairs import load_arm_pair, training_box
from gp_ctc.cli import main
from gp_ctc.learning.dataset import random_training_trajectories, residual_dataset
from gp_ctc.learning.options import LearningOptions
from gp_ctc.learning.residual import GPResidual
from gp_ctc.learning.rigid_body_mean import RigidBodyMean
from gp_ctc.scenarios import RunConfig, run_scenario


@pytest.fixture(scope="module")
def ur5_pair(tmp_path_factory):
    return load_arm_pair("ur5", seed=3, work_dir=tmp_path_factory.mktemp("ur5"))


def _data(arms, seed, count=3, noise=0.0):
    rng = np.random.default_rng(seed)
    lo, hi = training_box(arms.nominal)
    motions = random_training_trajectories(rng, lo, hi, count, crossing_time=2.5)
    return residual_dataset(arms.nominal, arms.real, motions, rng, sample_dt=0.05,
                            relative_noise=noise)


def test_regressor_times_parameters_is_inverse_dynamics(ur5, rng):
    """Y(q, q̇, q̈) π_nominal reproduces RNEA: the regressor is the model's, in its order."""
    mean = RigidBodyMean(ur5)
    pi = np.concatenate([ur5.model.inertias[i].toDynamicParameters()
                         for i in range(1, ur5.model.njoints)])
    for _ in range(5):
        q, dq, ddq = rng.uniform(-2, 2, (3, ur5.nv))
        assert np.allclose(mean.regressor(q, dq, ddq) @ pi, ur5.inverse_dynamics(q, dq, ddq),
                           atol=1e-10)


def test_fit_recovers_an_inertial_mismatch_on_unseen_states(ur5_pair):
    """A mass/COM/inertia mismatch lies in the regressor's span: noise-free data give it back
    on other states to rounding, and predict_one equals the batch path."""
    mean = RigidBodyMean(ur5_pair.nominal).fit(_data(ur5_pair, 0))
    test = _data(ur5_pair, 1, count=1)
    pred = mean.predict(test.q, test.dq, test.ddq)
    assert pred.shape == test.y_clean.shape
    nmse = ((pred - test.y_clean) ** 2).mean(0) / test.y_clean.var(0)
    assert nmse.max() < 1e-8
    assert np.allclose(mean.predict_one(test.q[7], test.dq[7], test.ddq[7]), pred[7])


def test_gp_residual_with_rigid_body_mean_beats_the_gps_alone(ur5_pair):
    """With noisy data the mean carries the inertial mismatch; the GPs alone at the same
    budget leave far more on held-out motion."""
    data, test = _data(ur5_pair, 0, noise=0.01), _data(ur5_pair, 1, count=1)
    kwargs = dict(objective="dtc", max_em_rounds=1, maxiter=20, multi_start=False)
    alone = GPResidual(6, "raw", 20, **kwargs).fit(data)
    both = GPResidual(6, "raw", 20, prior_mean=RigidBodyMean(ur5_pair.nominal), **kwargs).fit(data)
    nmse_alone, nmse_both = np.array(alone.test_nmse(test)), np.array(both.test_nmse(test))
    assert np.all(nmse_both < 0.1 * nmse_alone)
    step, _ = both.predict_step(test.q[3], test.dq[3], test.ddq[3])
    batch, _ = both.predict(test.q[:5], test.dq[:5], test.ddq[:5])
    assert np.allclose(step, batch[3], rtol=1e-6, atol=1e-8)


def test_saved_model_with_rigid_body_mean_needs_the_arm_to_load(ur5_pair, tmp_path):
    """Save/load keeps Δπ; loading without the arm, or for another arm, names the file."""
    data = _data(ur5_pair, 0, count=2, noise=0.01)
    res = GPResidual(6, "raw", 10, max_em_rounds=1, maxiter=5, multi_start=False,
                     prior_mean=RigidBodyMean(ur5_pair.nominal)).fit(data)
    folder = res.save(tmp_path / "res")
    back = GPResidual.load(folder, model=ur5_pair.nominal)
    q, dq, ddq = data.q[:20], data.dq[:20], data.ddq[:20]
    assert np.array_equal(res.predict(q, dq, ddq)[0], back.predict(q, dq, ddq)[0])
    with pytest.raises(ValueError, match=r"residual.json: holds a rigid-body prior mean"):
        GPResidual.load(folder)
    meta = json.loads((folder / "residual.json").read_text())
    meta["prior_mean"]["delta"] = meta["prior_mean"]["delta"][:-10]
    (folder / "residual.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"residual.json: prior_mean: 'delta' has 50 parameters"):
        GPResidual.load(folder, model=ur5_pair.nominal)


def test_prior_mean_option_is_checked(tmp_path):
    """A misspelt prior mean and the rigid-body mean online (no data to fit it) are errors."""
    with pytest.raises(ValueError, match="unknown prior_mean 'rigid'"):
        LearningOptions(prior_mean="rigid").resolved(load_arm_pair())
    with pytest.raises(ValueError, match="unknown prior_mean 'rigid'"):
        run_scenario("gp-online", RunConfig(duration=0.2, replay=False,
                                            options={"prior_mean": "rigid"}), tmp_path / "x")
    config = RunConfig(duration=0.2, replay=False, options={"prior_mean": "rigid_body"})
    with pytest.raises(ValueError, match="gp-online learns from no data"):
        run_scenario("gp-online", config, tmp_path)


def test_the_default_prior_mean_is_rigid_body_with_friction_and_zero_is_the_gps_alone(tmp_path):
    """Offline fits default to the rigid-body + friction mean; ``--prior-mean zero`` asks for the
    GPs alone and is accepted by every scenario (recorded only where there is a fit)."""
    assert LearningOptions().resolved(load_arm_pair()).prior_mean == "rigid_body+friction"
    assert LearningOptions(prior_mean="zero").resolved(load_arm_pair()).prior_mean == "zero"
    out = tmp_path / "online"
    assert main(["run", "gp-online", "--prior-mean", "zero", "--duration", "0.2", "--no-replay",
                 "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert "prior_mean" not in metrics["config"]["options"]
    assert metrics["gp"]["options"]["prior_mean"] == "zero"  # what the online GPs learn on


def test_cli_prior_mean_flag_reaches_the_fit(tmp_path, monkeypatch):
    """gp-ctc run --prior-mean rigid-body fits the mean and records the option; the flag on a
    scenario without a GP fit is bad usage."""
    fitted = []
    original = RigidBodyMean.fit
    monkeypatch.setattr(RigidBodyMean, "fit", lambda self, data: fitted.append(len(data))
                        or original(self, data))
    out = tmp_path / "rb"
    argv = ["run", "gp-offline-unknown", "--active-points", "10", "--duration", "1",
            "--no-replay", "--prior-mean", "rigid-body", "--out", str(out)]
    assert main(argv) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert len(fitted) == 1 and fitted[0] == metrics["gp"]["n_train"]
    assert metrics["gp"]["options"]["prior_mean"] == "rigid_body"
    assert main(["run", "fl-mismatch", "--prior-mean", "rigid-body", "--no-replay",
                 "--out", str(tmp_path / "fl")]) == 2


def test_fit_is_the_noise_weighted_least_squares_solution(ur5_pair):
    """The fitted torques equal those of the σ-weighted least-squares problem solved densely,
    and differ from the unweighted one (the weights matter: wrist noise is 100x smaller)."""
    data = _data(ur5_pair, 2, count=1, noise=0.01)
    mean = RigidBodyMean(ur5_pair.nominal).fit(data)
    Y = np.stack([mean.regressor(*s) for s in zip(data.q, data.dq, data.ddq, strict=True)])
    w = 1.0 / data.noise_std
    dense, *_ = np.linalg.lstsq((w[:, None] * Y).reshape(-1, Y.shape[2]),
                                (w * data.y).ravel(), rcond=None)
    plain, *_ = np.linalg.lstsq(Y.reshape(-1, Y.shape[2]), data.y.ravel(), rcond=None)
    fitted = mean.predict(data.q, data.dq, data.ddq)
    assert np.allclose(fitted, Y @ dense, rtol=1e-6, atol=1e-9 * np.abs(data.y).max())
    assert not np.allclose(fitted, Y @ plain, rtol=1e-3, atol=0)


@pytest.mark.parametrize("friction", [False, True])
def test_batches_equal_the_one_state_path_across_batch_edges(ur5_pair, monkeypatch, friction):
    """``regressors`` stacks ``regressor`` state by state, and the batched fit, predict and
    predict_var equal the one-state sums (batches of 7 states: the data cross several edges)."""
    import gp_ctc.learning.rigid_body_mean as rbm

    monkeypatch.setattr(rbm, "BATCH", 7)
    data = _data(ur5_pair, 4, count=1, noise=0.01)
    mean = RigidBodyMean(ur5_pair.nominal, friction=friction)
    Ys = np.stack([mean.regressor(*s) for s in zip(data.q, data.dq, data.ddq, strict=True)])
    np.testing.assert_array_equal(mean.regressors(data.q, data.dq, data.ddq), Ys)
    mean.fit(data)
    w2 = 1.0 / data.noise_std**2
    normal = np.einsum("nvp,v,nvq->pq", Ys, w2, Ys)
    rhs = np.einsum("nvp,v,nv->p", Ys, w2, data.y)
    assert np.allclose(normal @ mean.delta, rhs, rtol=1e-8, atol=1e-8 * np.abs(rhs).max())
    pred = mean.predict(data.q, data.dq, data.ddq)
    one = np.array([mean.predict_one_var(*s) for s in zip(data.q, data.dq, data.ddq, strict=True)])
    batch = mean.predict_var(data.q, data.dq, data.ddq)
    np.testing.assert_allclose(pred, one[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(batch[0], one[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(batch[1], one[:, 1], rtol=1e-10, atol=1e-16)
    assert mean.predict(data.q[:0], data.dq[:0], data.ddq[:0]).shape == (0, ur5_pair.nominal.nv)


def test_prior_mean_corrects_before_any_gp_data_and_checks_the_arm(ur5_pair, nominal_2r):
    """A fitted mean under a residual that has seen no data yet gives the mean's correction
    with the mean's own std; a mean saved for 6 joints does not load onto the 2R."""
    mean = RigidBodyMean(ur5_pair.nominal).fit(_data(ur5_pair, 0, count=1))
    res = GPResidual(6, "raw", 10, prior_mean=mean)
    q = np.full(6, 0.3)
    correction, std = res.predict_step(q, q, q)
    assert np.array_equal(correction, mean.predict_one(q, q, q))
    assert np.array_equal(std, np.sqrt(mean.predict_one_var(q, q, q)[1]))
    with pytest.raises(ValueError, match=r"here: fitted for 6 joints .* has 2"):
        RigidBodyMean.from_dict(mean.to_dict(), nominal_2r, where="here")


def test_link_length_mismatch_is_left_to_the_gps(nominal_2r):
    """The 2R's real arm also has other link lengths (Table 2): a kinematic change that the
    nominal arm's regressor cannot express (joint 2 keeps a large part), which the GPs on top
    then learn."""
    arms = load_arm_pair()
    data, test = _data(arms, 0, count=12, noise=0.01), _data(arms, 1, count=2)
    mean = RigidBodyMean(nominal_2r).fit(data)
    left = ((mean.predict(test.q, test.dq, test.ddq) - test.y_clean) ** 2).mean(0)
    left_nmse = left / test.y_clean.var(0)
    assert left_nmse[1] > 0.01
    both = GPResidual(2, "periodic", 30, objective="dtc", prior_mean=RigidBodyMean(nominal_2r))
    assert both.fit(data).test_nmse(test)[1] < left_nmse[1] / 3


def test_friction_columns_recover_viscous_and_coulomb_friction(ur5_pair):
    """With friction columns the mean recovers a real arm's inertial change plus per-joint viscous
    and Coulomb friction from noise-free data, and predicts unseen states; without them it
    cannot (friction is outside the rigid-body regressor's span)."""
    from gp_ctc.sim.effects import PlantEffects

    nominal, real = ur5_pair.nominal, ur5_pair.real
    effects = PlantEffects(viscous=tuple(np.linspace(0.2, 0.7, 6)), coulomb=tuple(np.linspace(0.3, 1.2, 6)),
                           smoothing=tuple([0.01] * 6)).resolve(real)
    rng = np.random.default_rng(5)
    lo, hi = training_box(nominal)
    train = residual_dataset(nominal, real, random_training_trajectories(rng, lo, hi, 6, 2.5), rng,
                             noise_std=0.0, effects=effects)
    test = residual_dataset(nominal, real, random_training_trajectories(rng, lo, hi, 2, 2.5), rng,
                            noise_std=0.0, effects=effects)
    with_friction = RigidBodyMean(nominal, friction=True).fit(train)
    np.testing.assert_allclose(with_friction.delta[-12:-6], effects.viscous, rtol=1e-3)
    np.testing.assert_allclose(with_friction.delta[-6:], effects.coulomb, rtol=1e-3)
    err = with_friction.predict(test.q, test.dq, test.ddq) - test.y_clean
    assert np.sqrt(np.mean(err**2)) < 1e-3 * np.sqrt(np.mean(test.y_clean**2))
    rigid = RigidBodyMean(nominal).fit(train)
    err_rigid = rigid.predict(test.q, test.dq, test.ddq) - test.y_clean
    assert np.sqrt(np.mean(err_rigid**2)) > 30 * np.sqrt(np.mean(err**2))
    back = RigidBodyMean.from_dict(json.loads(json.dumps(with_friction.to_dict())), nominal)
    assert back.friction and np.array_equal(back.delta, with_friction.delta)


def test_gp_query_option_is_checked():
    """gp_query is one of GP_QUERIES; anything else is named."""
    with pytest.raises(ValueError, match="unknown gp_query 'estimated'"):
        LearningOptions(gp_query="estimated").resolved(load_arm_pair())
    assert LearningOptions(gp_query="desired").resolved(load_arm_pair()).gp_query == "desired"


def test_parameter_covariance_is_the_dense_weighted_least_squares_one(ur5_pair):
    """Σ = s² (YᵀWY)⁺ on the identifiable directions (column-scaled, as the fit cuts them), s²
    the weighted residuals' unit variance, both computed directly from the stacked regressor."""
    data = _data(ur5_pair, 0, count=2, noise=0.02)
    mean = RigidBodyMean(ur5_pair.nominal).fit(data)
    Y = np.vstack([mean.regressor(*s) for s in zip(data.q, data.dq, data.ddq, strict=True)])
    w = np.tile(1.0 / np.asarray(data.noise_std) ** 2, len(data))
    normal = Y.T @ (w[:, None] * Y)
    d = np.sqrt(np.diag(normal))
    d[d == 0] = 1.0
    scaled = normal / np.outer(d, d)
    scaled_inv = np.linalg.pinv(scaled, rcond=mean.rcond, hermitian=True)
    rank = np.linalg.matrix_rank(scaled, tol=mean.rcond * np.linalg.norm(scaled, 2))
    res = data.y.reshape(-1) - Y @ mean.delta
    unit_var = float(res @ (w * res)) / (res.size - rank)
    want = unit_var * scaled_inv / np.outer(d, d)
    got = mean.std_factor @ mean.std_factor.T
    assert mean.std_factor.shape[1] == rank
    assert np.allclose(got, want, rtol=1e-6, atol=1e-9 * np.abs(want).max())
    q, dq, ddq = data.q[5], data.dq[5], data.ddq[5]
    m, var = mean.predict_one_var(q, dq, ddq)
    Yq = mean.regressor(q, dq, ddq)
    assert np.allclose(m, mean.predict_one(q, dq, ddq))
    assert np.allclose(var, np.diag(Yq @ want @ Yq.T), rtol=1e-6)


def test_parameter_std_covers_the_means_error_at_95_percent(ur5_pair):
    """Monte Carlo over noise draws: the mean's error on unseen states falls inside ±2 std about
    95 % of the time (white noise of the given std; the error is the fit's, from the noise)."""
    test = _data(ur5_pair, 1, count=1)
    inside = []
    for draw in range(30):
        mean = RigidBodyMean(ur5_pair.nominal).fit(_data(ur5_pair, 100 + draw, count=2, noise=0.05))
        pred, var = mean.predict_var(test.q, test.dq, test.ddq)
        inside.append(np.abs(pred - test.y_clean) <= 2.0 * np.sqrt(var))
    coverage = np.mean(inside)
    assert 0.90 <= coverage <= 0.99, coverage
