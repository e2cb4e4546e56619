"""The plant-effects study (issue 14, part 4): what each model of the error buys on arms with friction.

Run: ``.venv/bin/python benchmarks/bench_plant.py [--seeds 5] [--arms ur5 panda] [--m 100]
[--no-2r] [--no-mujoco] [--quick] [--state DIR] [--fresh] [--results FILE]``; writes the
``plant`` section of benchmarks/RESULTS.md (``--quick``: a 1-seed, m = 20, 2 s smoke run whose
section goes to a file in its state folder instead).

1. UR5 and Panda with ``effects="full"`` (the real arm: the seeded 10-20 % perturbation of
   masses, COMs and inertias, plus the arm's documented friction, armature, payload,
   saturation and lag; docs/plant.md), seeds 0..N-1, the unseen motion, encoder sensing. Per
   arm and seed, the improvement per joint (baseline RMS / RMS, the baseline being the nominal
   model alone on the same motion, plant and sensors) of
   (a) the perfect rigid-body model (the real arm's own URDF in the controller: friction,
       armature and payload still unknown),
   (b) the GPs alone (``gp-offline-unknown``, prior mean zero),
   (c) the parametric mean alone (the rigid-body + friction regressor fitted on the same
       training data, no GPs),
   (d) the parametric mean + GPs (``gp-offline-unknown``, prior mean rigid_body+friction).
   Targets: (d) >= 3x on every joint in every run; on each run's worst joint (of (d)) better
   than (b) and than (c) there. The planar 2R with full effects gets the same four.
2. MuJoCo beside Pinocchio (seed 0, full effects): fl-mismatch RMS error (its default ideal
   sensing, reference motion), gp-offline-unknown improvement (GPs alone) and each loop's
   real-time factor.

The training data of (b), (c) and (d) depend only on the arm, seed, plant and sensors (the
prior mean is fitted after them), so they are recorded once per arm and seed and shared: the
offline scenario's own data path (``learning.offline._datasets``) behind a one-entry cache.
Finished runs are kept in a JSON file in the state folder and the section is rewritten after
each run, so an interrupted study resumes where it stopped.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _results import RESULTS_PATH, State, machine_line, write_section  # noqa: E402
from _results import fmt_values as _fmt  # noqa: E402

from gp_ctc.arms.pairs import load_arm_pair  # noqa: E402
from gp_ctc.learning import offline as _offline  # noqa: E402
from gp_ctc.learning.options import LearningOptions  # noqa: E402
from gp_ctc.learning.rigid_body_mean import RigidBodyMean  # noqa: E402
from gp_ctc.progress import QUIET  # noqa: E402
from gp_ctc.scenarios import RunConfig, get_scenario, run_scenario, timed_simulation  # noqa: E402
from gp_ctc.sim.control import DEFAULT_GP_QUERY  # noqa: E402
from gp_ctc.sim.simulation import tracking_metrics  # noqa: E402

TARGET = 3.0
SCENARIO = "gp-offline-unknown"
TWO_R = "planar-2r"
METHODS = {
    "a": "perfect rigid-body model",
    "b": "GPs alone",
    "c": "parametric mean alone",
    "d": "parametric mean + GPs",
}
QUICK = {"m": 20, "duration": 2.0, "trajectories_per_joint": 1, "em_starts": 1}


# ---------------------------------------------------------------------- shared training data
_original_datasets = _offline._datasets
_cache: dict = {}


def _shared_datasets(scenario, arms, config, opts, extra, progress):
    """``offline._datasets`` behind a one-entry cache keyed on everything the data depend on
    (not the prior mean, which is fitted on them afterwards)."""
    key = repr((scenario.name, arms.name, _config_key(config),
                dataclasses.replace(opts, prior_mean="zero"), len(extra)))
    if key not in _cache:
        _cache.clear()
        _cache[key] = _original_datasets(scenario, arms, config, opts, extra, progress)
    return _cache[key]


def _config_key(config: RunConfig) -> tuple:
    options = {k: v for k, v in config.options.items() if k != "prior_mean"}
    return (config.robot, config.seed, config.plant, config.effects, config.sensors,
            config.duration, config.dt, config.substeps, json.dumps(options, sort_keys=True))


_offline._datasets = _shared_datasets


class MeanOnly:
    """A fitted parametric mean as the controller's residual, without GPs (std zero)."""

    def __init__(self, mean: RigidBodyMean) -> None:
        self.mean, self.nv = mean, mean.model.nv

    def predict_step(self, q, dq, v):
        return self.mean.predict_one(q, dq, v), np.zeros(self.nv)


