"""Online sparse GP over a bounded window: ME insertion, eq.-28 deletion, factor up/downdates."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Generator
from dataclasses import dataclass
from typing import NamedTuple, TypeVar

import numpy as np

from .kernel import rbf, rbf_point
from .linalg import (
    CholeskyError,
    chol_append,
    chol_delete,
    lowrank_factor,
    safe_cholesky,
    solve_lower,
    solve_lower_t,
)
from .options import MIN_COND_VAR
from .posterior import Posterior
from .selection import deletion_scores

T = TypeVar("T")

__all__ = [
    "OnlineState",
    "Pushed",
    "active_deletion_scores",
    "drain",
    "empty_state",
    "online_add_work",
    "online_finish_work",
    "online_step",
    "refactor",
    "refactor_work",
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
      window is full, the new point in and the oldest out are one rank-two modification
      (:func:`~gp_ctc.gp.linalg.chol_lowrank`): triangular solves with two right-hand sides,
      one m x m Cholesky and one m x m matrix product;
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


def empty_state(d: int, params: dict, window: int) -> OnlineState:
    """State with no active points and an empty window of capacity ``window``."""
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
        np.zeros((1, window)),
        np.zeros((window, d)),
        np.zeros(window),
        np.zeros(window, bool),
    )


def refactor(st: OnlineState, params: dict | None = None) -> None:
    """Recompute every factor from scratch (after re-optimisation or a failed downdate)."""
    drain(refactor_work(st, params))


def refactor_work(st: OnlineState, params: dict | None = None, chunk: int | None = None,
                  extra: tuple[np.ndarray, float, int] | None = None) -> Generator[None, None, None]:
    """:func:`refactor` as a sequence of stages (a generator: one stage per ``next``).

    With ``chunk`` the kernel between the active set and the window is computed ``chunk``
    window points per stage (after a first stage for ``K_I`` and its factor, before two last
    ones: ``M`` and its factor; ``L_A``, ``b`` and ``alpha``); None does everything in one
    stage. The state is only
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
    Kbuf = np.zeros((max(m + 1, len(st.Kbuf)), w))
    active = (Xa, ya, ids)
    if m == 0:
        _commit(st, (ls, sf2, sn2), active, Kbuf, np.zeros((0, 0)), 0.0, np.zeros((0, 0)),
                np.zeros(0))
        return
    L, jitter = safe_cholesky(rbf(Xa, Xa, ls, sf2))
    cols = np.flatnonzero(st.valid)
    step = len(cols) if chunk is None else max(1, int(chunk))
    V = np.empty((m, len(cols)))
    for start in range(0, len(cols), step):
        if chunk is not None:
            yield
        part = cols[start : start + step]
        Kbuf[:m, part] = Kuf = rbf(Xa, st.Xw[part], ls, sf2)
        V[:, start : start + step] = solve_lower(L, Kuf)
    if chunk is not None:
        yield
    M = V @ V.T
    M[np.diag_indices_from(M)] += sn2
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


def _refresh_alpha(st: OnlineState) -> None:
    """``alpha = A^-1 b`` from the factors ``L`` and ``L_M``."""
    st.alpha = _solve_A(st.L, st.LM, st.b)


