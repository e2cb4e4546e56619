"""Benchmark of gp_ctc.gp.SparseGP: accuracy vs scikit-learn's exact GP, fit scaling, latency.

Run as a script (takes several minutes): ``.venv/bin/python benchmarks/bench_gp.py``.
Writes ``benchmarks/gp_scaling.png`` and the ``gp`` section of ``benchmarks/RESULTS.md``.
SparseGP runs with its default ``blas_threads=1`` (it limits BLAS itself through
threadpoolctl during fitting); scikit-learn runs with the default BLAS threads (2 cores), which
suit its large dense Cholesky factorisations. One informational row fits SparseGP with
``blas_threads=None`` (default BLAS threads).
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from _results import machine_line, write_section  # noqa: E402

from gp_ctc.gp import FitOptions, SparseGP  # noqa: E402

__all__ = ["main"]

D = 6
NOISE = 0.1


def target(X: np.ndarray) -> np.ndarray:
    """Smooth synthetic d = 6 function (ridge sines), shape (n,)."""
    return (np.sin(X[:, 0]) + 0.5 * np.cos(1.5 * X[:, 1]) + np.sin(0.7 * (X[:, 2] + X[:, 3]))
            + 0.5 * np.sin(0.5 * (X[:, 4] - X[:, 5])))


def make_data(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Inputs uniform on [-2, 2]^6, noisy targets (noise std 0.1)."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2.0, 2.0, (n, D))
    return X, target(X) + NOISE * rng.standard_normal(n)


def smse(pred: np.ndarray, y: np.ndarray) -> float:
    """Standardised mean squared error."""
    return float(np.mean((pred - y) ** 2) / np.var(y))


def timed(fn, *args, **kwargs):
    """(result, seconds) of one call."""
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def bench_sklearn(X, y, Xs, ys) -> dict:
    """Exact GP (RBF ARD + WhiteKernel) from scikit-learn on the same data."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, WhiteKernel
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    kernel = C(1.0) * RBF(length_scale=np.ones(D)) + WhiteKernel(0.1)
    gpr = GaussianProcessRegressor(kernel=kernel, normalize_y=True, random_state=0)
    _, t = timed(gpr.fit, X, y)
    return {"fit_s": t, "smse": smse(gpr.predict(Xs), ys)}


def bench_sparse(X, y, Xs, ys, m: int, selection: str = "max_error", **kwargs) -> dict:
    """Fit (selection + hyperparameters, EM) and accuracy of SparseGP."""
    gp = SparseGP(n_active=m, selection=selection, **kwargs)
    _, t = timed(gp.fit, X, y)
    return {"fit_s": t, "smse": smse(gp.predict(Xs), ys), "gp": gp}


def _update_times(gp: SparseGP, X: np.ndarray, y: np.ndarray, predict: bool = False):
    """Per-call seconds of ``update`` (optionally followed by ``predict_one``) and insert flags."""
    ts, ins = np.empty(len(y)), np.zeros(len(y), bool)
    for i in range(len(y)):
        t0 = time.perf_counter()
        ins[i] = gp.update(X[i], y[i])
        if predict:
            gp.predict_one(X[i])
        ts[i] = time.perf_counter() - t0
    return ts, ins


def _median_us(ts: np.ndarray) -> float:
    return float(np.median(ts) * 1e6) if len(ts) else float("nan")