# ---------------------------------------------------------------------- the runs
def _config(robot: str, seed: int, m: int, quick: bool, prior_mean: str = "zero",
            plant: str = "pinocchio", sensors: str | None = "encoder") -> RunConfig:
    options = {"prior_mean": prior_mean}  # "zero" too: not the library's default
    duration = None
    if quick:
        nv = {"planar-2r": 2, "ur5": 6, "panda": 7}.get(robot, 6)
        options.update(n_trajectories=QUICK["trajectories_per_joint"] * nv,
                       em_starts=QUICK["em_starts"])
        duration = QUICK["duration"]
    return RunConfig(robot=robot, seed=seed, active_points=m, replay=False, sensors=sensors,
                     plant=plant, effects="full", duration=duration, options=options)


def _scenario_record(metrics: dict) -> dict:
    rec = {"rms": metrics["tracking"]["rms_error"],
           "realtime_factor": metrics["timing"]["realtime_factor"]}
    if "improvement" in metrics:
        rec.update(improvement=metrics["improvement"], baseline=metrics["baseline"]["rms_error"])
    if metrics.get("gp"):
        rec.update(fit_seconds=metrics["gp"]["fit_seconds"], n_active=metrics["gp"]["n_active"],
                   test_nmse=metrics["gp"]["test_nmse"])
    return rec


def run_gp(robot: str, seed: int, m: int, quick: bool, prior_mean: str, plant: str,
           work: Path) -> dict:
    """(b) or (d): gp-offline-unknown as ``gp-ctc run`` does it."""
    out = work / f"{robot}-{seed}-{prior_mean}-{plant}"
    try:
        return _scenario_record(run_scenario(SCENARIO, _config(robot, seed, m, quick, prior_mean,
                                                              plant), out))
    finally:
        shutil.rmtree(out, ignore_errors=True)


def run_floor_and_mean(robot: str, seed: int, m: int, quick: bool, work: Path) -> dict:
    """(a) and (c), each against the nominal model alone on the same plant, motion and sensors."""
    config = _config(robot, seed, m, quick, "rigid_body+friction")
    scenario = get_scenario(SCENARIO)
    arms = load_arm_pair(robot, seed=seed, work_dir=work)
    traj = scenario.trajectory_for(arms.nominal, seed)

    def rms(model, residual=None):
        rollout, seconds = timed_simulation(config.plant_for(arms), config.controller(model, residual),
                                            traj, config, sensors=config.sensors_for(scenario, arms))
        return np.array(tracking_metrics(rollout)["rms_error"]), float(rollout.t[-1]) / seconds

    base, _ = rms(arms.nominal)
    perfect, _ = rms(arms.real)
    opts = LearningOptions.from_config(config).resolved(arms, config.sensors_for(scenario, arms).kind)
    data, _, _, _ = _offline._datasets(scenario, arms, config, opts, [], QUIET)
    mean = RigidBodyMean(arms.nominal, friction=True).fit(data)
    with_mean, rtf = rms(arms.nominal, MeanOnly(mean))
    return {
        "baseline": base.tolist(),
        "a": {"rms": perfect.tolist(), "improvement": (base / perfect).tolist()},
        "c": {"rms": with_mean.tolist(), "improvement": (base / with_mean).tolist(),
              "realtime_factor": rtf, "n_train": len(data)},
    }


