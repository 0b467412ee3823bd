"""Compiled inner loop of the fixed-step engine (numba).

:func:`fixed_strang_steps` runs the whole step loop of :func:`ocmsweep.core.simulate.simulate`'s
fixed-step engine — the Strang splitting of the OCM loop into the exact gain flow
(Eqs. 6-7 with the states frozen: ``K += h φ1(h nu σ μ) (c + nu M K φ) (Γφ)^T``) and a
classical RK4 step of the states with frozen gains (Eqs. 1-5; the Horner form of the same
step for the linear loop) — for every member of a batch, in compiled code.  It computes what
the numpy implementation in ``simulate.py`` computes, operation by operation in the same
order, so the two agree to rounding (``tests/test_kernels.py`` holds them to 1e-12); the
numpy implementation stays the reference and serves what the kernel does not cover
(:func:`kernel_supports`): direct feed-through, commands and relative-limit chains.

Why: a batched numpy step of the two-state loop is ~60 small array operations, each costing
its call overhead rather than its arithmetic (0.29 ms for 100 members); compiled, the same
step is a few microseconds per member (``make bench``: ``transient_1000_kernel``).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["kernel_supports", "fixed_strang_steps", "flutter_strang_steps"]


def kernel_supports(*, has_D: bool, command, limits, m: int = 1) -> bool:
    """Whether :func:`fixed_strang_steps` covers a loop.

    Parameters
    ----------
    has_D : bool
        Plant or model has direct feed-through (not covered: ``u`` is an algebraic loop).
    command : Command or None
        Reference command (not covered).
    limits : InputLimits or None
        Input limits; covered when they are per-channel bounds only (no relative chains).
    m : int
        Number of inputs (any: one input uses the scalar ``B_c^T A_ref^-T P B_c`` of the
        exact gain flow, more its eigen-decomposition, as the numpy steps do).

    Returns
    -------
    bool

    Examples
    --------
    >>> kernel_supports(has_D=False, command=None, limits=None, m=1)
    True
    >>> kernel_supports(has_D=True, command=None, limits=None, m=1)
    False
    >>> kernel_supports(has_D=False, command=None, limits=None, m=2)
    True
    """
    if has_D or command is not None or m < 1:
        return False
    return limits is None or not limits.chains


def fixed_strang_steps(*, z, K, h, n_steps, is_rec, A0, Bp, Bo, Klqr_z, Ce, Phi, G_s, numM,
                       hnumu_half, hnumu_full, use_mu, nulam, V, Vi, BtPz, any_nu, n_x, ix0,
                       p, adapt_y, obs_applied, use_rk4, n_delay, has_lim, lower, upper,
                       thr2, rec_z, rec_K, rec_udel, alive, div_t, div_norm, last_rec):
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
    n_x, ix0, p : int
        Controller-model states, index of ``x̂`` in ``z``, outputs.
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

    Returns
    -------
    tuple of int
        ``(steps taken, index of the last sample)``.

    Examples
    --------
    See :func:`ocmsweep.core.simulate.simulate`, which prepares these arrays; the numpy
    implementation of the same steps is the reference in ``tests/test_kernels.py``.
    """
    return _steps(z, K, float(h), int(n_steps), is_rec, A0, Bp, Bo, Klqr_z, Ce, Phi, G_s,
                  numM, hnumu_half, hnumu_full, bool(use_mu), nulam, V, Vi, BtPz,
                  bool(any_nu), int(n_x), int(ix0), int(p), bool(adapt_y), bool(obs_applied),
                  bool(use_rk4), int(n_delay), bool(has_lim), lower, upper, float(thr2),
                  rec_z, rec_K, rec_udel, alive, div_t, div_norm, last_rec)


