"""Arms nobody tuned for (issue 18): gp-offline-unknown on every example-robot-data arm, one set of defaults.

Run: ``.venv/bin/python benchmarks/bench_arms.py [--arms ur3 ur5 ...] [--seeds 5] [--m 100]
[--variants default ...] [--effects rigid|typical] [--state FILE] [--fresh | --fresh-variants V ...]
[--sweep DIR [--workers N]]``; writes the ``arms`` section of benchmarks/RESULTS.md (``arms_typical``
with ``--effects typical``) after every run. With
``--sweep`` the missing runs are the cells of ``benchmarks/sweeps/arms.toml`` (the variant's
options added), run on Dask into ``DIR/<variant>`` (resumable there too); without it, one after
another in this process, the variants of an arm and seed sharing its training logs.

Every run is ``gp-ctc run gp-offline-unknown --robot ARM --seed S --active-points M`` with the
library's defaults (encoder sensing, rigid plant, training data from logs of the nominal
controller), or with ``--effects typical`` on a plant with friction, armature, a payload
and lag scaled from each arm's URDF (docs/plant.md); a *variant* changes named
options only (``VARIANTS``), the same for every arm. The
training logs depend on the arm and seed alone, so the variants of one arm and seed share them.
Per run: the improvement per joint, the held-out nMSE and ±2σ coverage, and the posterior's
tracking-error bound beside the measured error.

Targets (issue 18): on every arm and seed no joint worse than the nominal model alone
(improvement ≥ 1); ≥ 3× on every joint in ≥ 90 % of the arm × seed runs; the ±2σ band's
held-out coverage within [90 %, 99 %] on every joint.

The finished runs are kept in a JSON file in the repository (``--state``, default
benchmarks/state/arms-m<M>[-typical].json), written whole after every run: the study takes hours on two
cores, and a re-run, in this session or a later one, finishes only what is missing.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _results import State, machine_line, write_section  # noqa: E402
from _sweeps import spec_with  # noqa: E402

from gp_ctc.arms.sources import EXAMPLE_ARMS  # noqa: E402
from gp_ctc.learning import offline as _offline  # noqa: E402
from gp_ctc.progress import Progress  # noqa: E402
from gp_ctc.scenarios import RunConfig, run_scenario  # noqa: E402
from gp_ctc.sweep import run_sweep  # noqa: E402

SCENARIO = "gp-offline-unknown"
TARGET, FLOOR, RUN_SHARE = 3.0, 1.0, 0.9
COVERAGE = (0.90, 0.99)
VARIANTS: dict[str, dict] = {
    "default": {},
    "torque-v": {"gp_query": "desired_velocity", "residual_basis": "torque"},
    "torque-ff": {"gp_query": "desired", "residual_basis": "torque"},
    "accel-v": {"gp_query": "desired_velocity", "residual_basis": "acceleration"},
    "accel-ff": {"gp_query": "desired", "residual_basis": "acceleration"},
    "combined-ff": {"gp_query": "desired", "residual_basis": "combined"},
    "rb-mean": {"prior_mean": "rigid_body+friction"},
    "rb-mean-ff": {"prior_mean": "rigid_body+friction", "gp_query": "desired"},
    "gps-alone": {"prior_mean": "zero"},
    "two-starts": {"em_starts": 2},
}
"""Option sets, the same for every arm: ``default`` the library's defaults (since 2026-12-18 they
include ``rb-mean``'s prior mean); ``gps-alone`` the GPs without a prior mean, the report's model
and the default before; ``two-starts`` the any-arm default's EM starts before 2026-12-18's tenth
session."""

# ---------------------------------------------------------------------- shared training logs
_original_datasets = _offline._datasets
_cache: dict = {}


def _shared_datasets(scenario, arms, config, opts, extra, progress):
    """``offline._datasets`` behind a one-entry cache keyed on the arm, seed and m: the logs do
    not depend on the variant's options (the GPs' basis and query)."""
    key = (arms.name, config.seed, config.active_points)
    if key not in _cache:
        _cache.clear()
        _cache[key] = _original_datasets(scenario, arms, config, opts, extra, progress)
    return _cache[key]


_offline._datasets = _shared_datasets


def run_one(arm: str, seed: int, m: int, variant: str, work: Path, effects: str = "rigid") -> dict:
    """One gp-offline-unknown run; the figures the tables need."""
    config = RunConfig(robot=arm, seed=seed, active_points=m, replay=False, effects=effects,
                       options=dict(VARIANTS[variant]))
    return record(run_scenario(SCENARIO, config, work / f"{arm}-{seed}-{variant}"))


def record(metrics: dict) -> dict:
    """The figures the tables need from a run's metrics."""
    gp = metrics["gp"]
    logs = gp.get("held_out_logs") or {}
    return {"improvement": metrics["improvement"], "baseline": metrics["baseline"]["rms_error"],
            "rms": metrics["tracking"]["rms_error"], "test_nmse": gp["test_nmse"],
            "coverage": gp["test_coverage_2sigma"], "bound": gp["error_bound"],
            "log_coverage": logs.get("coverage_2sigma"), "log_nmse": logs.get("nmse"),
            "cal_coverage": (gp.get("calibration") or {}).get("coverage_2sigma"),
            "cal_scale": (gp.get("calibration") or {}).get("scale"),
            "cal_noise_scale": (gp.get("calibration") or {}).get("noise_scale"),
            "coverage_fitted": gp.get("test_coverage_2sigma_fitted"),
            "left_out": [g["gp"] for g in gp.get("left_out") or []],
            "fit_seconds": gp["fit_seconds"], "n_train": gp["n_train"],
            "realtime_factor": metrics["timing"]["realtime_factor"],
            "seconds": metrics["timing"]["wall_seconds"]}


