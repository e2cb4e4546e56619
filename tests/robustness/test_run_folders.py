"""Run folders that are whole and one run's (issue 17, cases 1, 2 and 5).

Each test is one case of the issue: it fails on the code before the fix (runs wrote straight
into --out, with no lock, and recorded relative paths) and passes now. Runs are tiny 2R ones.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import gp_ctc.reproduce as reproduce_module
from gp_ctc.arms.planar_2r import NOMINAL_URDF
from gp_ctc.cli import main
from gp_ctc.errors import InputError
from gp_ctc.files import folder_lock
from gp_ctc.reproduce import EXPERIMENTS, check_recorded_config, reproduce
from gp_ctc.scenarios import RunConfig
from gp_ctc.sim.simulation import Rollout

TINY = ["--duration", "0.2", "--no-replay"]


def _run(out: Path, *extra: str, scenario: str = "fl-mismatch") -> int:
    return main(["run", scenario, "--out", str(out), *TINY, *extra])


def _siblings(out: Path) -> list[str]:
    """The hidden lock / temporary names of ``out`` in its parent."""
    return sorted(p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}."))


def _hold_lock_in_subprocess(out: Path) -> subprocess.Popen:
    """A process holding the lock of ``out`` until killed; returns once it holds it."""
    code = ("import sys, time\nfrom gp_ctc.files import folder_lock\n"
            "with folder_lock(sys.argv[1]):\n    print('held', flush=True)\n    time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, "-c", code, str(out)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_a_second_run_into_a_locked_folder_is_refused_naming_the_holder(tmp_path, capsys):
    """Case 1: while a run holds --out, another run into it exits 2 naming the holder's pid and
    writes nothing; once the holder is SIGKILLed its lock is taken over."""
    out = tmp_path / "X"
    holder = _hold_lock_in_subprocess(out)
    try:
        assert _run(out) == 2
        err = capsys.readouterr().err
        assert f"--out {out}: another gp_ctc run is writing this folder (pid {holder.pid} on " in err
        assert not out.exists()
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    assert _run(out) == 0  # the dead holder's lock is taken over
    assert (out / "metrics.json").is_file() and _siblings(out) == []


def test_a_lock_held_in_this_process_refuses_a_second_holder(tmp_path):
    """The lock is per open: even this process cannot take it twice."""
    with folder_lock(tmp_path / "X") as out, pytest.raises(InputError, match=f"pid {os.getpid()} on"):
        with folder_lock(out):
            pass


def test_a_rerun_replaces_the_previous_run_as_a_whole(tmp_path):
    """Case 2: a run with a replay and a written real.urdf, then one without either, into the same
    --out, leaves only the second run's files (the stale replay.html and real.urdf are gone)."""
    out = tmp_path / "X"
    assert main(["run", "fl-mismatch", "--urdf", str(NOMINAL_URDF), "--out", str(out),
                 "--duration", "0.2"]) == 0
    assert (out / "replay.html").is_file() and (out / "real.urdf").is_file()
    assert _run(out, "--seed", "3") == 0
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "rollout.npz", "tracking.png"]
    assert json.loads((out / "metrics.json").read_text())["config"]["seed"] == 3
    assert _siblings(out) == []


def test_a_failed_run_leaves_the_previous_run_untouched(tmp_path, monkeypatch, capsys):
    """A run that fails half-way (here: its figure) leaves --out as the previous run left it and
    no temporary folder."""
    out = tmp_path / "X"
    assert _run(out) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def broken_plot(*args, **kwargs):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr("gp_ctc.scenarios.plot_tracking", broken_plot)
    assert _run(out, "--seed", "5") == 1
    assert "disk on fire" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before and _siblings(out) == []


