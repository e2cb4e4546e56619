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
  calibrated posterior, whatever the noise);
* ``error_ratio``: the targets' mean squared error with the GP's mean over that without it (the
  prior mean alone, if any, else no correction);
* ``harm_z``: how significantly the GP's mean moves the targets away, the paired statistic
  z = mean(d) / (std(d) / sqrt(n)) of d_i = (y_i − μ_i)² − y_i², samples taken as independent.
  Where the targets are mostly noise the error ratio is about 1 whatever the GP does, and z
  tells a harmful mean from noise.

**The gate** (:func:`leave_out_unhelpful`, every offline run with held-out logs): a GP with
``harm_z`` above ``HARM_Z`` (3), whose mean makes the held-out logs' targets significantly worse,
is left out (:meth:`~gp_ctc.learning.residual.GPResidual.leave_out`) before the closed-loop run, and
the run says which and why (``gp.left_out``). The closed loop can still fail where this passes:
docs/uncertainty.md has the mechanism.
"""

from __future__ import annotations

import numpy as np

from .combined import CombinedResidual
from .dataset import ResidualData
from .residual import GPResidual

__all__ = ["HARM_Z", "gp_parts", "held_out_log_check", "inside_band", "leave_out_unhelpful",
           "noise_variances"]

HARM_Z = 3.0
"""A GP whose mean moves the held-out logs' targets away with z above this is left out."""


def gp_parts(residual: GPResidual | CombinedResidual) -> list[GPResidual]:
    """The residual's GP sets in the order their GPs are reported: the combined residual's
    torque part, then its acceleration part; a plain residual alone."""
    return [residual.torque, residual.acceleration] if isinstance(residual, CombinedResidual) else [residual]


def noise_variances(part: GPResidual) -> np.ndarray:
    """Each GP's noise variance in its own basis as its predictive band uses it, (nv,): the
    fitted one times the squared calibrated noise factor (``part.noise_scale``)."""
    return np.array([float(gp.params_["noise_var"]) for gp in part.gps]) * np.square(part.noise_scale)


def inside_band(err: np.ndarray, std: np.ndarray, noise_var: np.ndarray) -> np.ndarray:
    """Whether each error lies inside the predictive band ±2 sqrt(std² + noise_var), (n, k)
    from errors and latent stds (n, k) and noise variances (k,) or (n, k)."""
    return np.abs(err) <= 2.0 * np.sqrt(np.square(std) + noise_var)


def _one_basis(residual: GPResidual, data: ResidualData) -> dict[str, list[float]]:
    targets = residual.own_basis_targets(data)
    mean, std = residual.own_basis(data.q, data.dq, data.ddq)
    noise_var = noise_variances(residual)
    err = targets - mean
    mse = np.mean(np.square(err), axis=0)
    nmse = mse / np.maximum(np.var(targets, axis=0), 1e-300)
    ratio = mse / np.maximum(np.mean(np.square(targets), axis=0), 1e-300)
    d = np.square(err) - np.square(targets)
    spread = np.std(d, axis=0) / np.sqrt(max(len(d), 1))
    z = np.where(spread > 0, np.mean(d, axis=0) / np.where(spread > 0, spread, 1.0), 0.0)
    covered = np.mean(inside_band(err, std, noise_var), axis=0)
    return {"nmse": nmse.tolist(), "coverage_2sigma": covered.tolist(),
            "error_ratio": ratio.tolist(), "harm_z": z.tolist()}


def held_out_log_check(residual: GPResidual | CombinedResidual, data: ResidualData) -> dict:
    """``{"n": samples, "nmse": [...], "coverage_2sigma": [...], "error_ratio": [...],
    "harm_z": [...]}``, one entry per GP (for the combined residual the torque GPs', then the
    acceleration GPs'), on held-out log data, for the GPs as currently applied (offline runs
    check before :func:`leave_out_unhelpful`)."""
    out: dict = {"n": len(data), "nmse": [], "coverage_2sigma": [], "error_ratio": [], "harm_z": []}
    for part in gp_parts(residual):
        for key, values in _one_basis(part, data).items():
            out[key] += values
    return out


def leave_out_unhelpful(residual: GPResidual | CombinedResidual, check: dict) -> list[dict]:
    """Leave out every GP whose ``harm_z`` in ``check`` (:func:`held_out_log_check` of this
    residual) is above ``HARM_Z``; one entry ``{"gp", "basis", "joint", "error_ratio", "harm_z"}``
    per GP left out (``gp`` indexes the check's lists, ``joint`` the arm's joints from 0)."""
    left, start = [], 0
    for part in gp_parts(residual):
        z = check["harm_z"][start:start + part.nv]
        bad = [j for j in range(part.nv) if z[j] > HARM_Z]
        part.leave_out(bad)
        left += [{"gp": start + j, "basis": part.basis, "joint": j,
                  "error_ratio": check["error_ratio"][start + j], "harm_z": z[j]} for j in bad]
        start += part.nv
    return left