def run_as_sweep(args, state: State, variant: str) -> None:
    """The variant's missing runs as sweep cells (benchmarks/sweeps/arms.toml) on Dask."""
    missing = [(a, s) for a in args.arms for s in _seeds(args, variant)
               if f"{a}/{s}/{variant}" not in state.runs]
    if not missing:
        return
    options = {k: v.replace("_", "-") for k, v in VARIANTS[variant].items()}
    if args.effects != "rigid":
        options["effects"] = args.effects
    spec = spec_with("arms", robots=sorted({a for a, _ in missing}, key=args.arms.index),
                     seeds=sorted({s for _, s in missing}), active_points=[args.m], options=options)
    result = run_sweep(spec, args.sweep / variant, args.workers,
                       progress=Progress(enabled=True, stream=sys.stderr))
    for cell, outcome in zip(spec.cells, result.outcomes, strict=True):
        key = f"{cell.robot}/{cell.seed}/{variant}"
        if key in state.runs or (cell.robot, cell.seed) not in missing:
            continue
        if outcome.status == "failed":
            state.put(key, {"error": outcome.message[:200], "seconds": outcome.seconds})
        else:
            metrics = json.loads((args.sweep / variant / cell.folder / "metrics.json").read_text())
            state.put(key, record(metrics))


def _seeds(args, variant: str) -> range:
    """The seeds of ``variant``: ``--seeds``, or fewer with ``--variant-seeds``."""
    return range(min(args.seeds, args.variant_seeds.get(variant, args.seeds)))


def _variant_seeds(parser: argparse.ArgumentParser, items: list[str]) -> dict[str, int]:
    """``--variant-seeds NAME=N ...`` as ``{NAME: N}`` (a usage error names a bad item)."""
    out = {}
    for item in items:
        name, _, count = item.partition("=")
        if name not in VARIANTS or not count.isdigit() or int(count) < 1:
            parser.error(f"--variant-seeds: '{item}' is not VARIANT=N (N >= 1, a variant of "
                         f"{', '.join(VARIANTS)})")
        out[name] = int(count)
    return out


# ---------------------------------------------------------------------- markdown
def _percent(values) -> str:
    return " / ".join(f"{x:.0%}" for x in values) if values else "—"


def _imp(values) -> str:
    return " / ".join(f"**{v:.3g}**" if v < TARGET else f"{v:.3g}" for v in values)


def _factors(r: dict) -> str:
    """A run's calibration factors per GP: κ, with λ in brackets where it is not 1 (to three
    digits: a λ a rounding error below 1, where the band at λ = 1 held one sample too many, is
    not shown)."""
    if not r.get("cal_scale"):
        return "—"
    lams = r.get("cal_noise_scale") or [1.0] * len(r["cal_scale"])
    return " / ".join(f"{k:.2g}" + ("" if abs(lam - 1.0) < 5e-4 else f" ({lam:.3g})")
                      for k, lam in zip(r["cal_scale"], lams, strict=True))


