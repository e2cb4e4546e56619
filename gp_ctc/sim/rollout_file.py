"""Reading a saved rollout (``rollout.npz``) with every field checked before it is used.

:meth:`Rollout.save <gp_ctc.sim.simulation.Rollout.save>` writes the file;
:func:`load_rollout` reads it back through :func:`gp_ctc.archive.read_npz` (no pickles, the
size checked before decompression, damaged files named) and checks the format version, the
fields' shapes (t (N+1,), the others (N+1, nv)), finiteness, strictly increasing times, a
non-negative GP std and a JSON object as meta. Any failure is one
:class:`~gp_ctc.errors.InputError` naming the file and the field.
"""

from __future__ import annotations

import json
import os
from dataclasses import fields
from pathlib import Path

import numpy as np

from ..archive import check_array, check_int, read_npz
from ..errors import InputError
from .simulation import ROLLOUT_FORMAT, Rollout

__all__ = ["MAX_ROLLOUT_BYTES", "load_rollout"]

MAX_ROLLOUT_BYTES = 1024 * 2**20
"""Largest uncompressed rollout read [bytes]: 14 float arrays of (N+1, nv) make
112 (N+1) nv bytes, so 1 GiB holds about 20 minutes of a 7-joint arm at 1 kHz."""

_REQUIRED = ("t", "step_ns", "q", "dq", "ddq", "u", "q_des", "dq_des", "ddq_des", "meta_json")
# every other field of a Rollout is an optional (N+1, nv) array (gp_std, q_meas, ...)
_MATRICES = tuple(f.name for f in fields(Rollout) if f.name not in ("t", "step_ns", "meta"))
_KNOWN = {"t", "step_ns", *_MATRICES, "meta_json", "format_version"}


def load_rollout(path: str | os.PathLike, max_bytes: int = MAX_ROLLOUT_BYTES) -> Rollout:
    """Read and check a rollout written by :meth:`Rollout.save`.

    Args:
        path: The ``.npz`` file.
        max_bytes: Bound on its uncompressed size [bytes].

    Raises:
        InputError: naming the file and the field: an unreadable, damaged or oversized file, an
            unknown format version, a missing or unknown field, a wrong shape, a non-finite
            value, times that do not increase, a negative GP std or meta that is not a JSON
            object.
    """
    path = Path(path)
    data = read_npz(path, "rollout", max_bytes)
    if "format_version" not in data:
        raise InputError(f"{path}: not a rollout file: field 'format_version' is missing")
    version = check_int(path, "format_version", data["format_version"])
    if version != ROLLOUT_FORMAT:
        raise InputError(f"{path}: rollout format {version}, expected {ROLLOUT_FORMAT}")
    unknown = sorted(set(data) - _KNOWN)
    if unknown:
        raise InputError(f"{path}: unknown rollout fields {unknown}")
    for name in _REQUIRED:
        if name not in data:
            raise InputError(f"{path}: rollout file lacks field '{name}'")
    t = check_array(path, "t", data["t"], (None,))
    if len(t) < 1:
        raise InputError(f"{path}: field 't' is empty")
    if np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise InputError(f"{path}: field 't' does not increase at sample {k}")
    n = len(t)
    nv = data["q"].shape[1] if data["q"].ndim == 2 else None
    if not nv:
        raise InputError(f"{path}: field 'q' has shape {data['q'].shape}, expected ({n}, nv)")
    kwargs: dict = {"t": t}
    for name in _MATRICES:
        if name in data:
            kwargs[name] = check_array(path, name, data[name], (n, nv), nonnegative=name == "gp_std")
    kwargs["step_ns"] = check_array(path, "step_ns", data["step_ns"], (n,), "i", nonnegative=True)
    if ("gp_std" in data) != ("gp_mean" in data):
        raise InputError(f"{path}: fields 'gp_std' and 'gp_mean' come together; one is missing")
    if ("q_meas" in data) != ("tau_meas" in data):
        raise InputError(f"{path}: fields 'q_meas' and 'tau_meas' come together; one is missing")
    meta = data["meta_json"]
    if meta.dtype.kind != "U" or meta.ndim != 0:
        raise InputError(f"{path}: field 'meta_json' must be a string, got {meta.dtype} {meta.shape}")
    try:
        kwargs["meta"] = json.loads(str(meta))
    except (ValueError, RecursionError) as exc:
        raise InputError(f"{path}: field 'meta_json' is not valid JSON: {exc}") from exc
    if not isinstance(kwargs["meta"], dict):
        raise InputError(f"{path}: field 'meta_json' must hold a JSON object")
    return Rollout(**kwargs)
