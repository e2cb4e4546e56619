"""The report's experiments on the 2R arm, over several seeds, against the issue's targets.

Run: ``.venv/bin/python benchmarks/bench_learning.py [--seeds 3] [--out DIR] [--workers N]``;
writes the ``learning`` section of benchmarks/RESULTS.md. The runs are the sweep
``benchmarks/sweeps/learning.toml`` (into ``--out``, resumed if it holds part of it; a temporary
folder by default). Each seed draws new training trajectories, noise and (for
``gp-offline-random``) a new random active set; the reference and unseen trajectories are fixed.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _results import fmt_values as _fmt  # noqa: E402
from _results import machine_line, write_section  # noqa: E402
from _sweeps import spec_with, sweep  # noqa: E402

from gp_ctc.reproduce import EXPERIMENTS, summary_row  # noqa: E402

TARGETS = {  # (scenario, m): (minimum improvement on every joint, what it is compared with)
    ("gp-offline-known", 50): 20.0,
    ("gp-offline-unknown", 50): 5.0,
    ("gp-online", 50): 10.0,
}


def run(seeds: int, out: Path | None = None, workers: int | None = None) -> dict:
    """rows[(scenario, m)] = list of summary rows (``report.summary_row``), one per seed."""
    spec = spec_with("learning", seeds=list(range(seeds)))
    with tempfile.TemporaryDirectory() as tmp:
        metrics = sweep(spec, out or Path(tmp) / "sweep", workers)
    results: dict = {}
    for seed in range(seeds):
        for name, m in EXPERIMENTS:
            folder = f"{name}/planar-2r/m{m or 50}/seed{seed}"
            results.setdefault((name, m), []).append(summary_row(folder, metrics[folder]))
    return results


def table(results: dict) -> str:
    rows = ["| scenario | m | RMS error [rad] (j1 / j2) | improvement, min–max over seeds | "
            "test nMSE | mean GP std [N m] | fit [s] | real-time factor |",
            "|---|---|---|---|---|---|---|---|"]
    for (name, m), runs in results.items():
        rms = np.mean([r["rms_error"] for r in runs], axis=0)
        rtf = np.median([r["realtime_factor"] for r in runs])
        if runs[0]["m"] is None:
            rows.append(f"| {name} | – | {_fmt(rms)} | – | – | – | – | {rtf:.0f}× |")
            continue
        imp = np.array([r["improvement"] for r in runs])
        nmse = [r["test_nmse"] for r in runs if r["test_nmse"] is not None]
        std = np.mean([r["mean_std"] for r in runs], axis=0)
        fits = [r["fit_seconds"] for r in runs if r["fit_seconds"] is not None]
        spread = " / ".join(f"{lo:.3g}–{hi:.3g}" for lo, hi in zip(imp.min(0), imp.max(0), strict=True))
        rows.append(f"| {name} | {m} | {_fmt(rms)} | {spread} | "
                    f"{_fmt(np.mean(nmse, axis=0)) if nmse else '–'} | {_fmt(std)} | "
                    f"{f'{np.mean(fits):.2f}' if fits else '–'} | "
                    f"{rtf:.0f}× |")
    return "\n".join(rows)


def verdicts(results: dict) -> str:
    lines = ["| target | measured (worst joint, worst seed) | status |", "|---|---|---|"]
    for (name, m), target in TARGETS.items():
        worst = float(np.min([r["improvement"] for r in results[(name, m)]]))
        lines.append(f"| {name}, m = {m}: ≥ {target:.0f}× on both joints | {worst:.1f}× | "
                     f"{'met' if worst >= target else 'NOT met'} |")
    for m in (10, 50):
        me = np.array([r["improvement"] for r in results[("gp-offline-known", m)]])
        rnd = np.array([r["improvement"] for r in results[("gp-offline-random", m)]])
        wins = int(np.sum(np.all(me > rnd, axis=1)))
        ratio = np.exp(np.mean(np.log(me / rnd), axis=0))
        lines.append(f"| ME beats random selection, m = {m} | ME / random improvement (geometric "
                     f"mean) {_fmt(ratio)}; ME better on both joints in {wins}/{len(me)} seeds | "
                     f"{'met' if wins == len(me) else ('mixed' if wins else 'NOT met')} |")
    rtf = min(r["realtime_factor"] for r in results[("gp-offline-known", 50)])
    lines.append(f"| 1 kHz loop with the GP (m = 50) ≥ 20× real time | {rtf:.1f}× (slowest seed) | "
                 f"{'met' if rtf >= 20 else 'NOT met'} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--out", type=Path, help="the sweep's folder (kept; a re-run resumes it)")
    parser.add_argument("--workers", type=int, help="Dask worker processes (default: one per core)")
    args = parser.parse_args()
    warnings.simplefilter("ignore", RuntimeWarning)
    results = run(args.seeds, args.out, args.workers)
    text = (
        "## GP-corrected computed torque on the 2R arm (`benchmarks/bench_learning.py`)\n\n"
        f"{machine_line()}\n\n"
        f"Every experiment of `gp-ctc reproduce` for seeds 0–{args.seeds - 1}; RMS errors, nMSE "
        "and std are means over seeds. Improvement = RMS error under the nominal model alone / "
        "RMS error with the GP, on the same trajectory.\n\n"
        f"{table(results)}\n\n### Targets\n\n{verdicts(results)}\n"
    )
    write_section("learning", text)
    print(text)


if __name__ == "__main__":
    main()
