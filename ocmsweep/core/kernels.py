"""Compiled step loops of the fixed-step engine (numba).

:func:`fixed_strang_steps` runs the whole step loop of
:func:`ocmsweep.core.fixed_step.integrate_fixed` for any :class:`~ocmsweep.core.loop.LoopSystem`
it covers (:func:`kernel_supports`) — the Strang splitting into the exact gain flow (Eqs. 6-7
/ 47 with the states frozen: ``K += h φ1(h nu σ M) (c + nu M K φ) (Γφ)^T``) and a classical
RK4 step of the states with frozen gains (the Horner form of the same step for the linear
loop), with delay history, input limits (Eq. 33), commands and divergence stops — for every
member of a batch, the members being the innermost (SIMD) loop.  A batch of one member (the
flutter-suppression loop, 191 states) multiplies through the nonzero runs of its matrices
(:func:`column_segments`, :func:`segment_matvec`: ``[A_s; K_lqr; V] z`` in one pass, the
observer's output injection ``U (V z)`` of rank n_y added from its ``V z`` rows, ``φ_0``
gathered, a diagonal Γ elementwise): 3.5k multiply-adds per stage instead of a dense 191² (36k).  It
computes what the numpy steps of :mod:`ocmsweep.core.fixed_step` compute, so the two agree to
rounding (``tests/test_kernels.py``, ``tests/test_flutter_loop.py``); the numpy steps stay the
reference and serve what :func:`kernel_supports` excludes.

Why: a batched numpy step of the two-state loop is ~60 small array operations, each costing
its call overhead rather than its arithmetic (~6 µs per member and step); compiled, it is
0.1-0.2 µs (``make bench``: ``transient_1000_vs_issue_time``).  numba caches the machine code
(the first call after an install or a change compiles, seconds).
"""

from __future__ import annotations

import logging

import numpy as np

from .jit import cache_dir, njit

__all__ = ["kernel_supports", "fixed_strang_steps", "column_segments", "segment_matvec",
           "kernels_cached", "warm_up"]

_log = logging.getLogger("ocmsweep")


def kernel_supports(*, has_D: bool) -> bool:
    """Whether :func:`fixed_strang_steps` covers a loop.

    Every loop is covered — any number of inputs (one input: the scalar
    ``B_c^T A_ref^-T P B_c`` of the exact gain flow; more: its eigen-decomposition, as the
    numpy steps do), commands, per-channel bounds and relative chains (Eq. 33), direct
    feed-through into the observer — except direct feed-through into an adapted ``K_y``'s
    regressor ``ε`` (``integrate_fixed`` also needs ``E = None`` and ``Φ_0`` a selection).

    Parameters
    ----------
    has_D : bool
        ``K_y`` adapts on an ``ε`` with direct feed-through (not covered: ``u`` is then an
        algebraic loop, solved by the numpy steps).

    Returns
    -------
    bool

    Examples
    --------
    >>> kernel_supports(has_D=False)
    True
    >>> kernel_supports(has_D=True)
    False
    """
    return not has_D