def bench_latency(gp: SparseGP, Xs: np.ndarray) -> dict:
    """predict_one median, batch predict median, update medians (steady state, budget full)."""
    out = {}
    ts = np.empty(20000)
    for i in range(len(ts)):
        x = Xs[i % len(Xs)]
        t0 = time.perf_counter()
        gp.predict_one(x)
        ts[i] = time.perf_counter() - t0
    out["predict_one_us"] = _median_us(ts)
    tb = [timed(gp.predict, Xs[:10000], return_std=True)[1] for _ in range(30)]
    out["batch_ms"] = float(np.median(tb) * 1e3)
    Xu, yu = make_data(12000, 99)
    _update_times(gp, Xu[:1000], yu[:1000])  # warm-up: the window refills with online points
    tu, ins = _update_times(gp, Xu[1000:6000], yu[1000:6000])
    out["update_us"], out["insert_frac"] = _median_us(tu), float(ins.mean())
    out["update_plain_us"], out["update_insert_us"] = _median_us(tu[~ins]), _median_us(tu[ins])
    out["n_active_after"] = len(gp.active_)
    out["update_predict_us"] = _median_us(_update_times(gp, Xu[6000:9000], yu[6000:9000],
                                                        predict=True)[0])
    gp.online = dataclasses.replace(gp.online, insert_threshold=0.0)  # worst case: all candidates
    tw, insw = _update_times(gp, Xu[9000:], yu[9000:])
    out["update_worst_us"], out["worst_insert_frac"] = _median_us(tw), float(insw.mean())
    out["update_worst_insert_us"] = _median_us(tw[insw])
    return out


def bench_scaling(Xs, ys) -> list[dict]:
    """Fit time over n (m = 50 and 200) and over m (n = 10,000)."""
    rows = []
    grid = [(n, 50) for n in (2000, 5000, 10000, 20000, 50000, 100000)]
    grid += [(n, 200) for n in (5000, 10000, 20000, 50000, 100000)]
    grid += [(10000, m) for m in (25, 100, 400)]
    for n, m in grid:
        X, y = make_data(n, 1)
        r = bench_sparse(X, y, Xs, ys, m)
        rows.append({"n": n, "m": m, "fit_s": r["fit_s"], "smse": r["smse"]})
        print(f"  scaling n={n:6d} m={m:3d}: fit {r['fit_s']:.2f} s, SMSE {r['smse']:.4f}",
              flush=True)
    return rows


def plot_scaling(rows: list[dict], path: Path) -> None:
    """Two panels: fit time vs n (per m) and vs m at n = 10,000."""
    import matplotlib.ticker
    from matplotlib.figure import Figure

    from gp_ctc.report.plots import save_figure

    fig = Figure(figsize=(10, 4))
    a, b = fig.subplots(1, 2)
    for m in (50, 200):
        pts = sorted((r["n"], r["fit_s"]) for r in rows if r["m"] == m)
        a.loglog(*zip(*pts, strict=True), "o-", label=f"m = {m}")
    subset = FitOptions().max_opt_points
    a.axvline(subset, color="grey", ls="--", lw=1)
    a.text(subset * 1.05, a.get_ylim()[0] * 1.3, f"hyperparameters on a\n{subset:,}-point subset ->",
           fontsize=8, color="grey")
    a.set(xlabel="n (training points)", ylabel="fit time [s]", title="SparseGP fit vs n")
    a.grid(True, which="both", alpha=0.3)
    a.legend()
    pts = sorted((r["m"], r["fit_s"]) for r in rows if r["n"] == 10000)
    b.loglog(*zip(*pts, strict=True), "s-", color="C2")
    b.set_xticks([p[0] for p in pts], [str(p[0]) for p in pts])
    b.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    b.set(xlabel="m (active points)", ylabel="fit time [s]", title="SparseGP fit vs m (n = 10,000)")
    b.grid(True, which="both", alpha=0.3)
    fig.suptitle("SparseGP.fit: selection + hyperparameters (EM), d = 6, 1 BLAS thread")
    fig.tight_layout()
    save_figure(fig, path)


def _met(ok: bool) -> str:
    return "met" if ok else "**not met**"


