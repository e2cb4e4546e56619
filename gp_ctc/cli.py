"""The ``gp-ctc`` command: list, run, fit a residual from logs, sweep, reproduce the report, replay."""

from __future__ import annotations

import argparse
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path

from .errors import InputError
from .progress import Progress
from .run_flags import (
    PRIOR_MEAN_FLAGS,
    add_arm_flags,
    add_run_flags,
    check_run_request,
    config_from_args,
    positive_int,
    seed_flag,
)

__all__ = ["build_parser", "main", "run_from_script"]

EXIT_OK, EXIT_RUNTIME, EXIT_USAGE = 0, 1, 2


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``gp-ctc``."""
    parser = argparse.ArgumentParser(prog="gp-ctc", description=__doc__)
    parser.add_argument("--debug", action="store_true",
                        help="on a failure, print the traceback, not just its one-line message")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="scenarios with one-line descriptions")
    run = sub.add_parser("run", help="run one scenario")
    run.add_argument("scenario")
    add_run_flags(run)
    rep = sub.add_parser("reproduce", help="every experiment of the report -> DIR/index.html")
    rep.add_argument("--out", type=Path, default=Path("results"),
                     help="report folder (default: results); one sub-folder per experiment")
    rep.add_argument("--seed", type=seed_flag, default=0, help="seed of every random choice (>= 0)")
    rep.add_argument("--no-replay", action="store_true")
    add_arm_flags(rep)
    fit = sub.add_parser("fit", help="fit a residual model from sensor logs -> MODEL_DIR")
    fit.add_argument("logs", nargs="+", type=Path, metavar="LOG",
                     help="sensor logs (.csv or .npz), e.g. from gp-ctc run --log")
    fit.add_argument("--out", type=Path, required=True, metavar="MODEL_DIR")
    fit.add_argument("--active-points", type=positive_int, default=50,
                     help="GP active-set size m, 1 to 2000 (default 50)")
    fit.add_argument("--seed", type=seed_flag, default=0,
                     help="seed of the held-out split and the fit (>= 0)")
    fit.add_argument("--prior-mean", choices=PRIOR_MEAN_FLAGS,
                     default="rigid-body+friction",
                     help="the GPs on top of a least-squares rigid-body regressor with per-joint "
                          "viscous and Coulomb friction (default), without the friction, or the "
                          "GPs alone (zero)")
    fit.add_argument("--calibration-logs", nargs="+", type=Path, default=[], metavar="LOG",
                     help="logs of other motions, not trained on: the GPs' std is calibrated on "
                          "them (each one checked with the factor from the others)")
    add_arm_flags(fit, real=False)
    sweep = sub.add_parser("sweep", help="every combination of a spec's scenarios, robots, m and "
                                          "seeds, on Dask -> DIR/summary.csv, index.html")
    sweep.add_argument("spec", type=Path, metavar="SPEC.toml")
    sweep.add_argument("--out", type=Path, required=True, metavar="DIR",
                       help="the sweep's folder; a re-run skips the cells finished there")
    sweep.add_argument("--workers", type=positive_int,
                       help="worker processes of the embedded Dask LocalCluster (default: one per core)")
    sweep.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on an existing Dask cluster (e.g. tcp://host:8786) instead")
    replay = sub.add_parser("replay", help="re-export replay.html from a saved rollout.npz")
    replay.add_argument("rollout", type=Path)
    replay.add_argument("--out", type=Path, help="output HTML (default: next to the rollout)")
    return parser


def _cmd_list(_args) -> int:
    from .scenarios import SCENARIOS

    width = max(len(n) for n in SCENARIOS)
    for name, sc in SCENARIOS.items():
        print(f"{name:<{width}}  {sc.description}")
    return EXIT_OK


def _cmd_run(args) -> int:
    from .scenarios import run_scenario

    check_run_request(args)
    out = args.out or Path("results") / args.scenario
    metrics = run_scenario(args.scenario, config_from_args(args), out, Progress())
    rms = ", ".join(f"{e:.3g}" for e in metrics["tracking"]["rms_error"])
    better = metrics.get("improvement")
    gain = "" if better is None else f", improvement [{', '.join(f'{b:.3g}' for b in better)}]x"
    print(f"{args.scenario}: RMS error [{rms}] rad{gain}, "
          f"{metrics['timing']['realtime_factor']:.0f}x real time -> {out}")
    _print_calibration((metrics.get("gp") or {}).get("calibration"))
    for gate in (metrics.get("gp") or {}).get("left_out") or []:
        print(f"gp-ctc: joint {gate['joint'] + 1}'s GP ({gate['basis']} basis) left out: on the held-out "
              f"logs its mean moved the targets away (error ratio {gate['error_ratio']:.3g} with it / "
              f"without it, z = {gate['harm_z']:.2g})", file=sys.stderr)
    worse = [j for j, b in enumerate(better or []) if b < 1.0]
    if worse:
        names = ", ".join(f"{j + 1} ({better[j]:.2g}x)" for j in worse)
        print(f"gp-ctc: warning: the GP correction made joint {names} track worse than the nominal "
              "model alone; docs/uncertainty.md has the mechanism and the options (the GPs alone, "
              "--prior-mean zero, do this more often than the default rigid-body+friction mean)",
              file=sys.stderr)
    return EXIT_OK


def _print_calibration(calibration: dict | None) -> None:
    """One line on the std's calibration, if there was one."""
    if not calibration:
        return
    if calibration.get("scale") is None:
        print(f"gp-ctc: the GPs' std is as fitted: calibrating it needs two or more held-out "
              f"motions, there were {calibration['motions']}")
        return
    scales = ", ".join(f"{k:.2g}" for k in calibration["scale"])
    lams = calibration.get("noise_scale") or [1.0] * len(calibration["scale"])
    noise = ("" if all(lam == 1.0 for lam in lams) else
             "; noise factors [" + ", ".join(f"{lam:.2g}" for lam in lams) + "]")
    covered = ", ".join(f"{c:.0%}" for c in calibration["coverage_2sigma"])
    print(f"gp-ctc: the GPs' std calibrated on {calibration['motions']} held-out motions: factors "
          f"[{scales}]{noise}; predictive ±2σ coverage of each motion's targets, calibrated on the "
          f"others: [{covered}]")


