"""The gp-ctc command: list, run, exit codes, metrics.json contract, scripts."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gp_ctc.arms.perturbation import LinkPerturbation, perturb_urdf
from gp_ctc.arms.planar_2r import NOMINAL_URDF
from gp_ctc.cli import main
from gp_ctc.learning.residual import GPResidual
from gp_ctc.scenarios import SCENARIOS

ROOT = Path(__file__).resolve().parent.parent


def test_list_shows_every_registered_scenario(capsys):
    """`gp-ctc list` prints every scenario of the registry, the contract's six among them, with
    its description."""
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(SCENARIOS)
    for line, scenario in zip(lines, SCENARIOS.values(), strict=True):
        assert line.split(maxsplit=1)[1] == scenario.description
    assert {"fl-ideal", "fl-mismatch", "gp-offline-known", "gp-offline-unknown",
            "gp-offline-random", "gp-online"} <= set(SCENARIOS)


def test_every_scenario_has_its_script():
    """scripts/<scenario with underscores>.py exists for every scenario, and no script names a
    scenario that is not registered."""
    scripts = {p.stem for p in (ROOT / "scripts").glob("*.py")} - {"any_arm"}
    assert scripts == {name.replace("-", "_") for name in SCENARIOS}
    for name in SCENARIOS:
        text = (ROOT / "scripts" / f"{name.replace('-', '_')}.py").read_text()
        assert f'run_from_script("{name}")' in text


def test_run_writes_the_metrics_contract(tmp_path):
    """`gp-ctc run fl-mismatch` writes metrics.json with the contract's fields and tracking.png."""
    out = tmp_path / "run"
    assert main(["run", "fl-mismatch", "--out", str(out), "--duration", "0.5", "--no-replay"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["scenario"] == "fl-mismatch" and metrics["gp"] is None
    assert metrics["config"]["duration"] == pytest.approx(0.5)
    assert metrics["config"]["kp"] == [1000.0, 1000.0]
    for key in ("rms_error", "max_error", "final_error"):
        assert len(metrics["tracking"][key]) == 2
    for key in ("wall_seconds", "step_us_median", "step_us_p99", "realtime_factor"):
        assert metrics["timing"][key] > 0
    assert (out / "tracking.png").stat().st_size > 10_000
    assert (out / "rollout.npz").is_file() and not (out / "replay.html").exists()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", "no-such"], "unknown scenario 'no-such'"),
        (["run", "fl-ideal", "--urdf", "/nonexistent.urdf"], "/nonexistent.urdf: no such URDF"),
        (["run", "fl-ideal", "--robot", "r2d2"], "unknown example-robot-data arm 'r2d2'"),
        (["replay", "/nonexistent/rollout.npz"], "no such rollout file"),
    ],
)
def test_bad_input_exits_2_with_a_message(argv, message, capsys, tmp_path):
    """Bad scenario names, files and arms exit with code 2 and say what is wrong."""
    assert main([*argv, *(["--out", str(tmp_path)] if argv[0] == "run" else [])]) == 2
    assert message in capsys.readouterr().err