def run_fl(robot: str, plant: str, m: int, quick: bool, work: Path) -> dict:
    """fl-mismatch with its default sensing (ideal) on the full-effects plant."""
    out = work / f"{robot}-fl-{plant}"
    try:
        return _scenario_record(run_scenario("fl-mismatch", _config(robot, 0, m, quick, plant=plant,
                                                                   sensors=None), out))
    finally:
        shutil.rmtree(out, ignore_errors=True)


# ---------------------------------------------------------------------- state and driver


def _attempt(state: State, key: str, fn, *args) -> None:
    if state.get(key) is not None:
        print(f"[bench_plant] {key}: done before, kept", file=sys.stderr, flush=True)
        return
    start = time.perf_counter()
    print(f"[bench_plant] {key}: running", file=sys.stderr, flush=True)
    try:
        value = fn(*args)
    except Exception as exc:  # noqa: BLE001 - a failed run is recorded, the study goes on
        traceback.print_exc()
        value = {"error": f"{type(exc).__name__}: {exc}".splitlines()[0][:200]}
    value["seconds"] = time.perf_counter() - start
    state.put(key, value)
    if "error" in value:
        shown = value["error"]
    elif "residual" in value:
        shown = f"energy-balance residual {value['residual']:.1e}"
    elif "a" in value:
        shown = (f"(a) {np.round(value['a']['improvement'], 2).tolist()}, "
                 f"(c) {np.round(value['c']['improvement'], 2).tolist()}")
    else:
        shown = np.round(value.get("improvement", value["rms"]), 4).tolist()
    print(f"[bench_plant] {key}: {shown} ({value['seconds']:.0f} s)", file=sys.stderr, flush=True)


def energy_balance(robot: str, work: Path) -> dict:
    """The full-effects Pinocchio plant's energy balance over the reference run (5 s, the
    nominal controller, automatic sub-steps): ΔE (kinetic with the rotors, + potential) against
    ∫τ·q̇ dt − ∫τ_f·q̇ dt, the residual relative to |W_applied| + |W_friction|."""
    from gp_ctc.arms.pairs import reference_trajectory
    from gp_ctc.sim.control import ComputedTorque
    from gp_ctc.sim.effects import full_effects
    from gp_ctc.sim.plant import EffectsPlant
    from gp_ctc.sim.simulation import simulate

    pair = load_arm_pair(robot, work_dir=work)
    plant = EffectsPlant(pair.real, full_effects(robot), track_work=True)
    start = time.perf_counter()
    rollout = simulate(plant, ComputedTorque(pair.nominal), reference_trajectory(pair.nominal))
    seconds = time.perf_counter() - start
    delta = sum(plant.energy()) - sum(plant.energy(rollout.q[0], rollout.dq[0]))
    exchanged = abs(plant.work_applied) + abs(plant.work_friction)
    return {"delta_e": delta, "work_applied": plant.work_applied, "work_friction": plant.work_friction,
            "residual": abs(delta - plant.work_applied + plant.work_friction) / exchanged,
            "substeps": plant.settings["substeps"], "realtime_factor": float(rollout.t[-1]) / seconds}


def study(args, state: State, work: Path, flush) -> None:
    """Seed by seed (every arm at seed 0, then MuJoCo beside Pinocchio, then seed 1, ...), so
    that an interrupted study has whole seeds; the energy balances first (seconds)."""
    arms = list(args.arms) + ([TWO_R] if args.two_r else [])
    for robot in arms:
        _attempt(state, f"energy/{robot}", energy_balance, robot, work)
        flush()
    for seed in range(args.seed_from, args.seeds):
        for robot in arms:
            for prior, tag in (("zero", "b"), ("rigid_body+friction", "d")):
                _attempt(state, f"{robot}/{seed}/{tag}", run_gp, robot, seed, args.m, args.quick,
                         prior, "pinocchio", work)
                flush()
            _attempt(state, f"{robot}/{seed}/ac", run_floor_and_mean, robot, seed, args.m,
                     args.quick, work)
            flush()
        if seed == 0 and args.mujoco:
            _mujoco(args, state, work, flush)


