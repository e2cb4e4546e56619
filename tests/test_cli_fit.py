"""End to end: gp-ctc run --log, gp-ctc fit LOG... --out MODEL_DIR, gp-ctc run --residual, and
the exit-2 paths of sensing, logs and saved models."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from gp_ctc.cli import main
from gp_ctc.sim.sensors import ENCODER_RESOLUTION

pytestmark = pytest.mark.filterwarnings("ignore:only .* active points are distinct:RuntimeWarning")

# fl-random seeds whose first 2 s pass near the reference run's first second (q2 ≈ −π/2, q1 ≈ 0
# mod 2π), so a model fitted from their logs is asked about states it has seen
SEEDS = (12, 16)


@pytest.fixture(scope="module")
def flow(tmp_path_factory):
    """Two logged fl-random runs and a model fitted from them."""
    root = tmp_path_factory.mktemp("flow")
    codes, logs = [], []
    for seed in SEEDS:
        log = root / f"log{seed}.csv"
        codes.append(main(["run", "fl-random", "--seed", str(seed), "--duration", "2", "--log", str(log),
                           "--no-replay", "--out", str(root / f"run{seed}")]))
        logs.append(log)
    codes.append(main(["fit", *map(str, logs), "--out", str(root / "model")]))
    return {"root": root, "codes": codes, "logs": logs, "model": root / "model"}


def test_fl_random_logs_what_the_encoders_and_torque_sensors_reported(flow):
    """`run fl-random --log L.csv` exits 0 and writes the contract's CSV: header t,q_<joint>...,
    tau_<joint>... (no dq under encoder sensing), 2001 regular rows of whole encoder counts; its
    metrics record encoder sensing with the resolution."""
    assert flow["codes"] == [0, 0, 0]
    with flow["logs"][0].open(newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t", "q_joint1", "q_joint2", "tau_joint1", "tau_joint2"]
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (2001, 5)
    assert np.allclose(np.diff(data[:, 0]), 1e-3, rtol=1e-9, atol=0)
    counts = data[:, 1:3] / ENCODER_RESOLUTION
    assert np.abs(counts - np.round(counts)).max() < 1e-4
    metrics = json.loads((flow["root"] / f"run{SEEDS[0]}" / "metrics.json").read_text())
    assert metrics["config"]["sensors"] == "encoder"
    assert metrics["config"]["encoder_resolution"] == ENCODER_RESOLUTION
    assert metrics["config"]["log"] == str(flow["logs"][0])
    assert len(metrics["estimation"]["dq_rms_error"]) == 2


def test_fit_writes_model_dir_with_fit_json(flow):
    """`gp-ctc fit LOG LOG --out M` writes the saved residual and fit.json: samples used (both
    logs' inner samples at 50 Hz), noise estimate and held-out nMSE per joint; the GPs are
    fitted over the default rigid-body + friction mean, saved with them."""
    model = flow["model"]
    assert {"residual.json", "fit.json", "gp_0.npz", "gp_1.npz"} <= {p.name for p in model.iterdir()}
    fit = json.loads((model / "fit.json").read_text())
    assert fit["samples_used"] == 2 * len(range(25, 2001 - 25, 20))
    assert len(fit["noise_std"]) == 2 and all(s > 0 for s in fit["noise_std"])
    assert len(fit["held_out_nmse"]) == 2 and all(0 <= e < 0.1 for e in fit["held_out_nmse"])
    assert fit["logs"] == [str(p.resolve()) for p in flow["logs"]]
    assert fit["prior_mean"] == "rigid_body+friction"  # the default, as the offline scenarios'
    assert fit["calibration"] is None  # no calibration logs: the std as fitted
    saved = json.loads((model / "residual.json").read_text())
    assert saved["prior_mean"]["friction"] is True


def test_fl_mismatch_with_the_saved_residual_improves_both_joints(flow, tmp_path):
    """`run fl-mismatch --residual M` exits 0 and reports baseline and improvement > 1 on both
    joints, the saved model named in the gp block."""
    out = tmp_path / "corrected"
    assert main(["run", "fl-mismatch", "--residual", str(flow["model"]), "--duration", "1",
                 "--no-replay", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert len(metrics["improvement"]) == 2 and min(metrics["improvement"]) > 1, metrics["improvement"]
    base, rms = metrics["baseline"]["rms_error"], metrics["tracking"]["rms_error"]
    assert metrics["improvement"] == pytest.approx([b / r for b, r in zip(base, rms, strict=True)])
    assert metrics["gp"]["selection"] == "saved"
    assert metrics["gp"]["residual"] == str(flow["model"].resolve())
    assert metrics["config"]["residual"] == str(flow["model"]) and metrics["config"]["sensors"] == "ideal"


def test_fit_with_calibration_logs_scales_the_std_and_checks_each_log(flow, tmp_path, capsys):
    """`gp-ctc fit LOG LOG --calibration-logs C C`: the std calibrated on the two other motions,
    each checked with the factor from the other; fit.json and residual.json record it, the
    command says it; the training and its held-out nMSE are those of the fit without them."""
    held = []
    for seed in (5, 7):
        held.append(tmp_path / f"held{seed}.csv")
        assert main(["run", "fl-random", "--seed", str(seed), "--duration", "2", "--log",
                     str(held[-1]), "--no-replay", "--out", str(tmp_path / f"run{seed}")]) == 0
    capsys.readouterr()
    model = tmp_path / "model"
    assert main(["fit", *map(str, flow["logs"]), "--calibration-logs", *map(str, held),
                 "--out", str(model)]) == 0
    assert "std calibrated on 2 held-out motions" in capsys.readouterr().out
    fit = json.loads((model / "fit.json").read_text())
    calibration = fit["calibration"]
    assert calibration["motions"] == 2 and calibration["logs"] == [str(p.resolve()) for p in held]
    assert len(calibration["scale"]) == 2 and all(k >= 0 for k in calibration["scale"])
    assert all(0.0 <= c <= 1.0 for c in calibration["coverage_2sigma"])
    saved = json.loads((model / "residual.json").read_text())
    assert saved["std_scale"] == calibration["scale"]
    assert saved["noise_scale"] == calibration["noise_scale"] and min(saved["noise_scale"]) >= 0
    plain = json.loads((flow["model"] / "fit.json").read_text())
    assert fit["held_out_nmse"] == plain["held_out_nmse"] and fit["n_train"] == plain["n_train"]


def test_a_calibration_log_that_is_a_training_log_exits_2(flow, tmp_path, capsys):
    log = str(flow["logs"][0])
    assert main(["fit", log, "--calibration-logs", log, "--out", str(tmp_path / "m")]) == 2
    assert "a calibration log must not be a training log as well" in capsys.readouterr().err
    assert not (tmp_path / "m").exists()


def test_fit_on_a_bad_log_exits_2_naming_the_file_and_row(flow, tmp_path, capsys):
    """A log with a NaN: `gp-ctc fit` exits 2, names the file, row and column, writes no model."""
    lines = flow["logs"][0].read_text().splitlines()
    fields = lines[99].split(",")
    fields[3] = "nan"
    lines[99] = ",".join(fields)
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    capsys.readouterr()
    assert main(["fit", str(flow["logs"][1]), str(bad), "--out", str(tmp_path / "m")]) == 2
    err = capsys.readouterr().err
    assert f"{bad}: row 100: column 'tau_joint1' is not a finite number" in err
    assert "Traceback" not in err and not (tmp_path / "m").exists()


def test_fit_on_a_log_of_other_joints_exits_2(flow, tmp_path, capsys):
    """A log whose joints are not the arm's: exit 2 naming both joint lists."""
    text = flow["logs"][0].read_text().replace("joint1", "shoulder", 2)
    other = tmp_path / "other.csv"
    other.write_text(text)
    assert main(["fit", str(other), "--out", str(tmp_path / "m")]) == 2
    assert "do not match the arm's ['joint1', 'joint2']" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["run", "gp-offline-known", "--residual", "{model}"], "--residual applies to fl-ideal, fl-mismatch"),
    (["run", "fl-mismatch", "--residual", "{tmp}/nowhere"], "no saved residual model there"),
    (["run", "fl-mismatch", "--log", "{tmp}/x.txt"], "x.txt: a sensor log is a .csv or .npz file"),
    (["fit", "{tmp}/missing.csv", "--out", "{tmp}/m"], "missing.csv: no such log file"),
])
def test_bad_sensing_and_model_flags_exit_2(argv, message, flow, tmp_path, capsys):
    """--residual on a GP scenario or without a model, --log with another extension, a missing
    log: exit 2 with a one-line message saying what."""
    argv = [a.format(model=flow["model"], tmp=tmp_path) for a in argv]
    out = ["--out", str(tmp_path / "run"), "--duration", "0.2", "--no-replay"] if argv[0] == "run" else []
    capsys.readouterr()
    assert main(argv + out) == 2
    err = capsys.readouterr().err
    assert message.format(tmp=tmp_path) in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.txt").exists() and not (tmp_path / "m").exists()


