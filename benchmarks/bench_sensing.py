"""Learning from what a robot measures (2R): encoder against ideal sensing, estimator errors,
the online loop's step times with learning, and logs -> ``gp-ctc fit`` -> ``--residual``.

Run: ``.venv/bin/python benchmarks/bench_sensing.py [--seeds 5]``; writes the ``sensing``
section of benchmarks/RESULTS.md. Run it alone on the machine: the step times are wall-clock.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _results import fmt_values as _fmt  # noqa: E402
from _results import machine_line, write_section  # noqa: E402

import gp_ctc  # noqa: E402
from gp_ctc.arms.pairs import load_nominal_arm  # noqa: E402
from gp_ctc.learning.saved import fit_from_logs  # noqa: E402
from gp_ctc.learning.targets import estimate_states, smooth_torques  # noqa: E402
from gp_ctc.scenarios import RunConfig, run_scenario  # noqa: E402
from gp_ctc.sim.logs import SensorLog  # noqa: E402
from gp_ctc.sim.sensors import ENCODER_RESOLUTION, Sensors  # noqa: E402

LOAD_BEFORE = "n/a"
SCENARIOS = {"gp-offline-known": 20.0, "gp-offline-unknown": 5.0, "gp-online": 10.0}
M = 50
REOPTIMIZING = "encoder, re-optimising"
"""gp-online with the report's online re-optimisation (every 200 updates, in the background
worker), beside the default that keeps the physically scaled hyperparameters."""
VARIANTS = {"encoder": ("encoder", {}), "ideal": ("ideal", {}),
            REOPTIMIZING: ("encoder", {"online_reoptimize_every": 200})}


def learning_runs(seeds: int, tmp: Path) -> dict:
    """results[(scenario, variant)] = list of metrics, one per seed."""
    results: dict = {}
    for seed in range(seeds):
        for name in SCENARIOS:
            variants = list(VARIANTS) if name == "gp-online" else ["encoder", "ideal"]
            for variant in variants:
                sensing, options = VARIANTS[variant]
                out = tmp / f"{name}-{len(options)}-{sensing}-{seed}"
                config = RunConfig(seed=seed, active_points=M, replay=False, sensors=sensing,
                                   options=options)
                results.setdefault((name, variant), []).append(run_scenario(name, config, out))
                print(f"seed {seed} {name} {variant} done", file=sys.stderr, flush=True)
    return results


def learning_table(results: dict) -> str:
    rows = ["| scenario, m = 50 | sensing | improvement j1 / j2, min–max over seeds | worst | "
            "target | status | step p99 / max [µs] (median over seeds) |", "|---|---|---|---|---|---|---|"]
    for (name, sensing), runs in results.items():
        imp = np.array([r["improvement"] for r in runs])
        spread = " / ".join(f"{lo:.3g}–{hi:.3g}" for lo, hi in zip(imp.min(0), imp.max(0), strict=True))
        worst = float(imp.min())
        target = SCENARIOS[name]
        p99 = np.median([r["timing"]["step_us_p99"] for r in runs])
        top = np.median([r["timing"]["step_us_max"] for r in runs])
        status = ("met" if worst >= target else "NOT met") if sensing == "encoder" else "(beside)"
        rows.append(f"| {name} | {sensing} | {spread} | {worst:.1f}× | ≥ {target:.0f}× | {status} | "
                    f"{p99:.0f} / {top:.0f} |")
    return "\n".join(rows)


def loop_table(results: dict) -> str:
    """The online loop's step times against the issue's targets (the default and the
    re-optimising variant), and the re-optimisations' times in the worker."""
    rows = ["| gp-online, m = 50, seeds 0–4 | measured (worst seed) | target | status |",
            "|---|---|---|---|"]
    for variant in ("encoder", REOPTIMIZING):
        runs = results[("gp-online", variant)]
        p99 = max(r["timing"]["step_us_p99"] for r in runs)
        top = max(r["timing"]["step_us_max"] for r in runs)
        rows += [f"| {variant}: step time p99, learning included | {p99:.0f} µs | ≤ 200 µs | "
                 f"{'met' if p99 <= 200 else 'NOT met'} |",
                 f"| {variant}: step time max, learning included | {top:.0f} µs | ≤ 1000 µs | "
                 f"{'met' if top <= 1000 else 'NOT met'} |"]
        split = [r["gp"]["online"].get("step_us_p99_by_learning") for r in runs]
        for key, label in (("with", "steps that did learning work"), ("without", "steps without")):
            values = [x[key]["p99"] for x in split if x and x[key]["p99"] is not None]
            share = np.mean([x[key]["steps"] / (x["with"]["steps"] + x["without"]["steps"])
                             for x in split if x])
            if values:
                rows.append(f"| {variant}: step time p99, {label} ({100 * share:.0f} % of steps) | "
                            f"{max(values):.0f} µs | – | – |")
        reopt = [r["gp"]["online"].get("reoptimize", {}) for r in runs]
        med = [x["seconds_median"] for x in reopt if x.get("seconds_median") is not None]
        worst = [x["seconds_max"] for x in reopt if x.get("seconds_max") is not None]
        if med:
            rows.append(f"| {variant}: re-optimisation in the worker process (off the loop), "
                        f"median / max | {1e3 * float(np.median(med)):.1f} / {1e3 * max(worst):.1f} "
                        "ms | – | – |")
    return "\n".join(rows)


