"""The GPs' latent std calibrated on held-out logs, and the calibration checked motion by motion.

A sparse GP's std is only as right as its hyperparameters. On the arms (docs/uncertainty.md,
*Calibration*) it is off both ways, mostly too wide: where the prior mean leaves little but
noise, a DTC fit can put short-lengthscale spikes on the few largest targets, and its std away
from them is then the prior's, several times the noise, while its mean is nearly exact.

Each GP's latent std σ is scaled by one factor κ ≥ 0 (:meth:`GPResidual.calibrate_std
<gp_ctc.learning.residual.GPResidual.calibrate_std>`), chosen on held-out logs so that the
predictive band ±2 sqrt(κ²σ² + σ_n²) (σ_n² the GP's fitted noise variance) holds
``TARGET_COVERAGE`` of their measured targets, in the GP's own basis. A sample is inside from
κ_i = sqrt(max(0, r_i²/4 − σ_n²)) / σ_i on (r_i its error); of the factors whose coverage is
the target's within two binomial standard errors, the one nearest 1 is taken (:func:`std_scale`): a band
already at the target is left as fitted, and one too wide is narrowed no further than the logs
ask. Where the latent error is far below the noise, the logs cannot resolve it (the coverage
hardly moves with κ), and the std is left as wide as they allow. The controller's std, the
tracking-error bound and every reported band use κσ.

Where the noise alone holds more than the tolerance allows (no κ can narrow the band enough:
σ_n wider than the held-out errors, or a noise lighter-tailed than a Gaussian's), the noise std
of the predictive band is scaled the same way, by λ ≤ 1 with κσ held (:func:`scales`); λ is 1
wherever κ suffices. λ enters the predictive bands only
(:func:`~gp_ctc.learning.diagnostics.noise_variances`), never the controller.

The check (:func:`calibrate`): motion by motion, κ from the *other* held-out motions and the
band's coverage on this one (leave-one-motion-out); the pooled fraction is what the
calibration gives data it did not see. Samples within one motion are strongly correlated, so
a whole motion is the unit held out. With a single held-out motion no check is possible and
the GPs' std stays as fitted (κ = λ = 1).
"""

from __future__ import annotations

import math

import numpy as np

from .combined import CombinedResidual
from .dataset import ResidualData
from .diagnostics import gp_parts, inside_band, noise_variances
from .residual import GPResidual

__all__ = ["MAX_SCALE", "TARGET_COVERAGE", "TOLERANCE_Z", "calibrate", "scale_thresholds", "scales",
           "std_scale"]

TARGET_COVERAGE = 0.95
"""Share of held-out targets the calibrated predictive ±2σ band is to hold."""
TOLERANCE_Z = 2.0
"""A band is moved only if its coverage is more than this many binomial standard errors,
sqrt(p (1 − p) / n), from p = ``TARGET_COVERAGE`` (a two-sided test at about 95 %)."""
MAX_SCALE = 1e3
"""Largest factor on a GP's std (a GP whose std is zero where its errors are)."""


def scale_thresholds(err: np.ndarray, std: np.ndarray, noise_var: np.ndarray) -> np.ndarray:
    """Per sample and GP, the smallest κ with |err| ≤ 2 sqrt(κ² std² + noise_var), (n, k).

    Args:
        err: Targets minus the GP's mean, (n, k), in the GP's basis.
        std: The GP's latent std there (before any calibration), (n, k).
        noise_var: The GPs' noise variances, (k,).

    Returns:
        0 where the noise alone holds the sample, inf where the std is 0 and it does not.
    """
    need = np.square(err) / 4.0 - noise_var
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = np.sqrt(np.maximum(need, 0.0)) / std
    return np.where(need <= 0.0, 0.0, np.where(std > 0.0, kappa, np.inf))


def _levels(n: int) -> tuple[int, int]:
    """The lowest and highest count of n samples inside whose share is within the tolerance."""
    tolerance = TOLERANCE_Z * math.sqrt(TARGET_COVERAGE * (1.0 - TARGET_COVERAGE) / max(n, 1))
    return math.ceil((TARGET_COVERAGE - tolerance) * n), math.floor((TARGET_COVERAGE + tolerance) * n)