def flutter_strang_steps(*, n_steps, h, FwT, BpT, BoT, G_uT, A_refT, B_ref, g_r, phi_idx,
                         Gam, BtP, Mm, lam, W, Wi, nu_x, n_p, r0, rm, r1, has_lim, lower,
                         upper, chain_idx, chain_step, chain_ptr, chain_diff, rec_slot, zs, Ks):
    """The fixed-step engine of the flutter-suppression loop, compiled (arrays in place).

    The steps of ``ocmsweep.flutter.servo.simulate_adaptive(method="fixed")`` (Eqs. 46-49):
    a gain half step (the exact flow of the masked ``K_x`` law with the states frozen,
    through the eigen-decomposition of ``M = B^T A_ref^-T P B``), a classical RK4 step of
    the loop states ``w`` and the reference model ``x_ref`` with the gains frozen (the
    Eq. (33) limits on the plant input), a gain half step — the numpy implementation in
    ``servo.py`` operation by operation; matrix-vector products run column by column.

    Parameters
    ----------
    n_steps : int
        Number of steps.
    h : float
        Step [s].
    FwT, BpT, BoT, G_uT, A_refT : ndarray
        Transposes (C-contiguous) of the open-loop matrix ``F_w`` (N, N), the plant and
        observer input columns (N, m), the nominal gain ``G_u`` (m, N) and ``A_ref``.
    B_ref, g_r : ndarray, shapes (n_r,), (m,)
        Command columns of the reference model and of the nominal control law.
    phi_idx : ndarray of int, shape (d,)
        Entries of ``w`` forming the regressor ``x̄`` (``Φ`` is a selection).
    Gam : ndarray, shape (d,)
        Diagonal learning rate ``Γ_x``.
    BtP, Mm : ndarray, shapes (m - 1, d), (m - 1, m - 1)
        ``B^T P`` and ``M``.
    lam, W, Wi : ndarray, complex
        Eigenvalues, eigenvectors and their inverse of ``M``.
    nu_x : float
        Modification parameter.
    n_p : int
        Plant states (``w[n_p]`` is the tracking integrator).
    r0, rm, r1 : ndarray, shape (n_steps,)
        ``γ_c`` at the start, middle and end of each step [rad].
    has_lim : bool
        Apply the limits.
    lower, upper : ndarray, shape (m,)
        Per-channel bounds [rad].
    chain_idx, chain_step, chain_ptr, chain_diff : ndarray
        Relative-limit chains flattened: chain ``c`` holds the channels
        ``chain_idx[chain_ptr[c]:chain_ptr[c + 1]]`` and the steps
        ``chain_step[chain_ptr[c] - c : chain_ptr[c + 1] - c - 1]``; ``chain_diff[c]`` is
        1 for a ``"difference"`` chain.
    rec_slot : ndarray of int, shape (n_steps + 1,)
        Sample index after each step (-1: none).
    zs, Ks : ndarray, shapes (k, N + n_r), (k, m - 1, d)
        Sample stores.

    Returns
    -------
    int
        Steps completed; less than ``n_steps`` when the states stopped being finite.

    Examples
    --------
    See :func:`ocmsweep.flutter.servo.simulate_adaptive` (``method="fixed"``), which prepares
    these arrays; ``tests/test_kernels.py`` compares with the numpy implementation.
    """
    return _flutter_steps(int(n_steps), float(h), FwT, BpT, BoT, G_uT, A_refT, B_ref, g_r,
                          phi_idx, Gam, BtP, Mm, lam, W, Wi, float(nu_x), int(n_p), r0, rm,
                          r1, bool(has_lim), lower, upper, chain_idx, chain_step, chain_ptr,
                          chain_diff, rec_slot, zs, Ks)


_jit = numba.njit(cache=True, fastmath=False, error_model="numpy")