def _mujoco(args, state: State, work: Path, flush) -> None:
    """fl-mismatch on both plants and gp-offline-unknown on MuJoCo, seed 0 (the peer of the
    latter is the study's seed-0 GPs-alone run)."""
    for robot in args.arms:
        for plant in ("pinocchio", "mujoco"):
            _attempt(state, f"mujoco/{robot}/fl/{plant}", run_fl, robot, plant, args.m,
                     args.quick, work)
            flush()
        _attempt(state, f"mujoco/{robot}/gp/mujoco", run_gp, robot, 0, args.m, args.quick,
                 "zero", "mujoco", work)
        flush()


# ---------------------------------------------------------------------- markdown
def _bold_below(values, target=TARGET) -> str:
    return " / ".join(f"**{v:.3g}**" if v < target else f"{v:.3g}" for v in values)


def _run_values(state: State, robot: str, seed: int) -> dict:
    """Per method: improvement array, or an error string, or None (not run yet)."""
    out = {}
    ac = state.get(f"{robot}/{seed}/ac")
    for tag in "abcd":
        rec = ac if tag in "ac" else state.get(f"{robot}/{seed}/{tag}")
        if rec is None:
            out[tag] = None
        elif "error" in rec:
            out[tag] = rec["error"]
        else:
            out[tag] = np.array((rec[tag] if tag in "ac" else rec)["improvement"])
    return out


def _cell(value, bold: bool = False) -> str:
    if value is None:
        return "—"
    if isinstance(value, str):
        return f"error: {value}"
    return _bold_below(value) if bold else _fmt(value)


def _rec_cell(rec, what) -> str:
    if rec is None:
        return "—"
    if "error" in rec:
        return f"error: {rec['error']}"
    return what(rec)


def _rtf(rec) -> str:
    return f"{rec['realtime_factor']:.1f}×"


