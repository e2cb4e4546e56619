"""Sweeps: every combination of scenarios, robots, active-set sizes and seeds, run on Dask.

``gp-ctc sweep SPEC.toml --out DIR`` (:func:`load_spec`, then :func:`run_sweep`): each cell runs
exactly as ``gp-ctc run`` would into ``DIR/<scenario>/<robot>/m<M>/seed<S>/``, finished cells
are skipped on a re-run, and ``DIR/summary.csv``, ``summary.json`` and ``index.html`` gather
them.
"""

from .cells import CellOutcome, run_cell
from .engine import SweepResult, run_sweep
from .spec import Cell, SweepSpec, load_spec, parse_spec

__all__ = ["Cell", "CellOutcome", "SweepResult", "SweepSpec", "load_spec", "parse_spec", "run_cell",
           "run_sweep"]
