"""Save and load models as versioned ``.npz`` files (arrays only, no pickles, atomic writes)."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np

from ..archive import MAX_NPZ_BYTES, check_array, check_factor, check_int, check_positive, read_npz
from ..errors import InputError
from ..files import atomic_output
from .linalg import solve_lower
from .multi import MultiOutputSparseGP
from .online_state import OnlineState
from .options import FitOptions, OnlineOptions
from .posterior import Posterior
from .sparse import SparseGP
from .state import SparseGPState

__all__ = ["FORMAT_VERSION", "load_model", "save_model"]

FORMAT_VERSION = 2
"""Version 2 stores an online state's ``L_M`` (version 1: ``L_A = L L_M``, still read)."""
_PARAM_KEYS = ("lengthscales", "signal_var", "noise_var")
_SIGNATURE = inspect.signature(SparseGP.__init__).parameters
_GROUPS = {"fitting": FitOptions, "online": OnlineOptions}
# Scalar settings stored as ``cfg/<name>``, option-group fields flat as ``cfg/<field>`` (the
# format predates the groups). A None-valued setting is not stored, so a missing key means None
# for the settings that may be None; any other missing key is a setting newer than the file:
# it gets its default.
_SCALARS = {name: (p.default, "None" in str(p.annotation)) for name, p in _SIGNATURE.items()
            if name not in ("self", "params", "param_bounds", *_GROUPS)}
_FLOATS = ("signal_var", "noise_var", "jitter")


def _put_params(out: dict, prefix: str, params: dict | None) -> None:
    """Store a hyperparameter dict (if any) under ``prefix``."""
    if params is not None:
        for key in _PARAM_KEYS:
            out[f"{prefix}{key}"] = np.asarray(params[key], dtype=float)


def _get_params(arrs: dict, prefix: str) -> dict | None:
    """Read back what :func:`_put_params` stored, or None."""
    if f"{prefix}signal_var" not in arrs:
        return None
    return {"lengthscales": np.array(arrs[f"{prefix}lengthscales"], dtype=float),
            "signal_var": float(arrs[f"{prefix}signal_var"]),
            "noise_var": float(arrs[f"{prefix}noise_var"])}


def _settings_arrays(settings: dict, p: str) -> dict:
    """Arrays of the constructor settings, keys prefixed by ``p``."""
    values = {name: settings[name] for name in _SCALARS}
    for group in _GROUPS:
        values.update(dataclasses.asdict(settings[group]))
    out = {f"{p}cfg/{name}": np.asarray(v) for name, v in values.items() if v is not None}
    if settings["param_bounds"] is not None:
        for key in _PARAM_KEYS:
            lo, hi = settings["param_bounds"][key]
            out[f"{p}bounds/{key}_lo"] = np.asarray(lo, dtype=float)
            out[f"{p}bounds/{key}_hi"] = np.asarray(hi, dtype=float)
    _put_params(out, f"{p}init/", settings["params"])
    return out


def _settings_from(arrs: dict, p: str) -> dict:
    """Constructor settings from :func:`_settings_arrays` output."""

    def value(name: str, default, nullable: bool):
        key = f"{p}cfg/{name}"
        return arrs[key].item() if key in arrs else (None if nullable else default)

    settings = {name: value(name, *spec) for name, spec in _SCALARS.items()}
    for group, cls in _GROUPS.items():
        settings[group] = cls(**{f.name: value(f.name, f.default, "None" in str(f.type))
                                 for f in dataclasses.fields(cls)})
    settings["params"] = _get_params(arrs, f"{p}init/")
    settings["param_bounds"] = None
    if f"{p}bounds/noise_var_lo" in arrs:
        settings["param_bounds"] = {k: (np.array(arrs[f"{p}bounds/{k}_lo"]),
                                        np.array(arrs[f"{p}bounds/{k}_hi"])) for k in _PARAM_KEYS}
    return settings


def _state_arrays(st: SparseGPState, p: str) -> dict:
    """All arrays describing one :class:`SparseGPState`, keys prefixed by ``p``."""
    out = _settings_arrays(st.settings, p)
    _put_params(out, f"{p}params/", st.params)
    scalars = {"n_seen": st.n_seen, "n_updates": st.n_updates, "auto_params": st.auto_params,
               "d": -1 if st.d is None else st.d}
    optional = {"_active": st.active, "_active_y": st.active_y, "_lml": st.objective_value}
    if st.tail is not None:
        optional["tail_X"], optional["tail_y"] = st.tail
    for key, value in {**scalars, **optional}.items():
        if value is not None:
            out[f"{p}state/{key}"] = np.asarray(value)
    if st.posterior is not None:
        out.update({f"{p}post/{k}": np.asarray(v) for k, v in st.posterior._asdict().items()})
    if st.online is not None:
        for fld in _saved_fields():
            out[f"{p}online/{fld.name}"] = np.asarray(getattr(st.online, fld.name))
    return out