@_jit
def _steps(z, K, h, n_steps, is_rec, A0, Bp, Bo, Klqr_z, Ce, Phi, G_s, numM, hnumu_half,
           hnumu_full, use_mu, nulam, V, Vi, BtPz, any_nu, n_x, ix0, p, adapt_y, obs_applied,
           use_rk4, n_delay, has_lim, lower, upper, thr2, rec_z, rec_K, rec_udel, alive,
           div_t, div_norm, last_rec):
    b, N = z.shape
    S, m, d = K.shape[0], K.shape[2], K.shape[3]
    hist = np.zeros((max(n_delay, 1), 4, b, m))
    ks = np.empty((4, N))
    us = np.empty((4, m))
    zs = np.empty(N)
    u = np.empty(m)
    ua = np.empty(m)
    uo = np.empty(m)
    e = np.empty(max(p, 1))
    phi = np.empty(d)
    g = np.empty(d)
    r0 = np.empty(m)
    kp = np.empty(m)
    q = np.empty(m, dtype=np.complex128)
    T = np.empty((N, N))
    v = np.empty(N)
    w = np.empty(N)
    G = np.empty((m, N))
    work = (phi, g, r0, kp, q)
    j = 0
    _record(z, K, hist, n_delay, 0, 0, rec_z, rec_K, rec_udel, alive, last_rec)
    _advance(z, K, 0.5, h, Phi, G_s, numM, hnumu_half, use_mu, nulam, V, Vi, BtPz, any_nu,
             work)
    steps_done = n_steps
    for step in range(n_steps):
        slot = step % n_delay if n_delay else 0
        for i in range(b):
            if use_rk4:
                _rk4_member(i, z, K, h, A0, Bp, Bo, Klqr_z, Ce, n_x, ix0, p, adapt_y,
                            obs_applied, n_delay, hist, slot, has_lim, lower, upper, ks, us,
                            zs, u, ua, uo, e)
            else:
                _linear_member(i, z, K, h, A0, Bp, Bo, Klqr_z, Phi, T, v, w, G)
        over = False
        for i in range(b):
            qn = 0.0
            for k in range(N):
                qn += z[i, k] * z[i, k]
            if not qn <= thr2:
                over = True
                if alive[i]:                     # newly diverged: stopped, zeroed
                    div_t[i] = (step + 1) * h
                    div_norm[i] = np.sqrt(qn)
                    alive[i] = False
                    for k in range(N):
                        z[i, k] = 0.0
                    for s in range(S):
                        for c in range(m):
                            for r in range(d):
                                K[s, i, c, r] = 0.0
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
            _advance(z, K, 0.5, h, Phi, G_s, numM, hnumu_half, use_mu, nulam, V, Vi, BtPz,
                     any_nu, work)
            j += 1
            _record(z, K, hist, n_delay, j, step + 1, rec_z, rec_K, rec_udel, alive, last_rec)
            if not last:
                _advance(z, K, 0.5, h, Phi, G_s, numM, hnumu_half, use_mu, nulam, V, Vi,
                         BtPz, any_nu, work)
        else:
            _advance(z, K, 1.0, h, Phi, G_s, numM, hnumu_full, use_mu, nulam, V, Vi, BtPz,
                     any_nu, work)
    return steps_done, j


@_jit
def _record(z, K, hist, n_delay, j, step, rec_z, rec_K, rec_udel, alive, last_rec):
    b, N = z.shape
    S, m, d = K.shape[0], K.shape[2], K.shape[3]
    for i in range(b):
        for k in range(N):
            rec_z[i, j, k] = z[i, k]
        for s in range(S):
            for c in range(m):
                for r in range(d):
                    rec_K[s, i, j, c, r] = K[s, i, c, r]
        if n_delay:
            for c in range(m):
                rec_udel[i, j, c] = hist[step % n_delay, 0, i, c]
        if alive[i]:
            last_rec[i] = j