def std_scale(thresholds: np.ndarray) -> np.ndarray:
    """κ per GP, (k,), from :func:`scale_thresholds`' (n, k): the factor nearest 1 whose
    coverage is within ``TOLERANCE_Z`` binomial standard errors, sqrt(p (1 − p) / n), of p =
    ``TARGET_COVERAGE`` (if none is, nearest the level nearest p), capped at ``MAX_SCALE``.

    The coverage c(κ) = #{κ_i ≤ κ} / n is a step function: it is j/n on [κ_(j), κ_(j+1)) (κ_(j)
    the j-th smallest threshold). The levels j/n within the tolerance span one interval of κ,
    and 1 is clipped into it: a band whose coverage is already at p is left as fitted, and one
    too wide is narrowed only as far as the data ask, which matters where the noise alone
    holds nearly p and the coverage barely moves with κ.
    """
    t = np.sort(thresholds, axis=0)
    n = t.shape[0]
    lowest, highest = _levels(n)
    out = np.ones(t.shape[1])
    for g in range(t.shape[1]):
        col = t[:, g]
        zeros, finite = int(np.sum(col == 0.0)), int(np.sum(np.isfinite(col)))
        first = max(lowest, zeros)  # lowest level taken
        last = min(highest, finite)  # highest
        if first > last:  # no κ reaches the tolerance: the attainable level nearest p
            first = last = zeros if zeros > last else finite
        low = col[first - 1] if first > 0 else 0.0
        high = col[last] if last < n else np.inf  # c(κ) = last / n just below it
        kappa = min(max(1.0, low), np.nextafter(high, 0.0) if np.isfinite(high) else np.inf)
        out[g] = min(kappa, MAX_SCALE)
    return out


def scales(err: np.ndarray, std: np.ndarray, noise_var: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The latent std's factor κ and the noise std's λ per GP, each (k,), from errors ``err``
    and the fitted latent ``std`` (n, k) and noise variances (k,).

    κ first (:func:`std_scale`, the noise as fitted); then λ the same way with κσ held: the
    band ±2 sqrt(κ²σ² + λ²σ_n²). λ is 1 wherever κ alone brings the coverage within the
    tolerance, and below 1 where the noise alone holds more than that (σ_n wider than the
    held-out errors; with a non-Gaussian noise, e.g. a quantised one, this happens even where
    σ_n is their RMS).
    """
    thresholds = scale_thresholds(err, std, noise_var)
    kappa = std_scale(thresholds)
    lowest, highest = _levels(len(err))
    inside = np.sum(thresholds <= kappa, axis=0)
    noise_std = np.broadcast_to(np.sqrt(noise_var), err.shape)
    lam = std_scale(scale_thresholds(err, noise_std, np.square(kappa * std)))
    return kappa, np.where((inside >= lowest) & (inside <= highest), 1.0, lam)


def _own_basis_errors(part: GPResidual, data: ResidualData) -> tuple[np.ndarray, np.ndarray]:
    """The part's errors against the measured targets and its latent std as fitted (its
    calibration reset), (n, nv)."""
    part.calibrate_std(np.ones(part.nv))
    mean, std = part.own_basis(data.q, data.dq, data.ddq)
    return part.own_basis_targets(data) - mean, std


def calibrate(residual: GPResidual | CombinedResidual, data: ResidualData) -> dict:
    """Scale each GP's latent std and noise std on held-out logs ``data`` (with ``motion``
    recorded), in place (:func:`scales`).

    Returns ``{"motions", "scale": [...], "noise_scale": [...], "coverage_2sigma": [...],
    "coverage_2sigma_before": [...]}``, one entry per GP (the combined residual's torque GPs,
    then its acceleration GPs): κ and λ from every motion (the ones applied), the
    leave-one-motion-out coverage of the calibrated band, and the same motions' coverage of the
    band as fitted. With fewer than two motions nothing is scaled and ``scale`` and
    ``noise_scale`` are None.
    """
    motions = np.unique(data.motion) if data.motion is not None else np.zeros(0)
    out: dict = {"motions": int(len(motions)), "scale": None, "noise_scale": None,
                 "coverage_2sigma": None, "coverage_2sigma_before": None}
    if len(motions) < 2:
        return out
    kappas, lams, covered, before = [], [], [], []
    for part in gp_parts(residual):
        err, std = _own_basis_errors(part, data)
        noise_var = noise_variances(part)
        inside = np.zeros(err.shape, dtype=bool)
        for motion in motions:
            this = data.motion == motion
            k, lam = scales(err[~this], std[~this], noise_var)
            inside[this] = inside_band(err[this], k * std[this], lam**2 * noise_var)
        kappa, lam = scales(err, std, noise_var)
        part.calibrate_std(kappa, lam)
        kappas += kappa.tolist()
        lams += lam.tolist()
        covered += inside.mean(axis=0).tolist()
        before += inside_band(err, std, noise_var).mean(axis=0).tolist()
    out.update(scale=kappas, noise_scale=lams, coverage_2sigma=covered, coverage_2sigma_before=before)
    return out