def fixed_strang_steps(*, z, K, h, n_steps, is_rec, A0, Bp, Bo, Klqr_z, Ce, Phi, G_s, numM,
                       hnumu_half, hnumu_full, use_mu, nulam, V, Vi, BtPz, any_nu, phi_idx,
                       p, adapt_y, obs_applied, use_rk4, n_delay, has_lim, lower, upper,
                       thr2, rec_z, rec_K, rec_udel, alive, div_t, div_norm, last_rec,
                       r_steps=None, r_half=None, Ez=None, Kff=None, chains=(), u_max=None,
                       r_end=None, A0_split=None):
    """Run the fixed-step engine's step loop in compiled code (arrays updated in place).

    Parameters
    ----------
    z : ndarray, shape (b, N)
        Loop states ``[x; x̂; x_ref]`` at t = 0, advanced in place.
    K : ndarray, shape (S, b, m, d)
        Stacked gains (``K_x``; ``K_y`` when ``S = 2``), advanced in place.
    h : float
        Step [s].
    n_steps : int
        Number of steps.
    is_rec : ndarray of bool, shape (n_steps + 1,)
        Steps after which a sample is stored.
    A0, Bp, Bo : ndarray, shapes (b, N, N), (b, N, m), (b, N, m)
        Loop matrix and the input columns to the plant (``u_a``) and observer (``u_o``).
    Klqr_z : ndarray, shape (m, N)
        ``K_lqr`` acting on ``x̂``.
    Ce : ndarray, shape (b, p, N)
        ``ε = Ce z``.
    Phi, G_s : ndarray, shapes (S, b, d, N), (S, b, d, d)
        Regressors ``φ_s = Phi_s z`` and learning rates.
    numM : ndarray, shape (S, b, m, m)
        ``nu_s M``.
    hnumu_half, hnumu_full : ndarray, shape (S, b)
        ``(h/2) nu_s μ`` and ``h nu_s μ`` (one input, ``M = μ``; else unused).
    use_mu : bool
        One input: the gain flow's ``φ1`` is the scalar ``expm1(x)/x``; else it goes through
        the eigen-decomposition ``M = V diag(λ) V^-1``.
    nulam : ndarray, complex, shape (S, b, m)
        ``nu_s λ`` (unused with ``use_mu``).
    V, Vi : ndarray, complex, shape (m, m)
        Eigenvectors of ``M`` and their inverse (unused with ``use_mu``).
    BtPz : ndarray, shape (m, N)
        ``B_c^T P e = BtPz z``.
    any_nu : bool
        Some ``nu_s > 0`` (else the gain flow is the plain ``h c (Γφ)^T``).
    phi_idx : ndarray of int, shape (n_x,)
        The ``K_x`` regressor ``φ_0 = z[phi_idx]`` (``Phi_0`` a selection).
    p : int
        Entries of ``ε`` used by ``K_y``.
    adapt_y, obs_applied, use_rk4 : bool
        ``K_y`` adapts; the observer sees ``u_a``; RK4 (else the Horner step of the
        linear loop).
    n_delay : int
        Delay in steps (0: none).
    has_lim : bool
        Input limits are applied (``lower``/``upper``).
    lower, upper : ndarray, shape (m,)
        Input bounds [units of ``u``].
    thr2 : float
        Squared divergence threshold on ``‖z‖``.
    rec_z, rec_K, rec_udel : ndarray
        Sample stores, shapes (b, k, N), (S, b, k, m, d), (b, k, m) (the last unused
        without delay).
    alive, div_t, div_norm, last_rec : ndarray, shape (b,)
        Per-member status, updated in place.
    r_steps, r_half : ndarray, shapes (n_steps + 1, q), (n_steps, q), optional
        A command ``r`` at the steps ``k h`` and half steps ``k h + h/2`` [units of ``r``]
        (``None``: no command).
    r_end : ndarray, shape (n_steps, q), optional
        The command at the end of each step as seen from inside it (its left limit: a
        switch on the step grid belongs to the next step); default ``r_steps[1:]``.
    Ez, Kff : ndarray, shapes (N, q), (m, q), optional
        Where the command enters the states and the control law (``u += K_ff r``).
    chains : sequence of RelativeChain
        Relative limits applied after the per-channel bounds, in order (Eq. 33).
    u_max : ndarray, shape (b, m), optional
        Updated in place with the largest ``|u|`` (commanded input at the start of every
        RK4 step) of each member while it runs.
    A0_split : tuple of ndarray, optional
        ``(A_s, U, V)``, ``A0[0] = A_s + U V`` (:class:`~ocmsweep.core.loop.LoopSystem`):
        one member's ``A0 z`` as ``A_s z + U (V z)``.

    Returns
    -------
    tuple of int
        ``(steps taken, index of the last sample)``.

    Examples
    --------
    See :func:`ocmsweep.core.simulate.simulate`, which prepares these arrays; the numpy
    implementation of the same steps is the reference in ``tests/test_kernels.py``.
    """
    N, m = z.shape[1], K.shape[2]
    has_cmd = r_steps is not None
    if not has_cmd:
        r_steps, r_half = np.zeros((n_steps + 1, 1)), np.zeros((max(n_steps, 1), 1))
    if r_end is None:
        r_end = r_steps[1:] if n_steps else r_half
    q = r_steps.shape[1]
    has_ez, has_kff = has_cmd and Ez is not None, has_cmd and Kff is not None
    Ez = np.ascontiguousarray(Ez, dtype=float) if has_ez else np.zeros((N, q))
    Kff = np.ascontiguousarray(Kff, dtype=float) if has_kff else np.zeros((m, q))
    if u_max is None:
        u_max = np.zeros((z.shape[0], Bp.shape[2]))
    b, d = z.shape[0], K.shape[3]
    # One member: its products through the nonzero runs of the matrices (column_segments):
    # [A_s; K_lqr; Ce] z in one pass per stage (+ U V z), the input columns, B^T P e; a
    # diagonal Γ.
    if b == 1:
        A_s, U_lr, V_lr = A0_split if A0_split is not None else (
            A0[0], np.zeros((N, 0)), np.zeros((0, N)))
        W = np.vstack([A_s, Klqr_z, Ce[0][:p] if adapt_y else np.zeros((0, N)), V_lr])
        segs = (column_segments(W), column_segments(Bp[0] + Bo[0]), column_segments(Bp[0]),
                column_segments(Bo[0]), column_segments(BtPz), column_segments(U_lr))
        n_lr = V_lr.shape[0]
        gdiag = all(np.array_equal(G_s[s, 0], np.diag(np.diag(G_s[s, 0])))
                    for s in range(G_s.shape[0]))
        gd = np.ascontiguousarray([np.diag(G_s[s, 0]) for s in range(G_s.shape[0])],
                                  dtype=float).reshape(G_s.shape[0], d)
    else:
        segs, n_lr = (column_segments(np.zeros((0, 0))),) * 6, 0
        gdiag, gd = False, np.zeros((K.shape[0], d))
    if not _steps.signatures and not kernels_cached():
        _log.warning("ocmsweep: compiling the simulation kernels once (about a minute; "
                     "cached in %s)", cache_dir() or "memory only: no writable cache")
    return _steps(z, K, float(h), int(n_steps), is_rec, A0, Bp, Bo, Klqr_z, Ce, Phi, G_s,
                  numM, hnumu_half, hnumu_full, bool(use_mu), nulam, V, Vi, BtPz,
                  bool(any_nu), np.ascontiguousarray(phi_idx, dtype=np.int64), int(p), bool(adapt_y), bool(obs_applied),
                  bool(use_rk4), int(n_delay), bool(has_lim), lower, upper, float(thr2),
                  rec_z, rec_K, rec_udel, alive, div_t, div_norm, last_rec,
                  np.ascontiguousarray(r_steps, dtype=float),
                  np.ascontiguousarray(r_half, dtype=float),
                  np.ascontiguousarray(r_end, dtype=float), Ez, Kff, has_ez, has_kff,
                  *_flat_chains(chains), u_max, segs, int(n_lr), bool(gdiag), gd)


