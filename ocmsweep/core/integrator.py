"""Adaptive, error-controlled integrator of the OCM adaptive loop (batched).

The loop (plant, observer, reference model, Eq. 5 control law, Eqs. 6-7 gain laws) is

    z' = A_0 z + B_p u_a + B_o u_o + E_z r(t)                      (states)
    u  = K_0 z + K_ff r + E Σ_s K_s φ_s,   φ_0 = S_x z,  φ_1 = ε     (commanded input)
    K_s' = (c + nu_s M K_s φ_s) (Γ_s φ_s)^T,   c = B^T P e = C_e z   (Eqs. 6-7)

with ``u_a = lim(u(t - τ))`` and ``u_o = u(t - τ)`` (or ``u_a``).  The term
``nu_s M K_s φ_s (Γ_s φ_s)^T`` is stiff (rate ``nu σ |μ(M)|``, ``σ = φ^T Γ φ``, ~1e6 s^-1 in
the paper's cases) but *linear in K for given states*, of rank one in its right factor.

Method
------
Additive (IMEX) Runge-Kutta ARK4(3)6L[2]SA of Kennedy & Carpenter (2003): the stiff gain
term is treated by the L-stable ESDIRK tableau, everything else by the explicit one; both
share the weights ``b`` (order 4) and the embedded ``b̂`` (order 3) that estimate the local
error.  Each implicit stage equation ``K_i = R + hγ nu M K_i φ (Γφ)^T`` is solved *exactly*:
right-multiplying by ``φ`` gives the m×m system ``(I - hγ nu σ M) K_i φ = R φ`` — the exact
gain sub-step of the fixed-step engine, here inside an error-controlled 4th-order scheme.
Steps are chosen by the standard controller on the RMS norm of the error estimate weighted
by ``atol + rtol |y|`` (the maximum over the batch members still running); the gain part
of the estimate is filtered by ``(I - hγ J_K)^-2`` (``J_K`` the stiff gain term), which
damps its stiff component as RADAU5's filtered estimate does.

Dense output is the cubic Hermite interpolant of ``(z, K)`` between accepted steps (the
derivative at the new point is the first stage of the next step).  Stored samples are read
from it at the requested times.  With an input delay τ the commanded input of each accepted
step is stored as a cubic in time (through ``u`` at 0, 1/3, 2/3, 1 of the step, the interior
values computed from the interpolant), and the stages read ``u(t - τ)`` from these segments
(``u = 0`` for ``t < 0``); steps are at most τ long, so every stage reads already-accepted
history (the method of steps, as MATLAB's ``dde23``).  The jump of ``u(t - τ)`` at ``t = τ``
(and the kinks at 2τ, 3τ) and the command discontinuities are step end points.  The input
limits make the right-hand side continuous with kinks at saturation switches; a step
across a switch has a larger error estimate and is rejected and shortened until the local
error meets the tolerance (step rejection at switches).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

__all__ = ["ARK436L2SA", "ButcherPair", "LoopSystem", "AdaptiveSolution", "integrate_adaptive"]


@dataclass(frozen=True)
class ButcherPair:
    """An additive Runge-Kutta pair: explicit ``A_E``, implicit ``A_I``, shared ``c, b, b_hat``."""

    A_E: np.ndarray
    A_I: np.ndarray
    c: np.ndarray
    b: np.ndarray
    b_hat: np.ndarray
    gamma: float
    order: int
    embedded_order: int


def _ark436():
    AE = np.zeros((6, 6))
    AE[1, 0] = 1 / 2
    AE[2, :2] = [13861 / 62500, 6889 / 62500]
    AE[3, :3] = [-116923316275 / 2393684061468, -2731218467317 / 15368042101831,
                 9408046702089 / 11113171139209]
    AE[4, :4] = [-451086348788 / 2902428689909, -2682348792572 / 7519795681897,
                 12662868775082 / 11960479115383, 3355817975965 / 11060851509271]
    AE[5, :5] = [647845179188 / 3216320057751, 73281519250 / 8382639484533,
                 552539513391 / 3454668386233, 3354512671639 / 8306763924573, 4040 / 17871]
    b = np.array([82889 / 524892, 0, 15625 / 83664, 69875 / 102672, -2260 / 8211, 1 / 4])
    AI = np.zeros((6, 6))
    AI[1, :2] = [1 / 4, 1 / 4]
    AI[2, :3] = [8611 / 62500, -1743 / 31250, 1 / 4]
    AI[3, :4] = [5012029 / 34652500, -654441 / 2922500, 174375 / 388108, 1 / 4]
    AI[4, :5] = [15267082809 / 155376265600, -71443401 / 120774400, 730878875 / 902184768,
                 2285395 / 8070912, 1 / 4]
    AI[5] = b
    b_hat = np.array([4586570599 / 29645900160, 0, 178811875 / 945068544,
                      814220225 / 1159782912, -3700637 / 11593932, 61727 / 225920])
    c = np.array([0, 1 / 2, 83 / 250, 31 / 50, 17 / 20, 1])
    return ButcherPair(AE, AI, c, b, b_hat, 0.25, 4, 3)


#: Kennedy & Carpenter's ARK4(3)6L[2]SA (Appl. Numer. Math. 44, 2003, Table 5 / SUNDIALS
#: ARKODE ``ARK436L2SA``); the order conditions are checked in ``tests/test_integrator.py``.
ARK436L2SA = _ark436()


@dataclass(frozen=True)
class LoopSystem:
    """Matrices of a batch of ``b`` adaptive loops (see the module docstring).

    Attributes
    ----------
    A0 : ndarray, shape (b, N, N)
    Bp, Bo : ndarray, shape (b, N, m)
        Input to the plant (``u_a``) and to the observer (``u_o``) rows.
    K0 : ndarray, shape (m, N)
        Fixed part of the control law (``K_lqr`` acting on ``x̂``).
    E : ndarray, shape (m, m_K) or None
        Rows of ``u`` the adaptive gains act on (``None``: all, ``m_K = m``).
    Phi : ndarray, shape (S, b, d, N)
        ``φ_s = Phi_s z`` (for s = 1 the D-free part of ε).
    Gam : ndarray, shape (S, b, d, d)
        Learning rates (with the batch scale).
    nu : ndarray, shape (S, b)
    M : ndarray, shape (m_K, m_K)
        ``B^T A_ref^-T P B``.
    C_e : ndarray, shape (m_K, N)
        ``B^T P e = C_e z``.
    lim : callable or None
        ``lim(u)`` for ``u`` of shape (..., m).
    obs_applied : bool
        The observer receives ``u_a`` instead of ``u_o``.
    Ce_eps, Dp, Dc : ndarray or None
        ``ε = Ce_eps z + D_p u_a - D_c u_o`` (shapes (b, p, N), (b, p, m), (b, p, m));
        ``None`` without ``K_y``.
    p : int
        Number of ε entries used by ``K_y`` (``K_1[..., :p]``).
    Ez : ndarray, shape (N, q) or None
    Kff : ndarray, shape (m, q) or None
    weight : ndarray, shape (S, m_K, d)
        1 for the real gain entries (0 for padding), used in the error norm.
    """

    A0: np.ndarray
    Bp: np.ndarray
    Bo: np.ndarray
    K0: np.ndarray
    E: Optional[np.ndarray]
    Phi: np.ndarray
    Gam: np.ndarray
    nu: np.ndarray
    M: np.ndarray
    C_e: np.ndarray
    lim: Optional[Callable]
    obs_applied: bool
    Ce_eps: Optional[np.ndarray]
    Dp: Optional[np.ndarray]
    Dc: Optional[np.ndarray]
    p: int
    Ez: Optional[np.ndarray]
    Kff: Optional[np.ndarray]
    weight: np.ndarray

    def __post_init__(self):
        has_D = self.Dp is not None and bool(np.any(self.Dp != 0) or np.any(self.Dc != 0))
        object.__setattr__(self, "has_D", has_D)

    def inputs(self, z, K, u_del=None, r=None):
        """Commanded ``u``, observer ``u_o``, applied ``u_a`` inputs and ε, shapes (·, ·, 1).

        ``z`` (..., N, 1), ``K`` (S, ..., m_K, d), ``u_del`` the delayed commanded input
        (..., m, 1) or ``None`` (no delay), ``r`` the command (..., q) or ``None``.
        """
        base = self.K0 @ z
        adj = K[0] @ (self.Phi[0] @ z) if self.nu.shape[0] else None
        if self.Kff is not None and r is not None:
            rr = r @ self.Kff.T
            base = base + (rr[:, None] if rr.ndim == 1 else rr[:, None, :, None])
        Ky = K[1, ..., :self.p] if K.shape[0] > 1 else None
        lim = self.lim
        eps0 = self.Ce_eps @ z if self.Ce_eps is not None else None
        if u_del is not None:
            ua = lim(u_del[..., 0])[..., None] if lim else u_del
            uo = ua if self.obs_applied else u_del
            eps = eps0 + self.Dp @ ua - self.Dc @ uo if (eps0 is not None and self.has_D) else eps0
            if Ky is not None:
                adj = adj + Ky @ eps
            return base + self._rows(adj), uo, ua, eps
        if Ky is None or not self.has_D:
            if Ky is not None:
                adj = adj + Ky @ eps0
            u = base + self._rows(adj) if adj is not None else base
            ua = lim(u[..., 0])[..., None] if lim else u
            uo = ua if self.obs_applied else u
            eps = eps0 + self.Dp @ ua - self.Dc @ uo if (eps0 is not None and self.has_D) else eps0
            return u, uo, ua, eps
        return self._feedthrough_inputs(base + self._rows(adj + Ky @ eps0), Ky, eps0)

    def _rows(self, v):
        return v if self.E is None else self.E @ v

    def _feedthrough_inputs(self, u_free, Ky, eps0):
        """Direct feed-through with ``K_y`` and no delay: algebraic loop in ``u`` (E = I)."""
        dD = self.Dp - self.Dc
        eye = np.eye(dD.shape[-1])
        base = u_free - Ky @ eps0
        u = np.linalg.solve(eye - Ky @ dD, u_free)
        if not self.lim:
            return u, u, u, eps0 + dD @ u
        for _ in range(50):
            ua = self.lim(u[..., 0])[..., None]
            uo = ua if self.obs_applied else u
            u_new = base + Ky @ (eps0 + self.Dp @ ua - self.Dc @ uo)
            done = np.allclose(u_new, u, rtol=1e-13, atol=1e-300)
            u = u_new
            if done:
                break
        ua = self.lim(u[..., 0])[..., None]
        uo = ua if self.obs_applied else u
        return u, uo, ua, eps0 + self.Dp @ ua - self.Dc @ uo

    def phi(self, z, eps):
        """Regressors ``φ_s`` (S, b, d, 1) at states ``z`` (ε given when it has D terms)."""
        ph = self.Phi @ z
        if eps is not None and ph.shape[0] > 1 and self.has_D:
            ph[1, :, :eps.shape[1]] = eps
        return ph


@dataclass(frozen=True)
class AdaptiveSolution:
    """Samples of an adaptive run at the requested output times.

    Attributes
    ----------
    t : ndarray, shape (k,)
        Output times reached [s] (all of them unless every member diverged).
    z : ndarray, shape (b, k, N)
    K : ndarray, shape (S, b, k, m_K, d)
    u_del : ndarray, shape (b, k, m) or None
        Delayed commanded input ``u(t - τ)`` at the samples (``None`` without delay).
    alive : ndarray of bool, shape (b,)
    diverged_time, diverged_norm : ndarray, shape (b,)
    last_sample : ndarray of int, shape (b,)
        Index of each member's last valid sample.
    n_steps, n_rejected, n_stages : int
        Accepted steps, rejected steps, stage evaluations.
    h_min, h_max : float
        Smallest and largest accepted step [s].
    """

    t: np.ndarray
    z: np.ndarray
    K: np.ndarray
    u_del: Optional[np.ndarray]
    alive: np.ndarray
    diverged_time: np.ndarray
    diverged_norm: np.ndarray
    last_sample: np.ndarray
    n_steps: int
    n_rejected: int
    n_stages: int
    h_min: float
    h_max: float


def integrate_adaptive(system: LoopSystem, z0, K0, *, t_out, rtol: float = 1e-7,
                       atol: float = 1e-10, delay: float = 0.0,
                       command: Optional[Callable] = None, breakpoints: Sequence[float] = (),
                       divergence_threshold: float = 1e8, h_init: Optional[float] = None,
                       h_max: float = np.inf, max_steps: int = 10_000_000) -> AdaptiveSolution:
    """Integrate a batch of adaptive loops with ARK4(3)6L[2]SA and error control.

    Parameters
    ----------
    system : LoopSystem
    z0 : ndarray, shape (b, N, 1)
    K0 : ndarray, shape (S, b, m_K, d)
    t_out : array_like, shape (k,)
        Increasing output times [s], ``t_out[0] = 0``; the run ends at ``t_out[-1]``.
    rtol, atol : float
        Relative and absolute local error tolerances (per component, weights
        ``atol + rtol max(|y_n|, |y_n+1|)``, RMS over the components of a member).
    delay : float
        Input delay τ ≥ 0 [s]; steps are at most τ long.
    command : callable, optional
        ``r(t)`` for a scalar time, returning shape (q,).
    breakpoints : sequence of float
        Times [s] where the command is discontinuous (steps end there).
    divergence_threshold : float
        A member stops when ``‖z‖`` exceeds this (its samples after that are ``nan``).
    h_init, h_max : float
        First trial step and largest step [s].
    max_steps : int
        Bound on accepted plus rejected steps.

    Returns
    -------
    AdaptiveSolution

    Examples
    --------
    See :func:`ocmsweep.core.simulate.simulate` (``method="adaptive"``), which builds the
    :class:`LoopSystem` of Eqs. (1)-(7) and calls this.
    """
    run = _Run(system, np.array(z0, dtype=float), np.array(K0, dtype=float),
               np.asarray(t_out, dtype=float), float(rtol), float(atol), float(delay), command,
               breakpoints, float(divergence_threshold), h_init, float(h_max), int(max_steps))
    return run.solve()


# ---- private helpers ----------------------------------------------------------------------

_EPS_T = 1e-9                      # stage times are pulled this fraction of h into the step
_V_INV = np.linalg.inv(np.vander([0, 1 / 3, 2 / 3, 1], 4, increasing=True))


class _History:
    """Commanded input as cubic segments per accepted step (``u = 0`` for ``t < 0``)."""

    def __init__(self, shape):
        self.t0 = np.empty(1024)
        self.h = np.empty(1024)
        self.coef = np.empty((1024, 4) + shape)
        self.n = 0
        self.zero = np.zeros(shape)

    def add(self, t0, h, samples):
        if self.n == self.t0.size:
            self.t0 = np.concatenate([self.t0, np.empty_like(self.t0)])
            self.h = np.concatenate([self.h, np.empty_like(self.h)])
            self.coef = np.concatenate([self.coef, np.empty_like(self.coef)])
        self.t0[self.n], self.h[self.n] = t0, h
        self.coef[self.n] = np.tensordot(_V_INV, samples, axes=1)
        self.n += 1

    def __call__(self, s):
        if s < 0 or self.n == 0:
            return self.zero
        i = int(np.searchsorted(self.t0[:self.n], s, side="right")) - 1
        th = (s - self.t0[i]) / self.h[i]
        c = self.coef[i]
        return c[0] + th * (c[1] + th * (c[2] + th * c[3]))

    def many(self, s):
        """Values at an array of times, shape (k, ...)."""
        out = np.zeros((len(s),) + self.zero.shape)
        ok = s >= 0
        if self.n == 0 or not ok.any():
            return out
        i = np.searchsorted(self.t0[:self.n], s[ok], side="right") - 1
        th = ((s[ok] - self.t0[i]) / self.h[i]).reshape((-1,) + (1,) * self.zero.ndim)
        c = self.coef[i]
        out[ok] = c[:, 0] + th * (c[:, 1] + th * (c[:, 2] + th * c[:, 3]))
        return out


class _Run:
    """State of one adaptive integration (kept in one object to keep ``solve`` readable)."""

    def __init__(self, sys_, z0, K0, t_out, rtol, atol, delay, command, breakpoints, thr,
                 h_init, h_max, max_steps):
        self.s, self.tab = sys_, ARK436L2SA
        self.z, self.K = z0, K0
        self.t_out, self.rtol, self.atol, self.delay = t_out, rtol, atol, delay
        self.command, self.thr2 = command, thr * thr
        self.t_end = float(t_out[-1])
        self.h_max = min(h_max, delay) if delay > 0 else h_max
        bp = [float(v) for v in breakpoints if 0 < v < self.t_end]
        if delay > 0:
            bp += [k * delay for k in (1, 2, 3) if k * delay < self.t_end]
        self.stops = sorted(set(bp)) + [self.t_end]
        self.h = h_init if h_init else self.t_end * 1e-4
        self.max_steps = max_steps
        b = z0.shape[0]
        self.b = b
        self.hist = _History((b,) + (sys_.K0.shape[0], 1)) if delay > 0 else None
        self.nu_M = sys_.nu[:, :, None, None] * sys_.M if sys_.nu.size else None
        self.eye = np.eye(sys_.M.shape[0])
        self.m_K = sys_.M.shape[0]
        self.n_filter = 2
        self.Fz = np.empty((6,) + z0.shape)
        self.FE = np.empty((6,) + K0.shape)
        self.FI = np.empty((6,) + K0.shape)
        self.Fz2, self.FE2, self.FI2 = (a.reshape(6, -1) for a in (self.Fz, self.FE, self.FI))
        self.wK = sys_.weight[:, None]                       # (S, 1, m_K, d)
        self.n_comp = z0.shape[1] + sys_.weight.sum()
        self.alive = np.ones(b, dtype=bool)
        self.div_t = np.full(b, np.nan)
        self.div_norm = np.full(b, np.nan)

    # -- right-hand side ------------------------------------------------------------------
    def _r(self, t):
        return None if self.command is None else np.asarray(self.command(t), dtype=float)

    def _u_del(self, t):
        return None if self.hist is None else self.hist(t - self.delay)

    def stage0(self, t, z, K):
        """All stage quantities at ``(t, z, K)`` (time taken as the right limit)."""
        return self._explicit(z, K, self._u_del(t), self._r(t))

    def _explicit(self, z, K, u_del, r):
        s = self.s
        u, uo, ua, eps = s.inputs(z, K, u_del, r)
        dz = s.A0 @ z
        dz += s.Bp @ ua
        dz += s.Bo @ uo
        if s.Ez is not None and r is not None:
            dz += (s.Ez @ r)[:, None]
        if self.nu_M is None:
            return dz, np.zeros_like(K), np.zeros_like(K), u
        ph = s.phi(z, eps)
        g = s.Gam @ ph
        fE = (s.C_e @ z) @ g.mT
        fI = (self.nu_M @ (K @ ph)) @ g.mT
        return dz, fE, fI, u

    def _stage(self, t_i, Zi, R, hg):
        """Stage ``i``: solve ``K = R + hγ nu M K φ (Γφ)^T`` exactly, then the rest."""
        s = self.s
        u_del, r = self._u_del(t_i), self._r(t_i)
        if self.nu_M is None:
            dz, fE, fI, u = self._explicit(Zi, R, u_del, r)
            return dz, fE, fI, R
        if s.has_D and s.Phi.shape[0] > 1:               # ε with D terms: from the predictor
            eps = s.inputs(Zi, R, u_del, r)[3]
        else:
            eps = None
        ph = s.phi(Zi, eps)
        g = s.Gam @ ph
        sig = ph.mT @ g                                  # (S, b, 1, 1)
        Kphi = self._solve(hg * sig, R @ ph)
        fI = (self.nu_M @ Kphi) @ g.mT
        Ki = R + hg * fI
        uu, uo, ua, _ = s.inputs(Zi, Ki, u_del, r)
        dz = s.A0 @ Zi
        dz += s.Bp @ ua
        dz += s.Bo @ uo
        if s.Ez is not None and r is not None:
            dz += (s.Ez @ r)[:, None]
        fE = (s.C_e @ Zi) @ g.mT
        return dz, fE, fI, Ki

    def _solve(self, a, v):
        """``(I - a nu M)^-1 v`` for the stacked gains (a: (S, b, 1, 1))."""
        if self.m_K == 1:
            return v / (1.0 - a * self.nu_M)
        return np.linalg.solve(self.eye - a * self.nu_M, v)

    # -- one step -------------------------------------------------------------------------
    def step(self, t, h, F0):
        tab = self.tab
        AE, AI, c = tab.A_E, tab.A_I, tab.c
        Fz, FE, FI = self.Fz, self.FE, self.FI
        Fz[0], FE[0], FI[0] = F0[0], F0[1], F0[2]
        hg = h * tab.gamma
        z, K = self.z, self.K
        fz, fe, fi = self.Fz2, self.FE2, self.FI2            # (6, ·) views
        zs, Ks = z.shape, K.shape
        for i in range(1, 6):
            Zi = z + (h * AE[i, :i] @ fz[:i]).reshape(zs)
            R = K + (h * AE[i, :i] @ fe[:i] + h * AI[i, :i] @ fi[:i]).reshape(Ks)
            Fz[i], FE[i], FI[i], _ = self._stage(t + c[i] * h * (1 - _EPS_T), Zi, R, hg)
        fk = fe + fi
        z1 = z + (h * tab.b @ fz).reshape(zs)
        K1 = K + (h * tab.b @ fk).reshape(Ks)
        db = tab.b - tab.b_hat
        ez = (h * db @ fz).reshape(zs)
        eK = (h * db @ fk).reshape(Ks)
        if self.nu_M is not None:
            eK = self._filter(eK, z1, K1, hg)
        return z1, K1, ez, eK

    def _filter(self, eK, z1, K1, hg):
        """Filtered gain error ``(I - hγ J_K)^-2 eK`` (stiff components damped, as in
        Hairer & Wanner's RADAU5 estimate, applied twice: the raw estimate of the relaxing
        gain component is pessimistic by ~``hγ nu σ |μ|``); ``J_K X = nu M X φ (Γφ)^T``."""
        ph = self.s.phi(z1, None)
        g = self.s.Gam @ ph
        a = hg * (ph.mT @ g)
        for _ in range(self.n_filter):
            eK = eK + hg * (self.nu_M @ self._solve(a, eK @ ph)) @ g.mT
        return eK

    def error_norm(self, z1, K1, ez, eK):
        """Weighted RMS error per member; ``inf`` where non-finite."""
        sz = self.atol + self.rtol * np.maximum(np.abs(self.z), np.abs(z1))
        sK = self.atol + self.rtol * np.maximum(np.abs(self.K), np.abs(K1))
        q = ((ez / sz) ** 2).sum(axis=(1, 2)) + ((eK / sK) ** 2 * self.wK).sum(axis=(0, 2, 3))
        q = np.sqrt(q / self.n_comp)
        q[~np.isfinite(q)] = np.inf
        return q

    # -- the loop -------------------------------------------------------------------------
    def solve(self) -> AdaptiveSolution:
        s, t_out = self.s, self.t_out
        S, b = self.K.shape[0], self.b
        n_out = t_out.size
        rec_z = np.full((b, n_out, self.z.shape[1]), np.nan)
        rec_K = np.full((S, b, n_out) + self.K.shape[2:], np.nan)
        rec_z[:, 0] = self.z[:, :, 0]
        rec_K[:, :, 0] = self.K
        last = np.zeros(b, dtype=int)
        j = 1
        t, h = 0.0, min(self.h, self.h_max)
        F0 = self.stage0(t, self.z, self.K)
        n_acc = n_rej = 0
        n_stage = 1
        h_lo, h_hi = np.inf, 0.0
        facmax = 5.0
        stop_i = 0
        with np.errstate(all="ignore"):
            while t < self.t_end and n_acc + n_rej < self.max_steps:
                while self.stops[stop_i] <= t:
                    stop_i += 1
                t_stop = self.stops[stop_i]
                h = min(h, self.h_max)
                at_stop = t + h >= t_stop * (1 - 1e-14) or t + 1.0001 * h >= t_stop
                if at_stop:
                    h = t_stop - t
                z1, K1, ez, eK = self.step(t, h, F0)
                n_stage += 5
                err_b = self.error_norm(z1, K1, ez, eK)
                err = float(err_b[self.alive].max())
                if not err <= 1.0 and h > 1e-13 * max(self.t_end, 1.0):
                    n_rej += 1
                    fac = 0.2 if not np.isfinite(err) else max(0.2, 0.9 * err ** -0.25)
                    h *= fac
                    facmax = 1.0
                    continue
                # accept
                t_new = t_stop if at_stop else t + h
                nrm = (z1.mT @ z1).ravel()
                bad = self.alive & ~(nrm <= self.thr2)
                if bad.any():
                    self.div_t[bad] = t_new
                    self.div_norm[bad] = np.sqrt(nrm[bad])
                    self.alive &= ~bad
                    z1[~self.alive] = 0.0
                    K1[:, ~self.alive] = 0.0
                F1 = self.stage0(t_new, z1, K1)
                n_stage += 1
                F1_left = F1
                if at_stop and stop_i < len(self.stops) - 1:
                    F1_left = self._explicit(z1, K1, self._u_del(t_new - _EPS_T * h),
                                             self._r(t_new - _EPS_T * h))
                    n_stage += 1
                dK0 = F0[1] + F0[2]
                dK1 = F1_left[1] + F1_left[2]
                if self.hist is not None:
                    self._add_segment(t, h, F0, z1, K1, F1_left, dK0, dK1)
                k_hi = int(np.searchsorted(t_out, t_new * (1 + 1e-13), side="right"))
                if k_hi > j:
                    th = (t_out[j:k_hi] - t) / h
                    rec_z[:, j:k_hi] = _hermite(self.z, F0[0], z1, F1_left[0], h, th)[..., 0]
                    rec_K[:, :, j:k_hi] = _hermite_K(self.K, dK0, K1, dK1, h, th)
                    last[self.alive] = k_hi - 1
                    j = k_hi
                self.z, self.K, F0, t = z1, K1, F1, t_new
                n_acc += 1
                h_lo, h_hi = min(h_lo, h), max(h_hi, h)
                if not self.alive.any():
                    break
                fac = 5.0 if err == 0 else min(facmax, max(0.2, 0.9 * err ** -0.25))
                h *= fac
                facmax = 5.0
        n_keep = j
        u_del = None
        if self.hist is not None:
            u_del = self.hist.many(t_out[:n_keep] - self.delay)[..., 0].transpose(1, 0, 2)
        for i in np.flatnonzero(~self.alive):
            rec_z[i, last[i] + 1:] = np.nan
            rec_K[:, i, last[i] + 1:] = np.nan
        return AdaptiveSolution(t=t_out[:n_keep], z=rec_z[:, :n_keep], K=rec_K[:, :, :n_keep],
                                u_del=u_del, alive=self.alive, diverged_time=self.div_t,
                                diverged_norm=self.div_norm, last_sample=last, n_steps=n_acc,
                                n_rejected=n_rej, n_stages=n_stage,
                                h_min=float(h_lo), h_max=float(h_hi))

    def _add_segment(self, t, h, F0, z1, K1, F1, dK0, dK1):
        """Store ``u`` on ``[t, t + h]`` as a cubic through θ = 0, 1/3, 2/3, 1."""
        vals = [F0[3]]
        for th in (1 / 3, 2 / 3):
            zt = _hermite(self.z, F0[0], z1, F1[0], h, np.array([th]))[:, 0]
            Kt = _hermite_K(self.K, dK0, K1, dK1, h, np.array([th]))[:, :, 0]
            tt = t + th * h
            vals.append(self.s.inputs(zt, Kt, self._u_del(tt), self._r(tt))[0])
        vals.append(F1[3])
        self.hist.add(t, h, np.stack(vals))


def _hermite(y0, f0, y1, f1, h, th):
    """Cubic Hermite of (b, N, 1) arrays at θ (k,), shape (b, k, N, 1)."""
    th = th[:, None, None]
    h00 = (1 + 2 * th) * (1 - th) ** 2
    h10 = th * (1 - th) ** 2
    h01 = th * th * (3 - 2 * th)
    h11 = th * th * (th - 1)
    return (h00 * y0[:, None] + (h * h10) * f0[:, None] + h01 * y1[:, None]
            + (h * h11) * f1[:, None])


def _hermite_K(K0, f0, K1, f1, h, th):
    """Cubic Hermite of (S, b, m, d) gains at θ (k,), shape (S, b, k, m, d)."""
    th = th[:, None, None]
    h00 = (1 + 2 * th) * (1 - th) ** 2
    h10 = th * (1 - th) ** 2
    h01 = th * th * (3 - 2 * th)
    h11 = th * th * (th - 1)
    return (h00 * K0[:, :, None] + (h * h10) * f0[:, :, None] + h01 * K1[:, :, None]
            + (h * h11) * f1[:, :, None])
