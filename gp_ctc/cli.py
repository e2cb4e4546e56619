"""The ``gp-ctc`` command: list scenarios, run one, fit a residual from logs, reproduce the report, replay."""

from __future__ import annotations

import argparse
import math
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path

from .arms.sources import EXAMPLE_ARMS
from .errors import InputError
from .progress import Progress
from .sim.control import GP_QUERIES
from .sim.sensors import SENSING

__all__ = ["build_parser", "main", "run_from_script"]

EXIT_OK, EXIT_RUNTIME, EXIT_USAGE = 0, 1, 2


def _positive_float(text: str) -> float:
    """A finite number > 0 (argparse names the flag; the ranges are RunConfig's)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be > 0 and finite, got {text}")
    return value


def _int_at_least(minimum: int):
    """argparse type: an integer >= ``minimum`` (upper bounds are checked with the run's config)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {text}")
        return value

    return parse


_positive_int, _seed = _int_at_least(1), _int_at_least(0)


def _add_arm_flags(p: argparse.ArgumentParser, real: bool = True) -> None:
    p.add_argument("--robot", default="planar-2r",
                   help="planar-2r (default), or an example-robot-data arm: "
                        + ", ".join(EXAMPLE_ARMS))
    p.add_argument("--urdf", help="your own nominal URDF (instead of --robot)")
    if real:
        p.add_argument("--real-urdf", help="the real arm's URDF (default: a seeded perturbation)")
    p.add_argument("--package-dir", action="append", default=[],
                   help="parent folder of a mesh package named by package:// (repeatable)")


def _add_run_flags(p: argparse.ArgumentParser) -> None:
    """Flags of ``gp-ctc run`` (the scripts in scripts/ reach them through ``main``)."""
    p.add_argument("--out", type=Path,
                   help="output folder (default: results/SCENARIO), replaced as a whole: it must be "
                        "absent, empty or an earlier run's")
    p.add_argument("--active-points", type=_positive_int, default=50,
                   help="GP active-set size m, 1 to 2000 (default 50)")
    p.add_argument("--seed", type=_seed, default=0, help="seed of every random choice (>= 0)")
    p.add_argument("--duration", type=_positive_float,
                   help="simulated time [s], at least 10 control periods, at most 600 (default 5)")
    p.add_argument("--no-replay", action="store_true", help="do not write replay.html")
    p.add_argument("--prior-mean", choices=["zero", "rigid-body", "rigid-body+friction"], default="zero",
                   help="offline GP scenarios: the GPs alone (zero, default) or on top of a "
                        "least-squares rigid-body regressor (rigid-body), with per-joint viscous and "
                        "Coulomb friction (rigid-body+friction)")
    p.add_argument("--residual-basis", choices=["torque", "acceleration", "combined"],
                   help="offline GP scenarios: the GPs learn the torque residual (default, the "
                        "report's), M(q)^-1 times it (the tracking loop's own drive), or both, "
                        "combined by their posteriors")
    p.add_argument("--gp-query", choices=[g.replace("_", "-") for g in GP_QUERIES],
                   help="where the controller evaluates the GPs: (q, q̇, v) with the measured "
                        "(estimated) velocity (measured, the report's), with the desired velocity "
                        "(desired-velocity, default), or at the desired state (desired: a pure "
                        "feedforward)"),
    p.add_argument("--sensors", choices=list(SENSING),
                   help="what the robot measures: encoder positions and torques (the learning "
                        "scenarios' default) or the exact state (ideal; the fl-* default)")
    p.add_argument("--plant", choices=["pinocchio", "mujoco"], default="pinocchio",
                   help="engine of the real arm: Pinocchio (default) or MuJoCo (pip install "
                        "gp_ctc[mujoco])")
    p.add_argument("--effects", default="rigid", metavar="rigid|full|FILE.toml",
                   help="what the real arm has beyond its URDF: nothing (rigid, default), the "
                        "arm's documented friction, armature, payload, saturation and lag (full), "
                        "or a plant description")
    p.add_argument("--log", type=Path, metavar="FILE.csv|FILE.npz",
                   help="write what the sensors reported during the run")
    p.add_argument("--residual", type=Path, metavar="MODEL_DIR",
                   help="fl-* scenarios: correct the controller with a saved residual model "
                        "(from gp-ctc fit) and report the improvement")
    _add_arm_flags(p)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``gp-ctc``."""
    parser = argparse.ArgumentParser(prog="gp-ctc", description=__doc__)
    parser.add_argument("--debug", action="store_true",
                        help="on a failure, print the traceback, not just its one-line message")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="scenarios with one-line descriptions")
    run = sub.add_parser("run", help="run one scenario")
    run.add_argument("scenario")
    _add_run_flags(run)
    rep = sub.add_parser("reproduce", help="every experiment of the report -> DIR/index.html")
    rep.add_argument("--out", type=Path, default=Path("results"),
                     help="report folder (default: results); one sub-folder per experiment")
    rep.add_argument("--seed", type=_seed, default=0, help="seed of every random choice (>= 0)")
    rep.add_argument("--no-replay", action="store_true")
    _add_arm_flags(rep)
    fit = sub.add_parser("fit", help="fit a residual model from sensor logs -> MODEL_DIR")
    fit.add_argument("logs", nargs="+", type=Path, metavar="LOG",
                     help="sensor logs (.csv or .npz), e.g. from gp-ctc run --log")
    fit.add_argument("--out", type=Path, required=True, metavar="MODEL_DIR")
    fit.add_argument("--active-points", type=_positive_int, default=50,
                     help="GP active-set size m, 1 to 2000 (default 50)")
    fit.add_argument("--seed", type=_seed, default=0,
                     help="seed of the held-out split and the fit (>= 0)")
    _add_arm_flags(fit, real=False)
    replay = sub.add_parser("replay", help="re-export replay.html from a saved rollout.npz")
    replay.add_argument("rollout", type=Path)
    replay.add_argument("--out", type=Path, help="output HTML (default: next to the rollout)")
    return parser


def _config(args: argparse.Namespace, **overrides):
    from .scenarios import RunConfig

    fields = dict(
        robot=args.robot, urdf=args.urdf, real_urdf=args.real_urdf,
        package_dirs=list(args.package_dir), seed=args.seed, replay=not args.no_replay,
    )
    if hasattr(args, "active_points"):
        fields.update(active_points=args.active_points, duration=args.duration, sensors=args.sensors,
                      plant=args.plant, effects=args.effects,
                      log=None if args.log is None else str(args.log),
                      residual=None if args.residual is None else str(args.residual))
        options = {}
        if args.prior_mean != "zero":
            options["prior_mean"] = args.prior_mean.replace("-", "_")
        if args.gp_query is not None:
            options["gp_query"] = args.gp_query.replace("-", "_")
        if args.residual_basis is not None:
            options["residual_basis"] = args.residual_basis
        if options:
            fields.update(options=options)
    fields.update(overrides)
    return RunConfig(**fields)


def _cmd_list(_args) -> int:
    from .scenarios import SCENARIOS

    width = max(len(n) for n in SCENARIOS)
    for name, sc in SCENARIOS.items():
        print(f"{name:<{width}}  {sc.description}")
    return EXIT_OK


def _cmd_run(args) -> int:
    from .scenarios import SCENARIOS, get_scenario, run_scenario

    scenario = get_scenario(args.scenario)
    if args.prior_mean != "zero" and "prior_mean" not in scenario.options:
        takers = [name for name, s in SCENARIOS.items() if "prior_mean" in s.options]
        raise InputError(f"--prior-mean applies to {', '.join(takers)}, not '{args.scenario}'")
    if args.residual_basis is not None and "prior_mean" not in scenario.options:
        takers = [name for name, s in SCENARIOS.items() if "prior_mean" in s.options]
        raise InputError(f"--residual-basis applies to {', '.join(takers)}, not '{args.scenario}'")
    if args.residual is not None and "residual" not in scenario.options:
        takers = [name for name, s in SCENARIOS.items() if "residual" in s.options]
        raise InputError(f"--residual applies to {', '.join(takers)}, not '{args.scenario}' "
                         "(it learns its own residual)")
    if (args.gp_query is not None and args.residual is None
            and "residual" in scenario.options):
        raise InputError(f"--gp-query applies to the GP scenarios and to runs with --residual, "
                         f"not to '{args.scenario}' alone")
    out = args.out or Path("results") / args.scenario
    metrics = run_scenario(args.scenario, _config(args), out, Progress())
    rms = ", ".join(f"{e:.3g}" for e in metrics["tracking"]["rms_error"])
    better = metrics.get("improvement")
    gain = "" if better is None else f", improvement [{', '.join(f'{b:.3g}' for b in better)}]x"
    print(f"{args.scenario}: RMS error [{rms}] rad{gain}, "
          f"{metrics['timing']['realtime_factor']:.0f}x real time -> {out}")
    worse = [j for j, b in enumerate(better or []) if b < 1.0]
    if worse:
        names = ", ".join(f"{j + 1} ({better[j]:.2g}x)" for j in worse)
        print(f"gp-ctc: warning: the GP correction made joint {names} track worse than the nominal "
              "model alone; docs/uncertainty.md has the mechanism and the options "
              "(--residual-basis acceleration, --gp-query desired)", file=sys.stderr)
    return EXIT_OK


def _cmd_fit(args) -> int:
    from .arms.pairs import load_nominal_arm
    from .files import check_output_folder
    from .learning.saved import fit_from_logs
    from .scenarios import check_active_points, check_seed

    check_active_points(args.active_points)
    check_seed(args.seed)
    check_output_folder(args.out, "--out")
    nominal = load_nominal_arm(args.robot, args.urdf, tuple(args.package_dir))
    report = fit_from_logs(nominal, args.logs, args.out, args.active_points, args.seed, Progress())
    nmse = ", ".join(f"{e:.3g}" for e in report["held_out_nmse"])
    print(f"fit: {report['samples_used']} samples from {len(args.logs)} logs, held-out nMSE "
          f"[{nmse}] -> {args.out}")
    return EXIT_OK


def _cmd_reproduce(args) -> int:
    from .reproduce import reproduce

    index = reproduce(args.out, _config(args), Progress())
    print(f"report: {index}")
    return EXIT_OK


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
             "replay": _cmd_replay}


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
