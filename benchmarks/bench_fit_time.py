"""Every joint's fit together, on the whole machine: UR5 and Panda, m = 100, the library's defaults.

Run: ``.venv/bin/python benchmarks/bench_fit_time.py [--arms ur5 panda] [--seeds 5] [--fresh]``;
writes the ``fit_time`` section of benchmarks/RESULTS.md. One gp-offline-unknown run at a time
(``bench_arms.run_one``: the library's defaults, encoder sensing, rigid plant), so each fit has
the machine to itself and fits its joints side by side on every core, as a user's ``gp-ctc run``
does. The peer in the same run, on the same logs: two EM starts (``em_starts = 2``, the any-arm
default before 2026-12-18's tenth session). Finished runs are kept in
``benchmarks/state/fit-time.json``; an interrupted study resumes.
Target (issue 15): every joint's fit of UR5 and of Panda in ≤ 20 s wall.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _results import State, machine_line, write_section  # noqa: E402
from bench_arms import run_one  # noqa: E402

TARGET_SECONDS = 20.0
PEERS = {"defaults": "default", "two EM starts": "two-starts"}
"""Each peer's label (its key in the state file) and its ``bench_arms.VARIANTS`` entry."""


def markdown(arms: list[str], seeds: int, state: State) -> str:
    rows = ["| arm | seed | samples | fit [s]: defaults / two EM starts | time ratio | "
            "lowest improvement: defaults / two EM starts | improvement per joint, defaults |",
            "|---|---|---|---|---|---|---|"]
    verdict = ["| arm | fits ≤ 20 s, defaults | median fit [s]: defaults / two EM starts | "
               "seeds ≥ 3× on every joint: defaults / two EM starts |", "|---|---|---|---|"]
    for arm in arms:
        runs = [(s, [state.get(f"{arm}/{s}/{p}") for p in PEERS]) for s in range(seeds)]
        runs = [(s, r) for s, r in runs if all(x is not None and "error" not in x for x in r)]
        for s, (one, two) in runs:
            rows.append(f"| {arm} | {s} | {one['n_train']} | {one['fit_seconds']:.1f} / "
                        f"{two['fit_seconds']:.1f} | {one['fit_seconds'] / two['fit_seconds']:.2f} | "
                        f"{min(one['improvement']):.3g}× / {min(two['improvement']):.3g}× | "
                        + " / ".join(f"{x:.3g}" for x in one["improvement"]) + " |")
        if runs:
            fits = np.array([[r[k]["fit_seconds"] for k in range(2)] for _, r in runs])
            met = [sum(min(r[k]["improvement"]) >= 3.0 for _, r in runs) for k in range(2)]
            verdict.append(f"| {arm} | {int(np.sum(fits[:, 0] <= TARGET_SECONDS))} of {len(runs)} | "
                           f"{np.median(fits[:, 0]):.1f} / {np.median(fits[:, 1]):.1f} | "
                           f"{met[0]} of {len(runs)} / {met[1]} of {len(runs)} |")
    return (
        "## Every joint's fit together on the whole machine: UR5 and Panda, m = 100 "
        "(`benchmarks/bench_fit_time.py`)\n\n"
        f"{machine_line()}; `bench_fit_time.py --arms {' '.join(arms)} --seeds {seeds}`. "
        "`gp-ctc run gp-offline-unknown --robot ARM --seed S --active-points 100` with the "
        "library's defaults, one run at a time (the joints' fits side by side on every core); "
        "the peer on the same logs: two EM starts. Fit: `gp.fit_seconds`, wall. Target: ≤ 20 s.\n\n"
        + "\n".join(verdict) + "\n\n" + "\n".join(rows) + "\n"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", nargs="+", default=["ur5", "panda"])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--fresh", action="store_true", help="forget the finished runs")
    args = parser.parse_args()
    state = State(Path(__file__).parent / "state" / "fit-time.json", args.fresh)
    with tempfile.TemporaryDirectory() as tmp:
        for arm in args.arms:
            for seed in range(args.seeds):
                for peer, variant in PEERS.items():
                    key = f"{arm}/{seed}/{peer}"
                    if state.get(key) is not None:
                        continue
                    print(f"[bench_fit_time] {key}: running", file=sys.stderr, flush=True)
                    start = time.perf_counter()
                    value = run_one(arm, seed, 100, variant, Path(tmp))
                    value["seconds"] = time.perf_counter() - start
                    state.put(key, value)
    text = markdown(args.arms, args.seeds, state)
    write_section("fit_time", text)
    print(text)


if __name__ == "__main__":
    main()
