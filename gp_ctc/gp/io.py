"""Save and load models as versioned ``.npz`` files (arrays only, no pickles, atomic writes)."""

from __future__ import annotations

import dataclasses
import inspect
import os
import tempfile
from pathlib import Path

import numpy as np

from .multi import MultiOutputSparseGP
from .online import OnlineState
from .posterior import Posterior
from .sparse import SparseGP

__all__ = ["FORMAT_VERSION", "load_model", "save_model"]

FORMAT_VERSION = 1
_PARAM_KEYS = ("lengthscales", "signal_var", "noise_var")
_SIGNATURE = inspect.signature(SparseGP.__init__).parameters
_CONFIG = [p for p in _SIGNATURE if p not in ("self", "params", "param_bounds")]
# A None-valued setting is not stored, so a missing key means None for the settings that may
# be None; any other missing key is a setting newer than the file: it gets its default.
_NULLABLE = {p for p in _CONFIG if "None" in str(_SIGNATURE[p].annotation)}
_BOUND_KEYS = ("lengthscales", "signal_var", "noise_var")


def _put_params(out: dict, prefix: str, params: dict | None) -> None:
    """Store a hyperparameter dict (if any) under ``prefix``."""
    if params is not None:
        for key in _PARAM_KEYS:
            out[f"{prefix}{key}"] = np.asarray(params[key], dtype=float)


def _get_params(arrs, prefix: str) -> dict | None:
    """Read back what :func:`_put_params` stored, or None."""
    if f"{prefix}signal_var" not in arrs:
        return None
    return {
        "lengthscales": np.array(arrs[f"{prefix}lengthscales"], dtype=float),
        "signal_var": float(arrs[f"{prefix}signal_var"]),
        "noise_var": float(arrs[f"{prefix}noise_var"]),
    }


def _gp_arrays(gp: SparseGP, p: str) -> dict:
    """All arrays describing one :class:`SparseGP`, keys prefixed by ``p``."""
    out: dict[str, np.ndarray] = {}
    for name in _CONFIG:
        value = getattr(gp, name)
        if value is not None:
            out[f"{p}cfg/{name}"] = np.asarray(value)
    if gp.param_bounds is not None:
        for key in _BOUND_KEYS:
            lo, hi = gp.param_bounds[key]
            out[f"{p}bounds/{key}_lo"] = np.asarray(lo, dtype=float)
            out[f"{p}bounds/{key}_hi"] = np.asarray(hi, dtype=float)
    _put_params(out, f"{p}init/", gp.params)
    _put_params(out, f"{p}params/", gp.params_)
    scalars = {"n_seen": gp._n_seen, "n_updates": gp._n_updates,
               "auto_params": gp._auto_params, "d": -1 if gp.d_ is None else gp.d_}
    for key, value in scalars.items():
        out[f"{p}state/{key}"] = np.asarray(value)
    for key in ("_active", "_active_y", "_lml"):
        if getattr(gp, key) is not None:
            out[f"{p}state/{key}"] = np.asarray(getattr(gp, key))
    if gp._tail is not None:
        out[f"{p}state/tail_X"], out[f"{p}state/tail_y"] = gp._tail
    if gp._post is not None:
        for key, value in gp._post._asdict().items():
            out[f"{p}post/{key}"] = np.asarray(value)
    if gp._online is not None:
        for fld in dataclasses.fields(OnlineState):
            out[f"{p}online/{fld.name}"] = np.asarray(getattr(gp._online, fld.name))
    return out


def _scalar(a: np.ndarray):
    """Python scalar from a 0-d array."""
    return a.item()


