"""SparseGP against its peers on robot inverse-dynamics data (issue 15), peers in the same run.

The data: the Panda with its documented full effects (friction, armature, payload), states
sampled along random quintic motions in its training box, 21 inputs x = [q, q̇, q̈] and the
torque the arm needs there (rigid body with armature and payload, plus friction) with the
torque sensors' documented noise (1 % of each joint's largest gravity torque); training and test
motions are independent; inputs and targets standardised by the training set. SMSE on the test
set against the noise-free torques.

Peers, each timed around its whole fit on this machine:
- ``SparseGP`` (library defaults; ``objective="dtc"``; each of those with the active inputs
  refined, ``FitOptions(refine_iters=150)``): greedy maximum-error selection with the sparse
  marginal likelihood, one BLAS thread;
- GPyTorch's SGPR (``InducingPointKernel``: inducing inputs learned, initialised at a random
  subset of the training inputs; Adam, learning rate 0.1, 200 steps; float64; 2 threads);
- scikit-learn's exact GP (ARD-RBF + white noise, default BLAS threads): the accuracy ceiling,
  on one joint.

Run: ``.venv/bin/python benchmarks/bench_gp_peers.py`` (GPyTorch from the ``bench`` extra:
``pip install -e '.[bench]'``); writes the ``gp_peers`` section of benchmarks/RESULTS.md. The
finished fits are kept in ``--state`` (resumable). Run it alone on the machine: fit times are
wall-clock.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from _results import RESULTS_PATH, State, machine_line, write_section  # noqa: E402

from gp_ctc.arms.pairs import load_nominal_arm, training_box  # noqa: E402
from gp_ctc.gp import FitOptions, SparseGP  # noqa: E402
from gp_ctc.learning.dataset import random_training_trajectories  # noqa: E402
from gp_ctc.sim.effects import full_effects  # noqa: E402
from gp_ctc.sim.sensors import default_torque_noise  # noqa: E402

__all__ = ["main", "panda_data"]

ARM = "panda"
JOINT = 1
"""The single-joint benchmark's joint (0-based): panda_joint2, the shoulder, whose torque is
the largest and the most state-dependent (gravity of the whole arm)."""
N_TRAIN, N_TEST = 3500, 1000
ADAM_STEPS, ADAM_LR = 200, 0.1
REFINE_ITERS = 150
SPARSE_PEERS = {
    "sparse": {},
    "sparse-dtc": {"objective": "dtc"},
    "sparse-refined": {"fitting": FitOptions(refine_iters=REFINE_ITERS)},
    "sparse-dtc-refined": {"objective": "dtc", "fitting": FitOptions(refine_iters=REFINE_ITERS)},
}
"""SparseGP's settings in each of its rows: the library defaults, ``objective="dtc"``, and each
with the active inputs refined (``FitOptions(refine_iters=150)``)."""
PEERS = (*SPARSE_PEERS, "gpytorch", "exact")
VERDICT_PEERS = (*SPARSE_PEERS, "gpytorch")
SYNTHETIC_M = 50
EXACT_MAXITER = 30


# ---------------------------------------------------------------------- data
def panda_data(seed: int = 0, n_train: int = N_TRAIN, n_test: int = N_TEST):
    """(X, Y, Xs, Ys): standardised training inputs (n_train, 21) and noisy torques
    (n_train, 7); test inputs (n_test, 21) and noise-free torques (n_test, 7), standardised
    with the training set's statistics."""
    arm = load_nominal_arm(ARM)
    effects = full_effects(ARM).resolve(arm)
    lo, hi = training_box(arm)
    rng = np.random.default_rng(seed)

    def states(n: int, motions: int):
        trajs = random_training_trajectories(rng, lo, hi, motions)
        per = -(-n // motions)
        parts = [t.sample(rng.uniform(0.0, t.duration, per)) for t in trajs]
        q, dq, ddq = (np.concatenate([p[i] for p in parts])[:n] for i in range(3))
        return np.hstack([q, dq, ddq]), effects.inverse_dynamics_batch(arm, q, dq, ddq)

    X, T = states(n_train, 35)
    Xs, Ts = states(n_test, 10)
    Y = T + default_torque_noise(arm, lo, hi) * rng.standard_normal(T.shape)
    mx, sx = X.mean(0), X.std(0)
    my, sy = Y.mean(0), Y.std(0)
    return (X - mx) / sx, (Y - my) / sy, (Xs - mx) / sx, (Ts - my) / sy


def synthetic_data(n_train: int = 10000, n_test: int = 2000):
    """``bench_gp.py``'s synthetic problem (d = 6, noise std 0.1): training inputs and noisy
    targets, test inputs and noise-free targets."""
    from bench_gp import make_data, target

    X, y = make_data(n_train, 0)
    Xs, _ = make_data(n_test, 12345)
    return X, y, Xs, target(Xs)


def smse(pred: np.ndarray, y: np.ndarray) -> float:
    """Standardised mean squared error of a prediction (n,) of targets (n,)."""
    return float(np.mean((pred - y) ** 2) / np.var(y))


# ---------------------------------------------------------------------- peers
def fit_sparse(X, y, Xs, ys, m: int, **kwargs) -> dict:
    gp = SparseGP(n_active=m, **kwargs)
    start = time.perf_counter()
    gp.fit(X, y)
    seconds = time.perf_counter() - start
    return {"fit_s": seconds, "smse": smse(gp.predict(Xs), ys)}


def fit_gpytorch(X, y, Xs, ys, m: int, seed: int = 0) -> dict:
    """GPyTorch SGPR (Titsias' collapsed bound, inducing inputs learned), as its docs set it
    up; float64, 2 threads."""
    import gpytorch
    import torch

    torch.set_num_threads(2)
    torch.manual_seed(seed)
    Xt, yt = torch.from_numpy(X), torch.from_numpy(y)
    start_points = Xt[torch.from_numpy(np.random.default_rng(seed).choice(len(X), m, replace=False))]

    class SGPR(gpytorch.models.ExactGP):
        def __init__(self, likelihood):
            super().__init__(Xt, yt, likelihood)
            self.mean_module = gpytorch.means.ConstantMean()
            base = gpytorch.kernels.ScaleKernel(gpytorch.kernels.RBFKernel(ard_num_dims=X.shape[1]))
            self.covar_module = gpytorch.kernels.InducingPointKernel(
                base, inducing_points=start_points.clone(), likelihood=likelihood)

        def forward(self, x):
            return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))

    start = time.perf_counter()
    likelihood = gpytorch.likelihoods.GaussianLikelihood().double()
    model = SGPR(likelihood).double()
    model.train()
    likelihood.train()
    optimizer = torch.optim.Adam(model.parameters(), lr=ADAM_LR)
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(likelihood, model)
    for _ in range(ADAM_STEPS):
        optimizer.zero_grad()
        loss = -mll(model(Xt), yt)
        loss.backward()
        optimizer.step()
    model.eval()
    likelihood.eval()
    with torch.no_grad():
        model(Xt[:1])  # the predictive caches: part of a usable fit
    seconds = time.perf_counter() - start
    with torch.no_grad():
        pred = model(torch.from_numpy(Xs)).mean.numpy()
    return {"fit_s": seconds, "smse": smse(pred, ys)}