def _saved_fields() -> list[dataclasses.Field]:
    """The :class:`OnlineState` fields a file holds (not its scratch buffers)."""
    return [f for f in dataclasses.fields(OnlineState) if not f.metadata.get("scratch")]


def _state_from(arrs: dict, p: str) -> SparseGPState:
    """Rebuild one :class:`SparseGPState` from :func:`_state_arrays` output."""

    def opt(key: str, kind=np.array):
        return kind(arrs[f"{p}state/{key}"]) if f"{p}state/{key}" in arrs else None

    posterior = online = tail = None
    if f"{p}post/Xa" in arrs:
        vals = {k: np.array(arrs[f"{p}post/{k}"]) for k in Posterior._fields}
        posterior = Posterior(**{**vals, **{k: float(vals[k]) for k in _FLOATS}})
    if f"{p}online/Xa" in arrs:
        if f"{p}online/LM" not in arrs:  # format version 1: L_A = L L_M
            arrs = {**arrs, f"{p}online/LM": solve_lower(arrs[f"{p}online/L"], arrs[f"{p}online/LA"])}
        vals = {f.name: np.array(arrs[f"{p}online/{f.name}"]) for f in _saved_fields()}
        vals.update({k: float(vals[k]) for k in _FLOATS})
        online = OnlineState(**{**vals, "head": int(vals["head"]), "count": int(vals["count"])})
    if f"{p}state/tail_X" in arrs:
        tail = (opt("tail_X"), opt("tail_y"))
    d = int(arrs[f"{p}state/d"])
    active = opt("_active")
    return SparseGPState(
        _settings_from(arrs, p), None if d < 0 else d, _get_params(arrs, f"{p}params/"),
        int(arrs[f"{p}state/n_seen"]), int(arrs[f"{p}state/n_updates"]),
        bool(arrs[f"{p}state/auto_params"]),
        None if active is None else active.astype(np.int64), opt("_active_y", _floats),
        opt("_lml", float), posterior, tail, online)


def _floats(a: np.ndarray) -> np.ndarray:
    """A float64 copy."""
    return np.array(a, dtype=float)


def save_model(model: SparseGP | MultiOutputSparseGP, path) -> None:
    """Write ``model`` to ``path`` (``.npz``) whole or not at all (:func:`gp_ctc.files.atomic_output`).

    Args:
        model: A :class:`SparseGP` or :class:`MultiOutputSparseGP`.
        path: Destination file.
    """
    out = {"format_version": np.asarray(FORMAT_VERSION), "kind": np.asarray(type(model).__name__)}
    if isinstance(model, MultiOutputSparseGP):
        if model.settings is not None:
            out.update(_settings_arrays(model.settings, "kw/"))
        out["n_outputs"] = np.asarray(len(model.models_))
        for k, g in enumerate(model.models_):
            out.update(_state_arrays(g.state(), f"out{k}/"))
    else:
        out.update(_state_arrays(model.state(), ""))
    with atomic_output(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **out)


