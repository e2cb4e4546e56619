"""Compiled kernels (Numba) for the control step's small dense work: triangular solves with one
right-hand side, rank-one Cholesky up- and downdates in O(m²), the RBF kernel column of one
input, the one-point features, and the online window's entry, an insertion's and a deletion's
two stages (the one-point predictions' kernels: :mod:`~gp_ctc.gp.compiled_point`).

At the control loop's sizes (m ≈ 50) each NumPy or LAPACK call costs a few microseconds of
wrapper around well under a microsecond of arithmetic, and an update was ~30 of them
(docs/gp-notes.md, "the step time"). Each function here is one call. They are compiled when this
module is imported (explicit signatures, cached on disk by Numba), so no control step ever pays
for a compilation. Arrays may have any memory layout; nothing here allocates.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "appended_factors",
    "chol_delete_into",
    "chol_rank1_inplace",
    "deleted_lm",
    "insertion_row",
    "periodic_features",
    "rbf_column",
    "refactor_columns",
    "solve_factored",
    "trsv_lower",
    "trsv_lower_t",
    "window_entry",
]

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


@numba.njit("boolean(f8[:, :], f8[:], f8[:])", **_JIT)
def trsv_lower(L, b, out):  # pragma: no cover - compiled
    """Solve ``L x = b`` (lower ``L`` (m, m), ``b`` (m,)) into ``out`` (m,), which may be ``b``.
    Returns False (``out`` undefined) if a diagonal element is zero."""
    m = L.shape[0]
    for i in range(m):
        s = b[i]
        for j in range(i):
            s -= L[i, j] * out[j]
        if L[i, i] == 0.0:
            return False
        out[i] = s / L[i, i]
    return True


@numba.njit("boolean(f8[:, :], f8[:], f8[:])", **_JIT)
def trsv_lower_t(L, b, out):  # pragma: no cover - compiled
    """Solve ``Lᵀ x = b`` (lower ``L`` (m, m), ``b`` (m,)) into ``out`` (m,), which may be
    ``b``. Returns False (``out`` undefined) if a diagonal element is zero."""
    m = L.shape[0]
    for i in range(m - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, m):
            s -= L[j, i] * out[j]
        if L[i, i] == 0.0:
            return False
        out[i] = s / L[i, i]
    return True


@numba.njit("boolean(f8[:, :], f8[:, :], f8[:], f8[:])", **_JIT)
def solve_factored(L, LM, b, out):  # pragma: no cover - compiled
    """``out = A⁻¹ b = L⁻ᵀ M⁻¹ L⁻¹ b`` for ``A = L M Lᵀ``, ``M = L_M L_Mᵀ`` (lower factors
    ``L``, ``LM`` (m, m); ``b``, ``out`` (m,)): four substitutions. Returns False on a zero
    pivot."""
    return (trsv_lower(L, b, out) and trsv_lower(LM, out, out) and trsv_lower_t(LM, out, out)
            and trsv_lower_t(L, out, out))


@numba.njit("boolean(f8[:, :], f8[:], f8)", **_JIT)
def chol_rank1_inplace(L, x, sign):  # pragma: no cover - compiled
    """Overwrite the lower factor ``L`` (m, m) of ``A`` with that of ``A + sign x xᵀ``
    (``sign`` +1 or -1), and ``x`` (m,) with scratch: the LINPACK rotations, O(m²).

    Returns False if a downdate makes a pivot non-positive (or not finite); ``L`` is then
    partly modified and must be discarded."""
    m = L.shape[0]
    for k in range(m):
        lkk = L[k, k]
        r2 = lkk * lkk + sign * x[k] * x[k]
        if not (r2 > 0.0 and r2 < np.inf):
            return False
        r = math.sqrt(r2)
        c = r / lkk
        s = x[k] / lkk
        L[k, k] = r
        for i in range(k + 1, m):
            lik = (L[i, k] + sign * s * x[i]) / c
            L[i, k] = lik
            x[i] = c * x[i] - s * lik
    return True


@numba.njit("boolean(f8[:, :], i8, f8[:, :], f8[:])", **_JIT)
def chol_delete_into(L, i, out, x):  # pragma: no cover - compiled
    """The lower factor of ``A`` with row and column ``i`` removed, from the factor ``L``
    (m, m) of ``A``, into ``out`` (m − 1, m − 1): the rows and columns other than ``i`` copied,
    the trailing block given a rank-one update with ``L``'s column ``i`` below the diagonal
    (:func:`chol_rank1_inplace`). ``x`` (m,) scratch. Returns False if that update fails."""
    m = L.shape[0]
    for r in range(m - 1):
        rs = r + (r >= i)
        for c in range(m - 1):
            out[r, c] = L[rs, c + (c >= i)] if c <= r else 0.0
    n = m - 1 - i
    for k in range(n):
        x[k] = L[i + 1 + k, i]
    return n == 0 or chol_rank1_inplace(out[i:, i:], x[:n], 1.0)


@numba.njit("boolean(f8[:, :], f8[:, :], i8, f8[:, :], f8[:, :], f8[:, :], f8[:])", **_JIT)
def deleted_lm(L, LM, i, L_new, A, LM_out, x):  # pragma: no cover - compiled
    """``L_M`` after the deletion of active point ``i`` (a deletion's second stage), into
    ``LM_out`` (m − 1, m − 1): ``L L_M`` (the factor of ``A = L M Lᵀ``, both lower (m, m)) into
    ``A`` (m, m) scratch, its row and column ``i`` removed (:func:`chol_delete_into`), then
    ``L_new⁻¹`` of that by forward substitution (``L_new`` (m − 1, m − 1), the shrunk ``L``).
    ``x`` (m,) scratch. Returns False if the update fails or a pivot is zero."""
    m = L.shape[0]
    for r in range(m):  # row by row, so that the inner loops run along rows
        for c in range(m):
            A[r, c] = 0.0
        for k in range(r + 1):
            lrk = L[r, k]
            for c in range(k + 1):
                A[r, c] += lrk * LM[k, c]
    if not chol_delete_into(A, i, LM_out, x):
        return False
    for r in range(m - 1):  # row r of L_new⁻¹ LM_out from the rows above it (all lower)
        for k in range(r):
            lrk = L_new[r, k]
            for c in range(k + 1):
                LM_out[r, c] -= lrk * LM_out[k, c]
        if L_new[r, r] == 0.0:
            return False
        for c in range(r + 1):
            LM_out[r, c] /= L_new[r, r]
    return True


@numba.njit("void(f8[:], f8[:, :], f8[:], f8, f8[:])", **_JIT)
def rbf_column(x, X, inv_ls, signal_var, out):  # pragma: no cover - compiled
    """``out[i] = signal_var exp(-|(X[i] - x) * inv_ls|² / 2)``: the ARD-RBF kernel between
    one input ``x`` (d,) and the rows of ``X`` (n, d), with ``inv_ls`` the inverse lengthscales
    (d,); ``out`` (n,)."""
    n, d = X.shape
    for i in range(n):
        s = 0.0
        for k in range(d):
            t = (X[i, k] - x[k]) * inv_ls[k]
            s += t * t
        out[i] = signal_var * math.exp(-0.5 * s)


@numba.njit("void(f8[:], f8[:], f8[:], f8[:])", **_JIT)
def periodic_features(q, dq, ddq, out):  # pragma: no cover - compiled
    """``out = [sin q, cos q, q̇, q̈]`` for one state (``q``, ``dq``, ``ddq`` (nv,), ``out``
    (4 nv,))."""
    n = q.shape[0]
    for i in range(n):
        out[i] = math.sin(q[i])
        out[n + i] = math.cos(q[i])
        out[2 * n + i] = dq[i]
        out[3 * n + i] = ddq[i]


@numba.njit("Tuple((f8, b1))(f8[:], f8, f8[:, :], f8[:], f8, f8[:], f8[:, :], f8[:, :], f8[:], f8[:, :], "
            "f8[:, :], f8[:], b1[:], i8, b1, f8[:], f8[:], f8[:, :], f8[:])", **_JIT)
def window_entry(x, y, Xa, inv_ls, signal_var, alpha, L, LM, b, Kbuf, Xw, yw, valid, slot, full,
                 k, v, LM_new, b_new):  # pragma: no cover - compiled
    """A point ``(x, y)`` enters the online window at ``slot`` (the oldest point leaves it when
    ``full``), O(m² + m d) for m active points (the state of :mod:`gp_ctc.gp.online_state`):

    * ``k = k_I(x)`` (m,) and ``v = L⁻¹ k`` (m,) into the given arrays;
    * ``LM_new`` (m, m): the factor of ``M + v vᵀ − v_old v_oldᵀ`` (``v_old = L⁻¹ k_old``,
      ``k_old`` the leaving point's column of ``Kbuf``), by a rank-one update then downdate;
    * ``b_new = b + k y − k_old y_old`` (m,);
    * ``Kbuf[:m, slot] = k``, ``Xw[slot] = x``, ``yw[slot] = y``, ``valid[slot] = True``.

    Returns the point's prediction error ``|y − k·alpha|`` under the model before it came (inf
    with no active points) and whether the modification succeeded (False: the downdate lost
    its digits, ``LM_new`` is garbage and the caller rebuilds the factors)."""
    m = Xa.shape[0]
    err = np.inf
    ok = True
    if m:
        rbf_column(x, Xa, inv_ls, signal_var, k)
        mu = 0.0
        for i in range(m):
            mu += k[i] * alpha[i]
        err = abs(y - mu)
        trsv_lower(L, k, v)
        b_new[:] = b + k * y
        LM_new[:, :] = LM
        scratch = v.copy()
        ok = chol_rank1_inplace(LM_new, scratch, 1.0)
        if full:
            old = np.empty(m)
            for i in range(m):
                old[i] = Kbuf[i, slot]
                b_new[i] -= old[i] * yw[slot]
            trsv_lower(L, old, old)
            ok = ok and chol_rank1_inplace(LM_new, old, -1.0)
        for i in range(m):
            Kbuf[i, slot] = k[i]
    Xw[slot] = x
    yw[slot] = y
    valid[slot] = True
    return err, ok


@numba.njit("boolean(f8[:], f8[:, :], f8[:], f8, b1[:], f8[:, :], f8[:], f8[:, :], f8, f8[:], "
            "f8[:], f8[:], f8[:], f8[:], f8[:])", **_JIT)
def insertion_row(x, Xw, inv_ls, signal_var, valid, L, l_row, Kuf, cond, yw, b, kW, v, b_out,
                  scratch):  # pragma: no cover - compiled
    """The row of ``V = L_new⁻¹ K_uf`` that a new active point ``x`` adds (the online
    insertion's first stage): ``kW`` (w,) = k(x, window) (0 at invalid slots) and
    ``v = (kW − K_ufᵀ L⁻ᵀ l_row) / √cond`` (w,), where ``l_row = L⁻¹ k_I(x)`` (m,), ``L`` (m, m)
    the active set's factor, ``K_uf`` (m, w) its kernel with the window, ``cond`` the
    conditional variance; ``b_out`` (m + 1,) = ``[b, kW · yw]`` (``b = K_uf yw`` (m,), ``yw``
    (w,) the window's targets). ``scratch`` (m,). Returns False on a zero pivot."""
    rbf_column(x, Xw, inv_ls, signal_var, kW)
    w, m = kW.shape[0], L.shape[0]
    b_new = 0.0
    for i in range(w):
        if not valid[i]:
            kW[i] = 0.0
        v[i] = kW[i]
        b_new += kW[i] * yw[i]
    for r in range(m):
        b_out[r] = b[r]
    b_out[m] = b_new
    if m and not trsv_lower_t(L, l_row, scratch):
        return False
    for r in range(m):  # row by row: K_uf is C-ordered
        t = scratch[r]
        for i in range(w):
            v[i] -= t * Kuf[r, i]
    s = 1.0 / math.sqrt(cond)
    for i in range(w):
        v[i] *= s
    return True


@numba.njit("boolean(f8[:, :], f8[:, :], f8[:], f8, f8[:, :], f8[:], f8, f8[:, :], f8[:, :], "
            "f8[:])", **_JIT)
def appended_factors(L, LM, l_row, kjj, Kuf, v, noise_var, L_out, LM_out,
                     scratch):  # pragma: no cover - compiled
    """The factors ``L`` and ``L_M`` (m, m) with the new active point's row and column
    (the insertion's second stage), into ``L_out``, ``LM_out`` (m + 1, m + 1):
    ``L``'s new row ``[l_row, √(kjj − |l_row|²)]``; ``L_M``'s ``[r, √(|v|² + s² − |r|²)]`` with
    ``r = L_M⁻¹ L⁻¹ K_uf v`` (``K_uf`` (m, w), ``v`` (w,) from :func:`insertion_row`: ``M`` gains
    the column ``[L⁻¹ K_uf v; |v|² + s²]``). ``scratch`` (m,). Returns False
    if a Schur complement is not positive (the outputs are then undefined)."""
    m, w = L.shape[0], v.shape[0]
    for r in range(m):
        acc = 0.0
        for i in range(w):
            acc += Kuf[r, i] * v[i]
        scratch[r] = acc
    if m and not (trsv_lower(L, scratch, scratch) and trsv_lower(LM, scratch, scratch)):
        return False
    d_lm = noise_var
    for i in range(w):
        d_lm += v[i] * v[i]
    d_l = kjj
    for r in range(m):
        d_lm -= scratch[r] * scratch[r]
        d_l -= l_row[r] * l_row[r]
    if not (d_lm > 0.0 and d_l > 0.0):
        return False
    for r in range(m):
        for c in range(m):
            L_out[r, c] = L[r, c]
            LM_out[r, c] = LM[r, c]
        L_out[r, m] = LM_out[r, m] = 0.0
        L_out[m, r] = l_row[r]
        LM_out[m, r] = scratch[r]
    L_out[m, m] = math.sqrt(d_l)
    LM_out[m, m] = math.sqrt(d_lm)
    return True


@numba.njit("boolean(f8[:, :], f8[:, :], i8[:], f8[:], f8, f8[:, :], f8[:, :], f8[:, :], f8[:])",
            **_JIT)
def refactor_columns(Xa, Xw, cols, inv_ls, signal_var, L, Kbuf, M, scratch):  # pragma: no cover
    """A refactorisation's share of the window columns ``cols``: for each window point c,
    ``Kbuf[:m, c] = k(Xa, Xw[c])`` and ``M += v vᵀ`` with ``v = L⁻¹ Kbuf[:m, c]`` (``Xa``
    (m, d) the active inputs, ``L`` (m, m) the factor of their kernel matrix, ``M`` (m, m)
    accumulated in full). ``scratch`` (m,). Returns False on a zero pivot."""
    m = Xa.shape[0]
    for c in cols:
        rbf_column(Xw[c], Xa, inv_ls, signal_var, scratch)
        for i in range(m):
            Kbuf[i, c] = scratch[i]
        if not trsv_lower(L, scratch, scratch):
            return False
        for i in range(m):
            vi = scratch[i]
            for j in range(m):
                M[i, j] += vi * scratch[j]
    return True


def _warm_up() -> None:
    """Call every kernel once: a cached kernel's first call still costs 0.1–0.4 ms (the
    dispatcher's set-up), which must not land in a control step."""
    one, vec, mat = np.ones(1), np.ones(1), np.eye(1)
    trsv_lower(mat, one, vec)
    trsv_lower_t(mat, one, vec)
    solve_factored(mat, mat, one, vec)
    chol_rank1_inplace(np.eye(1), np.zeros(1), 1.0)
    chol_delete_into(np.eye(2), 0, np.empty((1, 1)), np.empty(2))
    deleted_lm(np.eye(2), np.eye(2), 0, np.eye(1), np.empty((2, 2)), np.empty((1, 1)), np.empty(2))
    rbf_column(one, mat, one, 1.0, vec)
    periodic_features(one, one, one, np.empty(4))
    valid = np.zeros(1, dtype=np.bool_)
    window_entry(one, 1.0, mat, one, 1.0, one, mat, mat, one, np.zeros((1, 1)), np.zeros((1, 1)),
                 np.zeros(1), valid, 0, False, np.empty(1), np.empty(1), np.empty((1, 1)),
                 np.empty(1))
    insertion_row(one, mat, one, 1.0, np.ones(1, dtype=np.bool_), mat, one, mat, 1.0, one, one,
                  np.empty(1), np.empty(1), np.empty(2), np.empty(1))
    appended_factors(mat, mat, one, 2.0, mat, one, 1.0, np.empty((2, 2)), np.empty((2, 2)),
                     np.empty(1))
    refactor_columns(mat, mat, np.zeros(1, dtype=np.int64), one, 1.0, mat, np.zeros((1, 1)),
                     np.zeros((1, 1)), np.empty(1))


_warm_up()
