"""``reproduce``: every experiment of the report, a summary table and an index.html page."""

from __future__ import annotations

import dataclasses
import json
import os
import time
from pathlib import Path

from .errors import InputError
from .files import folder_lock
from .progress import QUIET, Progress
from .scenarios import SCENARIOS, RunConfig, run_scenario, write_json

__all__ = ["EXPERIMENTS", "SUMMARY_COLUMNS", "check_recorded_config", "reproduce", "summary_row"]

EXPERIMENTS: list[tuple[str, int | None]] = [
    (name, m) for name, scenario in SCENARIOS.items() for m in scenario.reproduce
]
"""(scenario, active-set size or None) of every run, from each scenario's ``reproduce`` entry:
the seed report's section 4 at m = 10 and 50, plus the two computed-torque runs."""

SUMMARY_COLUMNS = [
    ("scenario", "scenario"),
    ("m", "m"),
    ("rms_error", "RMS error per joint [rad]"),
    ("improvement", "improvement (baseline / RMS)"),
    ("test_nmse", "test nMSE"),
    ("mean_std", "mean GP std [N m]"),
    ("fit_seconds", "fit time [s]"),
    ("realtime_factor", "real-time factor"),
]


def summary_row(folder: str, metrics: dict) -> dict:
    """One row of the summary table from a run's metrics."""
    gp = metrics.get("gp") or {}
    return {
        "folder": folder,
        "scenario": metrics["scenario"],
        "m": metrics["config"]["active_points"] if gp else None,
        "rms_error": metrics["tracking"]["rms_error"],
        "improvement": metrics.get("improvement"),
        "test_nmse": gp.get("test_nmse"),
        "mean_std": gp.get("mean_std"),
        "fit_seconds": gp.get("fit_seconds") or None,  # online learning has no offline fit
        "realtime_factor": metrics["timing"]["realtime_factor"],
    }


_COMPARED = ("seed", "robot", "urdf", "package_dirs", "active_points", "replay", "plant", "dt",
             "residual", "log", "options")
"""RunConfig fields a run records unchanged in metrics.json's config, compared by reproduce (the
effects and sub-steps are recorded as resolved by the plant, and not compared)."""
_COMPARED_IF_GIVEN = ("real_urdf", "sensors", "kp", "kd")
"""Fields a run records resolved (a default filled in): compared only when the request sets them."""
_REPORT_FILES = ("summary.json", "index.html")


def _same(a, b) -> bool:
    """Equal once both are as JSON holds them (tuples as lists)."""
    return json.loads(json.dumps(a, default=str)) == json.loads(json.dumps(b, default=str))


def check_recorded_config(folder: Path, scenario: str, config: RunConfig) -> dict:
    """``folder/metrics.json``'s metrics if it records a run of ``scenario`` under ``config``;
    else an :class:`InputError` naming the folder, the field, what it holds and what was asked."""
    path = folder / "metrics.json"
    try:
        metrics = json.loads(path.read_text(encoding="utf-8"))
        recorded = metrics["config"]
        name = metrics["scenario"]
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: not the metrics of a finished run ({exc})") from exc
    asked = dataclasses.asdict(config)
    keys = [*_COMPARED, *(k for k in _COMPARED_IF_GIVEN if asked[k] is not None)]
    mismatch = [("scenario", name, scenario)] if name != scenario else []
    mismatch += [(k, recorded.get(k), asked[k]) for k in keys if not _same(recorded.get(k), asked[k])]
    if config.duration is not None and not abs(recorded.get("duration", -1) - config.duration) <= config.dt:
        mismatch.append(("duration", recorded.get("duration"), config.duration))
    if mismatch:
        key, held, wanted = mismatch[0]
        raise InputError(f"{folder}: its metrics.json records {key} = {held!r}, this reproduce asked "
                         f"for {wanted!r}; the folder holds another run (remove it or rerun)")
    return metrics


def _report_options(scenario: str, options: dict) -> dict:
    """The report's model on the offline scenarios (the GPs alone, ``prior_mean = zero``) unless
    the caller asks for another prior mean."""
    if "prior_mean" in SCENARIOS[scenario].options:
        return {"prior_mean": "zero", **options}
    return dict(options)


def reproduce(
    out_dir: str | os.PathLike, base: RunConfig | None = None, progress: Progress = QUIET
) -> Path:
    """Run every experiment into ``out_dir/<scenario>[-m<M>]/``; write summary.json, index.html.

    Holds the lock of ``out_dir`` (a second reproduce into it is refused) and first removes the
    summary.json and index.html of an earlier reproduce, so an interrupted one leaves no page
    describing folders it did not write. Each folder is written whole by
    :func:`~gp_ctc.scenarios.run_scenario`; the summary and the page are then built from what is
    on disk, each folder's recorded config checked against the request
    (:func:`check_recorded_config`).

    Returns:
        Path of index.html.

    Raises:
        InputError: ``out_dir`` is a file, read-only or locked; a folder records another run.
    """
    from .report.page import write_report_page

    base = (base or RunConfig()).resolved()
    with folder_lock(out_dir, "--out") as out:
        out.mkdir(exist_ok=True)
        for stale in _REPORT_FILES:
            (out / stale).unlink(missing_ok=True)
        start = time.perf_counter()
        runs = []
        for i, (name, m) in enumerate(EXPERIMENTS, start=1):
            folder = name if m is None else f"{name}-m{m}"
            progress("reproduce", f"{i}/{len(EXPERIMENTS)} {folder}")
            config = dataclasses.replace(base, active_points=m or base.active_points,
                                         options=_report_options(name, base.options))
            run_scenario(name, config, out / folder, progress)
            runs.append((name, folder, config))
        rows, sections = [], []
        for name, folder, config in runs:  # from disk: what the page links to is what it shows
            rows.append(summary_row(folder, check_recorded_config(out / folder, name, config)))
            links = [("metrics.json", f"{folder}/metrics.json")]
            if config.replay:
                links.insert(0, ("3-D replay", f"{folder}/replay.html"))
            sections.append({
                "title": folder,
                "text": SCENARIOS[name].description,
                "images": [f"{folder}/tracking.png"],
                "links": links,
            })
        summary = {
            "robot": base.robot if base.urdf is None else base.urdf,
            "seed": base.seed,
            "wall_seconds": time.perf_counter() - start,
            "rows": rows,
        }
        write_json(out / "summary.json", summary)
        title = f"gp_ctc: GP-corrected computed torque · {summary['robot']}"
        return write_report_page(out / "index.html", title, SUMMARY_COLUMNS, rows, sections)
