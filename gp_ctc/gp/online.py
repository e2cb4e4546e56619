"""Online sparse GP over a bounded window: ME insertion, eq.-28 deletion, factor up/downdates
(the state and its refactorisation: :mod:`gp_ctc.gp.online_state`)."""

from __future__ import annotations

import math
from collections.abc import Generator
from typing import NamedTuple

import numpy as np

from .compiled import window_entry
from .kernel import rbf_point
from .linalg import CholeskyError, chol_append, chol_delete, solve_lower, solve_lower_t
from .online_state import OnlineState, drain, refactor, refactor_work, refresh_alpha
from .options import MIN_COND_VAR
from .selection import deletion_scores

__all__ = [
    "Pushed",
    "active_deletion_scores",
    "online_add",
    "online_finish_work",
    "online_step",
]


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
    l_row: np.ndarray | None  # L^-1 k with the factor below (None: to be computed)
    L: np.ndarray  # the state's L when l_row was computed (factors are replaced, never changed)


def online_add(st: OnlineState, x: np.ndarray, y: float, idx: int) -> Pushed:
    """First part of :func:`online_step`: the point's prediction error under the current model
    and its entry into the window, where the oldest point leaves it once the window is full.
    ``M`` gains ``v vᵀ`` and loses ``v_old v_oldᵀ`` (``v = L⁻¹ k``, ``k = k_I(x)``): a
    rank-one update then downdate of ``L_M``, O(m²) each, and ``b`` changes likewise, all in
    one compiled call (:func:`~gp_ctc.gp.compiled.window_entry`). A downdate that fails (it
    lost its digits) rebuilds the factors. ``alpha`` is left stale until
    :func:`online_finish_work` (which recomputes it)."""
    slot, m = st.head, len(st.ya)
    k, v = np.empty(m), np.empty(m)
    LM, b = np.empty((m, m)), np.empty(m)
    err, ok = window_entry(x, float(y), st.Xa, 1.0 / st.lengthscales, st.signal_var, st.alpha,
                           st.L, st.LM, st.b, st.Kbuf, st.Xw, st.yw, st.valid, slot,
                           st.count == len(st.yw), k, v, LM, b)
    st.head = (slot + 1) % len(st.yw)
    st.count = min(st.count + 1, len(st.yw))
    st.b = b
    if ok:
        st.LM = LM
    else:
        refactor(st)
    return Pushed(x, y, k, err, idx, v if m and ok else None, st.L)


def online_finish_work(
    st: OnlineState,
    pushed: Pushed,
    budget: int,
    threshold: float,
    min_cond_var: float = MIN_COND_VAR,
    novelty: float = 0.0,
    chunk: int | None = None,
) -> Generator[None, None, bool]:
    """Second part of :func:`online_step` (after :func:`online_add`), in stages: a generator
    returning whether the point was inserted into the active set (a deletion follows above
    ``budget``):
    the decision; the insertion, if any, in two stages of its own; the deletion above
    ``budget``, if any, in two more (an insertion that needs a refactorisation does it in stages
    of ``chunk`` window points). Between stages the state is a consistent model."""
    x, y, k, err, idx, l_row, L = pushed
    inserted = False
    if l_row is None or L is not st.L:
        l_row = solve_lower(st.L, k) if len(k) else None
    novel = novelty > 0.0 and l_row is not None and (
        _conditional_var(st, l_row) > novelty * st.signal_var)
    if novel or err > threshold * math.sqrt(st.noise_var):
        l_row = solve_lower(st.L, k) if l_row is None else l_row
        refresh_alpha(st)  # a consistent model until the insertion's stages
        yield
        inserted = yield from _insert_work(st, x, y, k, l_row, idx, min_cond_var, chunk)
        if inserted and len(st.ya) > budget:
            refresh_alpha(st)
            yield
            yield from _delete_work(st)
    refresh_alpha(st)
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
    """One online update (:func:`online_add`, then :func:`online_finish_work`); returns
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
    pushed = online_add(st, x, y, idx)
    return drain(online_finish_work(st, pushed, budget, threshold, min_cond_var, novelty))


def _conditional_var(st: OnlineState, l_row: np.ndarray) -> float:
    """Prior variance of f(x) given the active values, k(x, x) − ‖l_row‖², l_row = L⁻¹k_I(x)."""
    return st.signal_var + st.jitter - float(l_row @ l_row)
