"""Online sparse GP over a bounded window: ME insertion, eq.-28 deletion, factor up/downdates
(the state and its refactorisation: :mod:`gp_ctc.gp.online_state`)."""

from __future__ import annotations

import math
from collections.abc import Generator
from typing import NamedTuple

import numpy as np

from .compiled import appended_factors, chol_delete_into, deleted_lm, insertion_row, window_entry
from .linalg import CholeskyError, solve_lower
from .online_state import OnlineState, refactor, refactor_work, refresh_alpha
from .options import MIN_COND_VAR
from .selection import deletion_scores

__all__ = [
    "Pushed",
    "active_deletion_scores",
    "insertion_due",
    "insertion_work",
    "online_add",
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
    w = len(st.yw)
    kW, v, scratch, b = np.empty(w), np.empty(w), np.empty(m), np.empty(m + 1)
    Kuf = st.Kbuf[:m]
    if not insertion_row(x, st.Xw, 1.0 / st.lengthscales, sf2, st.valid, st.L, l_row, Kuf, cond,
                         st.yw, st.b, kW, v, b, scratch):
        raise CholeskyError("triangular solve failed (a zero on the diagonal)")
    # the grown arrays are made here and committed in the next stage, to even out the stages
    Xa, ya, ids = np.vstack([st.Xa, x]), np.append(st.ya, y), np.append(st.ids, np.int64(idx))
    yield
    L, LM = np.empty((m + 1, m + 1)), np.empty((m + 1, m + 1))
    if not appended_factors(st.L, st.LM, l_row, kjj, Kuf, v, sn2, L, LM, scratch):
        yield from refactor_work(st, None, chunk, extra=(x, y, idx))
        return True
    if m == len(st.Kbuf):
        st.Kbuf = np.vstack([st.Kbuf, np.zeros_like(st.Kbuf)])
    st.Kbuf[m] = kW
    st.L, st.LM, st.b, st.Xa, st.ya, st.ids = L, LM, b, Xa, ya, ids
    return True


def _delete_work(st: OnlineState) -> Generator[None, None, None]:
    """Remove the active point with the smallest eq.-28 score: row and column ``i`` leave
    ``L`` and ``L L_M`` (the factor of ``A``; each a rank-one update of the trailing block),
    ``L_M = L⁻¹ (L L_M)`` after. Two stages, one compiled call each
    (:func:`~gp_ctc.gp.compiled.chol_delete_into`, :func:`~gp_ctc.gp.compiled.deleted_lm`);
    the state changes in the second."""
    i = int(np.argmin(active_deletion_scores(st)))
    m = len(st.ya)
    L, x = np.empty((m - 1, m - 1)), np.empty(m)
    if not chol_delete_into(st.L, i, L, x):
        raise CholeskyError("the deletion's update of L failed")
    yield
    LM, scratch = np.empty((m - 1, m - 1)), np.empty((m, m))
    if not deleted_lm(st.L, st.LM, i, L, scratch, LM, x):
        raise CholeskyError("the deletion's update of L_M failed")
    st.L, st.LM = L, LM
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
    """An online update's first part: the point's prediction error under the current model
    and its entry into the window, where the oldest point leaves it once the window is full.
    ``M`` gains ``v vᵀ`` and loses ``v_old v_oldᵀ`` (``v = L⁻¹ k``, ``k = k_I(x)``): a
    rank-one update then downdate of ``L_M``, O(m²) each, and ``b`` changes likewise, all in
    one compiled call (:func:`~gp_ctc.gp.compiled.window_entry`). A downdate that fails (it
    lost its digits) rebuilds the factors. ``alpha`` is left stale (the caller refreshes it
    after :func:`insertion_due`)."""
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


def insertion_due(st: OnlineState, pushed: Pushed, threshold: float,
                  novelty: float = 0.0) -> np.ndarray | None:
    """The active-set decision on a point that :func:`online_add` put in the window: its
    ``l_row = L⁻¹ k_I(x)`` if it is to be inserted (:func:`insertion_work`), else None.

    A point is inserted when the set is empty or ``|y − μ(x)| > threshold · √noise_var`` (the
    ME criterion, eq. 27), or, with ``novelty > 0``, when its conditional prior variance given
    the active set exceeds ``novelty · signal_var`` (the set no longer covers where the data
    are). ``alpha`` is left as it was (stale after :func:`online_add`): the caller refreshes
    it (:func:`~gp_ctc.gp.online_state.refresh_alpha`)."""
    x, y, k, err, idx, l_row, L = pushed
    if l_row is None or L is not st.L:
        l_row = solve_lower(st.L, k) if len(k) else None
    novel = novelty > 0.0 and l_row is not None and (
        _conditional_var(st, l_row) > novelty * st.signal_var)
    if not (novel or err > threshold * math.sqrt(st.noise_var)):
        return None
    return solve_lower(st.L, k) if l_row is None else l_row


def insertion_work(
    st: OnlineState,
    pushed: Pushed,
    l_row: np.ndarray,
    budget: int,
    min_cond_var: float = MIN_COND_VAR,
    chunk: int | None = None,
) -> Generator[None, None, bool]:
    """The insertion :func:`insertion_due` decided, in stages (two; a refactorisation that an
    insertion needs in stages of ``chunk`` window points), then above ``budget`` the deletion
    of the active point with the smallest eq.-28 score (two more): a generator returning
    whether the point was inserted (redundant points are not). ``alpha`` must be fresh when it
    starts; between stages the state is a consistent model."""
    x, y, k, _, idx, _, _ = pushed
    inserted = yield from _insert_work(st, x, y, k, l_row, idx, min_cond_var, chunk)
    if inserted and len(st.ya) > budget:
        refresh_alpha(st)
        yield
        yield from _delete_work(st)
    refresh_alpha(st)
    return inserted


def _conditional_var(st: OnlineState, l_row: np.ndarray) -> float:
    """Prior variance of f(x) given the active values, k(x, x) − ‖l_row‖², l_row = L⁻¹k_I(x)."""
    return st.signal_var + st.jitter - float(l_row @ l_row)
