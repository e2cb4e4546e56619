"""Any URDF arm, as a library: load, perturb, generate data, fit, control, export a replay.

    python scripts/any_arm.py --robot ur5 --out results/any_arm
    python scripts/any_arm.py --urdf my_arm.urdf --package-dir ~/ws/src --out results/mine
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import gp_ctc
from gp_ctc.learning.dataset import random_training_trajectories, residual_dataset
from gp_ctc.learning.options import LearningOptions
from gp_ctc.learning.rigid_body_mean import PRIOR_MEANS, prior_mean_named
from gp_ctc.report.replay import export_rollout_replay


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robot", default="ur5", help="example-robot-data arm (ur5, panda, ...)")
    parser.add_argument("--urdf", help="your own nominal URDF instead of --robot")
    parser.add_argument("--real-urdf", help="the real arm's URDF (default: a seeded perturbation)")
    parser.add_argument("--package-dir", action="append", default=[], help="mesh package parent")
    parser.add_argument("--active-points", type=int, default=100)
    parser.add_argument("--trajectories", type=int,
                        help="random training motions (default: the arm's learning defaults)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--prior-mean", choices=[n.replace("_", "-") for n in PRIOR_MEANS],
                        default="rigid-body+friction",
                        help="the GPs on a least-squares rigid-body + friction regressor (the "
                             "library's default), without the friction, or the GPs alone (zero)")
    parser.add_argument("--out", type=Path, default=Path("results/any_arm"))
    args = parser.parse_args()

    # 1. Load the arm and, unless --real-urdf names one, make a "real" one: masses, COMs and
    #    inertias perturbed by 10-20 %, written to OUT/real.urdf for inspection.
    arms = gp_ctc.load_arm_pair(args.robot, args.urdf, args.real_urdf,
                                package_dirs=tuple(args.package_dir), seed=args.seed,
                                work_dir=args.out)
    nominal, real = arms.nominal, arms.real
    print(f"{arms.name}: {nominal.nv} joints, real arm in {arms.real_urdf}")

    # 2. The library's settings for this arm (its ArmSource.learning defaults: input map,
    #    number and speed of training motions, EM starts), as `gp-ctc run` uses them.
    opts = LearningOptions(n_trajectories=args.trajectories).resolved(arms)

    # 3. Residual data Δu = ID_real − ID_nominal along random motions in the explored box.
    rng = np.random.default_rng(args.seed)
    lo, hi = gp_ctc.training_box(nominal)
    motions = random_training_trajectories(rng, lo, hi, opts.n_trajectories, opts.crossing_time)
    data = residual_dataset(nominal, real, motions, rng, opts.sample_dt,
                            relative_noise=opts.relative_noise)

    # 4. One sparse GP per joint (greedy max-error active set), on top of the rigid-body
    #    (+ friction) regressor fitted by least squares unless --prior-mean zero.
    mean = prior_mean_named(args.prior_mean.replace("-", "_"), nominal)
    residual = gp_ctc.GPResidual(nominal.nv, opts.feature, args.active_points, objective=opts.objective,
                                 em_starts=opts.em_starts, prior_mean=mean, seed=args.seed)
    residual.fit(data)
    print(f"fitted {nominal.nv} GPs on {len(data)} samples in {residual.fit_seconds:.1f} s")

    # 5. Control an unseen motion with and without the learned correction.
    traj = gp_ctc.unseen_trajectory(nominal)
    runs = {}
    for label, learned in (("nominal model", None), ("with GP", residual)):
        controller = gp_ctc.ComputedTorque(nominal, kp=1000.0, kd=100.0, residual=learned)
        runs[label] = gp_ctc.simulate(real, controller, traj)
        rms = gp_ctc.tracking_metrics(runs[label])["rms_error"]
        print(f"{label:>13}: RMS error per joint [rad] {np.array2string(np.array(rms), precision=2)}")

    # 6. A self-contained HTML replay of the corrected run.
    page = export_rollout_replay(real, runs["with GP"], args.out / "replay.html",
                                 title=f"{arms.name}: GP-corrected computed torque")
    print(f"replay: {page}")


if __name__ == "__main__":
    main()