def test_sensors_flag_is_recorded_and_shapes_the_log(tmp_path):
    """`--sensors encoder` on fl-mismatch records "sensors": "encoder" with the resolution and
    logs encoder counts without dq; its default ideal sensing logs the exact q with dq."""
    enc, ideal = tmp_path / "enc", tmp_path / "ideal"
    assert main(["run", "fl-mismatch", "--sensors", "encoder", "--duration", "0.3", "--no-replay",
                 "--out", str(enc), "--log", str(enc / "log.npz")]) == 0
    assert main(["run", "fl-mismatch", "--duration", "0.3", "--no-replay", "--out", str(ideal),
                 "--log", str(ideal / "log.csv")]) == 0
    config = json.loads((enc / "metrics.json").read_text())["config"]
    assert config["sensors"] == "encoder" and config["encoder_resolution"] == ENCODER_RESOLUTION
    assert len(config["torque_noise"]) == 2 and all(s > 0 for s in config["torque_noise"])
    with np.load(enc / "log.npz", allow_pickle=False) as log:
        assert sorted(log.files) == ["joint_names", "q", "t", "tau"]
        counts = log["q"] / ENCODER_RESOLUTION
        assert np.abs(counts - np.round(counts)).max() < 1e-4
    assert json.loads((ideal / "metrics.json").read_text())["config"]["sensors"] == "ideal"
    header = (ideal / "log.csv").read_text().splitlines()[0]
    assert header == "t,q_joint1,q_joint2,tau_joint1,tau_joint2,dq_joint1,dq_joint2"
