"""The flags of ``gp-ctc run`` and the RunConfig they make: shared by the command line and sweeps."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from .arms.sources import EXAMPLE_ARMS
from .errors import InputError
from .learning.rigid_body_mean import PRIOR_MEANS
from .sim.control import GP_QUERIES
from .sim.sensors import SENSING

__all__ = ["PRIOR_MEAN_FLAGS", "add_arm_flags", "add_run_flags", "check_run_request", "config_from_args",
           "positive_int", "seed_flag"]

PRIOR_MEAN_FLAGS = [name.replace("_", "-") for name in PRIOR_MEANS]
"""``--prior-mean`` values of ``run`` and ``fit``."""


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


positive_int, seed_flag = _int_at_least(1), _int_at_least(0)


def add_arm_flags(p: argparse.ArgumentParser, real: bool = True) -> None:
    p.add_argument("--robot", default="planar-2r",
                   help="planar-2r (default), or an example-robot-data arm: "
                        + ", ".join(EXAMPLE_ARMS))
    p.add_argument("--urdf", help="your own nominal URDF (instead of --robot)")
    if real:
        p.add_argument("--real-urdf", help="the real arm's URDF (default: a seeded perturbation)")
    p.add_argument("--package-dir", action="append", default=[],
                   help="parent folder of a mesh package named by package:// (repeatable)")


def add_run_flags(p: argparse.ArgumentParser) -> None:
    """Flags of ``gp-ctc run`` (the scripts in scripts/ reach them through ``main``)."""
    p.add_argument("--out", type=Path,
                   help="output folder (default: results/SCENARIO), replaced as a whole: it must be "
                        "absent, empty or an earlier run's")
    p.add_argument("--active-points", type=positive_int, default=50,
                   help="GP active-set size m, 1 to 2000 (default 50)")
    p.add_argument("--seed", type=seed_flag, default=0, help="seed of every random choice (>= 0)")
    p.add_argument("--duration", type=_positive_float,
                   help="simulated time [s], at least 10 control periods, at most 600 (default 5)")
    p.add_argument("--no-replay", action="store_true", help="do not write replay.html")
    p.add_argument("--prior-mean", choices=PRIOR_MEAN_FLAGS,
                   help="offline GP scenarios: the GPs on top of a least-squares rigid-body "
                        "regressor with per-joint viscous and Coulomb friction "
                        "(rigid-body+friction, the default), without the friction (rigid-body), "
                        "or the GPs alone (zero, the report's model)")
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
    p.add_argument("--effects", default="rigid", metavar="rigid|full|typical|FILE.toml",
                   help="what the real arm has beyond its URDF: nothing (rigid, default), the "
                        "arm's documented friction, armature, payload, saturation and lag (full: "
                        "2R, UR5, Panda), friction, armature, payload and lag scaled from any arm's URDF "
                        "(typical), "
                        "or a plant description")
    p.add_argument("--log", type=Path, metavar="FILE.csv|FILE.npz",
                   help="write what the sensors reported during the run")
    p.add_argument("--residual", type=Path, metavar="MODEL_DIR",
                   help="fl-* scenarios: correct the controller with a saved residual model "
                        "(from gp-ctc fit) and report the improvement")
    add_arm_flags(p)


def config_from_args(args: argparse.Namespace, **overrides):
    """The RunConfig of parsed ``run`` (or ``reproduce``) flags, with ``overrides`` on top."""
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
        if args.prior_mean is not None and _takes(args, "prior_mean"):
            options["prior_mean"] = args.prior_mean.replace("-", "_")
        if args.gp_query is not None:
            options["gp_query"] = args.gp_query.replace("-", "_")
        if args.residual_basis is not None:
            options["residual_basis"] = args.residual_basis
        if options:
            fields.update(options=options)
    fields.update(overrides)
    return RunConfig(**fields)


def _takes(args: argparse.Namespace, option: str) -> bool:
    """Whether the parsed command's scenario takes ``option`` (``--prior-mean zero``, the GPs
    alone, is accepted by every scenario and recorded only by those with a prior mean; a
    command without a scenario, ``reproduce``, passes it to those that take it)."""
    from .scenarios import get_scenario

    name = getattr(args, "scenario", None)
    return name is None or option in get_scenario(name).options


def check_run_request(args: argparse.Namespace) -> None:
    """An :class:`InputError` naming the flag if parsed ``run`` flags ask a scenario for an
    option it does not take (e.g. ``--prior-mean`` on ``gp-online``)."""
    from .scenarios import SCENARIOS, get_scenario

    scenario = get_scenario(args.scenario)

    def refuse(flag: str, option: str, why: str = "") -> None:
        if option not in scenario.options:
            takers = ", ".join(name for name, s in SCENARIOS.items() if option in s.options)
            raise InputError(f"{flag} applies to {takers}, not '{args.scenario}'{why}")

    if args.prior_mean not in (None, "zero"):
        refuse("--prior-mean", "prior_mean")
    if args.residual_basis is not None:
        refuse("--residual-basis", "prior_mean")
    if args.residual is not None:
        refuse("--residual", "residual", " (it learns its own residual)")
    if (args.gp_query is not None and args.residual is None
            and "residual" in scenario.options):
        raise InputError(f"--gp-query applies to the GP scenarios and to runs with --residual, "
                         f"not to '{args.scenario}' alone")