def _solve_A(L: np.ndarray, LM: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``A^-1 b = L^-T M^-1 L^-1 b`` from the factors ``L`` and ``L_M`` of ``A = L M L^T``."""
    if len(b) == 0:
        return np.zeros(0)
    return solve_lower_t(L, solve_lower_t(LM, solve_lower(LM, solve_lower(L, b))))


_SLIDE = np.array([1.0, -1.0])  # the new point in, the oldest out
_ENTER = np.array([1.0])  # the new point in, the window not yet full


def _slide_work(st: OnlineState, x: np.ndarray, y: float,
                k: np.ndarray) -> Generator[None, None, None]:
    """The point ``(x, y)`` with kernel column ``k = k_I(x)`` enters the window; when the window
    is full the oldest point leaves it in the same step: one rank-two modification of ``L_M``
    (:func:`~gp_ctc.gp.linalg.chol_lowrank`, rank one while the window fills) and of ``b``.
    Two stages: the modification's small factor (the state unchanged), then its application.
    A modification that fails (the downdate lost its digits) rebuilds the factors."""
    slot, m = st.head, len(k)
    full = st.count == len(st.yw)
    factor = None
    if m:
        Z = np.empty((m, 2 if full else 1))
        Z[:, 0] = k
        if full:
            Z[:, 1] = st.Kbuf[:m, slot]
        with contextlib.suppress(CholeskyError):  # M + v v^T - v_old v_old^T, v = L^-1 k
            factor = lowrank_factor(st.LM, solve_lower(st.L, Z), _SLIDE if full else _ENTER)
    yield
    if m:
        st.b = st.b + k * y - (st.Kbuf[:m, slot] * st.yw[slot] if full else 0.0)
        if factor is not None:
            st.LM = st.LM @ factor
        st.Kbuf[:m, slot] = k
    st.Xw[slot], st.yw[slot], st.valid[slot] = x, y, True
    st.head = (slot + 1) % len(st.yw)
    st.count = min(st.count + 1, len(st.yw))
    if m and factor is None:
        refactor(st)


def _insert_work(
    st: OnlineState, x: np.ndarray, y: float, kI: np.ndarray, l_row: np.ndarray, idx: int,
    min_cond_var: float, chunk: int | None = None,
) -> Generator[None, None, bool]:
    """Make the (already windowed) point ``x`` (with ``kI = k_I(x)``, ``l_row = L^-1 kI``)
    active; returns False if it is (near-)redundant. Two stages: the point's row of ``V``
    over the window; the factors' new rows and the state's update.

    With the new row ``[l_row, sqrt(c)]`` of ``L`` (``c = k(x, x) + jitter - |l_row|^2``, the
    conditional variance) the new row of ``V`` is ``v = (k_W - K_uf^T L^-T l_row) / sqrt(c)``
    and ``M`` gains the column ``[V v; |v|^2 + s2]``, ``V v = L^-1 K_uf v``: its Schur
    complement is at least s2. Should ``L_M``'s new row fail all the same, a
    refactorisation with the point follows, in stages of ``chunk`` window points
    (:func:`refactor_work`)."""
    sf2, sn2 = st.signal_var, st.noise_var
    m = len(kI)
    kjj = sf2 + st.jitter
    cond = kjj - float(l_row @ l_row)
    if not cond > min_cond_var * sf2:
        return False
    kW = rbf_point(x, st.Xw, st.lengthscales, sf2)
    kW[~st.valid] = 0.0
    Kuf = st.Kbuf[:m]
    v = kW - solve_lower_t(st.L, l_row) @ Kuf if m else kW.copy()
    v /= math.sqrt(cond)
    yield
    try:
        LM = chol_append(st.LM, solve_lower(st.L, Kuf @ v), float(v @ v) + sn2)
        L = chol_append(st.L, kI, kjj, l_row)
    except CholeskyError:
        yield from refactor_work(st, None, chunk, extra=(x, y, idx))
        return True
    st.L, st.LM = L, LM
    st.b = np.append(st.b, kW @ st.yw)
    if m == len(st.Kbuf):
        st.Kbuf = np.vstack([st.Kbuf, np.zeros_like(st.Kbuf)])
    st.Kbuf[m] = kW
    _append_point(st, x, y, idx)
    return True


def _append_point(st: OnlineState, x: np.ndarray, y: float, idx: int) -> None:
    """Append input, target and global index of a new active point."""
    st.Xa = np.concatenate([st.Xa, x[None, :]])
    st.ya = np.append(st.ya, y)
    st.ids = np.append(st.ids, np.int64(idx))


def _delete_work(st: OnlineState) -> Generator[None, None, None]:
    """Remove the active point with the smallest eq.-28 score: row and column ``i`` leave
    ``L`` and ``L L_M`` (the factor of ``A``; :func:`~gp_ctc.gp.linalg.chol_delete`, a
    rank-one update), ``L_M = L^-1 (L L_M)`` after. Two stages (the state changes in the
    second)."""
    i = int(np.argmin(active_deletion_scores(st)))
    L = chol_delete(st.L, i)
    yield
    m = len(st.ya)
    st.L, st.LM = L, solve_lower(L, chol_delete(st.L @ st.LM, i))
    st.Kbuf[i : m - 1] = st.Kbuf[i + 1 : m]
    st.b, st.Xa, st.ya, st.ids = (np.concatenate([a[:i], a[i + 1 :]])
                                  for a in (st.b, st.Xa, st.ya, st.ids))


def active_deletion_scores(st: OnlineState) -> np.ndarray:
    """Eq.-28 scores ``|delta_i alpha_i|`` with ``delta_i = |y_i - mu(x_i)|`` (current mean)."""
    mu_a = st.L @ (st.L.T @ st.alpha) - st.jitter * st.alpha
    return deletion_scores(st.alpha, np.abs(st.ya - mu_a))


class Pushed(NamedTuple):
    """A point that has entered the window and whose active-set decision is still to come."""

    x: np.ndarray  # (d,)
    y: float
    k: np.ndarray  # (m,) k_I(x) under the active set before the point came
    err: float  # |y - mu(x)| under the model before the point came
    idx: int  # global index of the point


def online_add_work(st: OnlineState, x: np.ndarray, y: float,
                    idx: int) -> Generator[None, None, Pushed]:
    """First part of :func:`online_step`, in two stages: the point's prediction error under the
    current model, and its entry into the window (:func:`_slide_work`). ``alpha`` is left stale
    until :func:`online_finish_work` (which recomputes it)."""
    k = rbf_point(x, st.Xa, st.lengthscales, st.signal_var)
    err = abs(y - float(k @ st.alpha)) if len(k) else np.inf
    yield from _slide_work(st, x, y, k)
    return Pushed(x, y, k, err, idx)


def online_finish_work(
    st: OnlineState,
    pushed: Pushed,
    budget: int,
    threshold: float,
    min_cond_var: float = MIN_COND_VAR,
    novelty: float = 0.0,
    chunk: int | None = None,
) -> Generator[None, None, bool]:
    """Second part of :func:`online_step` (after :func:`online_add_work`), in stages: a generator
    returning whether the point was inserted into the active set (a deletion follows above
    ``budget``):
    the decision; the insertion, if any, in two stages of its own; the deletion above
    ``budget``, if any, in two more (an insertion that needs a refactorisation does it in stages
    of ``chunk`` window points). Between stages the state is a consistent model."""
    x, y, k, err, idx = pushed
    inserted = False
    l_row = solve_lower(st.L, k) if novelty > 0.0 and len(k) else None
    novel = l_row is not None and _conditional_var(st, l_row) > novelty * st.signal_var
    if novel or err > threshold * math.sqrt(st.noise_var):
        l_row = solve_lower(st.L, k) if l_row is None else l_row
        _refresh_alpha(st)  # a consistent model until the insertion's stages
        yield
        inserted = yield from _insert_work(st, x, y, k, l_row, idx, min_cond_var, chunk)
        if inserted and len(st.ya) > budget:
            _refresh_alpha(st)
            yield
            yield from _delete_work(st)
    _refresh_alpha(st)
    return inserted


def online_step(
    st: OnlineState,
    x: np.ndarray,
    y: float,
    idx: int,
    budget: int,
    threshold: float,
    min_cond_var: float = MIN_COND_VAR,
    novelty: float = 0.0,
) -> bool:
    """One online update (:func:`online_add_work`, then :func:`online_finish_work`); returns
    whether ``x`` became active.

    The point enters the window; it is inserted when the set is empty or
    ``|y - mu(x)| > threshold * sqrt(noise_var)`` (the ME criterion, eq. 27), or, with
    ``novelty > 0``, when its conditional prior variance given the active set exceeds
    ``novelty * signal_var`` (the active set no longer covers where the data are); redundant
    points are never inserted. If the set then exceeds ``budget`` the point with the smallest
    eq.-28 score is deleted.

    Args:
        st: State, modified in place.
        x: Input, shape (d,).
        y: Target.
        idx: Global index recorded for the point if it becomes active.
        budget: Maximum number of active points.
        threshold: Insertion threshold in units of the noise standard deviation.
        min_cond_var: Relative floor on the conditional prior variance for insertion.
        novelty: Relative conditional variance above which a point is inserted whatever its
            error (0 disables this test).

    Returns:
        True if the point was inserted.
    """
    pushed = drain(online_add_work(st, x, y, idx))
    return drain(online_finish_work(st, pushed, budget, threshold, min_cond_var, novelty))


def _conditional_var(st: OnlineState, l_row: np.ndarray) -> float:
    """Prior variance of f(x) given the active values, k(x, x) − ‖l_row‖², l_row = L⁻¹k_I(x)."""
    return st.signal_var + st.jitter - float(l_row @ l_row)


def state_posterior(st: OnlineState) -> Posterior:
    """The current predictor (shares arrays with the state; treat as read-only; its ``L_A``
    is the product ``L L_M``, made here)."""
    return Posterior(st.Xa, st.lengthscales, st.signal_var, st.noise_var, st.L, st.L @ st.LM,
                     st.alpha, st.jitter)