def load_model(path, max_bytes: int = MAX_NPZ_BYTES) -> SparseGP | MultiOutputSparseGP:
    """Read a model written by :func:`save_model`, checking every field first.

    The file is read without pickles and size-checked before decompression
    (:func:`gp_ctc.archive.read_npz`); then shapes, finiteness, positive variances and
    lengthscales, lower-triangular Cholesky factors with a positive diagonal and the
    consistency of ``d``, ``m`` and ``n_outputs`` are checked.

    Args:
        path: The ``.npz`` file.
        max_bytes: Bound on its uncompressed size [bytes].

    Raises:
        InputError: If the file cannot be read, is damaged, not a model file, incomplete,
            has an unknown ``format_version`` or a field fails a check (the message names the
            file and the field).
    """
    arrs = read_npz(path, "GP model", max_bytes)
    if "format_version" not in arrs or "kind" not in arrs:
        raise InputError(f"{path}: not a gp_ctc.gp model file (no format_version/kind field)")
    version = check_int(path, "format_version", arrs["format_version"])
    if version not in (1, FORMAT_VERSION):
        raise InputError(f"{path}: unsupported format_version {version} "
                         f"(this library reads versions 1 to {FORMAT_VERSION})")
    if arrs["kind"].dtype.kind != "U" or arrs["kind"].ndim != 0:
        raise InputError(f"{path}: field 'kind' must be a string")
    kind = str(arrs["kind"])
    try:
        if kind == "SparseGP":
            _check_state(path, arrs, "")
            return SparseGP.from_state(_state_from(arrs, ""))
        if kind == "MultiOutputSparseGP":
            n_out = check_int(path, "n_outputs", arrs.get("n_outputs"), 1, 4096)
            stored = {key.split("/", 1)[0] for key in arrs if key.startswith("out")}
            if stored != {f"out{k}" for k in range(n_out)}:
                raise InputError(f"{path}: field 'n_outputs' is {n_out} but the file holds "
                                 f"{len(stored)} outputs ({sorted(stored)})")
            for k in range(n_out):
                _check_state(path, arrs, f"out{k}/")
            models = [SparseGP.from_state(_state_from(arrs, f"out{k}/")) for k in range(n_out)]
            if not any(key.startswith("kw/") for key in arrs):
                return MultiOutputSparseGP(models=models)
            _check_settings(path, arrs, "kw/")
            model = MultiOutputSparseGP(**_settings_from(arrs, "kw/"))
            model.models_ = models
            return model
    except InputError as exc:
        detail = str(exc).removeprefix(f"{path}: ")
        raise InputError(f"{path}: incomplete or invalid {kind} model file: {detail}") from exc
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path}: incomplete or invalid {kind} model file "
                         f"({type(exc).__name__}: {exc})") from exc
    raise InputError(f"{path}: unknown model kind {kind!r}")


def _check_settings(path, arrs: dict, p: str) -> None:
    """Settings are scalars, floats among them not NaN; bounds ordered; initial params valid."""
    for key, value in arrs.items():
        if key.startswith(f"{p}cfg/"):
            if value.ndim != 0:
                raise InputError(f"{path}: field '{key}' must be a scalar, got shape {value.shape}")
            if value.dtype.kind == "f" and np.isnan(value):
                raise InputError(f"{path}: field '{key}' is NaN")
    for key in _PARAM_KEYS:
        lo_key, hi_key = f"{p}bounds/{key}_lo", f"{p}bounds/{key}_hi"
        if lo_key in arrs or hi_key in arrs:
            lo = check_array(path, lo_key, arrs.get(lo_key), finite=False)
            hi = check_array(path, hi_key, arrs.get(hi_key), finite=False)
            if np.isnan(lo).any() or np.isnan(hi).any() or np.any(lo > hi):
                raise InputError(f"{path}: fields '{lo_key}', '{hi_key}' must be numbers with "
                                 "lo <= hi")
    _check_params(path, arrs, f"{p}init/", None)


def _check_params(path, arrs: dict, prefix: str, d: int | None) -> None:
    """Hyperparameters under ``prefix`` (if stored): lengthscales (d,) > 0, variances > 0."""
    if not any(key.startswith(prefix) for key in arrs):
        return
    for key in _PARAM_KEYS:
        if f"{prefix}{key}" not in arrs:
            raise InputError(f"{path}: field '{prefix}{key}' is missing")
    check_positive(path, f"{prefix}lengthscales", arrs[f"{prefix}lengthscales"],
                   (None,) if d is None else (d,))
    for key in ("signal_var", "noise_var"):
        check_positive(path, f"{prefix}{key}", arrs[f"{prefix}{key}"])


