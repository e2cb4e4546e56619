"""Sweeps on Dask: a killed sweep resumes without recomputing finished cells; a failed cell writes
error.txt and the sweep goes on; the summary has every cell; an existing cluster works the same."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gp_ctc.cli import main

pytestmark = pytest.mark.slow

SEEDS = 8


def _spec(tmp_path: Path, robots: str = '["planar-2r"]', seeds: int = SEEDS, duration: float = 2.0) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(f"""
[sweep]
scenarios = ["fl-mismatch"]
robots = {robots}
active_points = [10]
seeds = {list(range(seeds))}
duration = {duration}
""")
    return path


def _finished(out: Path) -> dict[str, tuple[int, int]]:
    """Cell folder -> (inode, mtime_ns) of its metrics.json, for every finished cell."""
    return {str(p.parent.relative_to(out)): (p.stat().st_ino, p.stat().st_mtime_ns)
            for p in out.glob("*/*/*/*/metrics.json")}


def test_a_sweep_killed_midway_finishes_only_the_rest(tmp_path):
    spec, out = _spec(tmp_path), tmp_path / "sweep"
    command = [sys.executable, "-m", "gp_ctc.cli", "sweep", str(spec), "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240
    while not _finished(out) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep, its Dask scheduler and worker processes
    proc.wait()
    before = _finished(out)
    assert 1 <= len(before) < SEEDS, f"kill landed after {len(before)} cells: {proc.stderr.read()!r}"
    assert not (out / "summary.csv").exists()

    assert main(["sweep", str(spec), "--out", str(out), "--workers", "2"]) == 0
    after = _finished(out)
    assert len(after) == SEEDS
    assert {k: after[k] for k in before} == before  # the finished cells were not recomputed
    summary = json.loads((out / "summary.json").read_text())
    folders = [f"fl-mismatch/planar-2r/m10/seed{s}" for s in range(SEEDS)]
    assert [r["folder"] for r in summary["rows"]] == folders
    assert summary["skipped"] == len(before) and summary["done"] == SEEDS - len(before)
    assert all(r["status"] in ("done", "skipped") and r["tracking.rms_error.0"] > 0 for r in summary["rows"])
    assert not [p for p in out.rglob(".*") if p.is_dir()]  # no killed run's temporary folder is left
    header = (out / "summary.csv").read_text().splitlines()[0].split(",")
    assert header[:7] == ["scenario", "robot", "m", "seed", "folder", "status", "error"]
    assert "tracking.rms_error.1" in header and "timing.step_us_p99" in header
    page = (out / "index.html").read_text()
    assert "fl-mismatch · planar-2r" in page and (out / "figures" / "fl-mismatch__planar-2r.png").is_file()


def test_a_failed_cell_is_written_down_and_the_sweep_goes_on_on_an_existing_cluster(tmp_path, capsys):
    from dask.distributed import LocalCluster

    (tmp_path / "broken.urdf").write_text("<robot name='broken'><link name='a'/>")
    spec, out = _spec(tmp_path, '["planar-2r", "broken.urdf"]', seeds=1, duration=0.2), tmp_path / "sweep"
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        code = main(["sweep", str(spec), "--out", str(out), "--scheduler", cluster.scheduler_address])
    assert code == 1
    assert "cell failed: fl-mismatch/broken/m10/seed0" in capsys.readouterr().err
    failed = out / "fl-mismatch" / "broken" / "m10" / "seed0"
    assert sorted(p.name for p in failed.iterdir()) == ["error.txt"]
    assert "broken.urdf" in (failed / "error.txt").read_text()
    rows = json.loads((out / "summary.json").read_text())["rows"]
    assert [r["status"] for r in rows] == ["done", "failed"]
    assert "broken.urdf" in rows[1]["error"] and "tracking.rms_error.0" not in rows[1]
    assert "error.txt" in (out / "index.html").read_text()

    (tmp_path / "broken.urdf").write_text(_nominal_urdf())  # mended: the re-run runs only that cell
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        assert main(["sweep", str(spec), "--out", str(out), "--scheduler", cluster.scheduler_address]) == 0
    names = {p.name for p in failed.iterdir()}
    assert "metrics.json" in names and "error.txt" not in names
    rows = json.loads((out / "summary.json").read_text())["rows"]
    assert [r["status"] for r in rows] == ["skipped", "done"]


def _nominal_urdf() -> str:
    from gp_ctc.arms.planar_2r import NOMINAL_URDF

    return Path(NOMINAL_URDF).read_text()


def test_an_unreachable_scheduler_is_exit_2(tmp_path, capsys):
    spec = _spec(tmp_path, seeds=1)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "s"), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert "--scheduler tcp://127.0.0.1:9" in capsys.readouterr().err


def test_workers_and_scheduler_together_are_exit_2(tmp_path, capsys):
    spec = _spec(tmp_path, seeds=1)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "s"), "--workers", "2",
                 "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert "--workers" in capsys.readouterr().err and not (tmp_path / "s").exists()