def kernels_cached() -> bool:
    """Whether numba's on-disk cache holds the compiled step loop (no compile on first use).

    Returns
    -------
    bool
        An index of :func:`fixed_strang_steps`' compiled loop for this source and Python is
        in :func:`ocmsweep.core.jit.cache_dir` (numba still checks it when loading).

    Examples
    --------
    >>> isinstance(kernels_cached(), bool)
    True
    """
    import inspect
    import os
    import sys
    where = getattr(getattr(_steps, "_cache", None), "cache_path", None)   # numba's choice
    if not where or not os.path.isdir(where):
        return False
    line = inspect.getsourcelines(_steps.py_func)[1]
    index = f"kernels._steps-{line}.py{sys.version_info[0]}{sys.version_info[1]}.nbi"
    return os.path.isfile(os.path.join(where, index))


def warm_up() -> None:
    """Compile the step loop into the on-disk cache now (``make install`` calls it), so that
    the first simulation does not spend a minute compiling.

    Examples
    --------
    >>> warm_up()                                              # doctest: +SKIP
    """
    from .ocm import design_ocm
    from .simulate import simulate
    from ..models.linear_model import LinearModel
    m = LinearModel.from_matrices([[1.0]], [[-3.0]], [[1.0]])
    one = np.eye(1)
    d = design_ocm(m, Q_lqr=one, R_lqr=one, Q_est=one, R_est=one, Q_lyap=one)
    simulate(d, m, x0=[1.0], gamma_x=1.0, nu_x=np.array([0.1, 0.5]), t_final=0.01,
             method="rk4")


def column_segments(A, *, max_gap: int = 8, min_diagonal: int = 4, min_row: int = 8):
    """The nonzeros of a matrix as runs: dense rows, columns and diagonals.

    ``A @ x`` is then, over the column runs, ``out[r0:r0 + n] += vals[p:p + n] * x[col]``
    (contiguous, vectorisable updates that skip the zero blocks; gaps of at most ``max_gap``
    zeros inside a column are kept in their run); over the diagonal runs
    ``out[r0:r0 + n] += dvals[p:p + n] * x[c0:c0 + n]`` (entries that would otherwise be
    column runs of one or two, such as an identity block or a chain of first-order lags, and
    lie on one diagonal, at least ``min_diagonal`` in a row); and over the row spans
    ``out[r] += rvals[p:p + n] · x[c0:c0 + n]`` (rows of at least ``min_row`` nonzeros,
    filling at least a quarter of their span, e.g. a gain row ``K z``: one dot product rather
    than a short column run in every column they cross).  On the flutter loop's
    ``[A_s; K_lqr; V]`` (199 × 191) that is 43 row spans, 11 column runs and 18 diagonal runs
    instead of 670 column runs (``tests/test_kernels.py`` checks the product).

    Parameters
    ----------
    A : ndarray, shape (r, c)
    max_gap : int
        Longest run of zeros kept inside a column run.
    min_diagonal : int
        Fewest consecutive entries of a diagonal run.
    min_row : int
        Fewest nonzeros of a row span.

    Returns
    -------
    tuple of ndarray
        ``(col, row0, length, ptr, vals, dcol0, drow0, dlength, dptr, dvals, rrow, rcol0,
        rlength, rptr, rvals)``: per column run its column, first row, length and offset into
        ``vals`` (``ptr``, one more entry than runs); per diagonal run its first column, first
        row, length and offset into ``dvals``; per row span its row, first column, length and
        offset into ``rvals``.

    Examples
    --------
    >>> seg = column_segments(np.array([[1.0, 0], [2, 0], [0, 0], [0, 3]]))
    >>> col, row0, n, ptr, vals = seg[:5]
    >>> col.tolist(), row0.tolist(), n.tolist(), vals.tolist()
    ([0, 1], [0, 3], [2, 1], [1.0, 2.0, 3.0])
    >>> seg = column_segments(np.eye(5, 6, k=1))       # one diagonal run, no column runs
    >>> seg[0].size, seg[5].tolist(), seg[6].tolist(), seg[7].tolist()
    (0, [1], [0], [5])
    >>> seg = column_segments(np.ones((2, 9)))         # two row spans
    >>> seg[0].size, seg[10].tolist(), seg[12].tolist()
    (0, [0, 1], [9, 9])
    """
    A = np.asarray(A, dtype=float)
    rrow, rcol0, rlength, rvals = [], [], [], []
    for r in range(A.shape[0]):
        cols = np.flatnonzero(A[r])
        if cols.size >= min_row and 4 * cols.size >= cols[-1] - cols[0] + 1:
            rrow.append(r)
            rcol0.append(int(cols[0]))
            rlength.append(int(cols[-1] - cols[0] + 1))
            rvals.append(A[r, cols[0]:cols[-1] + 1])
    A = A.copy()
    A[rrow] = 0.0
    short = np.zeros(A.shape, dtype=bool)
    for k, r0, n in zip(*_column_runs(A, max_gap)[:3]):
        if n <= 2:
            short[r0:r0 + n, k] = A[r0:r0 + n, k] != 0
    taken = np.zeros(A.shape, dtype=bool)
    dcol0, drow0, dlength, dvals = [], [], [], []
    for o in range(-A.shape[0] + 1, A.shape[1]):
        on = np.diagonal(short, offset=o)
        if on.sum() < min_diagonal:
            continue
        edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(np.int8), [0]])))
        for a, b in zip(edges[::2], edges[1::2]):
            if b - a >= min_diagonal:
                r0, c0 = a - min(o, 0), a + max(o, 0)
                t = np.arange(b - a)
                taken[r0 + t, c0 + t] = True
                dcol0.append(c0)
                drow0.append(r0)
                dlength.append(b - a)
                dvals.append(A[r0 + t, c0 + t])
    col, row0, length, vals = _column_runs(np.where(taken, 0.0, A), max_gap)
    i64 = np.int64

    def flat(parts):
        return np.concatenate(parts) if parts else np.zeros(0)

    return (np.array(col, dtype=i64), np.array(row0, dtype=i64),
            np.array(length, dtype=i64), np.cumsum([0] + length).astype(i64), flat(vals),
            np.array(dcol0, dtype=i64), np.array(drow0, dtype=i64),
            np.array(dlength, dtype=i64), np.cumsum([0] + dlength).astype(i64), flat(dvals),
            np.array(rrow, dtype=i64), np.array(rcol0, dtype=i64),
            np.array(rlength, dtype=i64), np.cumsum([0] + rlength).astype(i64), flat(rvals))