def _check_state(path, arrs: dict, p: str) -> None:
    """Every stored field of one SparseGP state (see :func:`_state_arrays`), before it is used."""
    _check_settings(path, arrs, p)
    for key in ("state/n_seen", "state/n_updates", "state/d", "state/auto_params"):
        if f"{p}{key}" not in arrs:
            raise InputError(f"{path}: field '{p}{key}' is missing")
    n_seen = check_int(path, f"{p}state/n_seen", arrs[f"{p}state/n_seen"], 0)
    check_int(path, f"{p}state/n_updates", arrs[f"{p}state/n_updates"], 0)
    check_array(path, f"{p}state/auto_params", arrs[f"{p}state/auto_params"], (), kind="b")
    d = check_int(path, f"{p}state/d", arrs[f"{p}state/d"], -1, 10**6)
    d = None if d < 0 else d
    if d == 0:
        raise InputError(f"{path}: field '{p}state/d' is 0; a model has at least one input")
    _check_params(path, arrs, f"{p}params/", d)
    m = None
    if f"{p}state/_active" in arrs:
        active = check_array(path, f"{p}state/_active", arrs[f"{p}state/_active"], (None,), "i",
                             nonnegative=True)
        m = len(active)
        if m and active.max() >= max(n_seen, 1):
            raise InputError(f"{path}: field '{p}state/_active' indexes point {active.max()} "
                             f"of {n_seen} seen")
        if f"{p}state/_active_y" in arrs:
            check_array(path, f"{p}state/_active_y", arrs[f"{p}state/_active_y"], (m,))
    if f"{p}state/_lml" in arrs:
        check_array(path, f"{p}state/_lml", arrs[f"{p}state/_lml"], ())
    if f"{p}state/tail_X" in arrs:
        tail = check_array(path, f"{p}state/tail_X", arrs[f"{p}state/tail_X"], (None, d))
        check_array(path, f"{p}state/tail_y", arrs.get(f"{p}state/tail_y"), (len(tail),))
    if any(key.startswith(f"{p}post/") for key in arrs):
        _check_predictor(path, arrs, f"{p}post/", d, m, ())
    if any(key.startswith(f"{p}online/") for key in arrs):
        legacy = f"{p}online/LA" in arrs and f"{p}online/LM" not in arrs  # format version 1
        _check_predictor(path, arrs, f"{p}online/", d, None, ("ya", "b"), "LA" if legacy else "LM")
        _check_online_buffers(path, arrs, f"{p}online/", d)


def _check_predictor(path, arrs: dict, q: str, d: int | None, m: int | None,
                     vectors: tuple[str, ...], factor: str = "LA") -> None:
    """The fields a Posterior and an OnlineState share: Xa (m, d), hyperparameters, jitter,
    the Cholesky factors L and ``factor`` (LA, or an online state's LM; (m, m)) and the
    weights alpha (m,)."""
    for key in ("Xa", "lengthscales", "signal_var", "noise_var", "jitter", "L", factor, "alpha"):
        if f"{q}{key}" not in arrs:
            raise InputError(f"{path}: field '{q}{key}' is missing")
    if d is None:
        raise InputError(f"{path}: field '{q}Xa' is stored but the model has no input size d")
    Xa = check_array(path, f"{q}Xa", arrs[f"{q}Xa"], (m, d))
    m = len(Xa)
    check_positive(path, f"{q}lengthscales", arrs[f"{q}lengthscales"], (d,))
    check_positive(path, f"{q}signal_var", arrs[f"{q}signal_var"])
    check_positive(path, f"{q}noise_var", arrs[f"{q}noise_var"])
    check_array(path, f"{q}jitter", arrs[f"{q}jitter"], (), nonnegative=True)
    check_factor(path, f"{q}L", arrs[f"{q}L"], m)
    check_factor(path, f"{q}{factor}", arrs[f"{q}{factor}"], m)
    for key in ("alpha", *vectors):
        check_array(path, f"{q}{key}", arrs.get(f"{q}{key}"), (m,))
    if f"{q}ids" in arrs:
        check_array(path, f"{q}ids", arrs[f"{q}ids"], (m,), "i", nonnegative=True)


def _check_online_buffers(path, arrs: dict, q: str, d: int) -> None:
    """The online window: Kbuf (capacity >= m, w), Xw (w, d), yw (w,), valid (w,), head, count."""
    m = arrs[f"{q}Xa"].shape[0]
    if f"{q}Xw" not in arrs:
        return
    w = check_array(path, f"{q}Xw", arrs[f"{q}Xw"], (None, d)).shape[0]
    if f"{q}yw" in arrs:
        check_array(path, f"{q}yw", arrs[f"{q}yw"], (w,))
    if f"{q}valid" in arrs:
        check_array(path, f"{q}valid", arrs[f"{q}valid"], (w,), "b")
    if f"{q}Kbuf" in arrs:
        kbuf = check_array(path, f"{q}Kbuf", arrs[f"{q}Kbuf"], (None, w))
        if kbuf.shape[0] < m:
            raise InputError(f"{path}: field '{q}Kbuf' has {kbuf.shape[0]} rows for {m} active "
                             "points")
    if f"{q}head" in arrs:
        check_int(path, f"{q}head", arrs[f"{q}head"], 0, max(w - 1, 0))
    if f"{q}count" in arrs:
        check_int(path, f"{q}count", arrs[f"{q}count"], 0, w)