def _gp_from(arrs, p: str) -> SparseGP:
    """Rebuild one :class:`SparseGP` from :func:`_gp_arrays` output."""
    cfg = {n: _scalar(arrs[f"{p}cfg/{n}"]) if f"{p}cfg/{n}" in arrs
           else (None if n in _NULLABLE else _SIGNATURE[n].default) for n in _CONFIG}
    bounds = None
    if f"{p}bounds/noise_var_lo" in arrs:
        bounds = {k: (np.array(arrs[f"{p}bounds/{k}_lo"]), np.array(arrs[f"{p}bounds/{k}_hi"]))
                  for k in _BOUND_KEYS}
    gp = SparseGP(**cfg, params=_get_params(arrs, f"{p}init/"), param_bounds=bounds)
    gp.params_ = _get_params(arrs, f"{p}params/")
    gp._n_seen = int(arrs[f"{p}state/n_seen"])
    gp._n_updates = int(arrs[f"{p}state/n_updates"])
    gp._auto_params = bool(arrs[f"{p}state/auto_params"])
    d = int(arrs[f"{p}state/d"])
    gp.d_ = None if d < 0 else d
    if f"{p}state/_active" in arrs:
        gp._active = np.array(arrs[f"{p}state/_active"], dtype=np.int64)
        gp._active_y = np.array(arrs[f"{p}state/_active_y"], dtype=float)
    if f"{p}state/_lml" in arrs:
        gp._lml = float(arrs[f"{p}state/_lml"])
    if f"{p}state/tail_X" in arrs:
        gp._tail = (np.array(arrs[f"{p}state/tail_X"]), np.array(arrs[f"{p}state/tail_y"]))
    if f"{p}post/Xa" in arrs:
        vals = {k: np.array(arrs[f"{p}post/{k}"]) for k in Posterior._fields}
        for k in ("signal_var", "noise_var", "jitter"):
            vals[k] = float(vals[k])
        gp._post = Posterior(**vals)
    if f"{p}online/Xa" in arrs:
        vals = {f.name: np.array(arrs[f"{p}online/{f.name}"]) for f in
                dataclasses.fields(OnlineState)}
        for k in ("signal_var", "noise_var", "jitter"):
            vals[k] = float(vals[k])
        vals["head"], vals["count"] = int(vals["head"]), int(vals["count"])
        gp._online = OnlineState(**vals)
    return gp


def save_model(model: SparseGP | MultiOutputSparseGP, path) -> None:
    """Write ``model`` to ``path`` (``.npz``): temp file in the same folder, then os.replace.

    Args:
        model: A :class:`SparseGP` or :class:`MultiOutputSparseGP`.
        path: Destination file.
    """
    path = Path(path)
    out = {"format_version": np.asarray(FORMAT_VERSION), "kind": np.asarray(type(model).__name__)}
    if isinstance(model, MultiOutputSparseGP):
        probe = SparseGP(**model.kwargs)
        out.update({k: v for k, v in _gp_arrays(probe, "kw/").items()
                    if k.startswith(("kw/cfg/", "kw/init/", "kw/bounds/"))})
        out["n_outputs"] = np.asarray(len(model.models_))
        for k, g in enumerate(model.models_):
            out.update(_gp_arrays(g, f"out{k}/"))
    else:
        out.update(_gp_arrays(model, ""))
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **out)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_model(path) -> SparseGP | MultiOutputSparseGP:
    """Read a model written by :func:`save_model`.

    Raises:
        ValueError: If the file is not a model file or has an unknown ``format_version``
            (the message names the file).
    """
    try:
        arrs = dict(np.load(path, allow_pickle=False))
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable .npz model file ({exc})") from exc
    if "format_version" not in arrs or "kind" not in arrs:
        raise ValueError(f"{path}: not a gp_ctc.gp model file (no format_version/kind field)")
    version = int(arrs["format_version"])
    if version != FORMAT_VERSION:
        raise ValueError(f"{path}: unsupported format_version {version} "
                         f"(this library reads version {FORMAT_VERSION})")
    kind = str(arrs["kind"])
    if kind == "SparseGP":
        return _gp_from(arrs, "")
    if kind == "MultiOutputSparseGP":
        probe = _gp_from({**arrs, "kw/state/n_seen": 0, "kw/state/n_updates": 0,
                          "kw/state/auto_params": False, "kw/state/d": -1}, "kw/")
        kwargs = {n: getattr(probe, n) for n in _CONFIG}
        kwargs["params"], kwargs["param_bounds"] = probe.params, probe.param_bounds
        model = MultiOutputSparseGP(**kwargs)
        model.models_ = [_gp_from(arrs, f"out{k}/") for k in range(int(arrs["n_outputs"]))]
        return model
    raise ValueError(f"{path}: unknown model kind {kind!r}")
