"""A sweep's summary, built from its cells' folders: summary.csv, summary.json, index.html.

A row per cell: the cell's keys (scenario, robot, m, seed), its folder and status, the failure's
message, then the run's metrics.json flattened (``tracking.rms_error.0``, ``gp.test_nmse.1``,
``timing.step_us_p99``, ...; lists by index, 0 the first joint). The page shows, per scenario
and robot, the improvement per joint against m (the RMS error where the scenario has no
baseline): the median over seeds, with bars from the lowest to the highest seed.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..files import write_text_atomic
from ..report.page import write_report_page
from ..report.plots import save_figure
from ..scenarios import write_json
from .cells import ERROR_FILE, CellOutcome
from .spec import SweepSpec

__all__ = ["CELL_KEYS", "flatten", "summary_rows", "write_summary"]

CELL_KEYS = ("scenario", "robot", "m", "seed", "folder", "status", "error")
"""The first columns of every row."""

_PAGE_COLUMNS = [("scenario", "scenario"), ("robot", "robot"), ("m", "m"), ("seed", "seed"),
                 ("status", "status"), ("improvement", "improvement per joint"),
                 ("rms_error", "RMS error per joint [rad]"), ("fit_seconds", "fit [s]"),
                 ("wall_seconds", "run [s]")]


def flatten(value, prefix: str = "") -> dict:
    """Nested dicts and lists as one level, keys joined by dots (list entries by index)."""
    if isinstance(value, dict):
        items = value.items()
    elif isinstance(value, list | tuple):
        items = ((str(i), v) for i, v in enumerate(value))
    else:
        return {prefix: value}
    out: dict = {}
    for key, item in items:
        out.update(flatten(item, f"{prefix}.{key}" if prefix else str(key)))
    return out


def _metrics(folder: Path) -> dict | None:
    try:
        return json.loads((folder / "metrics.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def summary_rows(spec: SweepSpec, root: Path, outcomes: Sequence[CellOutcome]) -> list[dict]:
    """One flat row per cell, in the spec's order, from the cells' folders."""
    rows = []
    for cell, outcome in zip(spec.cells, outcomes, strict=True):
        folder = root / cell.folder
        metrics = _metrics(folder) if outcome.status != "failed" else None
        error = outcome.message
        if outcome.status == "failed" and not error and (folder / ERROR_FILE).is_file():
            error = (folder / ERROR_FILE).read_text(encoding="utf-8").splitlines()[0]
        row = {"scenario": cell.scenario, "robot": cell.robot, "m": cell.active_points,
               "seed": cell.seed, "folder": str(cell.folder), "status": outcome.status, "error": error}
        row.update(flatten(metrics) if metrics is not None else {})
        rows.append(row)
    return rows


def _csv(rows: list[dict]) -> str:
    columns = list(CELL_KEYS)
    for row in rows:
        columns += [k for k in row if k not in columns]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, restval="", lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: "" if v is None else v for k, v in row.items()} for row in rows)
    return buffer.getvalue()


def _per_joint(row: dict, key: str) -> list[float] | None:
    values, j = [], 0
    while f"{key}.{j}" in row:
        values.append(row[f"{key}.{j}"])
        j += 1
    return values or None


def _figure(rows: list[dict], key: str, label: str, path: Path) -> Path:
    """Median over seeds and min–max bars, per joint, of ``key`` against m."""
    ms = sorted({r["m"] for r in rows})
    per_m = {m: np.array([_per_joint(r, key) for r in rows if r["m"] == m], dtype=float) for m in ms}
    nv = next(iter(per_m.values())).shape[1]
    fig = Figure(figsize=(6.4, 3.8))
    ax = fig.add_subplot()
    for j in range(nv):
        lo, mid, hi = (np.array([f(per_m[m][:, j]) for m in ms]) for f in (np.min, np.median, np.max))
        x = np.asarray(ms, dtype=float) * 1.03 ** (j - (nv - 1) / 2)  # joints side by side
        ax.errorbar(x, mid, yerr=[mid - lo, hi - mid], marker="o", capsize=3, label=f"joint {j + 1}")
    if len(ms) > 1:
        ax.set_xscale("log")
        ax.minorticks_off()
    ax.set_xticks(ms, [str(m) for m in ms])
    if np.all(np.concatenate([v.ravel() for v in per_m.values()]) > 0):
        ax.set_yscale("log")
    ax.set_xlabel("active points m")
    ax.set_ylabel(label)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, ncol=max(1, math.ceil(nv / 4)))
    fig.tight_layout()
    return save_figure(fig, path)


def _sections(rows: list[dict], root: Path) -> list[dict]:
    sections = []
    groups: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        groups.setdefault((row["scenario"], row["robot"]), []).append(row)
    for (scenario, robot), group in groups.items():
        done = [r for r in group if r["status"] != "failed"]
        key = "improvement" if any(_per_joint(r, "improvement") for r in done) else "tracking.rms_error"
        done = [r for r in done if _per_joint(r, key)]
        title = f"{scenario} · {robot}"
        what = "improvement (baseline / RMS error)" if key == "improvement" else "RMS error [rad]"
        text = (f"{len(done)} of {len(group)} cells finished. Median over seeds, bars from the "
                f"lowest to the highest seed, per joint: {what}.")
        images = []
        if done:
            name = f"figures/{scenario}__{robot}.png"
            _figure(done, key, "improvement" if key == "improvement" else "RMS error [rad]", root / name)
            images.append((name, f"{title}: {key} against m"))
        failed = [r for r in group if r["status"] == "failed"]
        links = [(f"{r['folder']}: {r['error']}", f"{r['folder']}/{ERROR_FILE}") for r in failed]
        sections.append({"title": title, "text": text, "images": images, "links": links})
    return sections


def _page_row(row: dict) -> dict:
    return {"scenario": row["scenario"], "robot": row["robot"], "m": row["m"], "seed": row["seed"],
            "status": row["status"], "improvement": _per_joint(row, "improvement"),
            "rms_error": _per_joint(row, "tracking.rms_error"),
            "fit_seconds": row.get("gp.fit_seconds"), "wall_seconds": row.get("timing.wall_seconds")}


def write_summary(spec: SweepSpec, root: Path, outcomes: Sequence[CellOutcome], wall: float) -> Path:
    """Write summary.csv, summary.json and index.html (with its figures) into ``root``; returns
    the page's path."""
    rows = summary_rows(spec, root, outcomes)
    write_text_atomic(root / "summary.csv", _csv(rows))
    counts = {s: sum(o.status == s for o in outcomes) for s in ("done", "skipped", "failed")}
    write_json(root / "summary.json", {"spec": str(spec.path), "wall_seconds": wall,
                                       "cells": len(rows), **counts, "rows": rows})
    title = f"gp_ctc sweep · {spec.path.name}"
    return write_report_page(root / "index.html", title, _PAGE_COLUMNS, [_page_row(r) for r in rows],
                             _sections(rows, root))