def markdown(args, state: State) -> str:
    """The section: per variant the targets' verdicts, then every run."""
    keys = [(a, s, v) for v in args.variants for a in args.arms for s in _seeds(args, v)]
    done = [k for k in keys if f"{k[0]}/{k[1]}/{k[2]}" in state.runs]
    minutes = sum(state.runs[f"{a}/{s}/{v}"].get("seconds", 0.0) for a, s, v in done) / 60
    progress = "" if len(done) == len(keys) else f"**In progress: {len(done)} of {len(keys)} runs.** "
    verdict = ["| variant | options | runs | no joint below 1× | ≥ 3× on every joint | "
               "latent coverage (truth) in [90 %, 99 %] on every joint | "
               "held-out logs: predictive coverage in [90 %, 99 %] on every GP, as fitted | "
               "calibrated: held-out logs' predictive coverage in [90 %, 99 %] on every GP "
               "(each motion on the others) | "
               "lowest improvement (arm, seed, joint) |",
               "|---|---|---|---|---|---|---|---|---|"]
    rows = ["| variant | arm | seed | improvement per joint | held-out nMSE | ±2σ coverage | "
            "held-out logs: predictive ±2σ coverage, as fitted → calibrated | std factor (noise factor) | "
            "bound RMS / error RMS (inside) | fit [s] |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for variant in args.variants:
        recs = [(a, s, state.runs.get(f"{a}/{s}/{variant}"))
                for a in args.arms for s in _seeds(args, variant)]
        recs = [(a, s, r) for a, s, r in recs if r is not None]
        ok = [(a, s, r) for a, s, r in recs if "error" not in r]
        floor = sum(min(r["improvement"]) >= FLOOR for _, _, r in ok)
        target = sum(min(r["improvement"]) >= TARGET for _, _, r in ok)
        calibrated = sum(all(COVERAGE[0] <= c <= COVERAGE[1] for c in r["coverage"]) for _, _, r in ok)
        logged = [r for _, _, r in ok if r.get("log_coverage")]
        log_calibrated = sum(all(COVERAGE[0] <= c <= COVERAGE[1] for c in r["log_coverage"]) for r in logged)
        checked = [r for _, _, r in ok if r.get("cal_coverage")]
        cal_ok = sum(all(COVERAGE[0] <= c <= COVERAGE[1] for c in r["cal_coverage"]) for r in checked)
        low = min(((min(r["improvement"]), a, s, int(np.argmin(r["improvement"])) + 1)
                   for a, s, r in ok), default=None)
        share = f" ({target / len(recs):.0%})" if recs else ""
        options = ", ".join(f"{k} = {v}" for k, v in VARIANTS[variant].items()) or "library defaults"
        verdict.append(f"| {variant} | {options} | {len(recs)} | {floor} of {len(recs)} | "
                       f"{target} of {len(recs)}{share} | {calibrated} of {len(recs)} | "
                       f"{log_calibrated} of {len(logged)} measured | {cal_ok} of {len(checked)} measured | "
                       + (f"{low[0]:.3g}× ({low[1]}, {low[2]}, {low[3]})" if low else "—") + " |")
        for a, s, r in recs:
            if "error" in r:
                rows.append(f"| {variant} | {a} | {s} | error: {r['error']} | | | | | | |")
                continue
            b = r["bound"]
            ratio = " / ".join(f"{x / max(y, 1e-300):.2g}"
                               for x, y in zip(b["rms"], b["error_rms"], strict=True))
            inside = min(b["inside"])
            rows.append(f"| {variant} | {a} | {s} | {_imp(r['improvement'])} | "
                        + " / ".join(f"{x:.2g}" for x in r["test_nmse"]) + " | "
                        + " / ".join(f"{x:.0%}" for x in r["coverage"]) + " | "
                        + _percent(r.get("log_coverage"))
                        + ("" if not r.get("cal_coverage") else " → " + _percent(r["cal_coverage"]))
                        + " | " + _factors(r)
                        + f" | {ratio} (≥ {inside:.0%}) | "
                        f"{r['fit_seconds']:.0f} |")
    command = (f"bench_arms.py --arms {' '.join(args.arms)} --seeds {args.seeds} --m {args.m} "
               f"--variants {' '.join(args.variants)}"
               + "".join(f" --variant-seeds {k}={n}" for k, n in args.variant_seeds.items())
               + ("" if args.effects == "rigid" else f" --effects {args.effects}"))
    plant = ("rigid plant" if args.effects == "rigid" else
             "`--effects typical`: friction, armature, payload and lag scaled from the "
             "arm's URDF")
    title = "" if args.effects == "rigid" else ", on typical plant effects"
    return f"""## Arms nobody tuned for: gp-offline-unknown on the example-robot-data arms{title} \
(`benchmarks/bench_arms.py`)

{machine_line()}; `{command}` ({minutes:.0f} min of runs). {progress}

Every run: `gp-ctc run {SCENARIO} --robot ARM --seed S --active-points {args.m}` with the library's
defaults (encoder sensing, {plant}, training data from logs of the nominal controller; each
seed a different real arm) and the variant's options, the same for every arm. `rb-mean`'s prior
mean is the library's default since 2026-12-18 (`gps-alone`: the default before); `rb-mean`'s runs
fit with one EM start, the default since 2026-12-18's tenth session, and hold out six motions,
the arms' default since its eleventh (`gps-alone`'s, older, two EM starts and three held-out
motions). Improvement = the
nominal model's RMS error / the RMS error with the GPs, per joint; bold below 3×. Coverage: the
fraction of held-out true residuals (the simulator's, at exact states) inside the GPs' latent ±2σ,
as the run applies it (calibrated, for runs recorded since 2026-12-18's calibration).
Held-out logs: the held-out motions logged and estimated as the training data are, the fraction of
their measured targets inside each GP's predictive band ±2 sqrt(σ² + σ_n²), per GP (combined: the
torque GPs, then the acceleration GPs; docs/uncertainty.md): as fitted, and → with σ calibrated
(`gp_ctc/learning/calibration.py`), each motion's coverage with the factor from the other held-out
motions; std factor: the one the run applies to σ (in brackets the factor λ on σ_n in the
predictive band, where it is not 1 to three digits: the noise alone held more than the target);
"—" for runs recorded before it.
Bound: the posterior's tracking-error bound
(docs/uncertainty.md), its RMS over the measured error's per joint, and the smallest fraction of
samples inside it over the joints.

### Targets: no joint below 1×; ≥ 3× on every joint in ≥ 90 % of the runs; coverage in [90 %, 99 %]

{chr(10).join(verdict)}

### Every run

{chr(10).join(rows)}
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", nargs="+", default=list(EXAMPLE_ARMS), choices=list(EXAMPLE_ARMS))
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--m", type=int, default=100)
    parser.add_argument("--variants", nargs="+", default=["default"], choices=list(VARIANTS))
    parser.add_argument("--effects", choices=["rigid", "typical"], default="rigid",
                        help="the real plant: the real URDF alone (default) or typical effects")
    parser.add_argument("--state", type=Path, default=None,
                        help="finished-runs JSON (default benchmarks/state/arms-m<M>[-typical].json)")
    parser.add_argument("--fresh", action="store_true", help="ignore finished runs in --state")
    parser.add_argument("--fresh-variants", nargs="+", default=[], choices=list(VARIANTS),
                        help="run these variants' runs of --arms again (drop them from --state first)")
    parser.add_argument("--sweep", type=Path, help="run the missing runs as a sweep into this folder")
    parser.add_argument("--workers", type=int, help="with --sweep: Dask worker processes")
    parser.add_argument("--results", type=Path, default=None, help="results file (default RESULTS.md)")
    parser.add_argument("--variant-seeds", nargs="+", default=[], metavar="VARIANT=N",
                        help="fewer seeds for these variants (their first N of --seeds)")
    args = parser.parse_args()
    args.variant_seeds = _variant_seeds(parser, args.variant_seeds)
    suffix = "" if args.effects == "rigid" else f"-{args.effects}"
    section = f"arms{suffix.replace('-', '_')}"
    state = State(args.state or Path(__file__).parent / "state" / f"arms-m{args.m}{suffix}.json", args.fresh)
    results = {} if args.results is None else {"path": args.results}
    for key in [k for k in state.runs if k.split("/")[0] in args.arms
                and k.rsplit("/", 1)[-1] in args.fresh_variants]:
        state.drop(key)
    if args.sweep is not None:
        for variant in args.variants:
            run_as_sweep(args, state, variant)
            write_section(section, markdown(args, state), **results)
    with tempfile.TemporaryDirectory() as tmp:
        for arm in args.arms:  # arm by arm, seed by seed: the variants share the logs
            for seed in range(args.seeds):
                for variant in args.variants:
                    key = f"{arm}/{seed}/{variant}"
                    if key in state.runs or seed not in _seeds(args, variant):
                        continue
                    print(f"[bench_arms] {key}: running", file=sys.stderr, flush=True)
                    start = time.perf_counter()
                    try:
                        value = run_one(arm, seed, args.m, variant, Path(tmp), args.effects)
                    except Exception as exc:  # noqa: BLE001 - a failed run is recorded, the study goes on
                        traceback.print_exc()
                        value = {"error": f"{type(exc).__name__}: {exc}".splitlines()[0][:200]}
                    value["seconds"] = time.perf_counter() - start
                    state.put(key, value)
                    shown = value.get("error") or np.round(value["improvement"], 2).tolist()
                    print(f"[bench_arms] {key}: {shown} ({value['seconds']:.0f} s)", file=sys.stderr,
                          flush=True)
                    write_section(section, markdown(args, state), **results)
    write_section(section, markdown(args, state), **results)
    print(markdown(args, state))


if __name__ == "__main__":
    main()