def fit_exact(X, y, Xs, ys) -> dict:
    """scikit-learn's exact GP, ARD-RBF + white noise, one optimiser start of at most
    ``EXACT_MAXITER`` L-BFGS-B iterations (each ~10 s at n = 3,500 with 23 hyperparameters:
    unbounded, one fit ran past 25 minutes)."""
    from scipy.optimize import minimize
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, WhiteKernel
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    def optimizer(obj_func, initial_theta, bounds):
        res = minimize(obj_func, initial_theta, jac=True, method="L-BFGS-B", bounds=bounds,
                       options={"maxiter": EXACT_MAXITER})
        return res.x, res.fun

    kernel = C(1.0) * RBF(length_scale=np.ones(X.shape[1])) + WhiteKernel(0.01)
    gpr = GaussianProcessRegressor(kernel=kernel, optimizer=optimizer, random_state=0)
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # convergence warnings: the fit is used as it ends
        gpr.fit(X, y)
    return {"fit_s": time.perf_counter() - start, "smse": smse(gpr.predict(Xs), ys)}


def run_peer(peer: str, X, y, Xs, ys, m: int) -> dict:
    """One peer's fit on training data (X, y), scored on (Xs, ys)."""
    if peer in SPARSE_PEERS:
        return fit_sparse(X, y, Xs, ys, m, **SPARSE_PEERS[peer])
    if peer == "gpytorch":
        return fit_gpytorch(X, y, Xs, ys, m)
    if peer == "exact":
        return fit_exact(X, y, Xs, ys)
    raise ValueError(f"unknown peer {peer!r}")


# ---------------------------------------------------------------------- the study
def study(args, state: State) -> None:
    X, Y, Xs, Ys = panda_data(args.seed, args.n_train, args.n_test)
    cells = [(p, JOINT, m) for m in args.m for p in args.peers if p != "exact"]
    if "exact" in args.peers:
        cells.append(("exact", JOINT, 0))
    if args.all_joints:
        cells += [(p, j, args.m[0]) for j in range(Y.shape[1]) if j != JOINT
                  for p in ("sparse", "sparse-refined", "gpytorch") if p in args.peers]
    jobs = [(f"{p}/j{j}/m{m}", p, (X, Y[:, j], Xs, Ys[:, j]), m) for p, j, m in cells]
    if args.synthetic:
        syn = synthetic_data()
        jobs += [(f"synthetic/{p}/m{SYNTHETIC_M}", p, syn, SYNTHETIC_M)
                 for p in VERDICT_PEERS if p in args.peers]
    for key, peer, data, m in jobs:
        if state.get(key) is not None:
            continue
        print(f"[bench_gp_peers] {key} ...", file=sys.stderr, flush=True)
        value = run_peer(peer, *data, m)
        state.put(key, value)
        print(f"[bench_gp_peers] {key}: SMSE {value['smse']:.4g} in {value['fit_s']:.1f} s",
              file=sys.stderr, flush=True)


