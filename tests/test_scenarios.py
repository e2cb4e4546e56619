"""The scenario registry and driver: every GP scenario learns, options are checked (gp_ctc/scenarios.py)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from gp_ctc.arms.pairs import load_arm_pair, reference_trajectory, training_box, unseen_trajectory
from gp_ctc.cli import main
from gp_ctc.errors import InputError
from gp_ctc.learning.residual import GPResidual
from gp_ctc.scenarios import SCENARIOS, RunConfig, run_scenario

SMALL = {"n_trajectories": 2, "n_test_trajectories": 1, "sample_dt": 0.05}


@pytest.fixture(scope="module")
def arms():
    return load_arm_pair()


def test_unseen_trajectory_is_inside_the_box_and_not_the_reference(arms):
    """The unseen test motion stays in the training box and differs from Table 3."""
    lo, hi = training_box(arms.nominal)
    q, _, _ = unseen_trajectory(arms.nominal).sample(np.linspace(0, 5, 101))
    assert np.all((q >= lo) & (q <= hi))
    q_ref, _, _ = reference_trajectory(arms.nominal).sample(np.linspace(0, 5, 101))
    assert np.abs(q - q_ref).max() > 1.0


GP_SCENARIOS = [name for name, s in SCENARIOS.items() if s.uses_gp]


def _small_config(name: str) -> RunConfig:
    options = dict(SMALL) if SCENARIOS[name].fits_offline else {}
    return RunConfig(duration=0.5, active_points=10, replay=False, options=options)


@pytest.mark.parametrize("name", GP_SCENARIOS)
def test_gp_scenarios_improve_tracking_on_every_joint(name, tmp_path):
    """Each GP scenario at reduced size tracks better than the nominal model alone on every
    joint (measured 8-72x at this size; a GP that adds nothing gives exactly 1), and writes the
    gp, baseline and improvement blocks."""
    metrics = run_scenario(name, _small_config(name), tmp_path)
    assert min(metrics["improvement"]) > 2.0, metrics["improvement"]
    gp = metrics["gp"]
    assert gp["selection"] == SCENARIOS[name].selection
    assert max(gp["n_active"]) <= 10 and len(gp["mean_std"]) == 2
    assert len(metrics["baseline"]["rms_error"]) == 2 and len(metrics["improvement"]) == 2
    if SCENARIOS[name].fits_offline:
        assert gp["fit_seconds"] > 0 and len(gp["test_nmse"]) == 2
        logs = gp["held_out_logs"]  # encoder sensing: training data, and this check, from logs
        assert logs["n"] > 0 and len(logs["nmse"]) == 2
        assert all(0.0 <= c <= 1.0 for c in logs["coverage_2sigma"])
        assert len(logs["error_ratio"]) == len(logs["harm_z"]) == 2
        assert gp["left_out"] == [g for g in range(2) if logs["harm_z"][g] > 3.0]
        assert gp["calibration"]["motions"] == 1 and gp["calibration"]["scale"] is None  # one held out
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["improvement"] == pytest.approx(metrics["improvement"])


def test_a_residual_that_adds_nothing_improves_nothing(tmp_path, monkeypatch):
    """The improvement test above can fail: with a GP whose correction is zero, the corrected run
    is the baseline run, and the improvement is exactly 1 on every joint."""

    def zero(self, q, dq, v):
        return np.zeros(self.nv), np.zeros(self.nv)

    monkeypatch.setattr(GPResidual, "predict_step", zero)
    monkeypatch.setattr(GPResidual, "predict_mean_step", lambda self, q, dq, v: zero(self, q, dq, v)[0])
    metrics = run_scenario("gp-offline-known", _small_config("gp-offline-known"), tmp_path)
    assert metrics["improvement"] == pytest.approx([1.0, 1.0], abs=1e-12)


def test_unknown_option_is_rejected(tmp_path):
    """A misspelt scenario option names itself."""
    config = RunConfig(duration=0.2, replay=False, options={"n_trajectory": 3})
    with pytest.raises(ValueError, match=r"unknown scenario options \['n_trajectory'\]"):
        run_scenario("gp-offline-known", config, tmp_path)


def test_active_points_must_be_positive(capsys):
    """--active-points 0 is bad usage (exit 2)."""
    with pytest.raises(SystemExit) as exc:
        main(["run", "gp-offline-known", "--active-points", "0"])
    assert exc.value.code == 2 and "--active-points: must be >= 1" in capsys.readouterr().err


def test_calibrate_std_false_keeps_the_std_as_fitted(tmp_path):
    """The option off: no calibration block, the latent coverage as fitted; a non-boolean value
    is refused, naming the option."""
    config = _small_config("gp-offline-unknown")
    options = {**config.options, "n_test_trajectories": 2, "calibrate_std": False}
    metrics = run_scenario("gp-offline-unknown", dataclasses.replace(config, options=options), tmp_path)
    gp = metrics["gp"]
    assert gp["calibration"] is None and gp["test_coverage_2sigma"] == gp["test_coverage_2sigma_fitted"]
    bad = dataclasses.replace(config, options={**config.options, "calibrate_std": "no"})
    with pytest.raises(InputError, match="calibrate_std must be true or false"):
        run_scenario("gp-offline-unknown", bad, tmp_path / "bad")


def test_the_combined_basis_runs_a_scenario_and_reports_both_bases(tmp_path):
    """gp-offline-unknown with residual_basis = combined: both bases' GPs are fitted (the
    gp block lists 2 × nv of them), the std is recorded, calibrated in both bases and the error
    bound computed, and the run is written like any other."""
    config = _small_config("gp-offline-unknown")
    config = dataclasses.replace(config, options={**config.options, "residual_basis": "combined",
                                                  "gp_query": "desired", "n_test_trajectories": 2})
    metrics = run_scenario("gp-offline-unknown", config, tmp_path)
    assert len(metrics["gp"]["n_active"]) == 4 and len(metrics["gp"]["params"]) == 4
    assert len(metrics["gp"]["held_out_logs"]["coverage_2sigma"]) == 4
    calibration = metrics["gp"]["calibration"]  # two held-out motions: each checked on the other
    assert calibration["motions"] == 2 and len(calibration["scale"]) == 4
    covered = calibration["coverage_2sigma"] + calibration["coverage_2sigma_before"]
    assert all(0.0 <= c <= 1.0 for c in covered)
    assert metrics["gp"]["options"]["residual_basis"] == "combined"
    assert len(metrics["improvement"]) == 2 and min(metrics["improvement"]) > 1.0
    assert all(0.0 <= f <= 1.0 for f in metrics["gp"]["error_bound"]["inside"])