@_jit
def _advance(z, K, frac, h, Phi, G_s, numM, hnumu, use_mu, nulam, V, Vi, BtPz, any_nu, work):
    """Exact gain flow over ``frac·h`` with the states frozen (``_GainFlow.advance``)."""
    phi, g, r0, kp, q = work
    b, N = z.shape
    S, m, d = K.shape[0], K.shape[2], K.shape[3]
    hh = frac * h
    for s in range(S):
        for i in range(b):
            for r in range(d):
                a = 0.0
                for k in range(N):
                    a += Phi[s, i, r, k] * z[i, k]
                phi[r] = a
            for r in range(d):
                a = 0.0
                for c in range(d):
                    a += G_s[s, i, r, c] * phi[c]
                g[r] = a
            for c in range(m):
                a = 0.0
                for k in range(N):
                    a += BtPz[c, k] * z[i, k]
                r0[c] = a
            if any_nu:
                X = 0.0
                for r in range(d):
                    X += phi[r] * g[r]
                for c in range(m):
                    a = 0.0
                    for r in range(d):
                        a += K[s, i, c, r] * phi[r]
                    kp[c] = a
                for c in range(m):
                    a = 0.0
                    for c2 in range(m):
                        a += numM[s, i, c, c2] * kp[c2]
                    r0[c] = a + r0[c]
                if use_mu:
                    X *= hnumu[s, i]
                    X -= 1e-300
                    ph = np.expm1(X)
                    ph /= X
                    ph *= hh
                    r0[0] *= ph
                else:
                    for c in range(m):
                        a = 0j
                        for c2 in range(m):
                            a += Vi[c, c2] * r0[c2]
                        Xc = X * (hh * nulam[s, i, c]) - 1e-300
                        q[c] = a * _cexpm1_div(Xc)
                    for c in range(m):
                        a = 0j
                        for c2 in range(m):
                            a += V[c, c2] * q[c2]
                        r0[c] = a.real * hh
            else:
                for c in range(m):
                    r0[c] = hh * r0[c]
            for c in range(m):
                for r in range(d):
                    K[s, i, c, r] += r0[c] * g[r]


@_jit
def _rk4_member(i, z, K, h, A0, Bp, Bo, Klqr_z, Ce, n_x, ix0, p, adapt_y, obs_applied,
                n_delay, hist, slot, has_lim, lower, upper, ks, us, zs, u, ua, uo, e):
    """One RK4 step of member ``i`` with frozen gains (``_Rk4.step``), in place."""
    N = z.shape[1]
    m = K.shape[2]
    same = (not has_lim) or obs_applied
    for k in range(N):
        zs[k] = z[i, k]
    for st in range(4):
        if st == 1 or st == 2:
            for k in range(N):
                zs[k] = z[i, k] + (0.5 * h) * ks[st - 1, k]
        elif st == 3:
            for k in range(N):
                zs[k] = z[i, k] + h * ks[2, k]
        if adapt_y:
            for r in range(p):
                a = 0.0
                for k in range(N):
                    a += Ce[i, r, k] * zs[k]
                e[r] = a
        for c in range(m):
            base = 0.0
            for k in range(N):
                base += Klqr_z[c, k] * zs[k]
            kx = 0.0
            for k in range(n_x):
                kx += K[0, i, c, k] * zs[ix0 + k]
            base += kx
            if adapt_y:
                ky = 0.0
                for r in range(p):
                    ky += K[1, i, c, r] * e[r]
                u[c] = base + ky
            else:
                u[c] = base
            if n_delay:
                ud = hist[slot, st, i, c]
                ua[c] = min(max(ud, lower[c]), upper[c]) if has_lim else ud
                uo[c] = ua[c] if obs_applied else ud
            else:
                ua[c] = min(max(u[c], lower[c]), upper[c]) if has_lim else u[c]
                uo[c] = ua[c] if obs_applied else u[c]
            us[st, c] = u[c]
        for r in range(N):
            a = 0.0
            for k in range(N):
                a += A0[i, r, k] * zs[k]
            bu = 0.0
            if same:
                for c in range(m):
                    bu += (Bp[i, r, c] + Bo[i, r, c]) * ua[c]
                a += bu
            else:
                bo = 0.0
                for c in range(m):
                    bu += Bp[i, r, c] * ua[c]
                    bo += Bo[i, r, c] * uo[c]
                a += bu
                a += bo
            ks[st, r] = a
    if n_delay:
        for st in range(4):
            for c in range(m):
                hist[slot, st, i, c] = us[st, c]
    cc = h / 6.0
    for k in range(N):
        z[i, k] += ((ks[0, k] + ks[3, k]) + 2.0 * (ks[1, k] + ks[2, k])) * cc


