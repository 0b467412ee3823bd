"""The fixed-step engine: Strang splitting of a :class:`~ocmsweep.core.loop.LoopSystem`.

One step ``h``: a half step of the exact gain flow (the OCM laws, Eqs. 6-7 / 47, with the
states frozen)::

    K(t + h) = K(t) + h φ1(h nu σ M) (C_e z + nu M K φ) (Γ φ)^T,   φ1(X) = (e^X - I) X^-1,

a classical RK4 step of the states with the gains frozen (the loop's one input path,
:meth:`LoopSystem.inputs`: delay, limits, what the plant, its sensors and the observer
receive; for a loop without delay, limits or command the Horner form of the same degree-4
Taylor step), then another exact half gain step.  With a delay of ``n`` steps the history
stores ``u`` at each RK4 stage, so stage ``j`` of step ``k`` reads stage ``j`` of step
``k - n`` (the method of steps).  Second order; stable for any ``nu σ h``, accurate when
``h`` resolves the loop's fastest rates, including the gain oscillation
``nu σ |λ(M)|`` (``docs/simulation.md``).

The steps run compiled (:func:`ocmsweep.core.kernels.fixed_strang_steps`) whenever
:func:`~ocmsweep.core.kernels.kernel_supports` covers the loop; the numpy steps below are
the reference the compiled ones are tested against (``tests/test_kernels.py``) and serve
the rest (direct feed-through with ``K_y``; gains on a subset of the inputs).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from ..defaults import DIVERGENCE_THRESHOLD
from ..errors import DesignError
from .loop import LoopSamples, LoopSystem

__all__ = ["FixedSolution", "integrate_fixed", "gain_eigen"]


@dataclass(frozen=True)
class FixedSolution(LoopSamples):
    """Samples of a fixed-step run (:class:`~ocmsweep.core.loop.LoopSamples`) and its step.

    Attributes
    ----------
    h : float
        The step [s].
    compiled : bool
        The compiled steps ran (else the numpy steps).
    u_abs_max : ndarray, shape (b, m)
        Largest ``|u|`` of the commanded input over every step (RK4 steps; NaN with the
        Horner step), not only at the samples.
    """

    h: float
    compiled: bool
    u_abs_max: np.ndarray


def gain_eigen(M):
    """``(μ, None)`` for a scalar ``M``, else ``(None, (λ, V, V^-1))`` (the exact gain flow).

    Parameters
    ----------
    M : ndarray, shape (m_K, m_K)
        ``B^T A_ref^-T P B``.

    Returns
    -------
    tuple

    Raises
    ------
    DesignError
        ``M`` is not diagonalizable (eigenvector condition number > 1e8; key ``model.B``).

    Examples
    --------
    >>> import numpy as np
    >>> gain_eigen(np.array([[-2.0]]))
    (-2.0, None)
    >>> mu, (lam, V, Vi) = gain_eigen(np.diag([-1.0, -3.0]))
    >>> lam.tolist()
    [-1.0, -3.0]
    """
    if M.shape[0] == 1:
        return float(M[0, 0]), None
    lam, V = np.linalg.eig(M)
    if np.linalg.cond(V) > 1e8:
        raise DesignError("B_c^T A_ref^-T P B_c is not diagonalizable (needed by the exact "
                          "gain flow)", key="model.B")
    return None, (lam, V, np.linalg.inv(V))


def integrate_fixed(system: LoopSystem, z0, *, h: float, n_steps: int, rec_idx,
                    divergence_threshold: float = DIVERGENCE_THRESHOLD, delay_steps: int = 0,
                    command: Optional[Callable] = None, use_rk4: bool = True,
                    compiled: Optional[bool] = None) -> FixedSolution:
    """Run ``n_steps`` fixed steps ``h`` of ``system`` from ``z0`` (``K(0) = 0``).

    Parameters
    ----------
    system : LoopSystem
        The loop (batch of ``b``).
    z0 : ndarray, shape (b, N)
        Initial states.
    h : float
        Step [s].
    n_steps : int
        Number of steps.
    rec_idx : sequence of int
        Steps after which a sample is stored (increasing, starting at 0).
    divergence_threshold : float
        A member is stopped (and zeroed) when ``‖z‖`` exceeds this or is not finite.
    delay_steps : int
        Input delay ``τ / h`` (0: none).
    command : callable, optional
        ``command(t)`` for a time array ``t`` (k,) returns ``r`` (k, q) (e.g.
        :meth:`ocmsweep.core.simulate.Command.evaluate`), right-continuous at switches;
        sampled at the steps, the half steps and just before each step's end.
    use_rk4 : bool
        RK4 state steps (required with delay, limits or a command); ``False``: the Horner
        step of the linear loop.
    compiled : bool, optional
        Force (``True``) or forbid (``False``) the compiled steps; default: when covered.

    Returns
    -------
    FixedSolution

    Examples
    --------
    See :func:`ocmsweep.core.simulate.simulate` and
    :func:`ocmsweep.suppression.servo.simulate_adaptive`, which build the :class:`LoopSystem`.
    """
    from .kernels import fixed_strang_steps, kernel_supports

    s = system
    b, N = s.A0.shape[0], s.A0.shape[1]
    m = s.Bp.shape[2]
    S = s.Phi.shape[0]
    m_K, d = s.weight.shape[1], s.weight.shape[2]
    n_delay = int(delay_steps)
    z = np.array(z0, dtype=float).reshape(b, N, 1)
    K = np.zeros((S, b, m_K, d))
    mu, eig = gain_eigen(s.M)
    rec_idx = list(rec_idx)
    n_rec = len(rec_idx)
    rec_z = np.full((b, n_rec, N), np.nan)
    rec_K = np.full((S, b, n_rec, m_K, d), np.nan)
    rec_udel = np.zeros((b, n_rec, m)) if n_delay else None
    is_rec = np.zeros(n_steps + 1, dtype=bool)
    is_rec[rec_idx] = True
    r_tab = None
    if command is not None:
        t_grid = np.arange(n_steps + 1) * h
        # a switch on the step grid belongs to the step it starts: each step's last stage
        # reads the command's left limit at its end (else the scheme drops to first order)
        r_tab = (np.asarray(command(t_grid), dtype=float).reshape(n_steps + 1, -1),
                 np.asarray(command(t_grid[:-1] + h / 2), dtype=float).reshape(n_steps, -1),
                 np.asarray(command(t_grid[1:] - 1e-9 * h), dtype=float).reshape(n_steps, -1))
    alive = np.ones(b, dtype=bool)
    div_t = np.full(b, np.nan)
    div_norm = np.full(b, np.nan)
    last_rec = np.zeros(b, dtype=int)
    thr2 = float(divergence_threshold) ** 2
    u_max = np.zeros((b, m)) if use_rk4 else np.full((b, m), np.nan)
    idx = s.regressor_index()
    covered = (s.E is None and idx is not None
               and kernel_supports(has_D=s.has_D and S > 1))
    if compiled and not covered:
        raise DesignError("the compiled steps do not cover this loop", key="simulate.method")
    if covered and compiled is not False:
        c = np.ascontiguousarray
        lo = s.limits.lower if s.limits is not None else np.full(m, -np.inf)
        hi = s.limits.upper if s.limits is not None else np.full(m, np.inf)
        nu = s.nu
        if mu is not None:
            numu = nu * mu
            nulam, V, Vi = (np.zeros((S, b, m_K), complex), np.eye(m_K, dtype=complex),
                            np.eye(m_K, dtype=complex))
        else:
            numu = np.zeros_like(nu)
            lam, V, Vi = eig
            nulam = nu[:, :, None] * np.asarray(lam, dtype=complex)
        Ce = s.Ce_eps if (S > 1 and s.Ce_eps is not None) else np.zeros((b, 1, N))
        zc = c(z[:, :, 0])
        n_done, j = fixed_strang_steps(
            z=zc, K=K, h=h, n_steps=n_steps, is_rec=is_rec, A0=c(s.A0), Bp=c(s.Bp),
            Bo=c(s.Bo), Klqr_z=c(s.K0, dtype=float), Ce=c(Ce), Phi=c(s.Phi), G_s=c(s.Gam),
            numM=c(nu[:, :, None, None] * s.M), hnumu_half=c(0.5 * h * numu),
            hnumu_full=c(h * numu), use_mu=mu is not None, nulam=c(nulam),
            V=c(V, dtype=complex), Vi=c(Vi, dtype=complex), BtPz=c(s.C_e, dtype=float),
            any_nu=bool(np.any(nu > 0)), phi_idx=c(idx), p=s.p if S > 1 else 0,
            adapt_y=S > 1, obs_applied=s.obs_applied, use_rk4=use_rk4, n_delay=n_delay,
            has_lim=s.limits is not None, lower=c(lo, dtype=float), upper=c(hi, dtype=float),
            thr2=thr2, rec_z=rec_z, rec_K=rec_K,
            rec_udel=rec_udel if n_delay else np.zeros((b, 1, m)), alive=alive,
            div_t=div_t, div_norm=div_norm, last_rec=last_rec,
            r_steps=None if r_tab is None else c(r_tab[0]),
            r_half=None if r_tab is None else c(r_tab[1]),
            r_end=None if r_tab is None else c(r_tab[2]),
            Ez=s.Ez, Kff=s.Kff, chains=s.limits.chains if s.limits is not None else (),
            u_max=u_max, A0_split=s.A0_split)
        return _solution(rec_idx, h, j, rec_z, rec_K, rec_udel, alive, div_t, div_norm,
                         last_rec, n_done, True, u_max)
    gain = _GainFlow(s, mu, eig, h)
    hist = np.zeros((max(n_delay, 1), 4, b, m, 1)) if n_delay else None
    hA0, hBu = h * s.A0, h * (s.Bp + s.Bo)

    def boundary_eps(step):
        """ε at a step boundary (for the gain flow; only needed with D terms and K_y)."""
        if not (s.has_D and S > 1):
            return None
        u_del = hist[step % n_delay, 0] if n_delay else None
        r = r_tab[0][step] if r_tab is not None else None
        return s.inputs(z, K, u_del, r)[3]

    def record(j, step):
        rec_z[:, j] = z[:, :, 0]
        rec_K[:, :, j] = K
        if n_delay:
            rec_udel[:, j] = hist[step % n_delay, 0, :, :, 0]
        last_rec[alive] = j

    with np.errstate(all="ignore"):
        j = 0
        record(0, 0)
        gain.advance(z, K, boundary_eps(0), 0.5)
        for step in range(n_steps):
            if use_rk4:
                u1 = np.abs(_rk4_step(s, z, K, h, step, hist, n_delay, r_tab)[:, :, 0])
                np.maximum(u_max, np.where(alive[:, None], u1, 0.0), out=u_max)
            else:
                _linear_step(s, z, K, hA0, hBu)
            nrm = (z.mT @ z).ravel()
            if not nrm.max() <= thr2:
                bad = alive & ~(nrm <= thr2)
                div_t[bad] = (step + 1) * h
                div_norm[bad] = np.sqrt(nrm[bad])
                alive &= ~bad
                z[bad] = 0.0
                K[:, bad] = 0.0
                if not alive.any():
                    n_steps = step + 1
                    break
            last = step + 1 == n_steps
            if is_rec[step + 1]:
                gain.advance(z, K, boundary_eps(step + 1), 0.5)
                j += 1
                record(j, step + 1)
                if not last:
                    gain.advance(z, K, boundary_eps(step + 1), 0.5)
            else:
                gain.advance(z, K, boundary_eps(step + 1), 1.0)
    return _solution(rec_idx, h, j, rec_z, rec_K, rec_udel, alive, div_t, div_norm, last_rec,
                     n_steps, False, u_max)


def _solution(rec_idx, h, j, rec_z, rec_K, rec_udel, alive, div_t, div_norm, last_rec,
              n_steps, compiled, u_max) -> FixedSolution:
    n_keep = j + 1
    return FixedSolution(
        t=np.asarray(rec_idx[:n_keep], dtype=float) * h, z=rec_z[:, :n_keep],
        K=rec_K[:, :, :n_keep], u_del=rec_udel[:, :n_keep] if rec_udel is not None else None,
        alive=alive, diverged_time=div_t, diverged_norm=div_norm, last_sample=last_rec,
        n_steps=int(n_steps), h=float(h), compiled=compiled, u_abs_max=u_max)


class _GainFlow:
    """Exact flow of the OCM gain equations (Eqs. 6-7) with the states frozen.

    For each stacked gain ``K_s`` (s = 0: ``K_x`` with ``φ = Phi_0 z``; s = 1: ``K_y`` with
    ``φ = ε``): ``K += h φ1(h nu σ M) (c + nu M K φ) (Γ φ)^T``, ``c = C_e z``.
    """

    def __init__(self, s: LoopSystem, mu, eig, h):
        self.Phi = s.Phi                                 # (S, b, d, N)
        self.G = s.Gam                                   # (S, b, d, d)
        self.BtPz = s.C_e
        self.h = h
        self.mu = mu
        self.eig = eig
        nu = s.nu
        self.numM = nu[:, :, None, None] * s.M           # (S, b, m, m)
        self.any_nu = bool(np.any(nu > 0))
        if mu is not None:
            numu = nu[:, :, None, None] * mu              # (S, b, 1, 1), ≤ 0
            self.hnumu = {0.5: 0.5 * h * numu, 1.0: h * numu}
        else:
            self.nulam = nu[:, :, None, None] * eig[0][:, None]   # (S, b, m, 1)

    def advance(self, z, K, eps, frac):
        """``K ← K(t + frac·h)`` in place, states ``z`` frozen (ε given when D ≠ 0)."""
        phi = self.Phi @ z                                # (S, b, d, 1)
        if eps is not None and phi.shape[0] > 1:
            phi[1, :, :eps.shape[1]] = eps
        g = self.G @ phi
        hh = frac * self.h
        if self.any_nu:
            X = phi.mT @ g                                # σ = φ^T Γ φ, (S, b, 1, 1)
            r0 = self.numM @ (K @ phi)
            r0 += self.BtPz @ z
            if self.mu is not None:
                X *= self.hnumu[frac]
                X -= 1e-300
                ph = np.expm1(X)
                ph /= X
                ph *= hh
                r0 *= ph
            else:
                lam, V, Vi = self.eig
                X = X * (hh * self.nulam) - 1e-300
                q = (Vi @ r0) * (np.expm1(X) / X)
                r0 = (V @ q).real
                r0 *= hh
        else:
            r0 = hh * (self.BtPz @ z)
        K += r0 @ g.mT


def _rk4_step(s: LoopSystem, z, K, h, step, hist, n_delay, r_tab):
    """One classical RK4 step of the states with frozen gains, in place (the loop's input
    path :meth:`LoopSystem.inputs` at each stage); returns ``u`` at its start."""
    if r_tab is not None:
        r0, rm, r1 = r_tab[0][step], r_tab[1][step], r_tab[2][step]
    else:
        r0 = rm = r1 = None
    if n_delay:
        buf = hist[step % n_delay]
        d0, d1, d2, d3 = buf[0], buf[1], buf[2], buf[3]
    else:
        buf = None
        d0 = d1 = d2 = d3 = None

    def deriv(zz, u_del, r):
        u, uo, ua, _ = s.inputs(zz, K, u_del, r)
        return s.rates(zz, uo, ua, r), u

    k1, u1 = deriv(z, d0, r0)
    k2, u2 = deriv(z + (0.5 * h) * k1, d1, rm)
    k3, u3 = deriv(z + (0.5 * h) * k2, d2, rm)
    k4, u4 = deriv(z + h * k3, d3, r1)
    if buf is not None:
        buf[0], buf[1], buf[2], buf[3] = u1, u2, u3, u4
    k2 += k3
    k2 *= 2.0
    k1 += k4
    k1 += k2
    k1 *= h / 6.0
    z += k1
    return u1


def _linear_step(s: LoopSystem, z, K, hA0, hBu):
    """The same step for the linear loop: ``z ← Σ_{k≤4} (A_z h)^k / k! z`` (Horner).

    ``u = G z`` with ``G = K_0 + E Σ_s K_s Φ_s`` (with ``K_y`` and feed-through, ``u``
    solves ``(I - K_y (D_p - D_c)) u = G z``).
    """
    G = (K @ s.Phi).sum(axis=0) if K.shape[0] > 1 else K[0] @ s.Phi[0]
    if s.E is not None:
        G = s.E @ G
    G += s.K0
    if K.shape[0] > 1 and s.has_D:
        Ky = K[1, :, :, :s.p]
        G = np.linalg.solve(np.eye(G.shape[1]) - Ky @ (s.Dp - s.Dc), G)
    T = hBu @ G
    T += hA0
    v = T @ z
    v *= 0.25
    v += z
    v = T @ v
    v *= 1.0 / 3.0
    v += z
    v = T @ v
    v *= 0.5
    v += z
    v = T @ v
    z += v