def _accuracy_lines(acc: dict) -> list[str]:
    """Table: sparse GP vs sklearn exact GP at n = 2,000."""
    sk = acc["sklearn"]
    lines = [
        "### Accuracy and fit time vs scikit-learn exact GP (n = 2,000, same data)",
        "",
        "| model | fit [s] | SMSE | fit time vs sklearn |",
        "| --- | ---: | ---: | ---: |",
        f"| sklearn GaussianProcessRegressor (RBF ARD + White, exact) | {sk['fit_s']:.2f} | "
        f"{sk['smse']:.4f} | 1 |",
    ]
    for name, key in (("SparseGP m = 50, max_error", "sparse50"),
                      ("SparseGP m = 50, random", "random50"),
                      ("SparseGP m = 200, max_error", "sparse200")):
        r = acc[key]
        lines.append(f"| {name} | {r['fit_s']:.2f} | {r['smse']:.4f} | "
                     f"{r['fit_s'] / sk['fit_s']:.3f} (x{sk['fit_s'] / r['fit_s']:.0f} faster) |")
    return lines


def _latency_lines(lat: dict) -> list[str]:
    """Table: single-point, batch and update latencies."""
    return [
        "### Latency (m = 50, model fitted on n = 10,000)",
        "",
        "| operation | median |",
        "| --- | ---: |",
        f"| predict_one (mean + std, one point) | {lat['predict_one_us']:.1f} us |",
        f"| predict 10,000 points (mean + std) | {lat['batch_ms']:.2f} ms |",
        f"| update, all steps (budget full, window 1000) | {lat['update_us']:.1f} us |",
        f"| update without insertion | {lat['update_plain_us']:.1f} us |",
        f"| update with insertion + eq.-28 deletion | {lat['update_insert_us']:.1f} us |",
        f"| update + predict_one (control-loop tick) | {lat['update_predict_us']:.1f} us |",
        f"| update, insert_threshold = 0 (all steps) | {lat['update_worst_us']:.1f} us |",
        f"| update, insert_threshold = 0 (insertions only) | "
        f"{lat['update_worst_insert_us']:.1f} us |",
        "",
        f"Insertion rate during the main update run: {100 * lat['insert_frac']:.1f} % "
        f"(threshold 2 noise std; the rest are rejected by the threshold or as near-redundant, "
        f"conditional variance < 1e-8 signal_var); with threshold 0: "
        f"{100 * lat['worst_insert_frac']:.1f} %. Active set stays at {lat['n_active_after']}.",
    ]


def _target_lines(lat: dict, fit: dict, full100k: float) -> list[str]:
    """Table: the stated targets, met or not."""
    t10k, t100k = fit[(10000, 50)], fit[(100000, 200)]
    return [
        "### Targets",
        "",
        "| target | measured | status |",
        "| --- | ---: | --- |",
        f"| fit n = 10,000, d = 6, m = 50 <= 1.5 s | {t10k:.2f} s | {_met(t10k <= 1.5)} |",
        f"| fit n = 100,000, m = 200 <= 60 s | {t100k:.2f} s | {_met(t100k <= 60)} |",
        f"| same, hyperparameters on all 100,000 points | {full100k:.2f} s | "
        f"{_met(full100k <= 60)} |",
        f"| predict_one m = 50 <= 20 us | {lat['predict_one_us']:.1f} us | "
        f"{_met(lat['predict_one_us'] <= 20)} |",
        f"| predict batch of 10,000 <= 20 ms | {lat['batch_ms']:.2f} ms | "
        f"{_met(lat['batch_ms'] <= 20)} |",
        f"| update m = 50 <= 100 us median | {lat['update_us']:.1f} us | "
        f"{_met(lat['update_us'] <= 100)} |",
        f"| (not a target) update steps that insert + delete | "
        f"{lat['update_insert_us']:.1f} us | "
        f"{'over' if lat['update_insert_us'] > 100 else 'within'} 100 us |",
    ]