@_jit
def _linear_member(i, z, K, h, A0, Bp, Bo, Klqr_z, Phi, T, v, w, G):
    """The Horner step ``z ← Σ_{k≤4} (A_z h)^k / k! z`` of the linear loop
    (``_Rk4.linear_step``), member ``i``."""
    N = z.shape[1]
    S, m, d = K.shape[0], K.shape[2], K.shape[3]
    for c in range(m):
        for k in range(N):
            a = Klqr_z[c, k]
            for s in range(S):
                for r in range(d):
                    a += K[s, i, c, r] * Phi[s, i, r, k]
            G[c, k] = a
    for r in range(N):
        for k in range(N):
            a = 0.0
            for c in range(m):
                a += h * (Bp[i, r, c] + Bo[i, r, c]) * G[c, k]
            T[r, k] = a + h * A0[i, r, k]
    for k in range(N):
        w[k] = z[i, k]
    for cf in (0.25, 1.0 / 3.0, 0.5, 1.0):
        for r in range(N):
            a = 0.0
            for k in range(N):
                a += T[r, k] * w[k]
            v[r] = a
        if cf != 1.0:
            for r in range(N):
                w[r] = v[r] * cf + z[i, r]
    for k in range(N):
        z[i, k] += v[k]


@_jit
def _cexpm1_div(X):
    """``expm1(X)/X`` for complex ``X`` with numpy's complex ``expm1`` formula."""
    x, y = X.real, X.imag
    a = np.sin(y / 2.0)
    return complex(np.expm1(x) * np.cos(y) - 2.0 * a * a, np.exp(x) * np.sin(y)) / X


@_jit
def _matvec_t(AT, x, out):
    """``out = A x`` from ``AT = A^T`` (C order): column by column (vectorisable)."""
    for r in range(out.shape[0]):
        out[r] = 0.0
    for k in range(AT.shape[0]):
        xk = x[k]
        for r in range(AT.shape[1]):
            out[r] += AT[k, r] * xk


@_jit
def _cexpm1_over(X):
    """``expm1(X)/X`` as numpy's ``np.where(|X| > 1e-12, expm1(X)/X, 1 + X/2)``; numpy's
    complex ``expm1`` formula."""
    if abs(X) > 1e-12:
        x, y = X.real, X.imag
        a = np.sin(y / 2.0)
        e = complex(np.expm1(x) * np.cos(y) - 2.0 * a * a, np.exp(x) * np.sin(y))
        return e / X
    return 1.0 + X / 2.0


@_jit
def _flutter_gain(w, xr, K, hh, phi_idx, Gam, BtP, Mm, lam, W, Wi, nu_x, xb, gx):
    d = phi_idx.shape[0]
    mk = K.shape[0]
    for j in range(d):
        xb[j] = w[phi_idx[j]]
        gx[j] = Gam[j] * xb[j]
    sigma = 0.0
    for j in range(d):
        sigma += xb[j] * gx[j]
    kx = np.empty(mk)
    for i in range(mk):
        a = 0.0
        for j in range(d):
            a += K[i, j] * xb[j]
        kx[i] = a
    r0 = np.empty(mk)
    for i in range(mk):
        a = 0.0
        for j in range(d):
            a += BtP[i, j] * (xr[j] - xb[j])
        m = 0.0
        for c in range(mk):
            m += Mm[i, c] * kx[c]
        r0[i] = a + nu_x * m
    q = np.empty(mk, dtype=np.complex128)
    for i in range(mk):
        a = 0j
        for c in range(mk):
            a += Wi[i, c] * r0[c]
        X = hh * nu_x * sigma * lam[i]
        q[i] = _cexpm1_over(X) * a
    for i in range(mk):
        a = 0j
        for c in range(mk):
            a += W[i, c] * q[c]
        v = hh * a.real
        for j in range(d):
            K[i, j] += v * gx[j]


@_jit
def _flutter_limit(u, ua, lower, upper, chain_idx, chain_step, chain_ptr, chain_diff):
    m = u.shape[0]
    for i in range(m):
        ua[i] = min(max(u[i], lower[i]), upper[i])
    for c in range(chain_ptr.shape[0] - 1):
        a, b = chain_ptr[c], chain_ptr[c + 1]
        for q in range(a + 1, b):
            i = chain_idx[q]
            r = chain_step[q - c - 1]
            if chain_diff[c]:
                ua[i] = min(max(ua[i], -r), r)
            else:
                prev = ua[chain_idx[q - 1]]
                ua[i] = prev + min(max(ua[i] - prev, -r), r)