def _cmd_fit(args) -> int:
    from .arms.pairs import load_nominal_arm
    from .files import check_output_folder
    from .learning.saved import fit_from_logs
    from .scenarios import check_active_points, check_seed

    check_active_points(args.active_points)
    check_seed(args.seed)
    check_output_folder(args.out, "--out")
    nominal = load_nominal_arm(args.robot, args.urdf, tuple(args.package_dir))
    report = fit_from_logs(nominal, args.logs, args.out, args.active_points, args.seed, Progress(),
                           prior_mean=args.prior_mean.replace("-", "_"),
                           calibration_logs=args.calibration_logs)
    nmse = ", ".join(f"{e:.3g}" for e in report["held_out_nmse"])
    print(f"fit: {report['samples_used']} samples from {len(args.logs)} logs, held-out nMSE "
          f"[{nmse}] -> {args.out}")
    _print_calibration(report.get("calibration"))
    return EXIT_OK


def _cmd_reproduce(args) -> int:
    from .reproduce import reproduce

    index = reproduce(args.out, config_from_args(args), Progress())
    print(f"report: {index}")
    return EXIT_OK


def _cmd_sweep(args) -> int:
    from .sweep import load_spec, run_sweep

    spec = load_spec(args.spec)
    result = run_sweep(spec, args.out, args.workers, args.scheduler, Progress())
    counts = {s: sum(o.status == s for o in result.outcomes) for s in ("done", "skipped", "failed")}
    print(f"sweep: {len(result.outcomes)} cells ({counts['done']} run, {counts['skipped']} finished "
          f"before, {counts['failed']} failed) in {result.wall_seconds:.0f} s -> {result.index}")
    for outcome in result.failed:
        print(f"gp-ctc: cell failed: {outcome.folder}: {outcome.message}", file=sys.stderr)
    return EXIT_RUNTIME if result.failed else EXIT_OK


def _cmd_replay(args) -> int:
    from .arms.robot import RobotModel
    from .arms.sources import ArmSource
    from .report.replay import export_rollout_replay
    from .sim.simulation import Rollout

    if not args.rollout.is_file():
        raise InputError(f"{args.rollout}: no such rollout file")
    rollout = Rollout.load(args.rollout)
    meta = rollout.meta
    if "arm_source" in meta:
        described = meta["arm_source"]
    elif "real_urdf" in meta:  # rollouts written before the meta held the whole source
        described = {"urdf": meta["real_urdf"], "package_dirs": meta.get("package_dirs", []),
                     "locked_joints": meta.get("locked_joints", [])}
    else:
        raise InputError(f"{args.rollout}: rollout meta lacks 'arm_source' (not written by run)")
    source = ArmSource.from_dict(described, where=f"{args.rollout}: meta")
    robot = RobotModel.from_source(source, name=meta.get("robot", ""))
    out = args.out or args.rollout.with_name("replay.html")
    export_rollout_replay(robot, rollout, out, title=f"{meta.get('scenario', '')} · {robot.name}")
    print(out)
    return EXIT_OK


_COMMANDS = {"list": _cmd_list, "run": _cmd_run, "fit": _cmd_fit, "reproduce": _cmd_reproduce,
             "replay": _cmd_replay, "sweep": _cmd_sweep}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code (0 ok, 1 runtime failure, 2 bad usage or input).

    Argparse's own errors exit 2 (by ``SystemExit``); an :class:`~gp_ctc.errors.InputError`
    returns 2 with its message; any other exception returns 1 with a one-line message, and the
    traceback with ``--debug``.
    """
    args = build_parser().parse_args(argv)
    try:
        return _COMMANDS[args.command](args)
    except InputError as exc:
        _report("error", exc, args.debug)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("gp-ctc: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001  every other failure is a runtime failure: exit 1
        _report("failed", exc, args.debug)
        return EXIT_RUNTIME


def _report(kind: str, exc: BaseException, debug: bool) -> None:
    """One line ``gp-ctc: <kind>: <message>`` on stderr; the traceback first with ``debug``."""
    if debug:
        traceback.print_exception(exc, file=sys.stderr)
    message = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    if not isinstance(exc, InputError | OSError):
        message = f"{type(exc).__name__}: {message}" if message else type(exc).__name__
    print(f"gp-ctc: {kind}: {message}", file=sys.stderr)


def run_from_script(scenario: str, argv: Sequence[str] | None = None) -> int:
    """What ``scripts/<scenario>.py`` does: ``gp-ctc run SCENARIO`` with the same flags."""
    argv = sys.argv[1:] if argv is None else list(argv)
    return main(["run", scenario, *argv])


if __name__ == "__main__":
    raise SystemExit(main())