def _column_runs(A, max_gap):
    """Per column, the runs of nonzero rows (gaps ≤ ``max_gap`` inside a run)."""
    col, row0, length, vals = [], [], [], []
    for k in range(A.shape[1]):
        rows = np.flatnonzero(A[:, k])
        if not rows.size:
            continue
        cut = np.flatnonzero(np.diff(rows) > max_gap + 1) + 1
        for run in np.split(rows, cut):
            col.append(k)
            row0.append(int(run[0]))
            length.append(int(run[-1] - run[0] + 1))
            vals.append(A[run[0]:run[-1] + 1, k])
    return col, row0, length, vals


def _flat_chains(chains):
    """Relative-limit chains as flat arrays: channels, steps, pointers, difference flags."""
    ptr = np.cumsum([0] + [len(ch.channels) for ch in chains]).astype(np.int64)
    idx = np.array([i for ch in chains for i in ch.channels] or [0], dtype=np.int64)
    step = np.array([v for ch in chains for v in ch.max_step] or [0.0], dtype=float)
    diff = np.array([ch.mode == "difference" for ch in chains] or [False])
    return idx, step, ptr, diff


_jit = njit(fastmath=False, error_model="numpy")      # cached where writable (core.jit)


@_jit
def _steps(z, K, h, n_steps, is_rec, A0, Bp, Bo, Klqr_z, Ce, Phi, G_s, numM, hnumu_half,
           hnumu_full, use_mu, nulam, V, Vi, BtPz, any_nu, phi_idx, p, adapt_y, obs_applied,
           use_rk4, n_delay, has_lim, lower, upper, thr2, rec_z, rec_K, rec_udel, alive,
           div_t, div_norm, last_rec, r_steps, r_half, r_end, Ez, Kff, has_ez, has_kff, chain_idx,
           chain_step, chain_ptr, chain_diff, u_max, segs, n_lr, gdiag, gd):
    # Member-last copies: every innermost loop runs over the members, which are independent
    # (SIMD lanes); per member the operations and their order are those of the numpy steps.
    b, N = z.shape
    S, m, d = K.shape[0], K.shape[2], K.shape[3]
    zT = np.empty((N, b))
    KT = np.empty((S, m, d, b))
    A0T = np.empty((N, N, b))
    BpT = np.empty((N, m, b))
    BoT = np.empty((N, m, b))
    CeT = np.empty((max(p, 1), N, b))
    PhiT = np.empty((S, d, N, b))
    GT = np.empty((S, d, d, b))
    nMT = np.empty((S, m, m, b))
    nlT = np.empty((S, m, b), dtype=np.complex128)
    for i in range(b):
        for k in range(N):
            zT[k, i] = z[i, k]
            for c in range(N):
                A0T[k, c, i] = A0[i, k, c]
            for c in range(m):
                BpT[k, c, i] = Bp[i, k, c]
                BoT[k, c, i] = Bo[i, k, c]
        for r in range(p):
            for k in range(N):
                CeT[r, k, i] = Ce[i, r, k]
        for s in range(S):
            for c in range(m):
                nlT[s, c, i] = nulam[s, i, c]
                for r in range(d):
                    KT[s, c, r, i] = K[s, i, c, r]
                for c2 in range(m):
                    nMT[s, c, c2, i] = numM[s, i, c, c2]
            for r in range(d):
                for k in range(N):
                    PhiT[s, r, k, i] = Phi[s, i, r, k]
                for c in range(d):
                    GT[s, r, c, i] = G_s[s, i, r, c]
    # One member (a single large loop): its products go through the nonzero runs of the
    # matrices (``segs``) instead of loops over a batch of one.
    one = 1 if b == 1 else 0
    PhiC = np.empty((S, d * one, N))
    GC = np.empty((S, d * one, d))
    if one:
        for s in range(S):
            PhiC[s] = Phi[s, 0]
            GC[s] = G_s[s, 0]
    acc = np.empty((7, max(N + m + p + n_lr, d) * one))
    hist = np.zeros((max(n_delay, 1), 4, m, b))
    ks = np.empty((4, N, b))
    us = np.empty((4, m, b))
    zs = np.empty((N, b))
    u = np.empty((m, b))
    ua = np.empty((m, b))
    uo = np.empty((m, b))
    e = np.empty((max(p, 1), b))
    tmp = np.empty((6, b))
    phi = np.empty((S, d, b))
    g = np.empty((S, d, b))
    c0 = np.empty((S, m, b))
    ph = np.empty((S, b))
    fac = np.empty((S, m, b), dtype=np.complex128)
    r0 = np.empty((m, b))
    kp = np.empty((m, b))
    q = np.empty(m, dtype=np.complex128)
    nl = 0 if use_rk4 else 1                    # the Horner step's work arrays only for it
    T = np.empty((N * nl, N, b))
    G = np.empty((m * nl, N, b))
    v = np.empty((N * nl, b))
    w = np.empty((N * nl, b))
    j = 0
    _record(zT, KT, hist, n_delay, 0, 0, rec_z, rec_K, rec_udel, alive, last_rec)
    _advance(zT, KT, 0.5, h, PhiT, GT, nMT, hnumu_half, use_mu, nlT, V, Vi, BtPz, any_nu,
             False, phi, g, c0, ph, fac, r0, kp, q, tmp, one, PhiC, GC, acc,
             phi_idx, segs[4], gdiag, gd)
    steps_done = n_steps
    for step in range(n_steps):
        slot = step % n_delay if n_delay else 0
        if use_rk4:
            _rk4(zT, KT, h, A0T, BpT, BoT, Klqr_z, CeT, phi_idx, p, adapt_y, obs_applied,
                 n_delay, hist, slot, has_lim, lower, upper, ks, us, zs, u, ua, uo, e, tmp,
                 r_steps[step], r_half[step], r_end[step], Ez, Kff, has_ez, has_kff,
                 chain_idx, chain_step, chain_ptr, chain_diff, one, segs, n_lr, acc)
            for c in range(m):                  # |u| at every step (stage 1)
                for i in range(b):
                    av = abs(us[0, c, i])
                    if alive[i] and av > u_max[i, c]:
                        u_max[i, c] = av
        else:
            _linear(zT, KT, h, A0T, BpT, BoT, Klqr_z, PhiT, T, G, v, w)
        over = False
        if one:
            tmp[0, 0] = _dot(zT[:, 0], zT[:, 0], None)
        else:
            for i in range(b):
                tmp[0, i] = 0.0
            for k in range(N):
                for i in range(b):
                    tmp[0, i] += zT[k, i] * zT[k, i]
        for i in range(b):
            qn = tmp[0, i]
            if not qn <= thr2:
                over = True
                if alive[i]:                     # newly diverged: stopped, zeroed
                    div_t[i] = (step + 1) * h
                    div_norm[i] = np.sqrt(qn)
                    alive[i] = False
                    for k in range(N):
                        zT[k, i] = 0.0
                    for s in range(S):
                        for c in range(m):
                            for r in range(d):
                                KT[s, c, r, i] = 0.0
        if over:
            n_alive = 0
            for i in range(b):
                if alive[i]:
                    n_alive += 1
            if n_alive == 0:
                steps_done = step + 1
                break
        last = step + 1 == n_steps
        if is_rec[step + 1]:
            _advance(zT, KT, 0.5, h, PhiT, GT, nMT, hnumu_half, use_mu, nlT, V, Vi, BtPz,
                     any_nu, False, phi, g, c0, ph, fac, r0, kp, q, tmp, one, PhiC, GC, acc,
             phi_idx, segs[4], gdiag, gd)
            j += 1
            _record(zT, KT, hist, n_delay, j, step + 1, rec_z, rec_K, rec_udel, alive,
                    last_rec)
            if not last:
                _advance(zT, KT, 0.5, h, PhiT, GT, nMT, hnumu_half, use_mu, nlT, V, Vi, BtPz,
                         any_nu, True, phi, g, c0, ph, fac, r0, kp, q, tmp, one, PhiC, GC,
                         acc, phi_idx, segs[4], gdiag, gd)
        else:
            _advance(zT, KT, 1.0, h, PhiT, GT, nMT, hnumu_full, use_mu, nlT, V, Vi, BtPz,
                     any_nu, False, phi, g, c0, ph, fac, r0, kp, q, tmp, one, PhiC, GC, acc,
             phi_idx, segs[4], gdiag, gd)
    for i in range(b):
        for k in range(N):
            z[i, k] = zT[k, i]
        for s in range(S):
            for c in range(m):
                for r in range(d):
                    K[s, i, c, r] = KT[s, c, r, i]
    return steps_done, j


