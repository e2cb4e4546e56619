"""fl-mismatch and gp-offline-unknown (m = 100) on UR5 and Panda, over several seeds.

Run: ``.venv/bin/python benchmarks/bench_any_arm.py [--seeds 5] [--robots ur5 panda]
[--prior-mean rigid-body] [--out DIR] [--workers N]``; writes the ``any_arm`` section of
benchmarks/RESULTS.md (``any_arm_rigid_body`` with the rigid-body regressor under the GPs). The
runs are the sweep ``benchmarks/sweeps/any_arm.toml`` (into ``--out``, resumed if it holds part of
it; a temporary folder by default). Each seed draws a new real arm (the seeded 10–20 %
perturbation), new training trajectories and new noise; the unseen trajectory is fixed.
Target (issue 6): the GP cuts the unseen trajectory's RMS error by ≥ 3× on every joint.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _results import fmt_values as _fmt  # noqa: E402
from _results import machine_line, write_section  # noqa: E402
from _sweeps import spec_with, sweep  # noqa: E402

from gp_ctc.arms.pairs import load_arm_pair, unseen_trajectory  # noqa: E402
from gp_ctc.scenarios import RunConfig, timed_simulation  # noqa: E402
from gp_ctc.sim.simulation import tracking_metrics  # noqa: E402

TARGET = 3.0
M = 100


def perfect_model_rms(robot: str, seed: int, work_dir: Path) -> list[float]:
    """RMS error on the unseen trajectory with the real arm's own model in the controller: the
    floor a perfect residual would reach (zero-order hold and RK4 error only)."""
    arms = load_arm_pair(robot, seed=seed, work_dir=work_dir)
    config = RunConfig(robot=robot, seed=seed)
    rollout, _ = timed_simulation(arms.real, config.controller(arms.real),
                                  unseen_trajectory(arms.nominal), config)
    return tracking_metrics(rollout)["rms_error"]


def run(robots: list[str], seeds: int, prior_mean: str = "zero", out: Path | None = None,
        workers: int | None = None) -> dict:
    """results[robot] = list of (fl-mismatch, gp-offline-unknown metrics, perfect-model RMS)."""
    grid = {"robots": robots, "seeds": list(range(seeds))}
    with tempfile.TemporaryDirectory() as tmp:
        out = out or Path(tmp) / "sweep"
        if prior_mean == "zero":
            metrics = sweep(spec_with("any_arm", **grid), out, workers)
        else:  # the prior mean is an option of the GP scenario only: two sweeps
            metrics = sweep(spec_with("any_arm", **grid, scenarios=["fl-mismatch"]), out / "nominal", workers)
            metrics |= sweep(spec_with("any_arm", **grid, scenarios=["gp-offline-unknown"],
                                       options={"prior_mean": prior_mean.replace("_", "-")}), out, workers)
        results: dict = {}
        for robot in robots:
            for seed in range(seeds):
                fl, gp = (metrics[f"{name}/{robot}/m{M}/seed{seed}"]
                          for name in ("fl-mismatch", "gp-offline-unknown"))
                results.setdefault(robot, []).append((fl, gp, perfect_model_rms(robot, seed, Path(tmp))))
    return results


def _active(n_active: list[int]) -> str:
    """``M each``, or every joint's count when the selection stopped short of M somewhere (the
    kernel's numerical rank on the data was below M: the rest of the points were redundant)."""
    return f"{M} each" if min(n_active) == M else " / ".join(str(n) for n in n_active)


def markdown(results: dict, prior_mean: str = "zero") -> str:
    rows = ["| arm | seed | fl-mismatch RMS [rad] | unseen, no GP, RMS [rad] | unseen, GP, RMS [rad] | "
            "improvement (per joint) | perfect model's improvement | test nMSE | active points | "
            "fit [s] | GP loop real-time factor |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    verdict = ["| arm | seeds meeting ≥ 3× on every joint | worst joint (worst seed) |", "|---|---|---|"]
    for robot, runs in results.items():
        met = 0
        for seed, (fl, gp, floor) in enumerate(runs):
            imp = np.array(gp["improvement"])
            best = np.array(gp["baseline"]["rms_error"]) / np.array(floor)
            met += bool(np.all(imp >= TARGET))
            marked = " / ".join(f"**{v:.3g}**" if v < TARGET else f"{v:.3g}" for v in imp)
            rows.append(
                f"| {robot} | {seed} | {_fmt(fl['tracking']['rms_error'], '.2e')} | "
                f"{_fmt(gp['baseline']['rms_error'], '.2e')} | {_fmt(gp['tracking']['rms_error'], '.2e')} | "
                f"{marked} | {_fmt(best, '.0f')} | {_fmt(gp['gp']['test_nmse'], '.2g')} | "
                f"{_active(gp['gp']['n_active'])} | {gp['gp']['fit_seconds']:.0f} | "
                f"{gp['timing']['realtime_factor']:.1f}× |")
        worst = min(float(np.min(gp["improvement"])) for _, gp, _ in runs)
        verdict.append(f"| {robot} | {met} of {len(runs)} | {worst:.2f}× |")
    under = "" if prior_mean == "zero" else ", GPs on the rigid-body prior mean"
    command = "bench_any_arm.py --seeds " + str(len(next(iter(results.values()))))
    command += "" if prior_mean == "zero" else " --prior-mean rigid-body"
    return (
        f"## UR5 and Panda: fl-mismatch and gp-offline-unknown, m = 100{under} "
        "(`benchmarks/bench_any_arm.py`)\n\n"
        f"{machine_line()}; `{command}`. Bold: below the 3× target. Each seed is a different real arm. "
        "*Perfect model*: the real arm's own model in the controller (what an exact residual "
        "would give; only the zero-order hold and RK4 errors remain).\n\n"
        + "\n".join(rows) + "\n\n### Target: ≥ 3× on every joint\n\n" + "\n".join(verdict) + "\n"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--robots", nargs="+", default=["ur5", "panda"])
    parser.add_argument("--prior-mean", default="zero", choices=["zero", "rigid-body"])
    parser.add_argument("--out", type=Path, help="the sweep's folder (kept; a re-run resumes it)")
    parser.add_argument("--workers", type=int, help="Dask worker processes (default: one per core)")
    args = parser.parse_args()
    prior_mean = args.prior_mean.replace("-", "_")
    text = markdown(run(args.robots, args.seeds, prior_mean, args.out, args.workers), prior_mean)
    write_section("any_arm" if prior_mean == "zero" else f"any_arm_{prior_mean}", text)
    print(text)


if __name__ == "__main__":
    main()
