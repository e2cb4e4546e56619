"""The state object of a SparseGP: its settings and what fit/update made of them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .online_state import OnlineState
from .posterior import Posterior

__all__ = ["SparseGPState"]


@dataclass(frozen=True)
class SparseGPState:
    """Everything that defines a :class:`SparseGP`: its settings and what fit/update made of them.

    A snapshot: :meth:`SparseGP.state` copies the mutable online statistics, and
    :meth:`SparseGP.from_state` copies them again, so neither side sees the other's updates.

    Attributes:
        settings: The constructor arguments (``SparseGP(**settings)`` is the unfitted model).
        d: Input size, None before any data.
        params: Hyperparameters in use (``params_``), None before any data.
        n_seen: Points seen so far (fitted data and updates); the next point gets this index.
        n_updates: Online updates since the last fit.
        auto_params: Online from scratch without ``params``: still on the unit-scale defaults.
        active: Active indices of the batch fit, shape (m,), or None.
        active_y: Their targets, shape (m,), or None.
        objective_value: The objective at the batch fit, or None.
        posterior: The batch fit's predictor, or None.
        tail: The batch fit's last ``window`` points ``(X (k, d), y (k,))``, or None.
        online: The online statistics, or None before the first update.
    """

    settings: dict
    d: int | None = None
    params: dict | None = None
    n_seen: int = 0
    n_updates: int = 0
    auto_params: bool = False
    active: np.ndarray | None = None
    active_y: np.ndarray | None = None
    objective_value: float | None = None
    posterior: Posterior | None = None
    tail: tuple[np.ndarray, np.ndarray] | None = None
    online: OnlineState | None = None
