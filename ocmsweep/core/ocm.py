"""Optimal Control Modification: reference model, asymptotic gain and A_cl∞.

With infinite learning rates the OCM laws (Eqs. 6-7) settle at (Eqs. 15-17)

    K_ad∞ = -(B_c^T A_ref^-T P B_c)^-1 B_c^T P G_x · s,   s = 1/nu_x + 1/nu_y,

(``G_x`` the 0/1 mask of adapted states, Eq. 50; identity by default).  Eq. (16) is
printed with ``1/nu_x``; deriving it from Eq. (7) gives ``1/nu_y``, which is what is
used here.  The closed loop of plant, observer and reference model is Eq. (18):

    d/dt [x; x̂; x_ref] = A_cl∞ [x; x̂; x_ref],   A_cl∞ = A_0 + s A_1,

where ``A_1`` has rank m (number of inputs).  Because the ``x_ref`` block is decoupled
(block upper-triangular), the spectrum of A_cl∞ is that of ``A_ref`` together with that
of the upper-left block ``F(s) = F_0 - s U V^T`` (plant and observer states).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..errors import DesignError
from ..models.linear_model import LinearModel
from .lqg import kalman, lqr, ltr_process_noise

__all__ = [
    "OcmDesign",
    "AsymptoticClosedLoop",
    "design_ocm",
    "reference_model",
    "lyapunov_P",
    "asymptotic_gain",
    "asymptotic_closed_loop",
    "s_from_nu",
]


@dataclass(frozen=True)
class OcmDesign:
    """Baseline LQG plus the OCM quantities computed on the controller's model.

    Attributes
    ----------
    model : LinearModel
        Controller's model (A_c, B_c, C_c, D_c).
    K_lqr : ndarray, shape (m, n_c)
        LQR gain, ``u_nom = K_lqr x̂`` (Eq. 3).
    L : ndarray, shape (n_c, p)
        Kalman observer gain (Eq. 2), with LTR when ``rho`` is set (Eq. 31).
    rho : float or None
        LTR parameter used for ``L`` (``None``: no LTR).
    A_ref : ndarray, shape (n_c, n_c)
        Hurwitz reference model (Eq. 4).
    P : ndarray, shape (n_c, n_c)
        Solution of ``P A_ref + A_ref^T P + Q = 0``.
    K_unit : ndarray, shape (m, n_c)
        Asymptotic gain per unit ``s``: ``K_ad∞ = s · K_unit`` (Eqs. 17, 50).
    G_x : ndarray, shape (n_c, n_c)
        0/1 diagonal mask of the adapted states (Eq. 50).
    """

    model: LinearModel
    K_lqr: np.ndarray
    L: np.ndarray
    rho: float | None
    A_ref: np.ndarray
    P: np.ndarray
    K_unit: np.ndarray
    G_x: np.ndarray

    @property
    def observer_gain_norm(self) -> float:
        """Spectral norm ``||L||_2`` of the observer gain (Fig. 9 titles)."""
        return float(np.linalg.norm(self.L, 2))

    def K_ad(self, s: float) -> np.ndarray:
        """``K_ad∞`` at ``s = 1/nu_x + 1/nu_y`` (Eq. 17).

        ``K_ad∞ = s · K_unit`` multiplies the tracking error ``e = x_ref - x̂`` in the
        asymptotic control law ``u∞ = K_lqr x̂ + K_ad∞ e`` (Eq. 17; with the mask ``G_x`` of
        Eq. 50).

        Parameters
        ----------
        s : float
            ``s = 1/nu_x + 1/nu_y ≥ 0`` [-] (see :func:`s_from_nu`); ``0`` is the baseline
            (no adaptation).

        Returns
        -------
        ndarray, shape (m, n_c)
            The asymptotic adaptive gain ``K_ad∞``.

        Examples
        --------
        The scalar system of Eqs. (19)-(20) (``a = 1``, ``b = -3``, ``q = r = 1``): the paper's
        ``k* = k_lqr + s a_ref/b`` (Section III.A, ``e = -x̂``) is ``K_lqr - K_ad∞(s)``.

        >>> import numpy as np
        >>> from ocmsweep.core.ocm import asymptotic_closed_loop, design_ocm
        >>> from ocmsweep.models.linear_model import LinearModel
        >>> m = LinearModel.from_matrices([[1.0]], [[-3.0]], [[1.0]])    # Eqs. (19)-(20)
        >>> I = np.eye(1)
        >>> d = design_ocm(m, Q_lqr=I, R_lqr=I, Q_est=I, R_est=I, Q_lyap=I)
        >>> d.K_lqr.round(4), d.A_ref.round(4)        # paper: k_lqr = 1.3874
        (array([[1.3874]]), array([[-3.1623]]))
        >>> d.K_ad(2.0).round(4)                        # nu_x = nu_y = 1
        array([[-2.1082]])
        >>> np.allclose(d.K_lqr - d.K_ad(2.0), d.K_lqr + 2.0 * d.A_ref / m.B)
        True
        """
        return s * self.K_unit


@dataclass(frozen=True)
class AsymptoticClosedLoop:
    """``A_cl∞ = A_0 + s A_1`` of Eq. (18) and its reduced plant/observer block.

    Attributes
    ----------
    A_0, A_1 : ndarray, shape (n_p + 2 n_c, n_p + 2 n_c)
        Full closed-loop matrix at ``s = 0`` and its derivative in ``s``.
    F_0 : ndarray, shape (n_p + n_c, n_p + n_c)
        Upper-left (plant, observer) block at ``s = 0``: the baseline LQG loop.
    U : ndarray, shape (n_p + n_c, m)
    Vt : ndarray, shape (m, n_p + n_c)
        Low-rank factors with ``F(s) = F_0 - s U Vt``.
    A_ref : ndarray
        The decoupled reference-model block.
    """

    A_0: np.ndarray
    A_1: np.ndarray
    F_0: np.ndarray
    U: np.ndarray
    Vt: np.ndarray
    A_ref: np.ndarray

    @property
    def F_1(self) -> np.ndarray:
        """``dF/ds = -U Vt``."""
        return -self.U @ self.Vt

    def matrix(self, nu_x: float, nu_y: float = np.inf, *, adapt_y: bool = True) -> np.ndarray:
        """Full ``A_cl∞`` (Eq. 18) at one ``(nu_x, nu_y)``.

        Parameters
        ----------
        nu_x : float
            OCM modification parameter of the ``K_x`` law (Eq. 6), > 0 [-]; ``inf`` switches
            its term off.
        nu_y : float
            OCM modification parameter of the ``K_y`` law (Eq. 7), > 0 [-]; default ``inf``
            (no ``K_y`` term).
        adapt_y : bool
            Whether the ``K_y`` term adapts; ``False`` ignores ``nu_y`` (``s = 1/nu_x``).

        Returns
        -------
        ndarray, shape (n_p + 2 n_c, n_p + 2 n_c)
            ``A_cl∞ = A_0 + s A_1`` with ``s = 1/nu_x + 1/nu_y`` (Eq. 17), acting on the
            state ``[x; x̂; x_ref]`` (plant, observer, reference model) [1/s].

        Examples
        --------
        The scalar system of Eqs. (19)-(20): at ``nu_x = nu_y = 1`` the upper-left block is
        Eq. (21), ``[[a, b k*], [l c, a - l c + b k*]]`` with ``k* = k_lqr + s a_ref/b``.

        >>> import numpy as np
        >>> from ocmsweep.core.ocm import asymptotic_closed_loop, design_ocm
        >>> from ocmsweep.models.linear_model import LinearModel
        >>> m = LinearModel.from_matrices([[1.0]], [[-3.0]], [[1.0]])    # Eqs. (19)-(20)
        >>> I = np.eye(1)
        >>> d = design_ocm(m, Q_lqr=I, R_lqr=I, Q_est=I, R_est=I, Q_lyap=I)
        >>> cl = asymptotic_closed_loop(d, m)
        >>> cl.matrix(1.0, 1.0).round(4)
        array([[  1.    , -10.4868,   6.3246],
               [  2.4142, -11.901 ,   6.3246],
               [  0.    ,   0.    ,  -3.1623]])
        >>> np.array_equal(cl.matrix(1.0, adapt_y=False), cl.matrix(1.0, 5.0, adapt_y=False))
        True
        """
        return self.A_0 + s_from_nu(nu_x, nu_y, adapt_y=adapt_y) * self.A_1

    def reduced(self, s: float) -> np.ndarray:
        """Plant/observer block ``F(s)`` whose eigenvalues decide stability.

        A_cl∞ (Eq. 18) is block upper-triangular, so its eigenvalues are those of
        ``F(s) = F_0 - s U Vt`` together with those of ``A_ref``.

        Parameters
        ----------
        s : float
            ``s = 1/nu_x + 1/nu_y ≥ 0`` [-] (Eq. 17; see :func:`s_from_nu`).

        Returns
        -------
        ndarray, shape (n_p + n_c, n_p + n_c)
            ``F(s)``, the upper-left (plant ``x``, observer ``x̂``) block of A_cl∞ [1/s].

        Examples
        --------
        >>> import numpy as np
        >>> from ocmsweep.core.ocm import asymptotic_closed_loop, design_ocm
        >>> from ocmsweep.models.linear_model import LinearModel
        >>> m = LinearModel.from_matrices([[1.0]], [[-3.0]], [[1.0]])    # Eqs. (19)-(20)
        >>> I = np.eye(1)
        >>> d = design_ocm(m, Q_lqr=I, R_lqr=I, Q_est=I, R_est=I, Q_lyap=I)
        >>> cl = asymptotic_closed_loop(d, m)
        >>> cl.reduced(2.0).round(4)
        array([[  1.    , -10.4868],
               [  2.4142, -11.901 ]])
        >>> np.array_equal(cl.reduced(2.0), cl.matrix(1.0, 1.0)[:2, :2])
        True
        """
        return self.F_0 - s * (self.U @ self.Vt)


def design_ocm(model: LinearModel, *, Q_lqr, R_lqr, Q_est, R_est, Q_lyap,
               rho: float | None = None, G_x=None, A_ref=None) -> OcmDesign:
    """Design the baseline LQG and the asymptotic OCM gain on the controller's model.

    Parameters
    ----------
    model : LinearModel
        Controller's model (A_c, B_c, C_c, D_c).
    Q_lqr, R_lqr : ndarray
        LQR weights; ``(A_c, B_c) ⇒ K_lqr``.
    Q_est, R_est : ndarray
        Kalman weights (``Q_est`` is ``Q_0`` before LTR); ``(A_c, C_c) ⇒ L``.
    Q_lyap : ndarray
        ``Q`` of the Lyapunov equation for ``P``.
    rho : float, optional
        LTR parameter of Eq. (31); ``None`` for none.
    G_x : array_like, optional
        Diagonal (vector) or full 0/1 mask of adapted states (Eq. 50).
    A_ref : ndarray, optional
        An explicit Hurwitz reference model; default ``A_c + B_c K_lqr`` (Eq. 4).

    Returns
    -------
    OcmDesign
        ``K_lqr``, ``L``, ``A_ref``, ``P``, ``K_unit`` and ``G_x`` on the controller's model.

    Raises
    ------
    DesignError
        With ``key`` set to the design step at fault.

    Examples
    --------
    The scalar system of Eqs. (19)-(20) with ``q = r = 1`` (paper: ``k_lqr = 1.3874``,
    ``l = 2.4142``):

    >>> import numpy as np
    >>> from ocmsweep.models.linear_model import LinearModel
    >>> m = LinearModel.from_matrices([[1.0]], [[-3.0]], [[1.0]])
    >>> I = np.eye(1)
    >>> d = design_ocm(m, Q_lqr=I, R_lqr=I, Q_est=I, R_est=I, Q_lyap=I)
    >>> round(float(d.K_lqr[0, 0]), 4), round(float(d.L[0, 0]), 4)
    (1.3874, 2.4142)
    >>> d.A_ref.round(4), d.K_unit.round(4)
    (array([[-3.1623]]), array([[-1.0541]]))
    """
    A, B, C = model.A, model.B, model.C
    try:
        K_lqr = lqr(A, B, Q_lqr, R_lqr).K
    except DesignError as exc:
        raise exc.with_key("design.lqr") from None
    try:
        L = kalman(A, C, ltr_process_noise(Q_est, B, rho), R_est).L
    except DesignError as exc:
        raise exc.with_key("design.kalman") from None
    if A_ref is None:
        A_ref = reference_model(A, B, K_lqr)
    else:
        A_ref = np.asarray(A_ref, dtype=float)
        if A_ref.shape != A.shape:
            raise DesignError(f"must be {A.shape[0]}x{A.shape[0]}, got {A_ref.shape}",
                              key="design.reference_A")
        _require_hurwitz(A_ref, "design.reference_A")
    try:
        P = lyapunov_P(A_ref, Q_lyap)
    except DesignError as exc:
        raise exc.with_key("design.lyapunov_Q") from None
    n = A.shape[0]
    if G_x is None:
        G = np.eye(n)
    else:
        G = np.asarray(G_x, dtype=float)
        G = np.diag(G) if G.ndim == 1 else G
        if G.shape != (n, n):
            raise DesignError(f"must have {n} diagonal entries, got shape {G.shape}",
                              key="design.adapt_mask")
    K_unit = asymptotic_gain(B, A_ref, P, G)
    return OcmDesign(model=model, K_lqr=K_lqr, L=L, rho=rho, A_ref=A_ref, P=P,
                     K_unit=K_unit, G_x=G)


def reference_model(A_c, B_c, K_lqr) -> np.ndarray:
    """``A_ref = A_c + B_c K_lqr`` (Eq. 4), checked Hurwitz.

    Parameters
    ----------
    A_c : array_like, shape (n_c, n_c)
        State matrix of the controller's model [1/s].
    B_c : array_like, shape (n_c, m)
        Input matrix of the controller's model.
    K_lqr : array_like, shape (m, n_c)
        LQR gain in the paper's sign convention ``u_nom = K_lqr x̂`` (Eq. 3).

    Returns
    -------
    ndarray, shape (n_c, n_c)
        The reference model ``A_ref`` [1/s].

    Raises
    ------
    DesignError
        With key ``design.lqr`` when ``A_ref`` is not Hurwitz.

    Examples
    --------
    The scalar system of Eqs. (19)-(20) with the paper's ``k_lqr = 1.3874``:

    >>> reference_model([[1.0]], [[-3.0]], [[1.3874]]).round(4)
    array([[-3.1622]])
    """
    A_ref = np.asarray(A_c) + np.asarray(B_c) @ np.asarray(K_lqr)
    _require_hurwitz(A_ref, "design.lqr")
    return A_ref


def lyapunov_P(A_ref, Q) -> np.ndarray:
    """Solve ``P A_ref + A_ref^T P + Q = 0`` for symmetric ``P`` (Section II).

    ``P`` is the matrix of the OCM laws (Eqs. 6-7) and of ``K_ad∞`` (Eq. 17).

    Parameters
    ----------
    A_ref : array_like, shape (n_c, n_c)
        Hurwitz reference model (Eq. 4) [1/s].
    Q : array_like, shape (n_c, n_c)
        Symmetric positive definite weight of the Lyapunov equation.

    Returns
    -------
    ndarray, shape (n_c, n_c)
        The symmetric (positive definite, for a Hurwitz ``A_ref``) solution ``P``.

    Raises
    ------
    DesignError
        When ``Q`` has the wrong shape or is not symmetric positive definite.

    Examples
    --------
    Scalar: ``2 a_ref p + q = 0``, so ``p = 1 / (2 sqrt(10))`` for ``a_ref = -sqrt(10)``:

    >>> import numpy as np
    >>> P = lyapunov_P([[-np.sqrt(10.0)]], [[1.0]])
    >>> P.round(6)
    array([[0.158114]])
    >>> bool(np.isclose(P[0, 0], 1 / (2 * np.sqrt(10.0))))
    True
    """
    A_ref = np.asarray(A_ref, dtype=float)
    Q = np.asarray(Q, dtype=float)
    n = A_ref.shape[0]
    if Q.shape != (n, n):
        raise DesignError(f"Q must be {n}x{n}, got shape {Q.shape}")
    if not np.allclose(Q, Q.T) or np.linalg.eigvalsh((Q + Q.T) / 2).min() <= 0:
        raise DesignError("Q must be symmetric positive definite")
    P = sla.solve_continuous_lyapunov(A_ref.T, -Q)
    return (P + P.T) / 2


def asymptotic_gain(B_c, A_ref, P, G_x=None) -> np.ndarray:
    """Asymptotic OCM gain per unit ``s``: ``-(B^T A_ref^-T P B)^-1 B^T P G_x`` (Eqs. 17, 50).

    Parameters
    ----------
    B_c : array_like, shape (n_c, m)
        Input matrix of the controller's model (full column rank).
    A_ref : array_like, shape (n_c, n_c)
        Hurwitz reference model (Eq. 4) [1/s].
    P : array_like, shape (n_c, n_c)
        Solution of ``P A_ref + A_ref^T P + Q = 0`` (:func:`lyapunov_P`).
    G_x : array_like, shape (n_c, n_c), optional
        Full 0/1 mask of the adapted states (Eq. 50); default the identity (all states
        adapt, Eq. 17).

    Returns
    -------
    ndarray, shape (m, n_c)
        ``K_unit``, with ``K_ad∞ = s · K_unit`` and ``s = 1/nu_x + 1/nu_y``.

    Raises
    ------
    DesignError
        When ``B_c^T A_ref^-T P B_c`` is singular.

    Examples
    --------
    Scalar: ``K_unit = -a_ref/b`` whatever ``p`` (so the paper's ``k* = k_lqr + s a_ref/b``
    of Section III.A, where ``e = -x̂``); for Eqs. (19)-(20), ``a_ref = -sqrt(10)``, ``b = -3``:

    >>> import numpy as np
    >>> a_ref = -np.sqrt(10.0)
    >>> asymptotic_gain([[-3.0]], [[a_ref]], lyapunov_P([[a_ref]], [[1.0]])).round(4)
    array([[-1.0541]])
    >>> asymptotic_gain([[-3.0]], [[a_ref]], [[7.0]]).round(4)
    array([[-1.0541]])
    >>> asymptotic_gain(np.eye(2), -np.eye(2), np.eye(2), G_x=np.diag([1.0, 0.0]))
    array([[1., 0.],
           [0., 0.]])
    """
    B = np.asarray(B_c, dtype=float)
    n = B.shape[0]
    G = np.eye(n) if G_x is None else np.asarray(G_x, dtype=float)
    M = B.T @ np.linalg.solve(np.asarray(A_ref).T, P @ B)
    if np.linalg.cond(M) > 1e12:
        raise DesignError("B_c^T A_ref^-T P B_c is singular (cond = %.3g); "
                          "B_c must have full column rank" % np.linalg.cond(M),
                          key="model.B")
    return -np.linalg.solve(M, B.T @ P @ G)


def asymptotic_closed_loop(design: OcmDesign, plant: LinearModel) -> AsymptoticClosedLoop:
    """Build ``A_cl∞ = A_0 + s A_1`` of Eq. (18) for a true plant that differs from the model.

    Parameters
    ----------
    design : OcmDesign
        Controller quantities computed on the model (n_c states).
    plant : LinearModel
        True plant (n_p ≥ n_c states, same inputs and outputs); ``C_p ≠ C_c`` and
        ``D_p ≠ D_c`` are allowed (the observer row carries ``B_c + L ΔD``).

    Returns
    -------
    AsymptoticClosedLoop
        ``A_0``, ``A_1`` (size ``n_p + 2 n_c``, state ``[x; x̂; x_ref]``) and the
        plant/observer factors ``F_0``, ``U``, ``Vt`` with ``F(s) = F_0 - s U Vt``.

    Raises
    ------
    DesignError
        With key ``plant`` when the plant's inputs or outputs differ from the model's.

    Examples
    --------
    The scalar system of Eqs. (19)-(20), plant equal to the model: ``F_0`` is the baseline
    LQG loop ``[[a, b k_lqr], [l c, a - l c + b k_lqr]]`` (Eq. 21 at ``s = 0``).

    >>> import numpy as np
    >>> from ocmsweep.models.linear_model import LinearModel
    >>> m = LinearModel.from_matrices([[1.0]], [[-3.0]], [[1.0]])
    >>> I = np.eye(1)
    >>> cl = asymptotic_closed_loop(design_ocm(m, Q_lqr=I, R_lqr=I, Q_est=I, R_est=I,
    ...                                        Q_lyap=I), m)
    >>> cl.F_0.round(4)
    array([[ 1.    , -4.1623],
           [ 2.4142, -5.5765]])
    >>> cl.A_0.shape, cl.U.ravel(), cl.Vt.round(4)
    ((3, 3), array([-3., -3.]), array([[ 0.    , -1.0541]]))
    """
    mdl = design.model
    if plant.n_inputs != mdl.n_inputs or plant.n_outputs != mdl.n_outputs:
        raise DesignError(
            f"plant has {plant.n_inputs} inputs/{plant.n_outputs} outputs, the model "
            f"{mdl.n_inputs}/{mdl.n_outputs}; they must match", key="plant")
    n_p, n_c = plant.n_states, mdl.n_states
    B_t = mdl.B + design.L @ (plant.D - mdl.D)               # B_c + L ΔD
    K, Kbar = design.K_lqr, design.K_unit
    F_0 = np.block([[plant.A, plant.B @ K],
                    [design.L @ plant.C, mdl.A - design.L @ mdl.C + B_t @ K]])
    U = np.vstack([plant.B, B_t])
    Vt = np.hstack([np.zeros((Kbar.shape[0], n_p)), Kbar])
    N = n_p + 2 * n_c
    A_0 = np.zeros((N, N))
    A_0[:n_p + n_c, :n_p + n_c] = F_0
    A_0[n_p + n_c:, n_p + n_c:] = design.A_ref
    A_1 = np.zeros((N, N))
    A_1[:n_p + n_c, n_p:n_p + n_c] = -U @ Kbar
    A_1[:n_p + n_c, n_p + n_c:] = U @ Kbar
    return AsymptoticClosedLoop(A_0=A_0, A_1=A_1, F_0=F_0, U=U, Vt=Vt, A_ref=design.A_ref)


def s_from_nu(nu_x, nu_y=np.inf, *, adapt_y: bool = True):
    """``s = 1/nu_x + 1/nu_y`` (Eq. 17); ``1/nu_x`` alone when ``K_y`` is not adapted.

    Parameters
    ----------
    nu_x, nu_y : float or ndarray
        OCM modification parameters of Eqs. (6)-(7) [-] (> 0; ``inf`` switches a term off);
        arrays broadcast against each other.
    adapt_y : bool
        Whether the ``K_y`` term adapts; ``False`` ignores ``nu_y`` and returns ``1/nu_x``.

    Returns
    -------
    float or ndarray
        ``s`` [-] (NumPy scalar or array of the broadcast shape).

    Examples
    --------
    >>> float(s_from_nu(1.0, 1.0))
    2.0
    >>> s_from_nu([1.0, 2.0, 4.0], 4.0)
    array([1.25, 0.75, 0.5 ])
    >>> float(s_from_nu(0.5)), float(s_from_nu(2.0, 0.5, adapt_y=False))
    (2.0, 0.5)
    """
    nu_x = np.asarray(nu_x, dtype=float)
    s = 1.0 / nu_x
    if adapt_y:
        s = s + 1.0 / np.asarray(nu_y, dtype=float)
    return s


def _require_hurwitz(A, key):
    ev = np.linalg.eigvals(A)
    if not np.all(ev.real < 0):
        raise DesignError("A_ref is not Hurwitz (max real part of eigenvalues "
                          f"{ev.real.max():.4g})", key=key)
