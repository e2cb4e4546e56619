"""Scenario `gp-offline-known`: the same as `gp-ctc run gp-offline-known`, with the same flags.

    python scripts/gp_offline_known.py --out results/gp-offline-known --active-points 50 --seed 0
"""

from gp_ctc.cli import run_from_script

if __name__ == "__main__":
    raise SystemExit(run_from_script("gp-offline-known"))