def estimator_table(results: dict) -> str:
    """Target and feedback estimation errors from the encoder runs, and at a coarse encoder."""
    known = results[("gp-offline-known", "encoder")]
    est = [r["gp"]["target_estimation"] for r in known]
    ctl = [r["estimation"] for r in known]
    rows = ["| estimate (2R, encoder 2^20 counts/turn) | RMS error j1 / j2 | against |", "|---|---|---|",
            f"| controller's q̇ (Kalman, causal) | {_fmt(np.mean([c['dq_rms_error'] for c in ctl], 0))} "
            "rad/s | true q̇ |",
            f"| target q̇ (Savitzky–Golay, L = 25) | {_fmt(np.mean([e['dq_rms_error'] for e in est], 0))} "
            "rad/s | true q̇ |",
            f"| target q̈ | {_fmt(np.mean([e['ddq_rms_error'] for e in est], 0))} rad/s² | exact q̈ at "
            "each control instant |",
            f"| target q̈ | {_fmt(np.mean([e['ddq_rms_error_filtered'] for e in est], 0))} rad/s² | "
            "exact q̈ through the same filter |"]
    encoders = (("2^20 counts/turn", ENCODER_RESOLUTION), ("0.01° (DLR LWR)", np.deg2rad(0.01)))
    for label, resolution in encoders:
        e = _estimate_reference_run(resolution)
        rows.append(f"| reference run, {label}: Kalman q̇ / SG q̇ / SG q̈ (filtered truth) | "
                    f"{_fmt(e[0])} / {_fmt(e[1])} / {_fmt(e[2])} | truth |")
    return "\n".join(rows)


def _estimate_reference_run(resolution: float) -> list[np.ndarray]:
    arms = gp_ctc.load_arm_pair("planar-2r")
    traj = gp_ctc.reference_trajectory(arms.nominal)
    r = gp_ctc.simulate(arms.real, gp_ctc.ComputedTorque(arms.nominal), traj,
                        sensors=Sensors("encoder", resolution=resolution))
    log = SensorLog.from_rollout(r, arms.nominal.joint_names)
    _, dq, ddq = estimate_states(log)
    inner = slice(25, len(log) - 25)
    rms = [np.sqrt(np.mean((r.dq_est - r.dq) ** 2, 0)),
           np.sqrt(np.mean((dq - r.dq)[inner] ** 2, 0)),
           np.sqrt(np.mean((ddq - smooth_torques(r.ddq))[inner] ** 2, 0))]
    return rms


def fit_flow(seeds: int, tmp: Path) -> str:
    """fl-random logs (seeds 0..S-1) -> gp-ctc fit -> fl-mismatch --residual."""
    logs = []
    for seed in range(seeds):
        path = tmp / f"log{seed}.csv"
        run_scenario("fl-random", RunConfig(seed=seed, replay=False, log=str(path)), tmp / f"random{seed}")
        logs.append(path)
    report = fit_from_logs(load_nominal_arm("planar-2r"), logs, tmp / "model", M)
    out = run_scenario("fl-mismatch", RunConfig(replay=False, residual=str(tmp / "model")), tmp / "fl")
    imp = out["improvement"]
    status = "met" if min(imp) >= 5 else "NOT met"
    return ("| logs | samples used | held-out nMSE | fl-mismatch --residual improvement | target | status |\n"
            "|---|---|---|---|---|---|\n"
            f"| {seeds} × `gp-ctc run fl-random --log` (encoder) | {report['samples_used']} | "
            f"{_fmt(report['held_out_nmse'])} | {_fmt(imp)} | ≥ 5× on both joints | {status} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    warnings.simplefilter("ignore", RuntimeWarning)
    global LOAD_BEFORE
    LOAD_BEFORE = " / ".join(f"{x:.2f}" for x in os.getloadavg())
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        results = learning_runs(args.seeds, tmp)
        flow = fit_flow(args.seeds, tmp)
    text = (
        "## Learning from what the robot measures: encoder against ideal sensing, 2R "
        "(`benchmarks/bench_sensing.py`)\n\n"
        f"{machine_line()}\n\n"
        f"Seeds 0–{args.seeds - 1}, m = {M}. *encoder*: the controller sees Kalman estimates of "
        "encoder positions (2^20 counts a turn), offline data come from logs of the nominal "
        "controller on the real plant (smoothed over ±25 samples) and online targets from a "
        "fixed-lag smoother (15 samples' lag); offline fits and `gp-ctc fit` put the GPs on the "
        "default rigid-body + friction prior mean; "
        "*ideal*: the exact state, the report's setting; *re-optimising*: gp-online with the "
        "report's online re-optimisation of the hyperparameters (every 200 updates, in a "
        "background worker) instead of the default physically scaled ones. Step times cover the "
        "robot computer's "
        "work in one control period (estimation, control with the GP mean, online learning); "
        "not the simulated sensors and plant, nor the GP std recorded for the report (the "
        "control law does not use it).\n\n"
        f"{learning_table(results)}\n\n### The online loop's step time\n\n{loop_table(results)}\n\n"
        f"Load average before the timed runs: {LOAD_BEFORE}; docs/gp-notes.md has the step-time "
        "analysis (rounds 5–6: an ordinary online update of one joint is one work item, a compiled "
        "call for the window's O(m²) factor work; an insertion two more, a re-optimisation's "
        "refactorisation one per 25 window points; at most one item per step until 20 wait)."
        f"\n\n### Estimation errors\n\n{estimator_table(results)}\n\n"
        f"### Logs, `gp-ctc fit`, `--residual`\n\n{flow}\n"
    )
    write_section("sensing", text)
    print(text)


if __name__ == "__main__":
    main()
