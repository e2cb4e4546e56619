"""The measurements behind two defaults of the GP scenarios: input features and objective.

Run: ``.venv/bin/python benchmarks/bench_choices.py [--seed 0]``; writes the ``choices`` section
of benchmarks/RESULTS.md. On the 2R arm, gp-offline-known and gp-offline-unknown for every
feature map (periodic, raw) × hyperparameter objective (dtc, vfe) × m (10, 50).
"""

from __future__ import annotations

import argparse
import itertools
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _results import fmt_values as _fmt  # noqa: E402
from _results import machine_line, write_section  # noqa: E402

from gp_ctc.scenarios import RunConfig, run_scenario  # noqa: E402


def run(seed: int) -> str:
    rows = ["| feature | objective | m | known: improvement j1 / j2 | unknown: improvement j1 / j2 | "
            "test nMSE (unknown) j1 / j2 |", "|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        for feature, objective, m in itertools.product(("periodic", "raw"), ("dtc", "vfe"), (10, 50)):
            config = RunConfig(seed=seed, active_points=m, replay=False, sensors="ideal",
                               options={"feature": feature, "objective": objective,
                                        "prior_mean": "zero"})  # the GPs alone, as measured
            known, unknown = (run_scenario(name, config, Path(tmp) / f"{name}-{feature}-{objective}-{m}")
                              for name in ("gp-offline-known", "gp-offline-unknown"))
            rows.append(f"| {feature} | {objective} | {m} | {_fmt(known['improvement'])} | "
                        f"{_fmt(unknown['improvement'])} | {_fmt(unknown['gp']['test_nmse'], '.1e')} |")
            print(rows[-1], file=sys.stderr, flush=True)
    return (f"## Feature map and objective on the 2R (`benchmarks/bench_choices.py`)\n\n"
            f"{machine_line()}, seed {seed}.\n\n" + "\n".join(rows) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    text = run(parser.parse_args().seed)
    write_section("choices", text)
    print(text)


if __name__ == "__main__":
    main()
