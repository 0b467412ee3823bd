"""Time-delay margins of the asymptotic OCM closed loop (Eqs. 22-28).

A delay ``τ`` [s] on the control signal turns the asymptotic closed loop of Eq. (18) into
the retarded delay-differential system (Eq. 22)

    X'(t) = A_0 X(t) + A_1 X(t - τ),      A_1 = B_u K_u  (rank m),

where ``u = K_u X`` is the control computed from the full state ``X = [x; x̂; x_ref]`` and
``B_u`` is where the *delayed* control ``u(t - τ)`` enters.  Its delay margin ``t_d`` is the
smallest ``τ > 0`` at which a characteristic root of

    det(λ I - A_0 - A_1 e^{-λτ}) = 0

reaches the imaginary axis (``λ = jω``).  Two exact algorithms are provided and must agree:

* ``"pencil"`` (Chen, Gu & Nett, Systems & Control Letters 26, 1995): ``jω`` is an
  eigenvalue of ``A_0 + z A_1`` with ``|z| = 1`` iff ``-jω`` is one of its conjugate
  ``A_0 + z^-1 A_1``, so the Kronecker sum ``(A_0 + z A_1) ⊕ (A_0 + z^-1 A_1)`` is
  singular; times ``z`` this is the quadratic pencil
  ``z² (A_1 ⊗ I) + z (A_0 ⊕ A_0) + (I ⊗ A_1)`` of size ``n²`` (linearized to ``2 n²``).
  Its unit-circle eigenvalues ``z_k = e^{-jθ_k}`` give ``τ_k = θ_k / ω_k``.
* ``"frequency"``: break the loop at the delayed signal, ``L(s) = K_u (sI - A_0)^-1 B_u``
  (m×m, positive feedback).  Since
  ``det(sI - A_0 - B_u K_u e^{-sτ}) = det(sI - A_0) det(I - e^{-sτ} L(s))``, a crossing at
  ``jω`` needs an eigenvalue ``μ`` of ``L(jω)`` with ``e^{-jωτ} μ = 1``, i.e. ``|μ| = 1``
  and ``ωτ = arg μ (mod 2π)``.  The frequencies where ``σ_max(L(jω)) = 1`` are the
  imaginary-axis eigenvalues of the 2n×2n Hamiltonian
  ``H = [[A_0, B_u B_u^T], [-K_u^T K_u, -A_0^T]]`` (zeros of ``I - L(-s)^T L(s)``), refined
  by Brent's method.  For ``m = 1`` (``|L| = σ_max``) they are the crossings.  For
  ``m > 1`` the eigenvalues of ``L(jω)`` are tabulated on ``[0, ω_ub]``, with
  ``ω_ub = ||A_0|| + ||K_u|| ||B_u||`` beyond which ``|μ| ≤ σ_max < 1``, on a log grid
  enriched with the σ_max = 1 frequencies, the resonances of ``A_0`` and approximate
  seeds from the ``2 n m`` Kronecker matrix of ``L(s) ⊗ L(-s)``; eigenvalue branches are
  matched between grid points and every crossing of ``|μ| = 1`` is bisected to machine
  precision on the number of eigenvalues outside the unit circle.  ``L(jω)``
  comes from one complex Schur form of ``A_0`` (O(n² m) per frequency).

See ``docs/delay_margins.md`` for the derivations and the check of the paper's Eqs. (26)-(28).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq, linear_sum_assignment

from ..errors import DesignError
from ..models.linear_model import LinearModel
from .ocm import OcmDesign, asymptotic_closed_loop, s_from_nu

__all__ = [
    "DelayMargin",
    "DelayMarginCurve",
    "DelayedLoop",
    "delayed_closed_loop",
    "delay_margin",
    "delay_margin_ocm",
    "delay_margin_curve",
    "scalar_delay_margin",
]


@dataclass(frozen=True)
class DelayMargin:
    """Delay margin of ``X' = A_0 X + A_1 X(t - τ)``.

    Attributes
    ----------
    tau : float
        Delay margin ``t_d`` [s]: the smallest ``τ > 0`` at which stability is lost; ``0``
        when the loop is unstable without delay, ``inf`` when it is stable for every delay.
    omega : float
        Crossing frequency ``ω_gc`` [rad/s] at ``τ = t_d`` (``nan`` unless finite).
    status : str
        ``"finite"``, ``"unstable_at_zero"`` or ``"delay_independent"``.
    method : str
        Algorithm used: ``"pencil"``, ``"frequency"`` or ``"closed_form"``.
    """

    tau: float
    omega: float
    status: str
    method: str

    @property
    def is_finite(self) -> bool:
        """Whether ``0 < t_d < ∞``."""
        return self.status == "finite"


@dataclass(frozen=True)
class DelayMarginCurve:
    """Delay margin along a list of ``(nu_x, nu_y)`` (Fig. 1).

    Attributes
    ----------
    nu_x, nu_y : ndarray, shape (k,)
        OCM modification parameters [-].
    s : ndarray, shape (k,)
        ``s = 1/nu_x + 1/nu_y`` [-] (Eq. 17).
    tau : ndarray, shape (k,)
        Delay margins [s] (``0``: unstable without delay, ``inf``: delay independent).
    omega : ndarray, shape (k,)
        Crossing frequencies [rad/s] (``nan`` unless finite).
    status : ndarray of str, shape (k,)
        Status of each point (see :class:`DelayMargin`).
    method : str
        Algorithm used for every point.
    """

    nu_x: np.ndarray
    nu_y: np.ndarray
    s: np.ndarray
    tau: np.ndarray
    omega: np.ndarray
    status: np.ndarray
    method: str


@dataclass(frozen=True)
class DelayedLoop:
    """Delayed loop ``X' = A_0 X + B_u u(t - τ)``, ``u = K_u X`` (Eq. 22).

    Attributes
    ----------
    A0 : ndarray, shape (N, N)
        Undelayed dynamics [1/s] (everything in A_cl∞ that does not pass through the
        delayed control).
    B_u : ndarray, shape (N, m)
        Where the delayed control enters.
    K_u : ndarray, shape (m, N)
        Control law ``u = K_u X``.
    at : str
        ``"both"``, ``"plant"`` or ``"generic"``.
    """

    A0: np.ndarray
    B_u: np.ndarray
    K_u: np.ndarray
    at: str = "generic"

    @property
    def A1(self) -> np.ndarray:
        """Delayed-state matrix ``A_1 = B_u K_u`` [1/s] (rank ≤ m)."""
        return self.B_u @ self.K_u

    @property
    def n_states(self) -> int:
        return self.A0.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B_u.shape[1]

    def undelayed(self) -> np.ndarray:
        """``A_0 + A_1``: the closed loop at ``τ = 0`` (equals A_cl∞ of Eq. 18)."""
        return self.A0 + self.A1

    def loop_gain(self, omega) -> np.ndarray:
        """Broken-loop gain ``L(jω) = K_u (jωI - A_0)^-1 B_u`` at each ω [rad/s].

        The loop of Eq. (22) broken at the delayed control (the ``"frequency"`` method of
        the module docstring).

        Parameters
        ----------
        omega : float or array_like, shape (k,)
            Frequencies ω [rad/s] (a scalar gives ``k = 1``); ``jω`` must not be an
            eigenvalue of ``A_0``.

        Returns
        -------
        ndarray, shape (k, m, m)
            Complex gains with the positive-feedback convention: a root ``jω`` of the
            delay system needs ``det(I - e^{-jωτ} L(jω)) = 0``.

        Examples
        --------
        >>> import numpy as np
        >>> loop = DelayedLoop(A0=np.array([[-1.0]]), B_u=np.array([[1.0]]),
        ...                    K_u=np.array([[-2.0]]))             # L(s) = -2 / (s + 1)
        >>> L = loop.loop_gain([0.0, 1.0])
        >>> L.shape
        (2, 1, 1)
        >>> np.round(L[:, 0, 0], 12)
        array([-2.+0.j, -1.+1.j])
        """
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        loop = _BrokenLoop(self.A0, self.B_u, self.K_u)
        return np.stack([loop(w) for w in omega])


def delayed_closed_loop(design: OcmDesign, plant: LinearModel, s: float, *, at: str = "both",
                        include_reference: bool = True) -> DelayedLoop:
    """Split the asymptotic closed loop A_cl∞ (Eq. 18) into undelayed and delayed parts.

    The control is ``u = (K_lqr - K_ad) x̂ + K_ad x_ref``, ``K_ad = s K_unit`` (Eq. 17).

    * ``at="both"`` (Eq. 22): ``u(t - τ)`` reaches the plant and the observer,
      ``x' = A_p x + B_p u_τ``, ``y = C_p x + D_p u_τ``, ``ŷ = C_c x̂ + D_c u_τ`` and
      ``x̂' = A_c x̂ + B_c u_τ + L (y - ŷ) = (A_c - L C_c) x̂ + L C_p x + (B_c + L ΔD) u_τ``
      with ``ΔD = D_p - D_c``; so ``B_u = [B_p; B_c + L ΔD; 0]``.
    * ``at="plant"``: only the plant input is delayed.  The plant's output feed-through acts
      on what the plant receives, ``y = C_p x + D_p u_τ``, while the observer's own copies
      use the undelayed command, ``x̂' = ... + B_c u - L D_c u + L D_p u_τ``; so
      ``B_u = [B_p; L D_p; 0]`` and ``[0; B_c - L D_c; 0] K_u`` stays in ``A_0``.

    In both cases ``A_0 = A_cl∞(s) - B_u K_u`` and ``A_0 + A_1 = A_cl∞(s)``.

    Parameters
    ----------
    design : OcmDesign
        Controller quantities (model, ``K_lqr``, ``L``, ``K_unit``).
    plant : LinearModel
        True plant.
    s : float
        ``s = 1/nu_x + 1/nu_y ≥ 0`` [-] (Eq. 17); ``0`` is the baseline LQG loop.
    at : {"both", "plant"}
        Where the delay acts.
    include_reference : bool
        Keep the ``x_ref`` states (``X = [x; x̂; x_ref]``, size ``n_p + 2 n_c``).  With
        ``False`` they are dropped (``X = [x; x̂]``): ``x_ref' = A_ref x_ref`` is not
        delayed and is decoupled (block triangular), with ``A_ref`` Hurwitz, so the
        delay margin is the same and the problem is smaller.

    Raises
    ------
    DesignError
        For a negative or non-finite ``s`` or an unknown ``at``.
    """
    if at not in ("both", "plant"):
        raise DesignError(f"at must be 'both' or 'plant', got {at!r}", key="delay.at")
    s = float(s)
    if not (np.isfinite(s) and s >= 0):
        raise DesignError(f"s = 1/nu_x + 1/nu_y must be finite and >= 0, got {s}", key="delay.nu")
    acl = asymptotic_closed_loop(design, plant)
    mdl = design.model
    n_p, n_c, m = plant.n_states, mdl.n_states, mdl.n_inputs
    K_ad = s * design.K_unit
    K_u = np.hstack([np.zeros((m, n_p)), design.K_lqr - K_ad, K_ad])
    if at == "both":
        B_obs = mdl.B + design.L @ (plant.D - mdl.D)
    else:
        B_obs = design.L @ plant.D
    B_u = np.vstack([plant.B, B_obs, np.zeros((n_c, m))])
    A0 = acl.A_0 + s * acl.A_1 - B_u @ K_u
    if not include_reference:
        keep = n_p + n_c
        A0, B_u, K_u = A0[:keep, :keep], B_u[:keep], K_u[:, :keep]
    return DelayedLoop(A0=A0, B_u=B_u, K_u=K_u, at=at)


def delay_margin(A0, A1=None, *, B_u=None, K_u=None, method: str = "auto",
                 max_pencil_states: int = 20) -> DelayMargin:
    """Exact delay margin of ``x' = A_0 x + A_1 x(t - τ)``.

    Parameters
    ----------
    A0 : array_like, shape (n, n)
        Undelayed dynamics [1/s].
    A1 : array_like, shape (n, n), optional
        Delayed-state matrix [1/s].  Give either ``A1`` or the factors ``B_u``, ``K_u``
        (``A_1 = B_u K_u``); without factors a rank-revealing SVD of ``A1`` is used.
    B_u : array_like, shape (n, m), optional
    K_u : array_like, shape (m, n), optional
        Broken-loop factors, ``L(s) = K_u (sI - A_0)^-1 B_u`` (positive feedback).
    method : {"auto", "pencil", "frequency"}
        ``"pencil"``: Chen-Gu-Nett pencil (size ``2 n²``); ``"frequency"``: broken loop
        ``L(jω)`` (a 2n Hamiltonian, plus a bracketed frequency scan when m > 1);
        ``"auto"``: pencil when
        ``n ≤ max_pencil_states`` else frequency.
    max_pencil_states : int
        Largest ``n`` accepted by the pencil method (its cost grows as ``(2 n²)³``).

    Returns
    -------
    DelayMargin
        ``tau`` [s] and ``omega`` [rad/s]; ``status`` ``"unstable_at_zero"`` when
        ``A_0 + A_1`` is not Hurwitz (``τ = 0``), ``"delay_independent"`` when no root
        reaches ``jω, ω > 0`` for any delay.  Roots at ``λ = 0`` are never delay-induced
        (``e^{-0·τ} = 1``), so ``ω = 0`` candidates are discarded.

    Raises
    ------
    DesignError
        For inconsistent shapes, an unknown method, or the pencil method on more than
        ``max_pencil_states`` states.
    """
    A0, B_u, K_u = _factors(A0, A1, B_u, K_u)
    n = A0.shape[0]
    if method not in _METHODS:
        raise DesignError(f"method must be one of {_METHODS}, got {method!r}", key="delay.method")
    if method == "auto":
        method = "pencil" if n <= max_pencil_states else "frequency"
    if method == "pencil" and n > max_pencil_states:
        raise DesignError(
            f"the Chen-Gu-Nett pencil method is limited to {max_pencil_states} states "
            f"(its eigenproblem has size 2n² = {2 * n * n}); this delayed loop has {n}: "
            "use method='frequency' or raise max_pencil_states", key="delay.method")
    A1m = B_u @ K_u
    if _unstable(A0 + A1m):
        return DelayMargin(0.0, float("nan"), "unstable_at_zero", method)
    if B_u.shape[1] == 0:
        return DelayMargin(float("inf"), float("nan"), "delay_independent", method)
    if method == "pencil":
        cands = _pencil_crossings(A0, A1m)
    else:
        cands = _frequency_crossings(A0, B_u, K_u)
    return _pick(cands, method)


def delay_margin_ocm(design: OcmDesign, plant: LinearModel, nu_x: float, nu_y: float = np.inf,
                     *, at: str = "both", method: str = "auto", adapt_y: bool = True,
                     max_pencil_states: int = 20) -> DelayMargin:
    """Delay margin of the asymptotic OCM loop (Eq. 22) at one ``(nu_x, nu_y)``.

    Parameters
    ----------
    design : OcmDesign
    plant : LinearModel
    nu_x, nu_y : float
        OCM modification parameters (> 0; ``inf`` switches a term off) [-].
    at : {"both", "plant"}
        Where the delay acts (see :func:`delayed_closed_loop`).
    method : {"auto", "pencil", "frequency"}
        See :func:`delay_margin`; applied to the ``n_p + n_c`` plant/observer states (the
        decoupled, undelayed reference model does not change the margin).
    adapt_y : bool
        Whether ``K_y`` is adapted (``s = 1/nu_x`` alone when not).
    max_pencil_states : int
        See :func:`delay_margin`.

    Raises
    ------
    DesignError
        For ``nu ≤ 0`` or nan, or as :func:`delay_margin`.
    """
    s = _s_checked(nu_x, nu_y, adapt_y)
    loop = delayed_closed_loop(design, plant, float(s), at=at, include_reference=False)
    return delay_margin(loop.A0, B_u=loop.B_u, K_u=loop.K_u, method=method,
                        max_pencil_states=max_pencil_states)


def delay_margin_curve(design: OcmDesign, plant: LinearModel, nu_values, nu_y=None, *,
                       at: str = "both", method: str = "auto", adapt_y: bool = True,
                       max_pencil_states: int = 20) -> DelayMarginCurve:
    """Delay margin along ``nu_x = nu_values`` (Fig. 1: ``nu_y = nu_x``).

    Parameters
    ----------
    design : OcmDesign
    plant : LinearModel
    nu_values : array_like, shape (k,)
        Values of ``nu_x`` (> 0) [-].
    nu_y : float or array_like, optional
        ``nu_y`` for each point; ``None`` (default) sets ``nu_y = nu_x`` (the diagonal).
    at, method, adapt_y, max_pencil_states
        As :func:`delay_margin_ocm`.

    Returns
    -------
    DelayMarginCurve
    """
    nu_x = np.atleast_1d(np.asarray(nu_values, dtype=float)).ravel()
    nu_y = nu_x.copy() if nu_y is None else np.broadcast_to(
        np.asarray(nu_y, dtype=float), nu_x.shape).copy()
    s = _s_checked(nu_x, nu_y, adapt_y)
    if method not in _METHODS:
        raise DesignError(f"method must be one of {_METHODS}, got {method!r}", key="delay.method")
    loop0 = delayed_closed_loop(design, plant, 0.0, at=at, include_reference=False)
    loop1 = delayed_closed_loop(design, plant, 1.0, at=at, include_reference=False)
    # A0, B_u are affine in s and K_u = K_u(0) + s (K_u(1) - K_u(0)): build once, reuse.
    dA0, dK = loop1.A0 - loop0.A0, loop1.K_u - loop0.K_u
    tau, omega = np.empty(s.size), np.empty(s.size)
    status = np.empty(s.size, dtype=object)
    used = method
    for i, si in enumerate(s):
        dm = delay_margin(loop0.A0 + si * dA0, B_u=loop0.B_u, K_u=loop0.K_u + si * dK,
                          method=method, max_pencil_states=max_pencil_states)
        tau[i], omega[i], status[i], used = dm.tau, dm.omega, dm.status, dm.method
    return DelayMarginCurve(nu_x=nu_x, nu_y=nu_y, s=s, tau=tau, omega=omega,
                            status=status.astype(str), method=used)


def scalar_delay_margin(a: float, b: float, c: float, k_star: float, l: float) -> DelayMargin:
    """Closed-form delay margin of the scalar OCM loop (Eqs. 21-27, corrected).

    The loop of Eq. (22) with ``u = k* x̂`` delayed at the plant and the observer,
    ``x' = a x + b k* x̂(t - τ)``, ``x̂' = (a - l c) x̂ + l c x + b k* x̂(t - τ)``, has the
    characteristic function ``(λ - a + l c)(λ - a - b k* e^{-λτ})``: the observer-error mode
    ``λ = a - l c`` is delay independent and the rest is ``λ = a + β e^{-λτ}``, ``β = b k*``.
    At ``λ = jω``: ``|β|² = a² + ω²`` (the positive root of Eq. 26,
    ``ω_gc = sqrt(β² - a²)``) and ``e^{-jωτ} = (jω - a)/β``, so

        t_d = atan2(-ω/β, -a/β) mod 2π / ω_gc,

    which for ``β < 0`` (the paper's ``b = -3, k* > 0``) is ``arccos(-a/(b k*)) / ω_gc``.
    The paper's Eq. (27) prints ``arccos(a/(b k*))`` (sign of the argument lost): at
    ``nu_x = nu_y = 1`` that gives its 0.160 s, the exact value is 0.1413 s.

    Parameters
    ----------
    a, b, c : float
        Scalar plant ``x' = a x + b u``, ``y = c x`` (Eqs. 19-20) [1/s], [-], [-].
    k_star : float
        Asymptotic gain ``k* = k_lqr + (1/nu_x + 1/nu_y) a_ref / b`` [-].
    l : float
        Observer gain [1/s].

    Returns
    -------
    DelayMargin
        With ``method="closed_form"``.
    """
    a, b, c, k_star, l = (float(v) for v in (a, b, c, k_star, l))
    beta = b * k_star
    if a - l * c >= 0 or a + beta >= 0:
        return DelayMargin(0.0, float("nan"), "unstable_at_zero", "closed_form")
    if beta * beta <= a * a:
        return DelayMargin(float("inf"), float("nan"), "delay_independent", "closed_form")
    omega = np.sqrt(beta * beta - a * a)
    theta = np.mod(np.arctan2(-omega / beta, -a / beta), 2 * np.pi)
    return DelayMargin(float(theta / omega), float(omega), "finite", "closed_form")


# --------------------------------------------------------------------------- private

_METHODS = ("auto", "pencil", "frequency")
_UNIT_TOL = 1e-6      # |z| = 1 and |μ| = 1 acceptance
_IMAG_TOL = 1e-6      # relative |Re λ| accepted as on the imaginary axis (after polishing)
_HAM_TOL = 1e-3       # relative |Re λ| of Hamiltonian eigenvalues kept as candidates
_KRON_MAX = 400       # largest 2nm for which the Kronecker seeds are computed
_DECADES = 8          # frequency span [ω_ub 1e-8, ω_ub] tabulated for m > 1
_ZERO_W = 1e-9        # relative ω below which a crossing is λ = 0 (never delay-induced)


def _s_checked(nu_x, nu_y, adapt_y):
    nx = np.asarray(nu_x, dtype=float)
    ny = np.asarray(nu_y, dtype=float)
    for name, v in (("nu_x", nx), ("nu_y", ny if adapt_y else np.ones(1))):
        if np.any(np.isnan(v)) or np.any(v <= 0):
            raise DesignError(f"{name} must be > 0 (inf switches the term off), got {v}",
                              key=f"delay.{name}")
    return s_from_nu(nx, ny, adapt_y=adapt_y)


def _factors(A0, A1, B_u, K_u):
    A0 = np.asarray(A0, dtype=float)
    if A0.ndim == 0:
        A0 = A0.reshape(1, 1)
    n = A0.shape[0]
    if A0.shape != (n, n):
        raise DesignError(f"A0 must be square, got shape {A0.shape}", key="delay.A0")
    if B_u is not None or K_u is not None:
        if A1 is not None or B_u is None or K_u is None:
            raise DesignError("give either A1 or both B_u and K_u", key="delay.A1")
        try:
            B_u = np.asarray(B_u, dtype=float).reshape(n, -1)
            K_u = np.asarray(K_u, dtype=float).reshape(-1, n)
        except ValueError:
            raise DesignError(f"B_u must have {n} rows and K_u {n} columns",
                              key="delay.B_u") from None
        if B_u.shape[1] != K_u.shape[0]:
            raise DesignError(f"B_u {B_u.shape} and K_u {K_u.shape} do not match",
                              key="delay.B_u")
        return A0, B_u, K_u
    if A1 is None:
        raise DesignError("give A1 or B_u and K_u", key="delay.A1")
    A1 = np.asarray(A1, dtype=float).reshape(np.shape(A1) or (1, 1))
    if A1.shape != (n, n):
        raise DesignError(f"A1 must be {n}x{n}, got shape {A1.shape}", key="delay.A1")
    U, sv, Vt = np.linalg.svd(A1)
    r = int(np.sum(sv > 1e-12 * max(1.0, sv[0] if sv.size else 0.0)))
    return A0, U[:, :r] * sv[:r], Vt[:r]


def _unstable(M):
    ev = np.linalg.eigvals(M)
    return bool(ev.real.max() >= -1e-12 * max(1.0, np.abs(ev).max()))


def _pick(cands, method):
    """Smallest ``τ`` among ``(τ, ω)`` crossings."""
    cands = [(t, w) for t, w in cands if np.isfinite(t) and t > 0]
    if not cands:
        return DelayMargin(float("inf"), float("nan"), "delay_independent", method)
    tau, omega = min(cands)
    return DelayMargin(float(tau), float(omega), "finite", method)


def _pencil_crossings(A0, A1):
    """Chen-Gu-Nett: unit-circle eigenvalues of ``z² (A1⊗I) + z (A0⊕A0) + I⊗A1``."""
    n = A0.shape[0]
    I = np.eye(n)
    N = n * n
    M2 = np.kron(A1, I)
    M1 = np.kron(A0, I) + np.kron(I, A0)
    M0 = np.kron(I, A1)
    Abig = np.zeros((2 * N, 2 * N))
    Bbig = np.zeros((2 * N, 2 * N))
    Abig[:N, N:] = np.eye(N)
    Abig[N:, :N] = -M0
    Abig[N:, N:] = -M1
    Bbig[:N, :N] = np.eye(N)
    Bbig[N:, N:] = M2
    ab = sla.eig(Abig, Bbig, right=False, homogeneous_eigvals=True)
    alpha, beta = ab[0], ab[1]
    big = np.maximum(np.abs(alpha), np.abs(beta))
    ok = (np.abs(beta) > 1e-10 * big) & (big > 0)
    z = alpha[ok] / beta[ok]
    z = z[np.abs(np.abs(z) - 1) < 1e2 * _UNIT_TOL]
    scale = max(1.0, np.linalg.norm(A0, 1) + np.linalg.norm(A1, 1))
    out = []
    for zk in z:
        zk = zk / abs(zk)
        ev = np.linalg.eigvals(A0 + zk * A1)
        for lam in ev[np.abs(ev.real) < 1e2 * _IMAG_TOL * scale]:
            res = _polish_theta(A0, A1, -np.angle(zk), lam)
            if res is None:
                continue
            theta, omega = res
            if omega < 0:                          # conjugate crossing: (z̄, -jω)
                theta, omega = -theta, -omega
            if omega <= 1e-9 * scale:              # λ = 0 is never delay-induced
                continue
            out.append((np.mod(theta, 2 * np.pi) / omega, omega))
    return out


def _polish_theta(A0, A1, theta, lam0, iters=4):
    """Newton on ``Re λ(θ) = 0`` for the eigenvalue of ``A0 + e^{-jθ} A1`` nearest ``lam0``."""
    scale = max(1.0, np.linalg.norm(A0, 1) + np.linalg.norm(A1, 1))
    lam = lam0
    for _ in range(iters):
        z = np.exp(-1j * theta)
        w, vl, vr = sla.eig(A0 + z * A1, left=True, right=True)
        k = int(np.argmin(np.abs(w - lam)))
        lam = w[k]
        y, x = vl[:, k], vr[:, k]
        d = (y.conj() @ (-1j * z * A1) @ x) / (y.conj() @ x)   # dλ/dθ
        if abs(lam.real) < 1e-14 * scale or abs(d.real) < 1e-300:
            break
        step = lam.real / d.real
        if abs(step) > 0.1:                       # not a transversal crossing: keep raw
            break
        theta -= step
    if abs(lam.real) > _IMAG_TOL * scale:
        return None
    return theta, lam.imag


class _BrokenLoop:
    """``L(jω) = K (jωI - A0)^-1 B`` from the complex Schur form ``A0 = Z T Z^H``.

    One O(n³) factorization, then O(n² m) triangular solves per frequency.
    """

    def __init__(self, A0, B, K):
        T, Z = sla.schur(np.asarray(A0, dtype=complex), output="complex")
        self.T = T
        self.Bz = Z.conj().T @ B
        self.Kz = K @ Z
        self._diag = np.diag_indices(T.shape[0])

    def __call__(self, omega):
        M = -self.T
        M[self._diag] += 1j * omega
        return self.Kz @ sla.solve_triangular(M, self.Bz, check_finite=False)

    def sigma_max(self, omega):
        Lw = self(omega)
        return abs(Lw[0, 0]) if Lw.shape == (1, 1) else np.linalg.norm(Lw, 2)

    def n_outside(self, omega):
        """Number of eigenvalues of ``L(jω)`` with modulus > 1."""
        return int(np.sum(np.abs(np.linalg.eigvals(self(omega))) > 1.0))

    def unit_eig(self, omega):
        """Eigenvalue of ``L(jω)`` whose modulus is closest to 1."""
        mu = np.linalg.eigvals(self(omega))
        return mu[int(np.argmin(np.abs(np.abs(mu) - 1.0)))]


def _frequency_crossings(A0, B, K, per_decade=64):
    """Broken-loop method (see the module docstring); returns ``(τ, ω)`` crossings.

    ``σ_max(L(jω)) = 1`` exactly at the imaginary-axis eigenvalues ``jω`` of the
    Hamiltonian ``H = [[A0, B B^T], [-K^T K, -A0^T]]`` (zeros of ``I - L~ L``); for
    ``m = 1`` these are the crossings.  For ``m > 1`` the count of eigenvalues of ``L(jω)``
    outside the unit circle is tabulated on ``[0, ω_ub]`` (log grid plus the σ_max = 1
    frequencies, the resonances of ``A0`` and Kronecker seeds), branches are matched
    between grid points and every crossing is bisected to machine precision.  ``ω_ub = ||A0|| + ||K|| ||B||`` is a guaranteed bound: above it
    ``|μ| ≤ σ_max(L) ≤ ||K|| ||B|| / (ω - ||A0||) < 1``.
    """
    n, m = B.shape
    loop = _BrokenLoop(A0, B, K)
    roots = _sigma_one_frequencies(A0, B, K, loop)
    if m == 1:
        return [(np.mod(np.angle(loop(w)[0, 0]), 2 * np.pi) / w, w) for w in roots]
    w_ub = (np.linalg.norm(A0, 2) + np.linalg.norm(K, 2) * np.linalg.norm(B, 2)) * (1 + 1e-9)
    w_lo = w_ub * 10.0 ** (-_DECADES)
    grid = [np.geomspace(w_lo, w_ub, int(per_decade * _DECADES) + 1)]
    for r in roots:
        grid.append(r * (1 + np.array([-1e-9, 0.0, 1e-9])))
    lam = np.diag(loop.T)
    res, damp = np.abs(lam.imag), np.abs(lam.real)
    sel = (res > w_lo) & (res < w_ub)
    if np.any(sel):                                # resolve lightly damped resonances
        offs = np.array([-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0])
        grid.append((res[sel][:, None] + damp[sel][:, None] * offs).ravel())
    if 2 * n * m <= _KRON_MAX:                    # approximate |μ| = 1 seeds (see below)
        grid.append(_kron_seeds(A0, B, K))
    w = np.unique(np.concatenate([np.ravel(x) for x in grid]))
    w = w[(w > 0) & (w <= w_ub)]
    if np.abs(lam).min() > 1e-12 * max(1.0, np.abs(lam).max()):
        w = np.concatenate([[0.0], w])             # L(0) finite: bracket low crossings too
    w, mus = _tabulate(loop, w)
    extra = _near_touch_points(w, mus)             # resolve |μ| - 1 dipping to 0 in a cell
    if extra.size:
        w, mus = _tabulate(loop, np.unique(np.concatenate([w, extra])))
    out = []
    for i in range(w.size - 1):
        if mus[i] is None or mus[i + 1] is None:
            continue
        for wx in _cell_crossings(loop, w[i], mus[i], w[i + 1], mus[i + 1], 0):
            mu = loop.unit_eig(wx)
            if wx > _ZERO_W * w_ub and abs(abs(mu) - 1.0) < _UNIT_TOL:
                out.append((np.mod(np.angle(mu), 2 * np.pi) / wx, wx))
    return out


def _tabulate(loop, w):
    """Eigenvalues of ``L(jω)`` on a grid (``None`` at a pole on the axis)."""
    mus = []
    for x in w:
        try:
            mus.append(np.linalg.eigvals(loop(x)))
        except (np.linalg.LinAlgError, ValueError):
            mus.append(None)
    return w, mus


def _near_touch_points(w, mus, depth=32, thresh=0.1):
    """Extra frequencies around grid points where a tracked ``|μ| - 1`` has a local
    minimum of its magnitude below ``thresh`` without changing sign (a near-tangent
    crossing pair could hide inside one cell)."""
    extra = []
    prev = None
    r_prev2 = r_prev = None
    for i, mu in enumerate(mus):
        if mu is None:
            prev, r_prev2, r_prev = None, None, None
            continue
        if prev is not None:
            ia, ib = linear_sum_assignment(np.abs(prev[:, None] - mu[None, :]))
            mu = mu[ib[np.argsort(ia)]]
        r = np.abs(mu) - 1.0
        if r_prev2 is not None:
            dip = ((np.abs(r_prev) < np.abs(r_prev2)) & (np.abs(r_prev) < np.abs(r))
                   & (np.abs(r_prev) < thresh) & (r_prev * r > 0) & (r_prev * r_prev2 > 0))
            if np.any(dip):
                extra.append(np.linspace(w[i - 2], w[i], 2 * depth + 1))
        prev, r_prev2, r_prev = mu, r_prev, r
    return np.concatenate(extra) if extra else np.empty(0)


def _kron_seeds(A0, B, K):
    """Approximate frequencies where ``L(jω)`` has a unit-modulus eigenvalue.

    ``|μ| = 1`` makes ``μ μ̄ = 1`` an eigenvalue of ``L(jω) ⊗ L(-jω)``, so such ω are
    imaginary-axis eigenvalues of ``[[A0 ⊗ I, B ⊗ K], [-K ⊗ B, -I ⊗ A0]]`` (2nm); its
    eigenvalues are clustered (``A0 ⊗ I`` repeats each eigenvalue m times) and therefore
    only used, loosely filtered, as extra grid points.
    """
    n, m = B.shape
    Im = np.eye(m)
    M = np.block([[np.kron(A0, Im), np.kron(B, K)], [-np.kron(K, B), -np.kron(Im, A0)]])
    ev = np.linalg.eigvals(M)
    sel = np.abs(ev.real) < 1e-2 * np.maximum(np.abs(ev), 1.0)
    wk = np.abs(ev.imag[sel])
    wk = wk[wk > 0]
    return (wk[:, None] * (1 + np.array([-1e-2, -1e-3, 0.0, 1e-3, 1e-2]))).ravel()


def _cell_crossings(loop, wa, mua, wb, mub, depth):
    """Frequencies in ``[wa, wb]`` where an eigenvalue branch of ``L(jω)`` crosses ``|μ| = 1``.

    Branches are matched between the ends (optimal assignment); a cell with several
    crossings is split until each holds one, which is then bisected on the number of
    eigenvalues outside the unit circle (robust to eigenvalue ordering).
    """
    ia, ib = linear_sum_assignment(np.abs(mua[:, None] - mub[None, :]))
    out_a, out_b = np.abs(mua[ia]) > 1.0, np.abs(mub[ib]) > 1.0
    n_cross = int(np.sum(out_a != out_b))
    if n_cross == 0:
        return []
    if n_cross > 1 and depth < 60 and wb - wa > 1e-12 * wb:
        wm = 0.5 * (wa + wb)
        mum = np.linalg.eigvals(loop(wm))
        return (_cell_crossings(loop, wa, mua, wm, mum, depth + 1)
                + _cell_crossings(loop, wm, mum, wb, mub, depth + 1))
    ca, cb = int(out_a.sum()), int(out_b.sum())
    if ca == cb:
        return []
    while wb - wa > 4 * np.finfo(float).eps * wb:
        wm = 0.5 * (wa + wb)
        if wm <= wa or wm >= wb:
            break
        if loop.n_outside(wm) == ca:
            wa = wm
        else:
            wb = wm
    return [0.5 * (wa + wb)]


def _sigma_one_frequencies(A0, B, K, loop):
    """Refined ``ω > 0`` with ``σ_max(L(jω)) = 1`` from the Hamiltonian's eigenvalues."""
    H = np.block([[A0, B @ B.T], [-K.T @ K, -A0.T]])
    ev = np.linalg.eigvals(H)
    scale = max(1.0, np.abs(ev).max())
    w_c = np.abs(ev.imag[np.abs(ev.real) < _HAM_TOL * np.maximum(np.abs(ev), 1.0)])
    w_c = np.unique(w_c[w_c > _ZERO_W * scale])

    def g(w):
        return loop.sigma_max(w) - 1.0

    roots = []
    for w0 in w_c:
        try:
            w = _refine_root(g, w0)
        except (np.linalg.LinAlgError, ValueError):   # pole of L on the axis
            continue
        if w is not None:
            roots.append(w)
    return np.unique(np.round(np.asarray(roots), 13)) if roots else np.empty(0)


def _refine_root(g, w0):
    """Root of ``g`` near ``w0`` by Brent's method in a growing bracket; ``None`` if none."""
    g0 = g(w0)
    if g0 == 0.0:
        return w0
    for rel in (1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-3, 1e-2):
        for lo, hi in ((w0 * (1 - rel), w0), (w0, w0 * (1 + rel))):
            glo = g(lo) if lo != w0 else g0
            ghi = g(hi) if hi != w0 else g0
            if glo * ghi <= 0:
                return brentq(g, lo, hi, xtol=1e-15 * w0, rtol=4 * np.finfo(float).eps,
                              maxiter=200)
    return w0 if abs(g0) < 1e-9 else None          # tangent touch or spurious candidate
