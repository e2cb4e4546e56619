"""How GPResidual's settings become each joint's: shared or per-joint values, the SparseGP
keyword arguments, staggered online schedules, per-joint scale factors."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import InputError
from ..gp import FitOptions, OnlineOptions

__all__ = ["checked_scale", "gp_settings", "per_joint", "staggered"]


def per_joint(name: str, value: dict | list[dict] | None, nv: int) -> list:
    """One entry per joint from a shared value or a per-joint list."""
    values = value if isinstance(value, list) else [value] * nv
    if len(values) != nv:
        raise InputError(f"{name} has {len(values)} entries for {nv} joints")
    return values


def staggered(online: OnlineOptions, j: int, nv: int) -> OnlineOptions:
    """Joint ``j``'s online options: off the control thread, its periodic work is offset by
    ``j * reoptimize_every // nv`` updates (see :class:`~gp_ctc.learning.residual.GPResidual`'s notes)."""
    if online.reoptimize == "inline" or online.schedule_offset:
        return online
    return dataclasses.replace(online, schedule_offset=j * online.reoptimize_every // nv)


def gp_settings(kwargs: dict) -> dict:
    """SparseGP keyword arguments from GPResidual's: single FitOptions and OnlineOptions fields
    are gathered into (a copy of) ``fitting`` and ``online``."""
    out = dict(kwargs)
    for group, cls in (("fitting", FitOptions), ("online", OnlineOptions)):
        single = {f.name: out.pop(f.name) for f in dataclasses.fields(cls) if f.name in out}
        if single:
            out[group] = dataclasses.replace(out.get(group) or cls(), **single)
    return out


def checked_scale(value, nv: int, what: str) -> np.ndarray:
    """``value`` as a new (nv,) float64 array of finite factors ≥ 0; ``what`` names it in the
    error."""
    out = np.array(value, dtype=np.float64)
    if out.shape != (nv,) or not np.all(np.isfinite(out)) or np.any(out < 0):
        raise InputError(f"{what} must be {nv} finite values >= 0, got {out.tolist()}")
    return out
