"""Scenario `fl-mismatch`: the same as `gp-ctc run fl-mismatch`, with the same flags.

    python scripts/fl_mismatch.py --out results/fl-mismatch --duration 5 --no-replay
"""

from gp_ctc.cli import run_from_script

if __name__ == "__main__":
    raise SystemExit(run_from_script("fl-mismatch"))
