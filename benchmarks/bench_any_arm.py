"""fl-mismatch and gp-offline-unknown (m = 100) on UR5 and Panda, over several seeds.

Run: ``.venv/bin/python benchmarks/bench_any_arm.py [--seeds 3] [--robots ur5 panda]``; writes
the ``any_arm`` section of benchmarks/RESULTS.md. Each seed draws a new real arm (the seeded
10–20 % perturbation), new training trajectories and new noise; the unseen trajectory is fixed.
Target (issue 6): the GP cuts the unseen trajectory's RMS error by ≥ 3× on every joint.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _results import machine_line, write_section  # noqa: E402

from gp_ctc.scenarios import RunConfig, run_scenario  # noqa: E402

TARGET = 3.0
M = 100


def run(robots: list[str], seeds: int) -> dict:
    """results[robot] = list of (fl-mismatch metrics, gp-offline-unknown metrics) per seed."""
    results: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for robot in robots:
            for seed in range(seeds):
                config = RunConfig(robot=robot, seed=seed, active_points=M, replay=False)
                pair = tuple(run_scenario(name, config, Path(tmp) / f"{robot}-{name}-{seed}")
                             for name in ("fl-mismatch", "gp-offline-unknown"))
                results.setdefault(robot, []).append(pair)
                imp = pair[1]["improvement"]
                print(f"{robot} seed {seed}: improvement {np.round(imp, 2)}", file=sys.stderr,
                      flush=True)
    return results


def _fmt(values, spec: str = ".3g") -> str:
    return " / ".join(format(v, spec) for v in values)


def markdown(results: dict) -> str:
    rows = ["| arm | seed | fl-mismatch RMS [rad] | unseen, no GP, RMS [rad] | unseen, GP, RMS [rad] | "
            "improvement (per joint) | test nMSE | fit [s] | GP loop real-time factor |",
            "|---|---|---|---|---|---|---|---|---|"]
    verdict = ["| arm | seeds meeting ≥ 3× on every joint | worst joint (worst seed) |", "|---|---|---|"]
    for robot, runs in results.items():
        met = 0
        for seed, (fl, gp) in enumerate(runs):
            imp = np.array(gp["improvement"])
            met += bool(np.all(imp >= TARGET))
            marked = " / ".join(f"**{v:.3g}**" if v < TARGET else f"{v:.3g}" for v in imp)
            rows.append(
                f"| {robot} | {seed} | {_fmt(fl['tracking']['rms_error'], '.2e')} | "
                f"{_fmt(gp['baseline']['rms_error'], '.2e')} | {_fmt(gp['tracking']['rms_error'], '.2e')} | "
                f"{marked} | {_fmt(gp['gp']['test_nmse'], '.2g')} | {gp['gp']['fit_seconds']:.0f} | "
                f"{gp['timing']['realtime_factor']:.1f}× |")
        worst = min(float(np.min(gp["improvement"])) for _, gp in runs)
        verdict.append(f"| {robot} | {met} of {len(runs)} | {worst:.2f}× |")
    return (
        "## UR5 and Panda: fl-mismatch and gp-offline-unknown, m = 100 "
        "(`benchmarks/bench_any_arm.py`)\n\n"
        f"{machine_line()}. Bold: below the 3× target. Each seed is a different real arm.\n\n"
        + "\n".join(rows) + "\n\n### Target: ≥ 3× on every joint\n\n" + "\n".join(verdict) + "\n"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--robots", nargs="+", default=["ur5", "panda"])
    args = parser.parse_args()
    text = markdown(run(args.robots, args.seeds))
    write_section("any_arm", text)
    print(text)


if __name__ == "__main__":
    main()
