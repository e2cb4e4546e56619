"""Scenario `fl-ideal`: the same as `gp-ctc run fl-ideal`, with the same flags.

    python scripts/fl_ideal.py --out results/fl-ideal --duration 5 --no-replay
"""

from gp_ctc.cli import run_from_script

if __name__ == "__main__":
    raise SystemExit(run_from_script("fl-ideal"))
