"""Plant effects from a TOML file (the format of docs/plant.md): every key checked, each error
naming the file and the key."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import InputError
from .effects import Payload, _vector

try:  # Python 3.11+
    import tomllib
except ImportError:  # pragma: no cover - Python 3.10 with tomli installed
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = ["effects_fields"]

_TOML_KEYS = {"": {"name", "joints", "friction", "rotor", "payload", "actuators"},
              "friction": {"viscous", "coulomb", "stribeck", "stribeck_velocity", "smoothing"},
              "rotor": {"armature"}, "payload": {"frame", "mass", "com", "inertia"},
              "actuators": {"saturation", "lag"}}
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def effects_fields(path: str | os.PathLike) -> dict:
    """The :class:`~gp_ctc.sim.effects.PlantEffects` fields a plant description file gives
    (docs/plant.md has the format).

    Raises:
        InputError: Naming the file and the key, on an unreadable file, invalid TOML, an
            unknown key or a value of the wrong kind.
    """
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except OSError as exc:
        raise InputError(f"{path}: cannot read the plant effects file: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from exc
    where = str(path)
    _known(doc, "", where)
    tables = {}
    for table in ("friction", "rotor", "payload", "actuators"):
        tables[table] = doc.get(table, {})
        if not isinstance(tables[table], dict):
            raise InputError(f"{where}: [{table}] must be a table")
        _known(tables[table], table, where)
    kwargs = {key: _toml_vector(tables["friction"][key], f"friction.{key}", where)
              for key in _TOML_KEYS["friction"] if key in tables["friction"]}
    if "armature" in tables["rotor"]:
        kwargs["armature"] = _toml_vector(tables["rotor"]["armature"], "rotor.armature", where)
    actuators = tables["actuators"]
    if not isinstance(actuators.get("saturation", False), bool):
        raise InputError(f"{where}: actuators.saturation must be true or false")
    lag = actuators.get("lag", 0.0)
    if isinstance(lag, bool) or not isinstance(lag, int | float):
        raise InputError(f"{where}: actuators.lag must be a number of seconds, got {lag!r}")
    joints = doc.get("joints")
    if joints is not None and not (isinstance(joints, list) and all(isinstance(j, str) for j in joints)):
        raise InputError(f"{where}: joints must be a list of joint names")
    payload = _toml_payload(tables["payload"], where) if tables["payload"] else None
    return dict(kwargs, payload=payload, saturation=actuators.get("saturation", False),
                lag=float(lag), joints=None if joints is None else tuple(joints),
                name=str(doc.get("name", where)))


def _known(table: dict, name: str, where: str) -> None:
    unknown = sorted(set(table) - _TOML_KEYS[name])
    if unknown:
        prefix = f"{name}." if name else ""
        raise InputError(f"{where}: unknown keys {[prefix + k for k in unknown]}; known: "
                         f"{sorted(prefix + k for k in _TOML_KEYS[name])}")


def _toml_vector(value, key: str, where: str) -> tuple[float, ...]:
    items = value if isinstance(value, list) else [value]
    if any(isinstance(x, bool) or not isinstance(x, int | float) for x in items):
        raise InputError(f"{where}: {key} must be a number or a list of numbers, got {value!r}")
    return _vector(items, key, where)


def _toml_payload(table: dict, where: str) -> Payload:
    if "frame" not in table or not isinstance(table["frame"], str):
        raise InputError(f"{where}: payload.frame must name a frame of the arm")
    mass = _toml_vector(table.get("mass", 0.0), "payload.mass", where)
    com = _toml_vector(table.get("com", [0.0, 0.0, 0.0]), "payload.com", where)
    inertia = table.get("inertia", {})
    if not isinstance(inertia, dict):
        raise InputError(f"{where}: payload.inertia must be a table {{ ixx = ..., iyy = ..., izz = ... }}")
    unknown = sorted(set(inertia) - set(_INERTIA_KEYS))
    if unknown or len(mass) != 1 or len(com) != 3:
        raise InputError(f"{where}: payload needs one mass, a com of 3 numbers and inertia keys from "
                         f"{list(_INERTIA_KEYS)}; got mass {mass}, com {com}, unknown {unknown}")
    values = tuple(_toml_vector(inertia.get(k, 0.0), f"payload.inertia.{k}", where)[0]
                   for k in _INERTIA_KEYS)
    return Payload(table["frame"], mass[0], com, values)