@_jit
def _record(zT, KT, hist, n_delay, j, step, rec_z, rec_K, rec_udel, alive, last_rec):
    N, b = zT.shape
    S, m, d = KT.shape[0], KT.shape[1], KT.shape[2]
    for i in range(b):
        for k in range(N):
            rec_z[i, j, k] = zT[k, i]
        for s in range(S):
            for c in range(m):
                for r in range(d):
                    rec_K[s, i, j, c, r] = KT[s, c, r, i]
        if n_delay:
            for c in range(m):
                rec_udel[i, j, c] = hist[step % n_delay, 0, c, i]
        if alive[i]:
            last_rec[i] = j


@_jit
def _advance(zT, KT, frac, h, PhiT, GT, nMT, hnumu, use_mu, nlT, V, Vi, BtPz, any_nu, reuse,
             phi, g, c0, ph, fac, r0, kp, q, tmp, one, PhiC, GC, acc, phi_idx, bt_seg, gdiag,
             gd):
    """Exact gain flow over ``frac·h`` with the states frozen (the numpy gain flow of :mod:`ocmsweep.core.fixed_step`).

    ``reuse``: the states have not changed since the last call with the same ``frac``
    (the second half step around a stored sample), so ``φ``, ``Γφ``, ``B^T P e`` and the
    ``φ1`` factors kept in ``phi, g, c0, ph, fac`` are the values a recomputation would give.
    One member (``one``): ``φ_0 = z[phi_idx]``, ``B^T P e`` through ``bt_seg`` and, with
    ``gdiag``, ``Γφ`` elementwise with the diagonals ``gd``.
    """
    N, b = zT.shape
    S, m, d = KT.shape[0], KT.shape[1], KT.shape[2]
    hh = frac * h
    for s in range(S):
        if not reuse and one:
            z1, av = acc[4, :N], acc[5, :d]
            for k in range(N):
                z1[k] = zT[k, 0]
            if s == 0:
                for r in range(d):
                    av[r] = 0.0
                for r in range(phi_idx.shape[0]):
                    av[r] = z1[phi_idx[r]]
            else:
                np.dot(PhiC[s], z1, av)
            for r in range(d):
                phi[s, r, 0] = av[r]
            if gdiag:
                for r in range(d):
                    g[s, r, 0] = gd[s, r] * av[r]
            else:
                np.dot(GC[s], av, acc[0, :d])
                for r in range(d):
                    g[s, r, 0] = acc[0, r]
        elif not reuse:
            for r in range(d):
                for i in range(b):
                    phi[s, r, i] = 0.0
                for k in range(N):
                    for i in range(b):
                        phi[s, r, i] += PhiT[s, r, k, i] * zT[k, i]
            for r in range(d):
                for i in range(b):
                    g[s, r, i] = 0.0
                for c in range(d):
                    for i in range(b):
                        g[s, r, i] += GT[s, r, c, i] * phi[s, c, i]
        if not reuse:
            if one:
                segment_matvec(bt_seg, acc[4, :N], acc[0, :m], False)
                for c in range(m):
                    c0[s, c, 0] = acc[0, c]
            else:
                for c in range(m):
                    for i in range(b):
                        c0[s, c, i] = 0.0
                    for k in range(N):
                        a = BtPz[c, k]
                        for i in range(b):
                            c0[s, c, i] += a * zT[k, i]
            if any_nu:
                for i in range(b):
                    tmp[0, i] = 0.0
                for r in range(d):
                    for i in range(b):
                        tmp[0, i] += phi[s, r, i] * g[s, r, i]
                if use_mu:
                    for i in range(b):
                        X = tmp[0, i]
                        X *= hnumu[s, i]
                        X -= 1e-300
                        f = np.expm1(X)
                        f /= X
                        f *= hh
                        ph[s, i] = f
                else:
                    for c in range(m):
                        for i in range(b):
                            fac[s, c, i] = _cexpm1_div(tmp[0, i] * (hh * nlT[s, c, i]) - 1e-300)
        for c in range(m):
            for i in range(b):
                r0[c, i] = c0[s, c, i]
        if any_nu:
            for c in range(m):
                if one:
                    kp[c, 0] = _dot(KT[s, c, :, 0], phi[s, :, 0], None)
                    continue
                for i in range(b):
                    kp[c, i] = 0.0
                for r in range(d):
                    for i in range(b):
                        kp[c, i] += KT[s, c, r, i] * phi[s, r, i]
            for c in range(m):
                for i in range(b):
                    tmp[1, i] = 0.0
                for c2 in range(m):
                    for i in range(b):
                        tmp[1, i] += nMT[s, c, c2, i] * kp[c2, i]
                for i in range(b):
                    r0[c, i] = tmp[1, i] + r0[c, i]
            if use_mu:
                for i in range(b):
                    r0[0, i] *= ph[s, i]
            else:
                for i in range(b):
                    for c in range(m):
                        a = 0j
                        for c2 in range(m):
                            a += Vi[c, c2] * r0[c2, i]
                        q[c] = a * fac[s, c, i]
                    for c in range(m):
                        a = 0j
                        for c2 in range(m):
                            a += V[c, c2] * q[c2]
                        r0[c, i] = a.real * hh
        else:
            for c in range(m):
                for i in range(b):
                    r0[c, i] = hh * r0[c, i]
        for c in range(m):
            for r in range(d):
                for i in range(b):
                    KT[s, c, r, i] += r0[c, i] * g[s, r, i]


