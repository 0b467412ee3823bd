"""The closed adaptive loop as one description (Eqs. 1-7, 46-49).

A batch of ``b`` loops with state ``z`` (plant, observer, reference model and any extra
states such as the flutter loop's tracking integrator)::

    z' = A_0 z + B_p u_a + B_o u_o + E_z r(t)                      (states)
    u  = K_0 z + K_ff r + E Σ_s K_s φ_s,   φ_0 = Phi_0 z,  φ_1 = ε  (commanded input, Eq. 5)
    K_s' = (c + nu_s M K_s φ_s) (Γ_s φ_s)^T,   c = B^T P e = C_e z   (Eqs. 6-7)

``u_a = lim(u(t - τ))`` reaches the plant and its sensors (``B_p`` holds the plant's input
columns *and* the observer's measurement term ``L D_p``), ``u_o = u(t - τ)`` (or ``u_a``
with ``obs_applied``) the observer's model (``B_o = B_c - L D_c`` rows).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from .inputs import InputLimits

__all__ = ["LoopSystem", "LoopSamples"]


@dataclass(frozen=True)
class LoopSamples:
    """Samples of a run of a :class:`LoopSystem`, the part both engines return.

    Attributes
    ----------
    t : ndarray, shape (k,)
        Sample times reached [s] (all of them unless every member diverged).
    z : ndarray, shape (b, k, N)
    K : ndarray, shape (S, b, k, m_K, d)
    u_del : ndarray, shape (b, k, m) or None
        Delayed commanded input ``u(t - τ)`` at the samples (``None`` without delay).
    alive : ndarray of bool, shape (b,)
    diverged_time, diverged_norm : ndarray, shape (b,)
        When and at what ``‖z‖`` a member was stopped (NaN if it was not).
    last_sample : ndarray of int, shape (b,)
        Index of each member's last valid sample.
    n_steps : int
        Steps taken (accepted steps of the adaptive engine).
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


