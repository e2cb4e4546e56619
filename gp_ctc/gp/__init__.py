"""Sparse Gaussian-process regression (ARD-RBF kernel, PP posterior, VFE/DTC objectives), no robotics."""

from __future__ import annotations

from ._threads import fit_threads
from .background import ReoptimizeStats
from .fitting import fit_active_set
from .io import FORMAT_VERSION, load_model, save_model
from .kernel import rbf, rbf_grad_log
from .multi import MultiOutputSparseGP
from .objective import objective_and_grad, objective_value
from .options import MIN_COND_VAR, REOPTIMIZE_MODES, FitOptions, OnlineOptions
from .posterior import Posterior, build_posterior, predict_posterior
from .predictor import PointPredictor
from .selection import greedy_max_error
from .sparse import SparseGP
from .state import SparseGPState
from .updates import UPDATE_STAGES
from .worker import shutdown_worker, start_worker

__all__ = [
    "fit_threads",
    "FORMAT_VERSION",
    "MIN_COND_VAR",
    "REOPTIMIZE_MODES",
    "UPDATE_STAGES",
    "FitOptions",
    "MultiOutputSparseGP",
    "OnlineOptions",
    "PointPredictor",
    "Posterior",
    "ReoptimizeStats",
    "SparseGP",
    "SparseGPState",
    "build_posterior",
    "fit_active_set",
    "greedy_max_error",
    "load_model",
    "objective_and_grad",
    "objective_value",
    "predict_posterior",
    "rbf",
    "rbf_grad_log",
    "save_model",
    "shutdown_worker",
    "start_worker",
]
