"""Sensor logs (what a robot records while it runs): the CSV / .npz format, checked on reading."""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..archive import read_npz
from ..errors import InputError
from ..files import atomic_output, write_text_atomic
from .simulation import Rollout

__all__ = ["MIN_ROWS", "SensorLog"]

MIN_ROWS = 101
"""Fewest samples a log must hold (0.1 s at 1 kHz): enough for the smoothing window and more."""

_RATE_TOLERANCE = 1e-3  # relative deviation of a time step from the median step
_MAX_BYTES = 2**30  # largest log read, .npz members summed uncompressed or CSV (crafted files)


@dataclass
class SensorLog:
    """Joint positions and torques sampled at a regular rate.

    Attributes:
        t: Times [s], (N,), strictly increasing at a regular rate.
        q: Measured joint positions [rad], (N, nv).
        tau: Measured applied joint torques [N m], (N, nv).
        joint_names: The URDF joint names in model order, (nv,).
        dq: Measured velocities [rad/s], (N, nv), or None when the robot does not report them.
    """

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    joint_names: list[str]
    dq: np.ndarray | None = None

    @property
    def dt(self) -> float:
        """Sampling period [s]."""
        return float(np.median(np.diff(self.t)))

    def __len__(self) -> int:
        return self.t.shape[0]

    @classmethod
    def from_rollout(cls, rollout: Rollout, joint_names: list[str]) -> SensorLog:
        """What the robot's sensors reported during a run (encoders and torques; with ideal
        sensing, the exact positions, velocities and applied torques)."""
        if rollout.q_meas is not None:
            return cls(rollout.t.copy(), rollout.q_meas.copy(), rollout.tau_meas.copy(),
                       list(joint_names))
        return cls(rollout.t.copy(), rollout.q.copy(), rollout.u.copy(), list(joint_names),
                   rollout.dq.copy())

    # ------------------------------------------------------------------ writing
    def save(self, path: str | os.PathLike) -> Path:
        """Write ``.csv`` (header ``t,q_<joint>...,tau_<joint>...[,dq_<joint>...]``) or ``.npz``,
        whole or not at all."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix == ".npz":
            arrays = {"t": self.t, "q": self.q, "tau": self.tau,
                      "joint_names": np.array(self.joint_names, dtype=str)}
            if self.dq is not None:
                arrays["dq"] = self.dq
            with atomic_output(path) as tmp, open(tmp, "wb") as fh:
                np.savez_compressed(fh, **arrays)
            return path
        if suffix != ".csv":
            raise InputError(f"{path}: a sensor log is a .csv or .npz file")
        columns = [self.t[:, None], self.q, self.tau] + ([self.dq] if self.dq is not None else [])
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(_header(self.joint_names, self.dq is not None))
        writer.writerows(np.hstack(columns).tolist())
        return write_text_atomic(path, buffer.getvalue())

    # ------------------------------------------------------------------ reading
    @classmethod
    def load(cls, path: str | os.PathLike, joint_names: list[str] | None = None) -> SensorLog:
        """Read and check a log; an :class:`InputError` names the file, and the row or column.

        Args:
            path: A ``.csv`` or ``.npz`` log.
            joint_names: The arm's joint names in model order: the log must name exactly these.

        Raises:
            InputError: missing or unknown columns, joints that do not match, too few rows,
                NaN or inf, non-increasing or irregular time stamps, unreadable files. A CSV
                row is named by its line in the file (the header is row 1, the first sample
                row 2); an .npz sample by its 0-based index into the arrays.
        """
        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: no such log file")
        suffix = path.suffix.lower()
        if suffix == ".csv":
            log, where = _read_csv(path), _csv_row
        elif suffix == ".npz":
            log, where = _read_npz(path), _npz_sample
        else:
            raise InputError(f"{path}: a sensor log is a .csv or .npz file")
        log._check(path, joint_names, where)
        return log

    def _check(self, path: Path, joint_names: list[str] | None, where=None) -> None:
        """Raise InputError on a bad log; ``where(i)`` names sample i (0-based) in the file."""
        where = where or _npz_sample
        nv = len(self.joint_names)
        if joint_names is not None and list(joint_names) != self.joint_names:
            raise InputError(f"{path}: the log's joints {self.joint_names} do not match the arm's "
                             f"{list(joint_names)} (URDF names in model order)")
        n = self.t.shape[0]
        for name, arr in (("t", self.t[:, None]), ("q", self.q), ("tau", self.tau), ("dq", self.dq)):
            if arr is None:
                continue
            if arr.shape != (n, nv if name != "t" else 1):
                raise InputError(f"{path}: '{name}' has shape {arr.shape}, expected ({n}, {nv})")
            bad = np.argwhere(~np.isfinite(arr))
            if bad.size:
                row, col = bad[0]
                column = "t" if name == "t" else f"{name}_{self.joint_names[col]}"
                raise InputError(f"{path}: {where(row)}: column '{column}' is not a finite number")
        if n < MIN_ROWS:
            raise InputError(f"{path}: {n} rows; a log needs at least {MIN_ROWS}")
        step = np.diff(self.t)
        back = np.flatnonzero(step <= 0)
        if back.size:
            raise InputError(f"{path}: {where(back[0] + 1)}: time {float(self.t[back[0] + 1])!r} s does "
                             f"not increase (previous {float(self.t[back[0]])!r} s)")
        dt = float(np.median(step))
        off = np.flatnonzero(np.abs(step - dt) > _RATE_TOLERANCE * dt)
        if off.size:
            raise InputError(f"{path}: {where(off[0] + 1)}: time step {step[off[0]]:.6g} s, the log's "
                             f"rate is {dt:.6g} s (samples must be regular)")


def _csv_row(i: int) -> str:
    """Sample i (0-based) of a CSV log, named by its line in the file (the header is row 1)."""
    return f"row {i + 2}"


def _npz_sample(i: int) -> str:
    """Sample i (0-based) of an .npz log, named by its index into the arrays."""
    return f"sample {i}"


def _header(names: list[str], with_dq: bool) -> list[str]:
    cols = ["t"] + [f"q_{j}" for j in names] + [f"tau_{j}" for j in names]
    return cols + ([f"dq_{j}" for j in names] if with_dq else [])


def _read_csv(path: Path) -> SensorLog:
    if path.stat().st_size > _MAX_BYTES:
        raise InputError(f"{path}: {path.stat().st_size} bytes, more than the {_MAX_BYTES} bytes "
                         "a log may hold")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read: {exc}") from exc
    rows = list(csv.reader(io.StringIO(text)))
    if not rows or not rows[0]:
        raise InputError(f"{path}: empty file; expected a header t,q_<joint>...,tau_<joint>...")
    header = [c.strip() for c in rows[0]]
    if header[0] != "t":
        raise InputError(f"{path}: the first column must be 't', got {header[0]!r}")
    q_names = [c[2:] for c in header if c.startswith("q_")]
    if not q_names:
        raise InputError(f"{path}: no q_<joint> columns in the header")
    with_dq = any(c.startswith("dq_") for c in header)
    expected = _header(q_names, with_dq)
    if header != expected:
        missing = [c for c in expected if c not in header]
        unknown = [c for c in header if c not in expected]
        detail = (f"missing {missing}" if missing else "") + (f" unknown {unknown}" if unknown else "")
        raise InputError(f"{path}: bad header: {detail.strip() or 'columns out of order'}; expected "
                         f"{','.join(expected)}")
    data = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise InputError(f"{path}: row {i}: {len(row)} values, the header has {len(header)}")
        try:
            data[i - 2] = [float(v) for v in row]
        except ValueError as exc:
            raise InputError(f"{path}: row {i}: not a number: {exc}") from exc
    nv = len(q_names)
    dq = data[:, 1 + 2 * nv:] if with_dq else None
    return SensorLog(data[:, 0], data[:, 1:1 + nv], data[:, 1 + nv:1 + 2 * nv], q_names, dq)


def _read_npz(path: Path) -> SensorLog:
    arrays = read_npz(path, "log", _MAX_BYTES)
    missing = [k for k in ("t", "q", "tau", "joint_names") if k not in arrays]
    if missing:
        raise InputError(f"{path}: missing arrays {missing}; a log holds t, q, tau, "
                         "joint_names and optionally dq")
    unknown = sorted(set(arrays) - {"t", "q", "tau", "joint_names", "dq"})
    if unknown:
        raise InputError(f"{path}: unknown arrays {unknown}")
    if arrays["joint_names"].dtype.kind not in "US" or arrays["joint_names"].ndim > 1:
        raise InputError(f"{path}: 'joint_names' must be a list of names, got "
                         f"{arrays['joint_names'].dtype} {arrays['joint_names'].shape}")
    names = [str(n) for n in np.atleast_1d(arrays["joint_names"])]
    as_float = {}
    for key in ("t", "q", "tau", "dq"):
        if key in arrays:
            if not np.issubdtype(arrays[key].dtype, np.number):
                raise InputError(f"{path}: '{key}' is not numeric ({arrays[key].dtype})")
            as_float[key] = np.asarray(arrays[key], dtype=np.float64)
    t = as_float["t"]
    if t.ndim != 1:
        raise InputError(f"{path}: 't' must be 1-D, got shape {t.shape}")
    return SensorLog(t, as_float["q"], as_float["tau"], names, as_float.get("dq"))

