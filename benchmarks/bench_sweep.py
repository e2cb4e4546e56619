"""The any-arm study as a sweep: 1 against 2 Dask workers on this machine, same results cell by cell.

Run: ``.venv/bin/python benchmarks/bench_sweep.py [--seeds 5] [--keep DIR] [--by-hand]``;
writes the ``sweep`` section of benchmarks/RESULTS.md. The study is
``benchmarks/sweeps/any_arm.toml`` (UR5 and Panda, fl-mismatch and gp-offline-unknown, m = 100):
run from scratch on an embedded LocalCluster of 2 worker processes, then of 1, and with
``--by-hand`` on a cluster started as a user would by hand (``dask scheduler``, then ``dask worker
tcp://127.0.0.1:PORT --nworkers 2 --nthreads 1``; started after the embedded runs, so that its
idle processes do not take their CPU) through ``--scheduler``. ``--keep DIR`` keeps the
2-worker sweep's folder (``bench_any_arm.py --out DIR`` then formats its section from it
without re-running).
Target (issue 16): 2 workers ≥ 1.7× faster than 1, the same results cell by cell.
"""

from __future__ import annotations

import argparse
import contextlib
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _results import machine_line, write_section  # noqa: E402
from _sweeps import spec_with  # noqa: E402

from gp_ctc.progress import Progress  # noqa: E402
from gp_ctc.sweep import run_sweep  # noqa: E402
from gp_ctc.sweep.summary import summary_rows  # noqa: E402

TARGET = 1.7
COMPARED = ("improvement", "tracking.rms_error", "gp.test_nmse", "gp.n_active")


def _timed(spec, out: Path, workers: int | None = None, scheduler: str | None = None):
    """(wall seconds, summary rows, summed cell seconds) of one sweep from scratch into ``out``."""
    shutil.rmtree(out, ignore_errors=True)
    result = run_sweep(spec, out, workers, scheduler, Progress(enabled=True, stream=sys.stderr))
    if result.failed:
        raise SystemExit("cells failed: " + "; ".join(f"{o.folder}: {o.message}" for o in result.failed))
    return result.wall_seconds, summary_rows(spec, out, result.outcomes), sum(
        o.seconds for o in result.outcomes)


@contextlib.contextmanager
def _by_hand_cluster(port: int = 8786, workers: int = 2) -> Iterator[str]:
    """``dask scheduler`` and ``dask worker`` as separate commands, as a user starts them; yields
    the scheduler's address once the workers have joined, stops both after."""
    from dask.distributed import Client

    dask = str(Path(sys.executable).with_name("dask"))
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([dask, "scheduler", "--port", str(port), "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        time.sleep(3)
        procs.append(subprocess.Popen([dask, "worker", address, "--nworkers", str(workers),
                                       "--nthreads", "1", "--no-dashboard"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(workers, timeout=60)
        yield address
    finally:
        for proc in reversed(procs):
            proc.terminate()
            proc.wait(timeout=30)


def _differences(a: list[dict], b: list[dict]) -> float:
    """Largest relative difference between two sweeps' compared figures, over every cell."""
    worst = 0.0
    for ra, rb in zip(a, b, strict=True):
        for key in (k for k in ra if k.startswith(COMPARED)):
            x, y = ra[key], rb.get(key)
            if x is None and y is None:
                continue
            worst = max(worst, float(abs(x - y) / max(abs(x), abs(y), 1e-300)))
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--keep", type=Path, help="keep the 2-worker sweep's folder here")
    parser.add_argument("--by-hand", action="store_true",
                        help="also run on a scheduler and workers started as separate commands")
    args = parser.parse_args()
    spec = spec_with("any_arm", seeds=list(range(args.seeds)))
    with tempfile.TemporaryDirectory() as tmp:
        runs = {"LocalCluster, 2 workers": _timed(spec, args.keep or Path(tmp) / "w2", 2),
                "LocalCluster, 1 worker": _timed(spec, Path(tmp) / "w1", 1)}
        if args.by_hand:
            with _by_hand_cluster() as address:
                runs["`dask scheduler` + `dask worker --nworkers 2 --nthreads 1`, `--scheduler`"] = \
                    _timed(spec, Path(tmp) / "ext", scheduler=address)
    one = runs["LocalCluster, 1 worker"][0]
    reference = runs["LocalCluster, 2 workers"][1]
    rows = ["| engine | wall [s] | cells' own run time, summed [s] | speedup over 1 worker | "
            "largest relative difference to the 2-worker sweep's figures |", "|---|---|---|---|---|"]
    for label, (wall, cells, summed) in runs.items():
        rows.append(f"| {label} | {wall:.0f} | {summed:.0f} | {one / wall:.2f}× | "
                    f"{_differences(reference, cells):.1g} |")
    speedup = one / runs["LocalCluster, 2 workers"][0]
    same = _differences(reference, runs["LocalCluster, 1 worker"][1]) == 0.0
    cells = len(reference)
    slowest = max(r["timing.wall_seconds"] for r in reference)
    text = (
        "## The any-arm study as a sweep: 1 against 2 workers (`benchmarks/bench_sweep.py`)\n\n"
        f"{machine_line()}; `bench_sweep.py --seeds {args.seeds}"
        f"{' --by-hand' if args.by_hand else ''}`. `benchmarks/sweeps/any_arm.toml`: {cells} "
        f"cells (UR5 and Panda, seeds 0–{args.seeds - 1}, fl-mismatch and gp-offline-unknown at "
        f"m = 100), each sweep from scratch; the slowest cell took {slowest:.0f} s. Compared: "
        f"{', '.join(COMPARED)}, per joint.\n\n" + "\n".join(rows) + "\n\n"
        f"Target: 2 workers ≥ {TARGET}× faster than 1 with the same results cell by cell: "
        f"{speedup:.2f}×, {'identical' if same else 'NOT identical'} — "
        f"**{'met' if speedup >= TARGET and same else 'NOT met'}**.\n"
    )
    write_section("sweep", text)
    print(text)
    print(f"speedup {speedup:.2f}, identical {same}, cells {len(reference)}; "
          f"median cell {np.median([r['timing.wall_seconds'] for r in reference]):.0f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
