"""General sparse Gaussian-process regression (ARD-RBF kernel, PP posterior, VFE/DTC).

Public API: :class:`SparseGP`, :class:`MultiOutputSparseGP`, plus the pure functions the
models are built from (kernel, posterior, objectives, selection) for advanced use.
"""

from __future__ import annotations

from .io import FORMAT_VERSION, load_model, save_model
from .kernel import rbf, rbf_grad_log
from .multi import MultiOutputSparseGP
from .objective import objective_and_grad, objective_value
from .posterior import Posterior, build_posterior, predict_posterior
from .selection import greedy_max_error
from .sparse import SparseGP
from .stacked import StackedPredictor

__all__ = [
    "FORMAT_VERSION",
    "MultiOutputSparseGP",
    "Posterior",
    "SparseGP",
    "StackedPredictor",
    "build_posterior",
    "greedy_max_error",
    "load_model",
    "objective_and_grad",
    "objective_value",
    "predict_posterior",
    "rbf",
    "rbf_grad_log",
    "save_model",
]
