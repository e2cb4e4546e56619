"""A sweep's spec (TOML) and its cells: every combination, checked whole before anything runs.

The spec (DESIGN.md, *Sweeps*)::

    [sweep]
    scenarios = ["gp-offline-unknown", "gp-online"]
    robots = ["planar-2r", "ur5"]          # names, or paths to URDFs
    active_points = [10, 50]
    seeds = [0, 1, 2]
    duration = 5.0                         # optional, as --duration
    replay = false                         # optional, default false
    [sweep.options]                        # optional: any option of `gp-ctc run`
    sensors = "encoder"

Every cell is made by parsing the ``gp-ctc run`` flags it stands for with the command line's
own parser (:mod:`gp_ctc.run_flags`), so a cell is exactly the run ``gp-ctc run`` would make,
and a bad value gets the command line's check, reported under the spec key that gave it. Paths
in the spec (URDF robots, ``package_dir``, ``real_urdf``, ``residual``, an effects ``.toml``)
are relative to the spec's folder.
"""

from __future__ import annotations

import argparse
import numbers
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from ..arms.pairs import PLANAR_2R
from ..arms.sources import EXAMPLE_ARMS
from ..errors import InputError
from ..run_config import RunConfig, check_active_points, check_seed
from ..run_flags import add_run_flags, check_run_request, config_from_args
from ..scenarios import get_scenario

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = ["Cell", "SweepSpec", "load_spec", "parse_spec"]

_LISTS = {"scenarios": str, "robots": str, "active_points": int, "seeds": int}
"""The spec's required lists and the type of their entries."""
_KIND_NAMES = {str: "a string", int: "an integer"}
_PATHS = {"package_dir", "real_urdf", "residual"}
"""`run` options that name files or folders: relative to the spec's folder, as its URDF robots."""
_OWNED = {"out", "active_points", "seed", "duration", "no_replay", "robot", "urdf", "log"}
"""`gp-ctc run` flags the sweep sets itself (from its lists, per cell), not [sweep.options]."""


@dataclass(frozen=True)
class Cell:
    """One run of a sweep.

    Attributes:
        scenario: Scenario name.
        robot: The robot's label in the cell's path: its name, or its URDF's file stem.
        active_points: GP active-set size m.
        seed: The run's seed.
        config: The :class:`~gp_ctc.run_config.RunConfig` ``gp-ctc run`` would run it with
            (paths resolved).
    """

    scenario: str
    robot: str
    active_points: int
    seed: int
    config: RunConfig

    @property
    def folder(self) -> PurePosixPath:
        """The cell's folder relative to the sweep's: ``<scenario>/<robot>/m<M>/seed<S>``."""
        return PurePosixPath(self.scenario, self.robot, f"m{self.active_points}", f"seed{self.seed}")

    @property
    def cost(self) -> int:
        """A rough relative cost, to start the longest cells first: GP scenarios by m."""
        return self.active_points if self.scenario.startswith("gp-") else 0


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep: where it came from and its cells, in the spec's order (scenarios, then
    robots, then active points, then seeds)."""

    path: Path
    cells: tuple[Cell, ...]


class _RaisingParser(argparse.ArgumentParser):
    """argparse that raises instead of exiting, so a spec's bad value names its key."""

    def error(self, message: str):  # type: ignore[override]
        raise InputError(message)


def _run_parser() -> argparse.ArgumentParser:
    parser = _RaisingParser(prog="gp-ctc run", add_help=False)
    parser.add_argument("scenario")
    add_run_flags(parser)
    return parser


