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
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..files import write_text_atomic
from ..report.page import write_report_page
from ..report.plots import save_figure
from ..reproduce import SUMMARY_COLUMNS, summary_row
from ..scenarios import write_json
from .cells import ERROR_FILE, CellOutcome
from .spec import SweepSpec

__all__ = ["CELL_KEYS", "flatten", "summary_rows", "write_summary"]

CELL_KEYS = ("scenario", "robot", "m", "seed", "folder", "status", "error")
"""The first columns of every row."""

_PAGE_COLUMNS = [("scenario", "scenario"), ("robot", "robot"), ("m", "m"), ("seed", "seed"),
                 ("status", "status"), *SUMMARY_COLUMNS[2:]]
"""The cell's keys and status, then the columns of ``gp-ctc reproduce``'s summary table."""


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


@dataclass(frozen=True)
class _CellRecord:
    """What one cell left: its keys' row head, its metrics (None if it failed) and the error."""

    head: dict
    metrics: dict | None

    @property
    def row(self) -> dict:
        """The flat summary row: the head, then the metrics flattened."""
        return {**self.head, **(flatten(self.metrics) if self.metrics is not None else {})}


def _records(spec: SweepSpec, root: Path, outcomes: Sequence[CellOutcome]) -> list[_CellRecord]:
    records = []
    for cell, outcome in zip(spec.cells, outcomes, strict=True):
        folder = root / cell.folder
        metrics = None
        if outcome.status != "failed":
            try:
                metrics = json.loads((folder / "metrics.json").read_text(encoding="utf-8"))
            except (OSError, ValueError):
                pass
        error = outcome.message
        if outcome.status == "failed" and not error and (folder / ERROR_FILE).is_file():
            error = (folder / ERROR_FILE).read_text(encoding="utf-8").splitlines()[0]
        head = {"scenario": cell.scenario, "robot": cell.robot, "m": cell.active_points,
                "seed": cell.seed, "folder": str(cell.folder), "status": outcome.status, "error": error}
        records.append(_CellRecord(head, metrics))
    return records


def summary_rows(spec: SweepSpec, root: Path, outcomes: Sequence[CellOutcome]) -> list[dict]:
    """One flat row per cell, in the spec's order, from the cells' folders."""
    return [r.row for r in _records(spec, root, outcomes)]


def _csv(rows: list[dict]) -> str:
    columns = list(CELL_KEYS)
    for row in rows:
        columns += [k for k in row if k not in columns]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, restval="", lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: "" if v is None else v for k, v in row.items()} for row in rows)
    return buffer.getvalue()


def _plotted(metrics: dict) -> list[float]:
    """What the page plots per joint: the improvement, or the RMS error without a baseline."""
    return metrics.get("improvement") or metrics["tracking"]["rms_error"]


def _figure(records: list[_CellRecord], label: str, path: Path) -> Path:
    """Median over seeds and min–max bars, per joint, of :func:`_plotted` against m."""
    ms = sorted({r.head["m"] for r in records})
    per_m = {m: np.array([_plotted(r.metrics) for r in records if r.head["m"] == m], dtype=float)
             for m in ms}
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


def _sections(records: list[_CellRecord], root: Path) -> list[dict]:
    sections = []
    groups: dict[tuple[str, str], list[_CellRecord]] = {}
    for record in records:
        groups.setdefault((record.head["scenario"], record.head["robot"]), []).append(record)
    for (scenario, robot), group in groups.items():
        done = [r for r in group if r.metrics is not None]
        gains = any(r.metrics.get("improvement") for r in done)
        label = "improvement" if gains else "RMS error [rad]"
        title = f"{scenario} · {robot}"
        what = "improvement (baseline / RMS error)" if gains else "RMS error [rad]"
        text = (f"{len(done)} of {len(group)} cells finished. Median over seeds, bars from the "
                f"lowest to the highest seed, per joint: {what}.")
        images = []
        if done:
            name = f"figures/{scenario}__{robot}.png"
            _figure(done, label, root / name)
            images.append((name, f"{title}: {label} against m"))
        failed = [r.head for r in group if r.head["status"] == "failed"]
        links = [(f"{h['folder']}: {h['error']}", f"{h['folder']}/{ERROR_FILE}") for h in failed]
        sections.append({"title": title, "text": text, "images": images, "links": links})
    return sections


def _page_row(record: _CellRecord) -> dict:
    """The page's row: the cell's keys and status, then what ``gp-ctc reproduce``'s table shows."""
    shown = summary_row(record.head["folder"], record.metrics) if record.metrics is not None else {}
    return {**shown, **{k: record.head[k] for k in ("scenario", "robot", "m", "seed", "status")}}


def write_summary(spec: SweepSpec, root: Path, outcomes: Sequence[CellOutcome], wall: float) -> Path:
    """Write summary.csv, summary.json and index.html (with its figures) into ``root``; returns
    the page's path."""
    records = _records(spec, root, outcomes)
    rows = [r.row for r in records]
    write_text_atomic(root / "summary.csv", _csv(rows))
    counts = {s: sum(o.status == s for o in outcomes) for s in ("done", "skipped", "failed")}
    write_json(root / "summary.json", {"spec": str(spec.path), "wall_seconds": wall,
                                       "cells": len(rows), **counts, "rows": rows})
    title = f"gp_ctc sweep · {spec.path.name}"
    return write_report_page(root / "index.html", title, _PAGE_COLUMNS, [_page_row(r) for r in records],
                             _sections(records, root))