@_jit
def _rk4(zT, KT, h, A0T, BpT, BoT, Klqr_z, CeT, phi_idx, p, adapt_y, obs_applied, n_delay,
         hist, slot, has_lim, lower, upper, ks, us, zs, u, ua, uo, e, tmp, r0, rm, r1, Ez, Kff,
         has_ez, has_kff, chain_idx, chain_step, chain_ptr, chain_diff, one, segs, n_lr,
         acc):
    """One RK4 step of every member with frozen gains (the numpy RK4 step of :mod:`ocmsweep.core.fixed_step`), in place; the command
    is ``r0`` at the start, ``rm`` in the middle and ``r1`` at the end of the step."""
    N, b = zT.shape
    m = KT.shape[1]
    q = r0.shape[0]
    same = (not has_lim) or obs_applied
    for st in range(4):
        rr = r0 if st == 0 else (r1 if st == 3 else rm)
        for k in range(N):
            if st == 0:
                for i in range(b):
                    zs[k, i] = zT[k, i]
            elif st == 3:
                for i in range(b):
                    zs[k, i] = zT[k, i] + h * ks[2, k, i]
            else:
                for i in range(b):
                    zs[k, i] = zT[k, i] + (0.5 * h) * ks[st - 1, k, i]
        wz = acc[0, :N + m + p + n_lr]
        if one:                                     # [A_s; K_lqr; Ce; V] zs (one member)
            z1 = acc[4, :N]
            for k in range(N):
                z1[k] = zs[k, 0]
            segment_matvec(segs[0], z1, wz, False)
            if n_lr:                                # + U (V z)
                segment_matvec(segs[5], wz[N + m + p:], wz, True)
        if adapt_y:
            for r in range(p):
                for i in range(b):
                    e[r, i] = wz[N + m + r] if one else 0.0
                if not one:
                    for k in range(N):
                        for i in range(b):
                            e[r, i] += CeT[r, k, i] * zs[k, i]
        for c in range(m):
            for i in range(b):
                tmp[0, i] = wz[N + c] if one else 0.0         # base
                tmp[1, i] = 0.0                               # K_x x̂
            if not one:
                for k in range(N):
                    a = Klqr_z[c, k]
                    for i in range(b):
                        tmp[0, i] += a * zs[k, i]
            if one:
                tmp[1, 0] = _dot(KT[0, c, :phi_idx.shape[0], 0], acc[4, :N], phi_idx)
            else:
                for k in range(phi_idx.shape[0]):
                    ik = phi_idx[k]
                    for i in range(b):
                        tmp[1, i] += KT[0, c, k, i] * zs[ik, i]
            for i in range(b):
                tmp[0, i] += tmp[1, i]
            if has_kff:
                ff = 0.0
                for j in range(q):
                    ff += rr[j] * Kff[c, j]
                for i in range(b):
                    tmp[0, i] += ff
            if adapt_y:
                for i in range(b):
                    tmp[2, i] = 0.0
                for r in range(p):
                    for i in range(b):
                        tmp[2, i] += KT[1, c, r, i] * e[r, i]
                for i in range(b):
                    u[c, i] = tmp[0, i] + tmp[2, i]
            else:
                for i in range(b):
                    u[c, i] = tmp[0, i]
            for i in range(b):
                if n_delay:
                    ud = hist[slot, st, c, i]
                    ua[c, i] = min(max(ud, lower[c]), upper[c]) if has_lim else ud
                    uo[c, i] = ua[c, i] if obs_applied else ud
                else:
                    ua[c, i] = min(max(u[c, i], lower[c]), upper[c]) if has_lim else u[c, i]
                    uo[c, i] = ua[c, i] if obs_applied else u[c, i]
                us[st, c, i] = u[c, i]
        if chain_ptr.shape[0] > 1:                  # relative limits after the clip (Eq. 33)
            for i in range(b):
                _chains(ua[:, i], chain_idx, chain_step, chain_ptr, chain_diff)
                if obs_applied:
                    for c in range(m):
                        uo[c, i] = ua[c, i]
        if one:                                     # the input columns (one member)
            a4, a5 = acc[1, :N], acc[2, :N]
            u1, o1 = acc[3, :m], acc[5, :m]
            for c in range(m):
                u1[c] = ua[c, 0]
                o1[c] = uo[c, 0]
            if same:
                segment_matvec(segs[1], u1, a4, False)
                for r in range(N):
                    ks[st, r, 0] = wz[r] + a4[r]
            else:
                segment_matvec(segs[2], u1, a4, False)
                segment_matvec(segs[3], o1, a5, False)
                for r in range(N):
                    ks[st, r, 0] = (wz[r] + a4[r]) + a5[r]
            if has_ez:
                for r in range(N):
                    ez = 0.0
                    for j in range(q):
                        ez += rr[j] * Ez[r, j]
                    ks[st, r, 0] += ez
            continue
        for r in range(N):
            for i in range(b):
                tmp[3, i] = 0.0
            for k in range(N):
                for i in range(b):
                    tmp[3, i] += A0T[r, k, i] * zs[k, i]
            for i in range(b):
                tmp[4, i] = 0.0
                tmp[5, i] = 0.0
            if same:
                for c in range(m):
                    for i in range(b):
                        tmp[4, i] += (BpT[r, c, i] + BoT[r, c, i]) * ua[c, i]
                for i in range(b):
                    ks[st, r, i] = tmp[3, i] + tmp[4, i]
            else:
                for c in range(m):
                    for i in range(b):
                        tmp[4, i] += BpT[r, c, i] * ua[c, i]
                        tmp[5, i] += BoT[r, c, i] * uo[c, i]
                for i in range(b):
                    ks[st, r, i] = (tmp[3, i] + tmp[4, i]) + tmp[5, i]
            if has_ez:
                ez = 0.0
                for j in range(q):
                    ez += rr[j] * Ez[r, j]
                for i in range(b):
                    ks[st, r, i] += ez
    if n_delay:
        for st in range(4):
            for c in range(m):
                for i in range(b):
                    hist[slot, st, c, i] = us[st, c, i]
    cc = h / 6.0
    for k in range(N):
        for i in range(b):
            zT[k, i] += ((ks[0, k, i] + ks[3, k, i]) + 2.0 * (ks[1, k, i] + ks[2, k, i])) * cc


