"""A fit checked on held-out logs, as a user with a real arm can check it.

The simulator's model-difference test set (``gp.test_nmse``, ``gp.test_coverage_2sigma``) scores
the GPs against the true residual at exact states, which no robot gives. Here the GPs are scored
on what a robot gives: logs of motions in no training set, their states estimated and their
residuals measured as the training data's were. In each GP's own basis (the torque basis: N m;
the acceleration basis: rad/s²), per GP:

* ``nmse``: mean squared error of the GP's mean against the measured targets, over their variance
  (the noise included, so it is floored by the noise's share);
* ``coverage_2sigma``: the fraction of measured targets inside the GP's predictive band
  mean ± 2 sqrt(σ² + σ_n²), σ the latent std and σ_n² its fitted noise variance (about 95 % for a
  calibrated posterior, whatever the noise).
"""

from __future__ import annotations

import numpy as np

from .combined import CombinedResidual
from .dataset import ResidualData
from .residual import GPResidual

__all__ = ["held_out_log_check"]


def _one_basis(residual: GPResidual, data: ResidualData) -> tuple[list[float], list[float]]:
    targets = residual.own_basis_targets(data)
    mean, std = residual.own_basis(data.q, data.dq, data.ddq)
    noise_var = np.array([float(gp.params_["noise_var"]) for gp in residual.gps])
    err = targets - mean
    band = 2.0 * np.sqrt(np.square(std) + noise_var)
    nmse = np.mean(np.square(err), axis=0) / np.maximum(np.var(targets, axis=0), 1e-300)
    return nmse.tolist(), np.mean(np.abs(err) <= band, axis=0).tolist()


def held_out_log_check(residual: GPResidual | CombinedResidual, data: ResidualData) -> dict:
    """``{"n": samples, "nmse": [...], "coverage_2sigma": [...]}``, one entry per GP (for the
    combined residual the torque GPs', then the acceleration GPs'), on held-out log data."""
    parts = [residual.torque, residual.acceleration] if isinstance(residual, CombinedResidual) else [residual]
    nmse, coverage = [], []
    for part in parts:
        a, b = _one_basis(part, data)
        nmse += a
        coverage += b
    return {"n": len(data), "nmse": nmse, "coverage_2sigma": coverage}
