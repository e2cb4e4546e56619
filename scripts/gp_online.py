"""Scenario `gp-online`: the same as `gp-ctc run gp-online`, with the same flags.

    python scripts/gp_online.py --out results/gp-online --active-points 50 --seed 0
"""

from gp_ctc.cli import run_from_script

if __name__ == "__main__":
    raise SystemExit(run_from_script("gp-online"))