@_jit
def _linear(zT, KT, h, A0T, BpT, BoT, Klqr_z, PhiT, T, G, v, w):
    """The Horner step ``z ← Σ_{k≤4} (A_z h)^k / k! z`` of the linear loop
    (the numpy Horner step of :mod:`ocmsweep.core.fixed_step`), every member."""
    N, b = zT.shape
    S, m, d = KT.shape[0], KT.shape[1], KT.shape[2]
    for c in range(m):
        for k in range(N):
            for i in range(b):
                G[c, k, i] = Klqr_z[c, k]
            for s in range(S):
                for r in range(d):
                    for i in range(b):
                        G[c, k, i] += KT[s, c, r, i] * PhiT[s, r, k, i]
    for r in range(N):
        for k in range(N):
            for i in range(b):
                T[r, k, i] = 0.0
            for c in range(m):
                for i in range(b):
                    T[r, k, i] += h * (BpT[r, c, i] + BoT[r, c, i]) * G[c, k, i]
            for i in range(b):
                T[r, k, i] = T[r, k, i] + h * A0T[r, k, i]
    for k in range(N):
        for i in range(b):
            w[k, i] = zT[k, i]
    for cf in (0.25, 1.0 / 3.0, 0.5, 1.0):
        for r in range(N):
            for i in range(b):
                v[r, i] = 0.0
            for k in range(N):
                for i in range(b):
                    v[r, i] += T[r, k, i] * w[k, i]
        if cf != 1.0:
            for r in range(N):
                for i in range(b):
                    w[r, i] = v[r, i] * cf + zT[r, i]
    for k in range(N):
        for i in range(b):
            zT[k, i] += v[k, i]