def markdown(args, state: State, started: str, load_before: str) -> str:
    arms = list(args.arms) + ([TWO_R] if args.two_r else [])
    seeds = range(args.seeds)
    rows = ["| arm | seed | nominal alone, RMS [rad] | (a) perfect rigid-body model | (b) GPs alone | "
            "(c) parametric mean alone | (d) parametric mean + GPs |", "|---|---|---|---|---|---|---|"]
    verdicts = ["| arm | seed | (d) ≥ 3× on every joint | (d)'s worst joint | (d) there | (b) there | "
                "(c) there | (d) better than either alone there |", "|---|---|---|---|---|---|---|---|"]
    summary = ["| arm | runs: (d) ≥ 3× on every joint | runs: (d) beats (b) and (c) on its worst joint | "
               "lowest (d) improvement (seed, joint) | lowest (b) / (c) / (a) improvement |",
               "|---|---|---|---|---|"]
    cost = ["| arm | seed | training samples | fit (b) / (d) [s] | loop real-time factor (b) / (c) / (d) |",
            "|---|---|---|---|---|"]
    done = total = 0
    base_dev = None  # (a)/(c)'s own baseline against the scenario runs' baseline
    for robot in arms:
        met3 = metboth = counted = 0
        lows = {t: (np.inf, None, None) for t in "abcd"}
        for seed in seeds:
            vals = _run_values(state, robot, seed)
            total += 4
            done += sum(v is not None for v in vals.values())
            ac = state.get(f"{robot}/{seed}/ac") or {}
            base = ac.get("baseline") or (state.get(f"{robot}/{seed}/b") or {}).get("baseline")
            for tag in "bd":
                other = (state.get(f"{robot}/{seed}/{tag}") or {}).get("baseline")
                if ac.get("baseline") and other:
                    base_dev = max(base_dev or 0.0, float(np.max(np.abs(np.array(ac["baseline"])
                                                                 / np.array(other) - 1))))
            rows.append(f"| {robot} | {seed} | {_fmt(base, '.2e') if base else '—'} | "
                        + " | ".join(_cell(vals[t], bold=t == "d") for t in "abcd") + " |")
            for t in "abcd":
                if isinstance(vals[t], np.ndarray):
                    j = int(np.argmin(vals[t]))
                    if vals[t][j] < lows[t][0]:
                        lows[t] = (float(vals[t][j]), seed, j + 1)
            d = vals["d"]
            if isinstance(d, np.ndarray):
                counted += 1
                j = int(np.argmin(d))
                ok3 = bool(np.all(d >= TARGET))
                others = [vals[t][j] if isinstance(vals[t], np.ndarray) else None for t in "bc"]
                ok_both = all(o is not None and d[j] > o for o in others)
                met3 += ok3
                metboth += ok_both
                fmt_o = [f"{o:.3g}" if o is not None else "—" for o in others]
                verdicts.append(f"| {robot} | {seed} | {'yes' if ok3 else '**no**'} "
                                f"(min {d.min():.3g}) | {j + 1} | {d[j]:.3g} | {fmt_o[0]} | {fmt_o[1]} | "
                                f"{'yes' if ok_both else '**no**'} |")
            elif isinstance(d, str):
                counted += 1  # a failed run meets no target
                verdicts.append(f"| {robot} | {seed} | error: {d} | — | — | — | — | — |")
            b, dd = state.get(f"{robot}/{seed}/b") or {}, state.get(f"{robot}/{seed}/d") or {}
            c = ac.get("c") or {}
            rtf = " / ".join(f"{r['realtime_factor']:.1f}×" if "realtime_factor" in r else "—"
                             for r in (b, c, dd))
            fits = " / ".join(f"{r['fit_seconds']:.0f}" if "fit_seconds" in r else "—" for r in (b, dd))
            cost.append(f"| {robot} | {seed} | {c.get('n_train', '—')} | {fits} | {rtf} |")
        low = lows["d"]
        low_d = f"{low[0]:.3g}× (seed {low[1]}, joint {low[2]})" if low[1] is not None else "—"
        low_o = " / ".join(f"{lows[t][0]:.3g}×" if lows[t][1] is not None else "—" for t in "bca")
        summary.append(f"| {robot} | {met3} of {counted} | {metboth} of {counted} | {low_d} | {low_o} |")

    mj = ["| arm | plant | fl-mismatch RMS [rad] | fl-mismatch real-time factor | "
          "gp-offline-unknown (GPs alone) improvement | GP loop real-time factor | fit [s] |",
          "|---|---|---|---|---|---|---|"]
    agree = ["| arm | fl-mismatch max over joints of \\|RMS_mujoco / RMS_pinocchio − 1\\| | "
             "real-time factor MuJoCo / Pinocchio: fl-mismatch, GP loop |", "|---|---|---|"]
    if args.mujoco:
        for robot in args.arms:
            recs = {}
            for plant in ("pinocchio", "mujoco"):
                fl = state.get(f"mujoco/{robot}/fl/{plant}")
                gp = state.get(f"{robot}/0/b" if plant == "pinocchio" else f"mujoco/{robot}/gp/mujoco")
                recs[plant] = (fl, gp)
                total += 2
                done += (fl is not None) + (gp is not None)

                mj.append(f"| {robot} | {plant} | {_rec_cell(fl, lambda r: _fmt(r['rms'], '.3e'))} | "
                          f"{_rec_cell(fl, _rtf)} | "
                          f"{_rec_cell(gp, lambda r: _bold_below(r['improvement']))} | "
                          f"{_rec_cell(gp, _rtf)} | "
                          f"{_rec_cell(gp, lambda r: format(r['fit_seconds'], '.0f'))} |")
            (flp, gpp), (flm, gpm) = recs["pinocchio"], recs["mujoco"]
            ok = lambda r: r is not None and "error" not in r  # noqa: E731
            dev = (f"{np.max(np.abs(np.array(flm['rms']) / np.array(flp['rms']) - 1)):.2g}"
                   if ok(flp) and ok(flm) else "—")
            r_fl = (f"{flm['realtime_factor'] / flp['realtime_factor']:.2f}"
                    if ok(flp) and ok(flm) else "—")
            r_gp = (f"{gpm['realtime_factor'] / gpp['realtime_factor']:.2f}"
                    if ok(gpp) and ok(gpm) else "—")
            agree.append(f"| {robot} | {dev} | {r_fl}, {r_gp} |")

    energy = ["| arm | ΔE [J] | W_applied [J] | W_friction [J] | residual | sub-steps | "
              "real-time factor |", "|---|---|---|---|---|---|---|"]
    for robot in arms:
        rec = state.get(f"energy/{robot}")
        total += 1
        done += rec is not None
        if rec is None or "error" in rec:
            energy.append(f"| {robot} | {_rec_cell(rec, str)} | | | | | |")
            continue
        energy.append(f"| {robot} | {rec['delta_e']:.4g} | {rec['work_applied']:.4g} | "
                      f"{rec['work_friction']:.4g} | {rec['residual']:.1e} | {rec['substeps']} | "
                      f"{rec['realtime_factor']:.1f}× |")
    command = f"bench_plant.py --seeds {args.seeds} --arms {' '.join(args.arms)} --m {args.m}"
    command += " --quick" if args.quick else ""
    command += "" if args.two_r else " --no-2r"
    command += "" if args.mujoco else " --no-mujoco"
    progress = "" if done == total else f"**In progress: {done} of {total} runs finished.** "
    shown = [f"{robot}/{seed}/{tag}" for robot in arms for seed in seeds for tag in ("b", "d", "ac")]
    shown += [f"energy/{robot}" for robot in arms]
    if args.mujoco:
        shown += [f"mujoco/{robot}/{kind}" for robot in args.arms
                  for kind in ("fl/pinocchio", "fl/mujoco", "gp/mujoco")]
    minutes = sum((state.get(k) or {}).get("seconds", 0.0) for k in shown) / 60
    quick = (f"**Smoke run (`--quick`): m = {args.m}, {QUICK['duration']} s of the motion, "
             f"{QUICK['trajectories_per_joint']} training motion per joint: not the study's figures.** "
             if args.quick else "")
    text = f"""## Plant effects: the study (`benchmarks/bench_plant.py`)

{machine_line()} (started {started}; load average before: {load_before}, now: {_load()});
`{command}` ({minutes:.0f} min of runs). {progress}{quick}

Every run: `--effects full` (the real arm is the seed's 10–20 % perturbation of masses, COMs and
inertias plus the arm's documented friction, armature, payload, saturation and lag,
docs/plant.md), Pinocchio plant, the unseen motion (`gp-offline-unknown`'s), encoder sensing,
m = {args.m}, training data from logs of the nominal controller on the real plant (recorded
once per arm and seed and shared by (b), (c) and (d)). Improvement = the nominal model's RMS
error on the same motion, plant and sensors / the RMS error with the method, per joint.
(a) the real arm's own rigid-body model in the controller (friction, armature and payload still
unknown); (b) GPs alone (prior mean zero); (c) the rigid-body + friction regressor alone, fitted
on the training data, no GPs; (d) that regressor as the GPs' prior mean
(`--prior-mean rigid-body+friction`). The controller evaluates (b), (c) and (d) at the desired
velocity (`gp_query`'s default, {DEFAULT_GP_QUERY!r}: (q, q̇_d, v)). Bold: below 3×. Accuracy figures do not
depend on the machine's load; the real-time factors were measured on a shared 2-core machine with other jobs
running and are rough.

### Improvement per joint (baseline RMS / RMS)

{chr(10).join(rows)}

### Targets: (d) ≥ 3× on every joint in every run; on each run's worst joint better than (b) and (c)

{chr(10).join(summary)}

Per run, at (d)'s worst joint:

{chr(10).join(verdicts)}

### Cost

{chr(10).join(cost)}
"""
    if base_dev is not None:
        text += ("\nThe nominal-alone run simulated for (a) and (c) reproduces the scenario runs' "
                 f"own baseline (largest relative difference {base_dev:.1g}).\n")
    if args.mujoco:
        text += f"""
### MuJoCo beside Pinocchio (seed 0, full effects)

fl-mismatch: the reference motion, its default ideal sensing; gp-offline-unknown: as (b) above
(the Pinocchio row is the study's seed-0 (b) run), the whole scenario (training logs, baseline and
run) on the named plant. MuJoCo's dry friction is a hard `frictionloss` constraint without Stribeck,
Pinocchio's a smooth tanh with Stribeck (docs/plant.md), so the two full-effects plants differ as
their friction models do. Real-time factors: loaded machine, as above.

{chr(10).join(mj)}

{chr(10).join(agree)}

### Energy balance of the full-effects plant (reference run, 5 s, the nominal controller)

ΔE (kinetic with the rotors, + potential) against ∫τ·q̇ dt − ∫τ_f·q̇ dt by the plant's own RK4
quadrature; residual = |ΔE − W_applied + W_friction| / (|W_applied| + |W_friction|).

{chr(10).join(energy)}
"""
    return text