@_jit
def _flutter_deriv(w, xr, K, r, FwT, BpT, BoT, G_uT, A_refT, B_ref, g_r, phi_idx, n_p,
                   has_lim, lower, upper, chain_idx, chain_step, chain_ptr, chain_diff,
                   u, ua, tmp, dw, dxr):
    m = u.shape[0]
    mk, d = K.shape
    _matvec_t(G_uT, w, u)
    for i in range(m):
        u[i] += g_r[i] * r
    for i in range(mk):
        a = 0.0
        for j in range(d):
            a += K[i, j] * w[phi_idx[j]]
        u[i + 1] += a
    if has_lim:
        _flutter_limit(u, ua, lower, upper, chain_idx, chain_step, chain_ptr, chain_diff)
    else:
        for i in range(m):
            ua[i] = u[i]
    _matvec_t(FwT, w, dw)
    _matvec_t(BpT, ua, tmp)
    for k in range(dw.shape[0]):
        dw[k] += tmp[k]
    _matvec_t(BoT, u, tmp)
    for k in range(dw.shape[0]):
        dw[k] += tmp[k]
    dw[n_p] -= r
    _matvec_t(A_refT, xr, dxr)
    for k in range(dxr.shape[0]):
        dxr[k] += B_ref[k] * r


@_jit
def _flutter_steps(n_steps, h, FwT, BpT, BoT, G_uT, A_refT, B_ref, g_r, phi_idx, Gam, BtP,
                   Mm, lam, W, Wi, nu_x, n_p, r0, rm, r1, has_lim, lower, upper, chain_idx,
                   chain_step, chain_ptr, chain_diff, rec_slot, zs, Ks):
    N = FwT.shape[0]
    nr = A_refT.shape[0]
    m = BpT.shape[0]
    mk, d = Ks.shape[1], Ks.shape[2]
    w = np.zeros(N)
    xr = np.zeros(nr)
    K = np.zeros((mk, d))
    kw = np.empty((4, N))
    kr = np.empty((4, nr))
    ws = np.empty(N)
    xs = np.empty(nr)
    u = np.empty(m)
    ua = np.empty(m)
    tmp = np.empty(N)
    xb = np.empty(d)
    gx = np.empty(d)
    for k in range(n_steps):
        _flutter_gain(w, xr, K, h / 2, phi_idx, Gam, BtP, Mm, lam, W, Wi, nu_x, xb, gx)
        for st in range(4):
            if st == 0:
                c, r = 0.0, r0[k]
            elif st == 3:
                c, r = h, r1[k]
            else:
                c, r = h / 2, rm[k]
            if st == 0:
                for i in range(N):
                    ws[i] = w[i]
                for i in range(nr):
                    xs[i] = xr[i]
            else:
                for i in range(N):
                    ws[i] = w[i] + c * kw[st - 1, i]
                for i in range(nr):
                    xs[i] = xr[i] + c * kr[st - 1, i]
            _flutter_deriv(ws, xs, K, r, FwT, BpT, BoT, G_uT, A_refT, B_ref, g_r, phi_idx,
                           n_p, has_lim, lower, upper, chain_idx, chain_step, chain_ptr,
                           chain_diff, u, ua, tmp, kw[st], kr[st])
        c6 = h / 6
        for i in range(N):
            w[i] = w[i] + c6 * (kw[0, i] + 2 * kw[1, i] + 2 * kw[2, i] + kw[3, i])
        for i in range(nr):
            xr[i] = xr[i] + c6 * (kr[0, i] + 2 * kr[1, i] + 2 * kr[2, i] + kr[3, i])
        _flutter_gain(w, xr, K, h / 2, phi_idx, Gam, BtP, Mm, lam, W, Wi, nu_x, xb, gx)
        for i in range(N):
            if not np.isfinite(w[i]):
                return k
        j = rec_slot[k + 1]
        if j >= 0:
            for i in range(N):
                zs[j, i] = w[i]
            for i in range(nr):
                zs[j, N + i] = xr[i]
            for i in range(mk):
                for q in range(d):
                    Ks[j, i, q] = K[i, q]
    return n_steps