@_jit
def _cexpm1_div(X):
    """``expm1(X)/X`` for complex ``X`` with numpy's complex ``expm1`` formula."""
    x, y = X.real, X.imag
    a = np.sin(y / 2.0)
    return complex(np.expm1(x) * np.cos(y) - 2.0 * a * a, np.exp(x) * np.sin(y)) / X


@_jit
def segment_matvec(seg, x, out, add):
    """``out = A x`` (``add``: ``out += A x``) from the runs of :func:`column_segments`.

    Parameters
    ----------
    seg : tuple of ndarray
        :func:`column_segments` of ``A`` (r, c): its column and diagonal runs.
    x : ndarray, shape (c,)
    out : ndarray, shape (r,)
        Written (or added to) in place.
    add : bool

    Examples
    --------
    >>> A = np.array([[1.0, 0.0], [0.0, 2.0]]); out = np.zeros(2)
    >>> segment_matvec(column_segments(A), np.array([3.0, 4.0]), out, False); out
    array([3., 8.])
    """
    col, row0, length, ptr, vals, dcol0, drow0, dlength, dptr, dvals = seg[:10]
    rrow, rcol0, rlength, rptr, rvals = seg[10:]
    if not add:
        for r in range(out.shape[0]):
            out[r] = 0.0
    for j in range(col.shape[0]):
        xk = x[col[j]]
        n = length[j]
        o = out[row0[j]:row0[j] + n]            # views: the update loop vectorises
        v = vals[ptr[j]:ptr[j] + n]
        for r in range(n):
            o[r] += v[r] * xk
    for j in range(dcol0.shape[0]):
        n = dlength[j]
        o = out[drow0[j]:drow0[j] + n]
        xs = x[dcol0[j]:dcol0[j] + n]
        v = dvals[dptr[j]:dptr[j] + n]
        for r in range(n):
            o[r] += v[r] * xs[r]
    for j in range(rrow.shape[0]):
        n = rlength[j]
        out[rrow[j]] += _dot(rvals[rptr[j]:rptr[j] + n], x[rcol0[j]:rcol0[j] + n], None)


@_jit
def _dot(v, x, idx):
    """``Σ_t v[t] x[t]`` (``x[idx[t]]`` with an index array) in four partial sums:
    independent chains instead of one add waiting on the last (one member)."""
    n = v.shape[0]
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    a3 = 0.0
    n4 = n - n % 4
    if idx is None:
        for t in range(0, n4, 4):
            a0 += v[t] * x[t]
            a1 += v[t + 1] * x[t + 1]
            a2 += v[t + 2] * x[t + 2]
            a3 += v[t + 3] * x[t + 3]
        for t in range(n4, n):
            a0 += v[t] * x[t]
    else:
        for t in range(0, n4, 4):
            a0 += v[t] * x[idx[t]]
            a1 += v[t + 1] * x[idx[t + 1]]
            a2 += v[t + 2] * x[idx[t + 2]]
            a3 += v[t + 3] * x[idx[t + 3]]
        for t in range(n4, n):
            a0 += v[t] * x[idx[t]]
    return (a0 + a1) + (a2 + a3)


@_jit
def _chains(v, chain_idx, chain_step, chain_ptr, chain_diff):
    """The relative chains of :meth:`InputLimits.apply`, in order, on one input ``v`` (m,)."""
    for c in range(chain_ptr.shape[0] - 1):
        a, b = chain_ptr[c], chain_ptr[c + 1]
        for q in range(a + 1, b):
            i = chain_idx[q]
            r = chain_step[q - c - 1]
            if chain_diff[c]:
                v[i] = min(max(v[i], -r), r)
            else:
                prev = v[chain_idx[q - 1]]
                v[i] = prev + min(max(v[i] - prev, -r), r)
