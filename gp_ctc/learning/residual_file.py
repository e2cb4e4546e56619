"""The residual model's folder: ``residual.json`` (format, sizes, feature, basis, offset, the
GPs applied and their std scales, prior mean) and one ``gp_<j>.npz`` per joint; read back with
every field checked, errors naming the file and the field.
:meth:`GPResidual.save <gp_ctc.learning.residual.GPResidual.save>` and
:meth:`~gp_ctc.learning.residual.GPResidual.load` call these."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..archive import check_array, check_int, read_json
from ..errors import InputError
from ..files import write_text_atomic
from ..gp import MultiOutputSparseGP, SparseGP
from .basis import BASES
from .dataset import FEATURE_MAPS, features
from .joint_settings import checked_scale
from .residual import GPResidual
from .rigid_body_mean import RigidBodyMean

__all__ = ["RESIDUAL_FORMAT", "load_residual", "save_residual"]

RESIDUAL_FORMAT = 2
"""Written by :func:`save_residual`: 2 added ``basis``; files of format 1 (torque basis) load."""
_READABLE_FORMATS = (1, 2)


def save_residual(residual: GPResidual, folder: str | os.PathLike) -> Path:
    """Write ``residual.json`` and one ``gp_<j>.npz`` per joint into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for j, gp in enumerate(residual.gps):
        gp.save(folder / f"gp_{j}.npz")
    meta = {"format_version": RESIDUAL_FORMAT, "nv": residual.nv, "feature": residual.feature,
            "n_active": residual.n_active, "fit_seconds": residual.fit_seconds,
            "offset": residual.offset.tolist(), "basis": residual.basis,
            "applied": residual.applied.tolist(), "std_scale": residual.std_scale.tolist(),
            "noise_scale": residual.noise_scale.tolist(),
            "prior_mean": None if residual.prior_mean is None else residual.prior_mean.to_dict()}
    write_text_atomic(folder / "residual.json", json.dumps(meta, indent=2))
    return folder


def load_residual(folder: str | os.PathLike, model=None) -> GPResidual:
    """Read a residual model written by :func:`save_residual`, checking it first; errors name the
    file and the field.

    ``residual.json`` must give a format version, ``nv`` >= 1, a known ``feature``,
    ``n_active`` >= 1 and an ``offset`` of nv finite numbers (``applied``, ``std_scale``
    and ``noise_scale``, absent in older files, default to every GP applied and unscaled);
    the folder must hold exactly ``gp_0.npz`` ... ``gp_<nv-1>.npz``, each a valid model (see
    :func:`gp_ctc.gp.load_model`) of the feature's input size.

    Args:
        folder: What :func:`save_residual` wrote.
        model: The nominal :class:`~gp_ctc.arms.robot.RobotModel`; needed only when the file
            holds a rigid-body prior mean or an acceleration-basis model (``basis``, absent
            in older files: torque).
    """
    folder = Path(folder)
    path = folder / "residual.json"
    if not folder.is_dir():
        raise InputError(f"{folder}: no such residual model folder")
    meta = read_json(path, "residual model")
    if not isinstance(meta, dict) or meta.get("format_version") not in _READABLE_FORMATS:
        version = meta.get("format_version") if isinstance(meta, dict) else None
        raise InputError(f"{path}: format {version}, expected one of {_READABLE_FORMATS}")
    for key in ("nv", "feature", "n_active"):
        if key not in meta:
            raise InputError(f"{path}: field '{key}' is missing")
    nv = check_int(path, "nv", meta["nv"], 1, 10_000)
    check_int(path, "n_active", meta["n_active"], 1)
    if not isinstance(meta["feature"], str) or meta["feature"] not in FEATURE_MAPS:
        raise InputError(f"{path}: field 'feature' is {meta['feature']!r}; known: "
                         f"{sorted(FEATURE_MAPS)}")
    basis = meta.get("basis", "torque")  # files before the acceleration basis: torque
    if basis not in BASES:
        raise InputError(f"{path}: field 'basis' is {basis!r}; known: {list(BASES)}")
    if basis == "acceleration" and model is None:
        raise InputError(f"{path}: an acceleration-basis model; pass the nominal arm, "
                         "GPResidual.load(folder, model=...)")
    try:
        out = GPResidual(nv, meta["feature"], meta["n_active"], basis=basis, arm=model)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path}: bad nv, feature or n_active ({exc!r})") from exc
    files = sorted((p.name for p in folder.glob("gp_*.npz")
                    if p.name[3:-4].isdigit()), key=lambda name: int(name[3:-4]))
    expected = [f"gp_{j}.npz" for j in range(nv)]
    if files != expected:
        raise InputError(f"{path}: field 'nv' is {nv} but the folder holds {files} "
                         f"(expected {expected})")
    offset = check_array(path, "offset", meta.get("offset", [0.0] * nv), (nv,))
    fit_seconds = check_array(path, "fit_seconds", meta.get("fit_seconds", 0.0), (),
                              nonnegative=True)
    d = features(out.feature, *(np.zeros((1, nv)),) * 3).shape[1]
    gps = []
    for j in range(nv):
        gp = SparseGP.load(folder / f"gp_{j}.npz")
        if gp.d_ is not None and gp.d_ != d:
            raise InputError(f"{folder / f'gp_{j}.npz'}: field 'state/d' is {gp.d_}; the "
                             f"'{out.feature}' feature of {nv} joints has {d} inputs")
        gps.append(gp)
    out.model = MultiOutputSparseGP(models=gps)
    out.fit_seconds = float(fit_seconds)
    out._has_data = all(gp.d_ is not None for gp in gps)
    out.offset = offset.copy()
    applied = meta.get("applied", [True] * nv)
    if not (isinstance(applied, list) and len(applied) == nv and all(isinstance(a, bool) for a in applied)):
        raise InputError(f"{path}: field 'applied' must be a list of {nv} true/false values")
    out.applied = np.array(applied, dtype=bool)
    out.calibrate_std(*(_scale_field(meta, key, nv, path) for key in ("std_scale", "noise_scale")))
    described = meta.get("prior_mean")
    if described is not None:
        if not isinstance(described, dict) or described.get("kind") != "rigid_body":
            kind = described.get("kind") if isinstance(described, dict) else described
            raise InputError(f"{path}: unknown prior_mean kind {kind!r}")
        if model is None:
            raise InputError(f"{path}: holds a rigid-body prior mean; pass the nominal arm, "
                             "GPResidual.load(folder, model=...)")
        out.prior_mean = RigidBodyMean.from_dict(described, model, where=f"{path}: prior_mean")
    return out


def _scale_field(meta: dict, key: str, nv: int, path: Path) -> np.ndarray:
    """A calibration factor list of residual.json (absent in older files: ones), (nv,)."""
    scale = meta.get(key, [1.0] * nv)
    if not (isinstance(scale, list) and len(scale) == nv
            and all(isinstance(k, (int, float)) and not isinstance(k, bool) for k in scale)):
        raise InputError(f"{path}: field '{key}' must be a list of {nv} numbers")
    return checked_scale(scale, nv, f"{path}: field '{key}'")
