"""The benchmark studies that are grids: their sweep specs (benchmarks/sweeps/), run on Dask."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from gp_ctc.progress import Progress
from gp_ctc.sweep import SweepSpec, parse_spec, run_sweep
from gp_ctc.sweep.spec import tomllib

__all__ = ["SPECS", "cell_metrics", "spec_with", "sweep"]

SPECS = Path(__file__).with_name("sweeps")


def spec_with(name: str, **changes) -> SweepSpec:
    """``benchmarks/sweeps/<name>.toml`` with some [sweep] keys replaced (``options`` merged)."""
    path = SPECS / f"{name}.toml"
    doc = tomllib.loads(path.read_text())
    options = changes.pop("options", None)
    doc["sweep"].update(changes)
    if options:
        doc["sweep"].setdefault("options", {}).update(options)
    return parse_spec(doc, path)


def sweep(spec: SweepSpec, out: Path, workers: int | None = None) -> dict[str, dict]:
    """Run (or resume) the sweep into ``out``; the metrics of every cell by folder. A failed cell
    stops the benchmark with its message."""
    result = run_sweep(spec, out, workers, progress=Progress(enabled=True, stream=sys.stderr))
    if result.failed:
        raise SystemExit("cells failed: " + "; ".join(f"{o.folder}: {o.message}" for o in result.failed))
    return cell_metrics(spec, out)


def cell_metrics(spec: SweepSpec, out: Path) -> dict[str, dict]:
    """metrics.json of every cell of a finished sweep, by cell folder."""
    return {str(c.folder): json.loads((out / c.folder / "metrics.json").read_text()) for c in spec.cells}
