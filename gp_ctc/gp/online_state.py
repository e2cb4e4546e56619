"""The online GP's state and its factorisation from scratch: window, active set, L and L_M."""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

from .compiled import refactor_columns, solve_factored
from .kernel import rbf
from .linalg import CholeskyError, safe_cholesky
from .posterior import Posterior

T = TypeVar("T")

__all__ = [
    "OnlineState",
    "drain",
    "empty_state",
    "refactor",
    "refactor_work",
    "refresh_alpha",
    "state_from_data",
    "state_posterior",
]


@dataclass
class OnlineState:
    """Mutable online statistics (m active points, window capacity w, d inputs).

    The state keeps, for the active set I (m points) and a ring buffer W of the last w points,
    ``K_uf = K_{I,W}`` (m, w, in a row buffer), ``b = K_uf y_W``, ``L = chol(K_I + jitter I)`` and
    ``L_M = chol(M)``, ``M = V V^T + s2 I``, ``V = L^-1 K_uf``, the factors the batch fit uses
    (``A = s2 (K_I + jitter I) + K_uf K_uf^T = L M L^T``; ``alpha = A^-1 b``). ``A`` itself is
    not factorised: on the 2R's online run its condition number reaches 1e17-1e19, beyond
    double precision, while M's stays near 1e6 (its eigenvalues are at least s2). All are
    maintained without refactorising:

    * a new window point is a rank-one update of ``L_M`` (with ``v = L^-1 k``); once the
      window is full, the oldest point's leaving is a rank-one downdate: O(m^2) each, in one
      compiled call (:func:`~gp_ctc.gp.compiled.window_entry`);
    * inserting an active point appends a row/column to ``L`` and ``L_M``, O(w m), the new
      row of ``V`` formed from ``K_uf`` without V itself;
    * deleting an active point removes a row/column of ``L`` (a rank-one update of its
      trailing block) and of ``L L_M`` (the same), ``L_M`` recovered by a triangular solve,
      plus an O(w m) copy of ``K_uf``.
    """

    lengthscales: np.ndarray  # (d,)
    signal_var: float
    noise_var: float
    jitter: float
    Xa: np.ndarray  # (m, d)
    ya: np.ndarray  # (m,)
    ids: np.ndarray  # (m,) int64 global indices of the active points
    L: np.ndarray  # (m, m) chol(K_I + jitter I)
    LM: np.ndarray  # (m, m) chol(V V^T + s2 I), V = L^-1 K_uf
    b: np.ndarray  # (m,) K_uf y_W
    alpha: np.ndarray  # (m,)
    Kbuf: np.ndarray  # (capacity >= m, w); rows [:m] hold K_uf, zero in empty window slots
    Xw: np.ndarray  # (w, d) ring buffer
    yw: np.ndarray  # (w,), zero in empty slots
    valid: np.ndarray  # (w,) bool
    head: int = 0  # next slot to write
    count: int = 0  # filled slots
    Kspare: np.ndarray | None = field(default=None, repr=False, metadata={"scratch": True})
    """The last ``Kbuf`` a refactorisation replaced, its next one's buffer (fresh memory's page
    faults cost ~0.3 ms in a control step); scratch, never saved."""


def empty_state(d: int, params: dict, window: int, capacity: int = 1) -> OnlineState:
    """State with no active points and an empty window of capacity ``window``; room for
    ``capacity`` active points' kernel rows before the buffer grows (a growth inside a control
    step copies it). The kernel buffer and its spare are written here (``np.full``), so that
    their pages are mapped before a control loop starts (``np.zeros`` maps them lazily, at the
    first write, inside a step)."""
    rows = max(int(capacity), 1)
    return OnlineState(
        np.asarray(params["lengthscales"], float).copy(),
        float(params["signal_var"]),
        float(params["noise_var"]),
        0.0,
        np.zeros((0, d)),
        np.zeros(0),
        np.zeros(0, np.int64),
        np.zeros((0, 0)),
        np.zeros((0, 0)),
        np.zeros(0),
        np.zeros(0),
        np.full((rows, window), 0.0),
        np.full((window, d), 0.0),
        np.zeros(window),
        np.zeros(window, bool),
        Kspare=np.full((rows, window), 0.0),
    )


def refactor(st: OnlineState, params: dict | None = None) -> None:
    """Recompute every factor from scratch (after re-optimisation or a failed downdate)."""
    drain(refactor_work(st, params))


