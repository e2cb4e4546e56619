"""Scenario `gp-offline-random`: the same as `gp-ctc run gp-offline-random`, with the same flags.

    python scripts/gp_offline_random.py --out results/gp-offline-random --active-points 50 --seed 0
"""

from gp_ctc.cli import run_from_script

if __name__ == "__main__":
    raise SystemExit(run_from_script("gp-offline-random"))