def test_a_folder_holding_something_else_is_refused(tmp_path, capsys):
    """--out on a folder of other files is exit 2 naming it, and the files stay."""
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert _run(out) == 2
    assert f"--out {out}: the folder holds files that are not a gp_ctc run (notes.txt)" in \
        capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_the_leftovers_of_a_sigkilled_run_are_removed_by_the_next_run(tmp_path):
    """Case 2: a run SIGKILLed while writing leaves its temporary folder and lock; the next run
    into the same --out removes the folder (its pid is dead), takes over the lock and succeeds.
    A temporary folder of a live process is left alone."""
    out = tmp_path / "X"
    proc = subprocess.Popen([sys.executable, "-m", "gp_ctc.cli", "run", "fl-mismatch", "--out",
                             str(out), "--duration", "60", "--no-replay"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 30
    while not any(".tmp-" in n for n in _siblings(out)) and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    leftovers = [n for n in _siblings(out) if ".tmp-" in n]
    assert leftovers == [n for n in leftovers if f".tmp-{proc.pid}-" in n] and len(leftovers) == 1
    live = tmp_path / f".X.tmp-{os.getpid()}-0123abcd"  # this process is alive: not a leftover
    live.mkdir()
    assert _run(out) == 0
    assert _siblings(out) == [live.name] and (out / "metrics.json").is_file()


def test_paths_in_the_meta_are_absolute_so_replay_works_from_another_folder(tmp_path, monkeypatch):
    """Case 5: `run --urdf arm/nominal.urdf --out o` from one folder records absolute paths
    (the rollout's arm source, metrics.json's config) that name the final folder, so `replay`
    from another folder draws the same arm."""
    work, elsewhere = tmp_path / "work", tmp_path / "elsewhere"
    (work / "arm").mkdir(parents=True)
    elsewhere.mkdir()
    shutil.copy(NOMINAL_URDF, work / "arm" / "nominal.urdf")
    monkeypatch.chdir(work)
    assert main(["run", "fl-mismatch", "--urdf", "arm/nominal.urdf", "--out", "o", *TINY]) == 0
    meta = Rollout.load(work / "o" / "rollout.npz").meta
    config = json.loads((work / "o" / "metrics.json").read_text())["config"]
    real = str(work / "o" / "real.urdf")
    assert meta["arm_source"]["urdf"] == meta["real_urdf"] == config["real_urdf"] == real
    assert config["urdf"] == str(work / "arm" / "nominal.urdf")
    monkeypatch.chdir(elsewhere)
    assert main(["replay", str(work / "o" / "rollout.npz"), "--out", "r.html"]) == 0
    assert (elsewhere / "r.html").stat().st_size > 100_000


def test_an_input_inside_the_folder_a_run_replaces_is_refused(tmp_path, capsys):
    """--real-urdf pointing into --out (say the previous run's real.urdf) would vanish with the
    previous run: exit 2 naming both."""
    out = tmp_path / "X"
    assert main(["run", "fl-mismatch", "--urdf", str(NOMINAL_URDF), "--out", str(out), *TINY]) == 0
    assert main(["run", "fl-mismatch", "--urdf", str(NOMINAL_URDF), "--real-urdf",
                 str(out / "real.urdf"), "--out", str(out), *TINY]) == 2
    assert f"--real-urdf {out / 'real.urdf'} is inside --out {out}" in capsys.readouterr().err


def _fake_run(seed_written: int | None = None):
    """A stand-in for run_scenario that writes a finished run's metrics.json in no time,
    recording ``seed_written`` instead of the requested seed when given."""
    def fake(name, config, out_dir, progress=None):
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        recorded = dict(vars(config), duration=0.2)
        if seed_written is not None:
            recorded["seed"] = seed_written
        metrics = {"scenario": name, "config": recorded, "gp": None,
                   "tracking": {"rms_error": [1e-3, 2e-3]}, "timing": {"realtime_factor": 20.0}}
        (out / "metrics.json").write_text(json.dumps(metrics))
        return metrics
    return fake


def test_reproduce_builds_its_page_from_disk_and_refuses_a_folder_of_another_run(tmp_path, monkeypatch):
    """Case 2 (reproduce): a folder whose metrics.json records another seed than the request is
    refused, naming the folder and the field; no summary.json or index.html is written."""
    monkeypatch.setattr(reproduce_module, "run_scenario", _fake_run(seed_written=0))
    with pytest.raises(InputError, match=r"fl-ideal: its metrics.json records seed = 0, this "
                                         r"reproduce asked for 1"):
        reproduce(tmp_path, RunConfig(seed=1, duration=0.2, replay=False))
    assert not (tmp_path / "summary.json").exists() and not (tmp_path / "index.html").exists()
    monkeypatch.setattr(reproduce_module, "run_scenario", _fake_run())
    reproduce(tmp_path, RunConfig(seed=1, duration=0.2, replay=False))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["seed"] == 1 and len(summary["rows"]) == len(EXPERIMENTS)


def test_an_interrupted_reproduce_leaves_no_page_describing_other_folders(tmp_path, monkeypatch):
    """Case 2 (reproduce): `reproduce --seed 1` interrupted after its first folder removes the
    summary.json and index.html of the earlier seed-0 reproduce instead of leaving them."""
    monkeypatch.setattr(reproduce_module, "run_scenario", _fake_run())
    reproduce(tmp_path, RunConfig(seed=0, duration=0.2, replay=False))
    assert (tmp_path / "index.html").is_file()
    calls = []

    def interrupted(name, config, out_dir, progress=None):
        if calls:
            raise KeyboardInterrupt
        calls.append(name)
        return _fake_run()(name, config, out_dir)

    monkeypatch.setattr(reproduce_module, "run_scenario", interrupted)
    with pytest.raises(KeyboardInterrupt):
        reproduce(tmp_path, RunConfig(seed=1, duration=0.2, replay=False))
    assert not (tmp_path / "summary.json").exists() and not (tmp_path / "index.html").exists()


def test_reproduce_into_a_locked_folder_is_refused(tmp_path):
    """Two reproduce into one --out: the second is refused while the first holds the folder."""
    with folder_lock(tmp_path / "results"), pytest.raises(InputError, match="another gp_ctc run"):
        reproduce(tmp_path / "results", RunConfig(duration=0.2, replay=False))


def test_a_real_run_passes_the_reproduce_check_and_another_seed_does_not(tmp_path):
    """check_recorded_config on a real run's metrics.json: the same request passes, another
    seed or scenario is named."""
    out = tmp_path / "fl-ideal"
    assert _run(out, "--seed", "2", scenario="fl-ideal") == 0
    asked = RunConfig(seed=2, duration=0.2, replay=False).resolved()
    assert check_recorded_config(out, "fl-ideal", asked)["config"]["seed"] == 2
    with pytest.raises(InputError, match="records seed = 2, this reproduce asked for 0"):
        check_recorded_config(out, "fl-ideal", RunConfig(duration=0.2, replay=False).resolved())
    with pytest.raises(InputError, match="records scenario = 'fl-ideal'"):
        check_recorded_config(out, "fl-mismatch", asked)