def refactor_work(st: OnlineState, params: dict | None = None, chunk: int | None = None,
                  extra: tuple[np.ndarray, float, int] | None = None) -> Generator[None, None, None]:
    """:func:`refactor` as a sequence of stages (a generator: one stage per ``next``).

    With ``chunk`` the kernel between the active set and the window, and its share of
    ``M = V Vᵀ + s² I``, is computed ``chunk`` window points per stage (after three first
    stages: ``K_I``, its factor, the kernel buffer's allocation; before two last ones: the
    factor of ``M``; ``b`` and ``alpha``); None does everything in one stage. The state is only
    written in the last stage, so in between it is the old, consistent model, and a
    factorisation that fails (``CholeskyError``) leaves it unchanged. Nothing else may change
    the state until the generator is exhausted. ``extra = (x, y, idx)`` makes a new (windowed)
    point active in the same refactorisation.
    """
    Xa, ya, ids = st.Xa, st.ya, st.ids
    if extra is not None:
        x, y, idx = extra
        Xa, ya, ids = np.vstack([Xa, x]), np.append(ya, y), np.append(ids, np.int64(idx))
    if params is None:
        ls, sf2, sn2 = st.lengthscales, st.signal_var, st.noise_var
    else:
        ls = np.asarray(params["lengthscales"], float).copy()
        sf2, sn2 = float(params["signal_var"]), float(params["noise_var"])
    m, w = len(ya), len(st.yw)
    active = (Xa, ya, ids)
    if m == 0:
        _commit(st, (ls, sf2, sn2), active, np.zeros((max(1, len(st.Kbuf)), w)),
                np.zeros((0, 0)), 0.0, np.zeros((0, 0)), np.zeros(0))
        return
    KI = rbf(Xa, Xa, ls, sf2)
    if chunk is not None:
        yield
    L, jitter = safe_cholesky(KI)
    if chunk is not None:
        yield
    shape, Kbuf = (max(m + 1, len(st.Kbuf)), w), st.Kspare
    if Kbuf is None or Kbuf.shape != shape:
        Kbuf = np.zeros(shape)
    else:
        Kbuf[:m] = 0.0  # the window's empty slots; the others are written below
    cols = np.flatnonzero(st.valid)
    step = len(cols) if chunk is None else max(1, int(chunk))
    M = np.zeros((m, m))
    M[np.diag_indices_from(M)] = sn2
    inv_ls, scratch = 1.0 / ls, np.empty(m)
    for start in range(0, len(cols), step):
        if chunk is not None:
            yield
        # K_uf's columns and M = V Vᵀ + s² I, accumulated chunk by chunk, in one compiled call
        if not refactor_columns(Xa, st.Xw, cols[start : start + step], inv_ls, sf2, L, Kbuf, M,
                                scratch):
            raise CholeskyError("triangular solve failed (a zero on the diagonal)")
    if chunk is not None:
        yield
    LM, _ = safe_cholesky(M, what="M = V V^T + noise_var I")
    if chunk is not None:
        yield
    _commit(st, (ls, sf2, sn2), active, Kbuf, L, jitter, LM, Kbuf[:m] @ st.yw)


def _commit(st: OnlineState, params: tuple, active: tuple, Kbuf: np.ndarray, L: np.ndarray,
            jitter: float, LM: np.ndarray, b: np.ndarray) -> None:
    """Write a refactorisation's results (``alpha`` first: its failure changes nothing)."""
    alpha = _solve_A(L, LM, b)
    st.lengthscales, st.signal_var, st.noise_var = params
    st.Xa, st.ya, st.ids = active
    if Kbuf is not st.Kbuf:
        st.Kspare = st.Kbuf
    st.Kbuf, st.L, st.jitter, st.LM, st.b, st.alpha = Kbuf, L, jitter, LM, b, alpha


def drain(work: Generator[None, None, T]) -> T:
    """Run every remaining stage of ``work``; returns its result."""
    while True:
        try:
            next(work)
        except StopIteration as stop:
            return stop.value


def state_from_data(
    Xw: np.ndarray,
    yw: np.ndarray,
    Xa: np.ndarray,
    ya: np.ndarray,
    ids: np.ndarray,
    params: dict,
    window: int,
) -> OnlineState:
    """State for recent data (k <= window points, oldest first) and a given active set.

    Args:
        Xw: Recent inputs, shape (k, d); only the last ``window`` rows are kept.
        yw: Recent targets, shape (k,).
        Xa: Active inputs, shape (m, d).
        ya: Active targets, shape (m,).
        ids: Global indices of the active points, shape (m,).
        params: Hyperparameters.
        window: Window capacity w.

    Returns:
        A freshly factorised state.
    """
    Xw, yw = Xw[-window:], yw[-window:]
    st = empty_state(Xa.shape[1], params, window)
    k = len(yw)
    st.Xw[:k], st.yw[:k], st.valid[:k] = Xw, yw, True
    st.head, st.count = k % window, k
    st.Xa, st.ya, st.ids = Xa.copy(), ya.astype(float).copy(), ids.astype(np.int64).copy()
    refactor(st)
    return st


def refresh_alpha(st: OnlineState) -> None:
    """``alpha = A^-1 b`` from the factors ``L`` and ``L_M``."""
    st.alpha = _solve_A(st.L, st.LM, st.b)


def _solve_A(L: np.ndarray, LM: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``A^-1 b = L^-T M^-1 L^-1 b`` from the factors ``L`` and ``L_M`` of ``A = L M L^T``."""
    out = np.empty(len(b))
    if len(b) and not solve_factored(L, LM, b, out):
        raise CholeskyError("triangular solve failed (a zero on the diagonal)")
    return out


def state_posterior(st: OnlineState) -> Posterior:
    """The current predictor (shares arrays with the state; treat as read-only; its ``L_A``
    is the product ``L L_M``, made here)."""
    return Posterior(st.Xa, st.lengthscales, st.signal_var, st.noise_var, st.L, st.L @ st.LM,
                     st.alpha, st.jitter)
