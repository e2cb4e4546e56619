"""Matplotlib figures of a rollout: joint positions, tracking errors, the GP's correction."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..files import atomic_output
from ..sim.simulation import Rollout

__all__ = ["plot_tracking", "save_figure"]


def save_figure(fig: Figure, path: str | os.PathLike, dpi: int = 110) -> Path:
    """Save a figure atomically (temporary file, then rename).

    The figure is a plain :class:`matplotlib.figure.Figure` (no pyplot): ``savefig`` picks
    the canvas for the file format itself (Agg for PNG), so no backend is selected globally
    and there is no pyplot figure to close. A figure made with pyplot is saved the same way
    but stays registered with pyplot; its owner closes it.

    Args:
        fig: Figure to write.
        path: Output file; its suffix names the format (``.png``, ``.svg``, ``.pdf``; none:
            PNG). Parent folders are created.
        dpi: Resolution [dots per inch] of raster formats.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.
    """
    path = Path(path)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")
    return path


def _plain(text: str) -> str:
    """Text drawn as written: matplotlib reads a pair of ``$`` as mathtext (a URDF joint named
    ``$\\joint$1`` would fail to render), so each ``$`` is escaped."""
    return str(text).replace("$", r"\$")


def _rows(rollout: Rollout) -> list[str]:
    """Figure rows: positions and errors, plus the GP correction where a GP was used."""
    rows = ["position", "error"]
    return rows + ["gp"] if rollout.gp_std is not None else rows


def plot_tracking(
    rollout: Rollout,
    path: str | os.PathLike,
    title: str,
    baseline: Rollout | None = None,
    joint_names: list[str] | None = None,
    error_bound: np.ndarray | None = None,
) -> Path:
    """Write the tracking figure: positions vs desired, errors, and the GP's torque correction.

    With at most three joints each joint gets a column; with more, joints share each axis.
    Where a GP is used, its correction (mean ± 2σ) [N m] is drawn in a third row, and
    ``baseline`` (the same trajectory under the nominal model alone) is overlaid on the error.

    Args:
        rollout: The run to plot: ``t`` (N+1,) [s], ``q``, ``q_des`` (N+1, nv) [rad] and,
            with a GP, ``gp_mean``, ``gp_std`` (N+1, nv) [N m].
        path: Output PNG.
        title: Figure title (drawn as written: a ``$`` is not mathtext).
        baseline: Optional nominal-model run of the same trajectory.
        joint_names: Labels per joint (nv of them), drawn as written; default ``joint 1``,
            ``joint 2``, ...
        error_bound: Optional bound on |q_d − q| [rad], (N+1, nv), drawn as ± dotted lines
            (the posterior's bound, :mod:`gp_ctc.learning.error_bound`).

    Returns:
        The written path.
    """
    nv = rollout.q.shape[1]
    names = joint_names or [f"joint {i + 1}" for i in range(nv)]
    rows = _rows(rollout)
    cols = nv if nv <= 3 else 1
    fig = Figure(figsize=(4.8 * cols + 1.5, 2.6 * len(rows) + 0.6))
    axes = fig.subplots(len(rows), cols, sharex=True, squeeze=False)
    t = rollout.t
    for j in range(nv):
        col = j if cols > 1 else 0
        color = f"C{j}" if cols == 1 else "C0"
        label = _plain(names[j])
        ax = axes[0, col]
        ax.plot(t, rollout.q_des[:, j], "--", color="0.35" if cols > 1 else color, lw=1.2,
                label="desired" if j == 0 or cols > 1 else None)
        ax.plot(t, rollout.q[:, j], color=color, lw=1.4, label="executed" if cols > 1 else label)
        ax.set_ylabel("position [rad]")
        ax.set_title(label if cols > 1 else "positions (dashed: desired)")
        ax = axes[1, col]
        if baseline is not None:
            ax.plot(baseline.t, baseline.error[:, j], color="0.6", lw=1.0,
                    label="nominal model only" if j == 0 or cols > 1 else None)
        ax.plot(t, rollout.error[:, j], color=color, lw=1.2,
                label="with GP" if baseline is not None and cols > 1 else label)
        if error_bound is not None:
            for sign in (1.0, -1.0):
                ax.plot(t, sign * error_bound[:, j], ":", color=color, lw=0.9,
                        label="bound (posterior)" if sign > 0 and (j == 0 or cols > 1) else None)
        ax.axhline(0.0, color="0.8", lw=0.8)
        ax.set_ylabel("error $q_d - q$ [rad]")
        if "gp" in rows:
            ax = axes[2, col]
            mean, std = rollout.gp_mean[:, j], rollout.gp_std[:, j]
            ax.fill_between(t, mean - 2 * std, mean + 2 * std, color=color, alpha=0.25, lw=0,
                            label="±2σ" if j == 0 or cols > 1 else None)
            ax.plot(t, mean, color=color, lw=1.1, label="GP mean" if cols > 1 else label)
            ax.set_ylabel("GP torque correction [N m]")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="best")
    fig.suptitle(_plain(title))
    fig.tight_layout()
    return save_figure(fig, path)