def _option_flags(parser: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    """[sweep.options] key -> the `run` action it sets (``package_dir`` also as ``package_dirs``)."""
    actions = {a.dest: a for a in parser._actions if a.option_strings}
    actions["package_dirs"] = actions["package_dir"]
    return {key: a for key, a in actions.items() if key not in _OWNED}


def _where(path: Path, key: str) -> str:
    return f"{path}: {key}"


def _list(path: Path, table: dict, key: str, kind: type) -> list:
    where = _where(path, f"sweep.{key}")
    if key not in table:
        raise InputError(f"{where}: missing (a list, each entry {_KIND_NAMES[kind]})")
    value = table[key]
    if not isinstance(value, list) or not value:
        raise InputError(f"{where}: must be a non-empty list, got {value!r}")
    for i, item in enumerate(value):
        if isinstance(item, bool) or not isinstance(item, kind):
            raise InputError(f"{where}[{i}]: must be {_KIND_NAMES[kind]}, got {item!r}")
    duplicates = sorted({str(v) for v in value if value.count(v) > 1})
    if duplicates:
        raise InputError(f"{where}: repeated entries {', '.join(duplicates)}")
    return value


def _option_argv(path: Path, options: object, flags: dict[str, argparse.Action]) -> list[str]:
    """The `run` flags of [sweep.options]."""
    if not isinstance(options, dict):
        raise InputError(f"{_where(path, 'sweep.options')}: must be a table, got {options!r}")
    argv: list[str] = []
    for key, value in options.items():
        where = _where(path, f"sweep.options.{key}")
        if key in _OWNED:
            raise InputError(f"{where}: set by the sweep itself (its lists, duration and replay), "
                             "not an option")
        if key not in flags:
            hint = key.replace("-", "_")
            known = f" (did you mean {hint}?)" if hint in flags else ""
            raise InputError(f"{where}: not an option of gp-ctc run{known}; options: "
                             + ", ".join(sorted(flags)))
        flag = flags[key].option_strings[-1]
        if flags[key].nargs == 0:  # a switch
            if not isinstance(value, bool):
                raise InputError(f"{where}: must be true or false, got {value!r}")
            argv += [flag] if value else []
            continue
        dest = flags[key].dest
        values = value if isinstance(value, list) and dest == "package_dir" else [value]
        for item in values:
            if isinstance(item, bool) or not isinstance(item, str | numbers.Real):
                raise InputError(f"{where}: must be a string or a number, got {item!r}")
            is_path = dest in _PATHS or (dest == "effects" and str(item).endswith(".toml"))
            argv += [flag, str((path.parent / str(item)).resolve()) if is_path else str(item)]
    return argv


def _robot_argv(path: Path, robots: list[str]) -> list[tuple[str, list[str]]]:
    """(label, `run` flags) of every robot: a name, or a URDF path relative to the spec."""
    out, labels = [], {}
    for i, robot in enumerate(robots):
        where = _where(path, f"sweep.robots[{i}]")
        if robot in (PLANAR_2R, *EXAMPLE_ARMS):
            label, argv = robot, ["--robot", robot]
        elif robot.endswith(".urdf"):
            urdf = (path.parent / robot).resolve()
            if not urdf.is_file():
                raise InputError(f"{where}: no URDF file {urdf}")
            label, argv = urdf.stem, ["--urdf", str(urdf)]
        else:
            raise InputError(f"{where}: unknown robot {robot!r}; give {PLANAR_2R}, an "
                             f"example-robot-data arm ({', '.join(EXAMPLE_ARMS)}) or a path to a .urdf")
        if label in labels:
            raise InputError(f"{where}: its folder name {label!r} is also robots[{labels[label]}]'s")
        labels[label] = i
        out.append((label, argv))
    return out


def parse_spec(doc: dict, path: Path) -> SweepSpec:
    """The checked cells of a parsed spec ``doc`` read from ``path`` (for messages and relative
    URDF paths); an :class:`InputError` naming the first bad key."""
    path = Path(path)
    unknown = sorted(set(doc) - {"sweep"})
    if unknown:
        raise InputError(f"{_where(path, unknown[0])}: unknown table or key; the spec has one [sweep] table")
    table = doc.get("sweep")
    if not isinstance(table, dict):
        raise InputError(f"{path}: no [sweep] table")
    extra = sorted(set(table) - {*_LISTS, "duration", "replay", "options"})
    if extra:
        raise InputError(f"{_where(path, 'sweep.' + extra[0])}: unknown key; known: "
                         + ", ".join([*_LISTS, "duration", "replay", "options"]))
    lists = {key: _list(path, table, key, kind) for key, kind in _LISTS.items()}
    for i, name in enumerate(lists["scenarios"]):
        _checked(path, f"sweep.scenarios[{i}]", get_scenario, name)
    for i, m in enumerate(lists["active_points"]):
        _checked(path, f"sweep.active_points[{i}]", check_active_points, m, "m")
    for i, seed in enumerate(lists["seeds"]):
        _checked(path, f"sweep.seeds[{i}]", check_seed, seed, "the seed")
    common = []
    if "duration" in table:
        duration = table["duration"]
        _checked(path, "sweep.duration", lambda d: RunConfig(duration=d), duration)
        common += ["--duration", repr(float(duration))]
    replay = table.get("replay", False)
    if not isinstance(replay, bool):
        raise InputError(f"{_where(path, 'sweep.replay')}: must be true or false, got {replay!r}")
    common += [] if replay else ["--no-replay"]
    parser = _run_parser()
    flags = _option_flags(parser)
    options = table.get("options", {})
    option_argv = _option_argv(path, options, flags)
    robots = _robot_argv(path, lists["robots"])
    cells = []
    for scenario in lists["scenarios"]:
        for label, robot in robots:
            for m in lists["active_points"]:
                for seed in lists["seeds"]:
                    argv = [scenario, "--active-points", str(m), "--seed", str(seed), *common,
                            *robot, *option_argv]
                    config = _checked(path, _option_key(options, flags), _cell_config, parser, argv)
                    cells.append(Cell(scenario, label, m, seed, config))
    return SweepSpec(path, tuple(cells))


def _checked(path: Path, key: str | Callable[[str], str], check: Callable, *args):
    """``check(*args)``, its :class:`InputError` re-raised under the spec's ``key`` (or
    ``key(message)``)."""
    try:
        return check(*args)
    except InputError as exc:
        where = key(str(exc)) if callable(key) else key
        raise InputError(f"{_where(path, where)}: {exc}") from None


def _option_key(options: dict, flags: dict[str, argparse.Action]) -> Callable[[str], str]:
    """The [sweep.options] key whose flag a `run` error message names."""
    def key(message: str) -> str:
        for name in options:
            if any(flag in message for flag in flags[name].option_strings):
                return f"sweep.options.{name}"
        return "sweep.options"
    return key


def _cell_config(parser: argparse.ArgumentParser, argv: list[str]) -> RunConfig:
    """What `gp-ctc run ARGV` would run, paths resolved."""
    args = parser.parse_args(argv)
    check_run_request(args)
    return config_from_args(args).resolved()


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep spec; an :class:`InputError` names the file and the key."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such sweep spec") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the sweep spec: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from exc
    return parse_spec(doc, path.resolve())