def _load() -> str:
    try:
        return " / ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 (default 5)")
    parser.add_argument("--seed-from", type=int, default=0,
                        help="run only seeds from this one on (to share seeds between two "
                             "processes with separate --state folders; merge their runs.json)")
    parser.add_argument("--arms", nargs="+", default=["ur5", "panda"])
    parser.add_argument("--m", type=int, default=100, help="GP active points (default 100)")
    parser.add_argument("--no-2r", dest="two_r", action="store_false", help="skip the planar 2R")
    parser.add_argument("--no-mujoco", dest="mujoco", action="store_false",
                        help="skip the MuJoCo-beside-Pinocchio runs")
    parser.add_argument("--quick", action="store_true",
                        help="smoke run: 1 seed, m = 20, 2 s, 1 training motion per joint")
    parser.add_argument("--state", type=Path, default=None,
                        help="folder of the finished-runs JSON (default: a fixed folder in the "
                             "system's temporary directory; re-running resumes from it)")
    parser.add_argument("--fresh", action="store_true", help="ignore finished runs in --state")
    parser.add_argument("--results", type=Path, default=None,
                        help="results file (default benchmarks/RESULTS.md; --quick: in --state)")
    args = parser.parse_args()
    if args.quick:
        args.seeds, args.m = 1, QUICK["m"]
    tag = f"{'quick' if args.quick else 'full'}-m{args.m}"
    state_dir = args.state or Path(tempfile.gettempdir()) / f"gp_ctc_bench_plant-{tag}"
    results = args.results or (state_dir / "RESULTS.md" if args.quick else RESULTS_PATH)
    state = State(state_dir / "runs.json", args.fresh)
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load_before = _load()
    print(f"[bench_plant] state {state.path}, results {results}", file=sys.stderr, flush=True)

    def flush() -> None:
        write_section("plant", markdown(args, state, started, load_before), results)

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        study(args, state, Path(tmp), flush)
    flush()
    print(markdown(args, state, started, load_before))
    print(f"[bench_plant] finished in {(time.perf_counter() - t0) / 60:.1f} min", file=sys.stderr)


if __name__ == "__main__":
    main()