def test_prior_mean_on_a_scenario_that_does_not_take_it_exits_2(capsys, tmp_path):
    """--prior-mean is checked against the scenario's declared options, before anything runs."""
    assert main(["run", "gp-online", "--prior-mean", "rigid-body", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--prior-mean applies to gp-offline-known, gp-offline-unknown, gp-offline-random" in err
    assert not (tmp_path / "metrics.json").exists()


def test_gp_query_without_a_residual_exits_2(capsys, tmp_path):
    """--gp-query on a nominal-model scenario without --residual would change nothing: exit
    2 naming the flag, before anything runs."""
    assert main(["run", "fl-mismatch", "--gp-query", "measured", "--out", str(tmp_path)]) == 2
    assert "--gp-query applies to the GP scenarios" in capsys.readouterr().err
    assert not (tmp_path / "metrics.json").exists()


def test_residual_basis_only_on_offline_scenarios(capsys, tmp_path):
    assert main(["run", "gp-online", "--residual-basis", "acceleration", "--out", str(tmp_path)]) == 2
    assert "--residual-basis applies to gp-offline-known" in capsys.readouterr().err
    assert main(["run", "gp-online", "--residual-basis", "combined", "--out", str(tmp_path)]) == 2
    assert "--residual-basis applies to gp-offline-known" in capsys.readouterr().err


def test_gp_query_reaches_the_run_options():
    """--gp-query becomes the run's gp_query option, recorded in metrics.json's config;
    without it the option is left to the default (the desired velocity)."""
    from gp_ctc.cli import build_parser
    from gp_ctc.learning.options import LearningOptions
    from gp_ctc.run_flags import config_from_args as _config

    parse = build_parser().parse_args
    given = _config(parse(["run", "gp-online", "--gp-query", "desired-velocity"]))
    assert given.options == {"gp_query": "desired_velocity"}
    basis = _config(parse(["run", "gp-offline-unknown", "--residual-basis", "acceleration"]))
    assert basis.options == {"residual_basis": "acceleration"}
    both = _config(parse(["run", "gp-offline-unknown", "--residual-basis", "combined"]))
    assert LearningOptions.from_config(both).residual_basis == "combined"
    default = _config(parse(["run", "gp-online"]))
    assert default.options == {} and LearningOptions.from_config(default).gp_query == "desired_velocity"


def test_diverging_run_exits_1_with_one_line(tmp_path, capsys):
    """A real arm 100x lighter than the model makes the loop gains 100x too high: the run
    diverges, which is a runtime failure (exit 1), reported in one line without a traceback."""
    light = perturb_urdf(NOMINAL_URDF, tmp_path / "light.urdf",
                         {"link1": LinkPerturbation(mass=0.01), "link2": LinkPerturbation(mass=0.01)})
    argv = ["run", "fl-mismatch", "--real-urdf", str(light), "--no-replay", "--out", str(tmp_path / "r")]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith("gp-ctc: failed: DivergenceError: ") and err.count("\n") == 1
    assert not (tmp_path / "r" / "metrics.json").exists()
    assert main(["--debug", *argv]) == 1
    assert "Traceback (most recent call last)" in capsys.readouterr().err


def test_failed_cholesky_in_a_fit_exits_1(tmp_path, capsys, monkeypatch):
    """numpy's LinAlgError is a ValueError, yet a factorisation that fails is a runtime failure:
    exit 1, not 2."""

    def failing_fit(self, data):
        np.linalg.cholesky(-np.eye(3))  # raises LinAlgError: not positive definite

    monkeypatch.setattr(GPResidual, "fit", failing_fit)
    assert main(["run", "gp-offline-known", "--duration", "0.2", "--no-replay",
                 "--out", str(tmp_path)]) == 1
    assert "gp-ctc: failed: LinAlgError: " in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["run", "fl-ideal", "--duration", "-1"], "--duration: must be > 0"),
    (["run", "fl-ideal", "--no-such-flag"], "unrecognized arguments: --no-such-flag"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
])
def test_bad_flag_exits_2(argv, message, capsys):
    """argparse rejects a bad flag, value or command with exit code 2, naming it."""
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_script_runs_the_same_scenario_with_the_same_flags(tmp_path):
    """scripts/fl_ideal.py accepts gp-ctc run's flags and writes the same outputs."""
    out = tmp_path / "script"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "fl_ideal.py"), "--out", str(out),
         "--duration", "0.2", "--no-replay"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads((out / "metrics.json").read_text())["scenario"] == "fl-ideal"


def test_replay_rebuilds_the_arm_from_the_rollout(tmp_path, capsys):
    """`gp-ctc replay` reloads the run's real arm from the rollout's meta; without it, exit 2."""
    from gp_ctc.sim.simulation import Rollout

    out = tmp_path / "run"
    assert main(["run", "fl-mismatch", "--out", str(out), "--duration", "0.2", "--no-replay"]) == 0
    html = tmp_path / "again.html"
    assert main(["replay", str(out / "rollout.npz"), "--out", str(html)]) == 0
    assert html.stat().st_size > 100_000
    rollout = Rollout.load(out / "rollout.npz")
    source = rollout.meta.pop("arm_source")
    rollout.meta.update(real_urdf=source["urdf"], package_dirs=[], locked_joints=[])
    rollout.save(tmp_path / "old.npz")  # the meta of earlier versions still replays
    assert main(["replay", str(tmp_path / "old.npz"), "--out", str(tmp_path / "old.html")]) == 0
    for key in ("real_urdf", "package_dirs", "locked_joints"):
        rollout.meta.pop(key)
    rollout.save(tmp_path / "bare.npz")
    assert main(["replay", str(tmp_path / "bare.npz")]) == 2
    assert "bare.npz: rollout meta lacks 'arm_source'" in capsys.readouterr().err


@pytest.mark.parametrize("improvement, warned", [([2.0, 0.5], "2 (0.5x)"), ([2.0, 3.0], None)])
def test_run_warns_when_the_gp_made_a_joint_worse(improvement, warned, capsys, tmp_path, monkeypatch):
    """A GP run whose correction tracks worse than the nominal model on some joint says which,
    on stderr; a run that helps every joint says nothing more."""
    import gp_ctc.scenarios

    def fake_run(name, config, out, progress):
        return {"tracking": {"rms_error": [1e-3, 1e-3]}, "improvement": improvement,
                "timing": {"realtime_factor": 5.0}}

    monkeypatch.setattr(gp_ctc.scenarios, "run_scenario", fake_run)
    assert main(["run", "gp-offline-unknown", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    if warned:
        assert f"warning: the GP correction made joint {warned} track worse" in err
    else:
        assert "warning" not in err