def _verdict_rows(runs: dict, prefix: str, m: int) -> list[str]:
    """Table rows of the peers at m under the key ``prefix`` (``{peer}`` in it), each against
    GPyTorch's fit of the same data."""
    ref = runs.get(prefix.format(peer="gpytorch"))
    rows = []
    for peer in VERDICT_PEERS:
        r = runs.get(prefix.format(peer=peer))
        if r is None:
            continue
        ratio, verdict = "– | –", "–"
        if ref and peer != "gpytorch":
            ratio = f"{r['smse'] / ref['smse']:.2f} | {r['fit_s'] / ref['fit_s']:.2f}"
            ok = r["smse"] <= ref["smse"] and r["fit_s"] <= 0.5 * ref["fit_s"]
            verdict = "met" if ok else "NOT met"
        rows.append(f"| {m} | {peer} | {r['smse']:.4g} | {r['fit_s']:.2f} | {ratio} | {verdict} |")
    return rows


def markdown(args, state: State) -> str:
    runs = state.runs
    lines = ["## GP peers on robot inverse-dynamics data (`bench_gp_peers.py`)", "",
             machine_line(), "",
             f"Panda with full effects, 21 inputs [q, q̇, q̈], {args.n_train} training and "
             f"{args.n_test} test samples from independent random motions, standardised; SMSE "
             "against the noise-free torques; fit time wall-clock on this machine, peers in the "
             f"same run. GPyTorch SGPR: inducing inputs learned, Adam {ADAM_STEPS} steps, float64, "
             "2 threads. Issue 15's targets: SparseGP SMSE ≤ GPyTorch's in ≤ ½ its time.", "",
             f"Joint {JOINT + 1} (panda_joint{JOINT + 1}):", "",
             "| m | peer | SMSE | fit [s] | SMSE / GPyTorch's | time / GPyTorch's | target |",
             "|---|---|---|---|---|---|---|"]
    for m in args.m:
        lines += _verdict_rows(runs, f"{{peer}}/j{JOINT}/m{m}", m)
    exact = runs.get(f"exact/j{JOINT}/m0")
    if exact:
        lines.append(f"| – | exact GP (scikit-learn, ≤ {EXACT_MAXITER} L-BFGS-B iterations) | "
                     f"{exact['smse']:.4g} | {exact['fit_s']:.1f} | – | – | ceiling |")
    if args.all_joints:
        m = args.m[0]
        lines += ["", f"Every joint, m = {m}:", "",
                  "| peer | SMSE per joint | fit, all joints [s] |", "|---|---|---|"]
        for peer in ("sparse", "sparse-refined", "gpytorch"):
            rs = [runs.get(f"{peer}/j{j}/m{m}") for j in range(7)]
            if all(r is not None for r in rs):
                per_joint = " / ".join(format(r["smse"], ".3g") for r in rs)
                lines.append(f"| {peer} | {per_joint} | {sum(r['fit_s'] for r in rs):.1f} |")
    if args.synthetic:
        lines += ["", "`bench_gp.py`'s synthetic problem (n = 10,000, d = 6, noise std 0.1; SMSE on "
                  "2,000 test inputs against the noise-free function):", "",
                  "| m | peer | SMSE | fit [s] | SMSE / GPyTorch's | time / GPyTorch's | target |",
                  "|---|---|---|---|---|---|---|"]
        lines += _verdict_rows(runs, f"synthetic/{{peer}}/m{SYNTHETIC_M}", SYNTHETIC_M)
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--m", type=int, nargs="+", default=[100, 300])
    parser.add_argument("--peers", nargs="+", choices=PEERS, default=list(PEERS))
    parser.add_argument("--all-joints", action="store_true",
                        help="also every other joint at the first m (SparseGP and GPyTorch)")
    parser.add_argument("--synthetic", action="store_true",
                        help="also bench_gp.py's synthetic d = 6 problem at m = 50")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-train", type=int, default=N_TRAIN)
    parser.add_argument("--n-test", type=int, default=N_TEST)
    parser.add_argument("--state", type=Path,
                        default=Path(tempfile.gettempdir()) / "gp_ctc_bench_gp_peers.json")
    parser.add_argument("--fresh", action="store_true", help="forget the finished fits in --state")
    parser.add_argument("--results", type=Path, default=RESULTS_PATH)
    args = parser.parse_args(argv)
    state = State(args.state, args.fresh)
    study(args, state)
    write_section("gp_peers", markdown(args, state), args.results)


if __name__ == "__main__":
    main()