def report(acc: dict, lat: dict, rows: list[dict], default_threads: dict, load: str) -> str:
    """Markdown section."""
    fit = {(r["n"], r["m"]): r["fit_s"] for r in rows}
    lines = [
        "## Sparse GP",
        "",
        f"Machine: {machine_line()} · load average before the run: {load}",
        "",
        "Script: `benchmarks/bench_gp.py`. Data: x uniform on [-2, 2]^6, y = smooth ridge-sine "
        "target + N(0, 0.1^2); 2,000 held-out noisy test points; SMSE = MSE / var(y_test). "
        "SparseGP fits run selection + hyperparameters (EM, VFE, L-BFGS-B) with the default "
        "`blas_threads=1`; scikit-learn uses the default BLAS threads (2 cores).",
        "",
        *_accuracy_lines(acc),
        "",
        "### Fit time scaling (selection + hyperparameters, EM)",
        "",
        "| n | m | fit [s] | SMSE |",
        "| ---: | ---: | ---: | ---: |",
        *[f"| {r['n']:,} | {r['m']} | {r['fit_s']:.2f} | {r['smse']:.4f} |" for r in rows],
        "",
        f"SparseGP with `blas_threads=None` (default OpenBLAS threads, 2 cores), n = 10,000, "
        f"m = 50: fit {default_threads['fit_s']:.2f} s (vs the 1-thread row above).",
        "",
        f"n = 100,000, m = 200 with hyperparameters optimised on all points "
        f"(`max_opt_points=None`): fit {default_threads['full100k_s']:.2f} s, "
        f"SMSE {default_threads['full100k_smse']:.4f}.",
        "",
        "![fit scaling](gp_scaling.png)",
        "",
        *_latency_lines(lat),
        "",
        *_target_lines(lat, fit, default_threads["full100k_s"]),
        "",
        f"Hyperparameters of fits with n > {FitOptions().max_opt_points:,} are optimised on a "
        f"random subset of {FitOptions().max_opt_points:,} points (`max_opt_points`); selection "
        "always uses all n points.",
    ]
    return "\n".join(lines)


def main() -> None:
    """Run everything, write the plot and the results section."""
    warnings.simplefilter("ignore", RuntimeWarning)
    load = " / ".join(f"{v:.2f}" for v in os.getloadavg())
    Xs, ys = make_data(2000, 12345)
    X2k, y2k = make_data(2000, 0)
    X10k, y10k = make_data(10000, 0)
    print("accuracy vs sklearn (n = 2,000)", flush=True)
    acc = {"sklearn": bench_sklearn(X2k, y2k, Xs, ys),
           "sparse50": bench_sparse(X2k, y2k, Xs, ys, 50),
           "random50": bench_sparse(X2k, y2k, Xs, ys, 50, "random"),
           "sparse200": bench_sparse(X2k, y2k, Xs, ys, 200)}
    for k, v in acc.items():
        print(f"  {k}: fit {v['fit_s']:.2f} s, SMSE {v['smse']:.4f}", flush=True)
    print("latency (m = 50)", flush=True)
    gp = bench_sparse(X10k, y10k, Xs, ys, 50)["gp"]
    lat = bench_latency(gp, make_data(10000, 7)[0])
    print("  ", {k: round(v, 2) for k, v in lat.items()}, flush=True)
    print("scaling", flush=True)
    rows = bench_scaling(Xs, ys)
    default_threads = bench_sparse(X10k, y10k, Xs, ys, 50, blas_threads=None)
    X100k, y100k = make_data(100000, 1)
    full = bench_sparse(X100k, y100k, Xs, ys, 200, fitting=FitOptions(max_opt_points=None))
    default_threads["full100k_s"], default_threads["full100k_smse"] = full["fit_s"], full["smse"]
    print(f"n = 100,000 m = 200, all points for hyperparameters: {full['fit_s']:.2f} s", flush=True)
    print(f"default threads n = 10,000 m = 50: {default_threads['fit_s']:.2f} s", flush=True)
    plot_scaling(rows, HERE / "gp_scaling.png")
    md = report(acc, lat, rows, default_threads, load)
    write_section("gp", md)
    print(md)


if __name__ == "__main__":
    main()