@dataclass(frozen=True)
class LoopSystem:
    """The closed loop of a batch of ``b`` adaptive loops (the module docstring's equations).

    The one description every time-domain run is built as (scalar, two-state, transient
    grids, verify and the flutter-suppression loop) and both engines run
    (:func:`ocmsweep.core.fixed_step.integrate_fixed`,
    :func:`ocmsweep.core.integrator.integrate_adaptive`).  :meth:`inputs` is the one input
    path: what the plant and its sensors receive (``u_a``) and what the observer's model
    receives (``u_o``).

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
    limits : InputLimits or None
        Limits on what reaches the plant (Eq. 33); ``u_a = limits.apply(u)``.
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
    A0_split : tuple of ndarray, optional
        ``(A_s, U, V)`` with ``A0[0] = A_s + U V`` (one member; shapes (N, N), (N, r),
        (r, N)): a sparse part and a low-rank one (an observer's output injection
        ``L C``), which the compiled steps multiply separately; checked to rounding.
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
    limits: Optional[InputLimits]
    obs_applied: bool
    Ce_eps: Optional[np.ndarray]
    Dp: Optional[np.ndarray]
    Dc: Optional[np.ndarray]
    p: int
    Ez: Optional[np.ndarray]
    Kff: Optional[np.ndarray]
    weight: np.ndarray
    A0_split: Optional[tuple] = None

    def __post_init__(self):
        has_D = self.Dp is not None and bool(np.any(self.Dp != 0) or np.any(self.Dc != 0))
        object.__setattr__(self, "has_D", has_D)
        if self.A0_split is not None:
            A_s, U, V = self.A0_split
            scale = np.abs(self.A0).max(initial=0.0)
            if self.A0.shape[0] != 1 or not np.allclose(A_s + U @ V, self.A0[0], rtol=0.0,
                                                        atol=1e-12 * max(scale, 1.0)):
                raise ValueError("A0_split does not reproduce A0 (one member, to rounding)")

    @property
    def lim(self) -> Optional[Callable]:
        """``lim(u)`` for ``u`` of shape (..., m), or ``None`` without limits."""
        return self.limits.apply if self.limits is not None else None

    def rates(self, z, u_o, u_a, r=None):
        """``z' = A_0 z + B_p u_a + B_o u_o + E_z r`` (the states' right-hand side).

        Parameters
        ----------
        z : ndarray, shape (b, N, 1)
            Loop state.
        u_o, u_a : ndarray, shape (b, m, 1)
            Observer and applied inputs (from :meth:`inputs`).
        r : ndarray, shape (q,), optional
            Command at this time (used with ``Ez``).

        Returns
        -------
        ndarray, shape (b, N, 1)

        Examples
        --------
        >>> import numpy as np
        >>> from ocmsweep.core.loop import LoopSystem
        >>> s = LoopSystem(A0=-np.eye(1)[None], Bp=np.ones((1, 1, 1)), Bo=np.zeros((1, 1, 1)),
        ...                K0=np.zeros((1, 1)), E=None, Phi=np.zeros((0, 1, 1, 1)),
        ...                Gam=np.zeros((0, 1, 1, 1)), nu=np.zeros((0, 1)), M=np.zeros((1, 1)),
        ...                C_e=np.zeros((1, 1)), limits=None, obs_applied=False, Ce_eps=None,
        ...                Dp=None, Dc=None, p=0, Ez=None, Kff=None, weight=np.zeros((0, 1, 1)))
        >>> s.rates(np.ones((1, 1, 1)), np.zeros((1, 1, 1)), np.full((1, 1, 1), 3.0)).ravel()
        array([2.])
        """
        if u_a is u_o:
            dz = self.A0 @ z + (self.Bp + self.Bo) @ u_a
        else:
            dz = self.A0 @ z + self.Bp @ u_a + self.Bo @ u_o
        if self.Ez is not None and r is not None:
            dz += (r @ self.Ez.T)[..., None, :, None]
        return dz

    def regressor_index(self):
        """Indices ``i`` with ``φ_0 = z[i]`` when ``Phi_0`` is a plain selection, else None.

        Rows of zeros (padding) may follow the selected rows; they are not listed.

        Returns
        -------
        ndarray of int, shape (n_x,), or None

        Examples
        --------
        >>> import numpy as np
        >>> from ocmsweep.core.loop import LoopSystem
        >>> Phi = np.zeros((1, 1, 3, 4)); Phi[0, 0, 0, 2] = Phi[0, 0, 1, 0] = 1.0
        >>> s = LoopSystem(A0=np.zeros((1, 4, 4)), Bp=np.zeros((1, 4, 1)),
        ...                Bo=np.zeros((1, 4, 1)), K0=np.zeros((1, 4)), E=None, Phi=Phi,
        ...                Gam=np.zeros((1, 1, 3, 3)), nu=np.zeros((1, 1)), M=np.zeros((1, 1)),
        ...                C_e=np.zeros((1, 4)), limits=None, obs_applied=False, Ce_eps=None,
        ...                Dp=None, Dc=None, p=0, Ez=None, Kff=None, weight=np.ones((1, 1, 3)))
        >>> s.regressor_index().tolist()
        [2, 0]
        """
        if not self.Phi.shape[0]:
            return None
        P0 = self.Phi[0]
        nz = np.any(P0[0] != 0, axis=1)
        n_x = int(nz.sum())
        if not np.all(nz[:n_x]):
            return None
        idx = np.argmax(P0[0, :n_x], axis=1)
        sel = np.zeros_like(P0[0])
        sel[np.arange(n_x), idx] = 1.0
        if not all(np.array_equal(sel, P0[i]) for i in range(P0.shape[0])):
            return None
        return idx.astype(np.int64)

    def route(self, u):
        """What each part receives of the input ``u`` (..., m, 1): ``(u_o, u_a)``.

        The plant and its sensors get ``u_a = lim(u)`` (Eq. 33 limits, if any); the
        observer's model gets ``u``, or ``u_a`` when ``obs_applied``.  ``u`` is the commanded
        input, delayed when the loop has a delay.  The one place that decides it (the
        compiled steps of :mod:`ocmsweep.core.kernels` do the same, tested against it).

        Parameters
        ----------
        u : ndarray, shape (..., m, 1)
            Commanded (or delayed commanded) input [units of ``u``].

        Returns
        -------
        u_o, u_a : ndarray, shape (..., m, 1)
            What the observer's model and what the plant and its sensors receive.

        Examples
        --------
        >>> import numpy as np
        >>> from ocmsweep.core.inputs import InputLimits
        >>> from ocmsweep.core.loop import LoopSystem
        >>> s = LoopSystem(A0=np.zeros((1, 1, 1)), Bp=np.ones((1, 1, 1)), Bo=np.zeros((1, 1, 1)),
        ...                K0=np.zeros((1, 1)), E=None, Phi=np.zeros((0, 1, 1, 1)),
        ...                Gam=np.zeros((0, 1, 1, 1)), nu=np.zeros((0, 1)), M=np.zeros((1, 1)),
        ...                C_e=np.zeros((1, 1)), limits=InputLimits.build(1, bound=2.0),
        ...                obs_applied=False, Ce_eps=None, Dp=None, Dc=None, p=0, Ez=None,
        ...                Kff=None, weight=np.zeros((0, 1, 1)))
        >>> [v.ravel().tolist() for v in s.route(np.full((1, 1, 1), 5.0))]
        [[5.0], [2.0]]
        """
        ua = self.lim(u[..., 0])[..., None] if self.lim else u
        return (ua if self.obs_applied else u), ua

    def inputs(self, z, K, u_del=None, r=None):
        """Commanded ``u``, observer ``u_o``, applied ``u_a`` inputs and ε, shapes (·, ·, 1).

        ``u = K_0 z + K_ff r + E Σ_s K_s φ_s`` (Eq. 5 with the adaptive gains), ``u_a =
        lim(u(t - τ))`` to the plant (Eq. 1), ``u_o = u(t - τ)`` (or ``u_a`` when
        ``obs_applied``) to the observer (Eq. 2), ``ε = y - ŷ``.  Without delay and with
        ``K_y`` and direct feed-through, ``u`` solves the algebraic loop through ``ε``.

        Parameters
        ----------
        z : ndarray, shape (..., N, 1)
            Loop state ``[x; x̂; x_ref]`` (e.g. (b, N, 1), or (k, b, N, 1) for ``k``
            samples) [units of the model's states].
        K : ndarray, shape (S, ..., m_K, d)
            Stacked adaptive gains: ``K[0]`` is ``K_x``, ``K[1, ..., :p]`` is ``K_y`` when
            ``S = 2`` (the padding columns are unused).
        u_del : ndarray, shape (..., m, 1), optional
            Delayed commanded input ``u(t - τ)`` [units of ``u``]; ``None`` without delay
            (then ``u_a = lim(u(t))``).
        r : ndarray, shape (q,) or (k, q), optional
            Command at the current time (or at each of ``k`` sample times, with ``z`` of
            shape (k, b, N, 1)) [units of ``r``]; only used through ``K_ff``.

        Returns
        -------
        u, u_o, u_a : ndarray, shape (..., m, 1)
            Commanded, observer and applied inputs [units of ``u``].
        eps : ndarray, shape (..., p, 1) or None
            ``ε = y - ŷ`` (``Ce_eps z`` plus the feed-through terms); ``None`` when
            ``Ce_eps`` is ``None``.

        Examples
        --------
        See :func:`ocmsweep.core.simulate.simulate` (``method="adaptive"``), which builds the
        :class:`LoopSystem` of Eqs. (1)-(7); :func:`integrate_adaptive` calls this at every
        stage.
        """
        base = self.K0 @ z
        adj = K[0] @ (self.Phi[0] @ z) if self.nu.shape[0] else None
        if self.Kff is not None and r is not None:
            rr = r @ self.Kff.T
            base = base + (rr[:, None] if rr.ndim == 1 else rr[:, None, :, None])
        Ky = K[1, ..., :self.p] if K.shape[0] > 1 else None
        eps0 = self.Ce_eps @ z if self.Ce_eps is not None else None
        if u_del is not None:
            uo, ua = self.route(u_del)
            eps = eps0 + self.Dp @ ua - self.Dc @ uo if (eps0 is not None and self.has_D) else eps0
            if Ky is not None:
                adj = adj + Ky @ eps
            return base + self._rows(adj), uo, ua, eps
        if Ky is None or not self.has_D:
            if Ky is not None:
                adj = adj + Ky @ eps0
            u = base + self._rows(adj) if adj is not None else base
            uo, ua = self.route(u)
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
            uo, ua = self.route(u)
            u_new = base + Ky @ (eps0 + self.Dp @ ua - self.Dc @ uo)
            done = np.allclose(u_new, u, rtol=1e-13, atol=1e-300)
            u = u_new
            if done:
                break
        uo, ua = self.route(u)
        return u, uo, ua, eps0 + self.Dp @ ua - self.Dc @ uo

    def phi(self, z, eps):
        """Regressors ``φ_s`` (S, b, d, 1) at states ``z`` (ε given when it has D terms).

        ``φ_0 = x̂`` (the regressor of the ``K_x`` law, Eq. 6) and ``φ_1 = ε = y - ŷ`` (the
        ``K_y`` law, Eq. 7), zero-padded to ``d`` rows.

        Parameters
        ----------
        z : ndarray, shape (b, N, 1)
            Loop state ``[x; x̂; x_ref]`` [units of the model's states].
        eps : ndarray, shape (b, p, 1) or None
            Full ``ε`` including the feed-through terms (the last output of
            :meth:`inputs`); used only when the loop has direct feed-through and ``S = 2``,
            otherwise ``φ_1 = Phi_1 z`` and ``None`` may be passed.

        Returns
        -------
        ndarray, shape (S, b, d, 1)
            ``φ_s`` for each stacked gain.

        Examples
        --------
        See :func:`ocmsweep.core.simulate.simulate` (``method="adaptive"``), which builds the
        :class:`LoopSystem`; :func:`integrate_adaptive` calls this at every stage.
        """
        ph = self.Phi @ z
        if eps is not None and ph.shape[0] > 1 and self.has_D:
            ph[1, :, :eps.shape[1]] = eps
        return ph
