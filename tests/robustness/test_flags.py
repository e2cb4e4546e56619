"""Bounds on every flag of run, reproduce and fit, each named in its message (issue 17, case 7).

Every case exits 2 before any simulation or fit starts; before the fix `--duration inf` was a
traceback-free exit 1 (OverflowError), `--duration 1e-9` a one-sample run (exit 0), `--duration
1e6` a 7.5 GiB allocation, `--active-points 5000` minutes of silence, `--seed -1` an unnamed
ValueError (exit 1) and `--out` on a file or a read-only folder exit 1.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import gp_ctc.files
from gp_ctc.cli import main
from gp_ctc.errors import InputError
from gp_ctc.scenarios import MAX_ACTIVE_POINTS, MAX_DURATION, MIN_CONTROL_PERIODS, RunConfig


def _code(argv: list[str], capsys) -> tuple[int, str]:
    """Exit code and stderr of ``gp-ctc argv`` (argparse's errors exit by SystemExit)."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err


RUN = ["run", "fl-ideal", "--no-replay"]


@pytest.mark.parametrize("argv, message", [
    ([*RUN, "--duration", "inf"], "argument --duration: must be > 0 and finite, got inf"),
    ([*RUN, "--duration", "nan"], "argument --duration: must be > 0 and finite, got nan"),
    ([*RUN, "--duration", "-1"], "argument --duration: must be > 0"),
    ([*RUN, "--duration", "soon"], "argument --duration: not a number: 'soon'"),
    ([*RUN, "--duration", "1e-9"], "--duration 1e-09 s is shorter than 10 control periods (0.01 s"),
    ([*RUN, "--duration", "0.009"], "--duration 0.009 s is shorter than 10 control periods"),
    ([*RUN, "--duration", "1e6"], "--duration 1e+06 s is longer than the maximum 600 s (MAX_DURATION)"),
    ([*RUN, "--active-points", "5000"], "--active-points must be an integer in [1, 2000]"),
    ([*RUN, "--active-points", "0"], "argument --active-points: must be >= 1, got 0"),
    ([*RUN, "--seed", "-1"], "argument --seed: must be >= 0, got -1"),
    ([*RUN, "--seed", "1.5"], "argument --seed: not an integer: '1.5'"),
    (["reproduce", "--seed", "-1"], "argument --seed: must be >= 0, got -1"),
    (["fit", "log.csv", "--out", "m", "--seed", "-1"], "argument --seed: must be >= 0, got -1"),
    (["fit", "log.csv", "--out", "m", "--active-points", "5000"],
     "--active-points must be an integer in [1, 2000]"),
])
def test_every_out_of_bounds_flag_exits_2_naming_it(argv, message, capsys, tmp_path, monkeypatch):
    """Each bad value is exit 2 with a message naming its flag, and nothing is written."""
    monkeypatch.chdir(tmp_path)
    code, err = _code(argv, capsys)
    assert code == 2 and message in err, err
    assert "Traceback" not in err and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["run", "reproduce", "fit"])
def test_out_on_a_file_exits_2_naming_it(command, capsys, tmp_path):
    """--out on a file is bad input (exit 2, naming the flag and the file), not a runtime failure."""
    target = tmp_path / "F"
    target.write_text("not a folder")
    argv = {"run": [*RUN, "--duration", "0.2"], "reproduce": ["reproduce", "--no-replay"],
            "fit": ["fit", str(tmp_path / "log.csv")]}[command]
    code, err = _code([*argv, "--out", str(target)], capsys)
    assert code == 2 and f"--out {target}: is a file, not a folder" in err, err
    assert target.read_text() == "not a folder"


@pytest.mark.parametrize("command", ["run", "reproduce", "fit"])
@pytest.mark.parametrize("where", ["folder", "parent"])
def test_out_on_a_read_only_folder_exits_2_naming_it(command, where, capsys, tmp_path, monkeypatch):
    """--out on a read-only folder (or inside one) is exit 2 naming it. The tests run as root,
    who may write anywhere, so the permission check itself is what is made to say no."""
    locked = tmp_path / "ro"
    locked.mkdir()
    out = locked if where == "folder" else locked / "sub"
    real_access = os.access

    def access(path, mode, *args, **kwargs):
        if Path(path) == locked and mode & os.W_OK:
            return False
        return real_access(path, mode, *args, **kwargs)

    monkeypatch.setattr(gp_ctc.files.os, "access", access)
    argv = {"run": [*RUN, "--duration", "0.2"], "reproduce": ["reproduce", "--no-replay"],
            "fit": ["fit", str(tmp_path / "log.csv")]}[command]
    code, err = _code([*argv, "--out", str(out)], capsys)
    expected = "the folder is read-only" if where == "folder" else f"its parent folder {locked} is read-only"
    assert code == 2 and f"--out {out}: {expected}" in err, err
    assert list(locked.iterdir()) == []


def test_the_bounds_themselves_are_accepted():
    """The documented limits are inclusive: 10 control periods, MAX_DURATION, 1 and
    MAX_ACTIVE_POINTS active points, seed 0."""
    assert MIN_CONTROL_PERIODS == 10 and MAX_DURATION == 600.0 and MAX_ACTIVE_POINTS == 2000
    RunConfig(duration=MIN_CONTROL_PERIODS * 1e-3, active_points=1, seed=0)
    RunConfig(duration=MAX_DURATION, active_points=MAX_ACTIVE_POINTS)


@pytest.mark.parametrize("fields, flag", [
    ({"duration": float("inf")}, "--duration"),
    ({"duration": 1e-9}, "--duration"),
    ({"duration": 1e6}, "--duration"),
    ({"active_points": 0}, "--active-points"),
    ({"active_points": 5000}, "--active-points"),
    ({"active_points": 2.5}, "--active-points"),
    ({"seed": -1}, "--seed"),
])
def test_the_library_config_checks_the_same_bounds(fields, flag):
    """RunConfig (what gp_ctc.run_scenario takes) applies the same bounds, naming the flag."""
    with pytest.raises(InputError, match=flag):
        RunConfig(**fields)
