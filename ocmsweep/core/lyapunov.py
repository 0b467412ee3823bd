"""Lyapunov bounds on the OCM modification parameters ``nu_x``, ``nu_y`` (Eqs. 8-14).

The Lyapunov function of Eq. (8),

    V = e^T P e + e_p^T W e_p + tr(K̃_x Γ_x^-1 K̃_x^T) + tr(K̃_y Γ_y^-1 K̃_y^T),

with ``e = x_ref - x̂``, ``e_p = x - x̂``, ``K̃ = K - K*`` and ``W`` from the observer
Lyapunov equation ``W (A_c - L C_c) + (A_c - L C_c)^T W + R = 0``, gives the bound (11)
with the constants ``c1 … c10`` defined after Eq. (11) (all norms spectral 2-norms):

    c1 = λmin(Q)                          c6  = ||B_c^T P A_ref^-1 B_c|| ||K_y*|| ||C_c||^2
    c2 = λmin(B_c^T A_ref^-T Q A_ref^-1 B_c)   c7  = ||W ΔA_a||,  ΔA_a = ΔA + ΔB K_y* C_c
    c3 = ||B_c^T P A_ref^-1 B_c|| ||K_x*||     c8  = ||W ΔA_b||,  ΔA_b = ΔA + ΔB (K_lqr + K_x*)
    c4 = λmin(R)                          c9  = ||W ΔB||
    c5 = c2 ||C_c||^2                     c10 = c9 ||C_c||

Two readings of the stability conditions (14a)-(14d) are evaluated, both in closed form
(quadratic inequalities in ``nu``):

``literal``
    Eqs. (14a)-(14d) exactly as printed.  (14b) ``c8 + nu_x^2 c3^2/(nu_x c2 - c9) < 0``
    can never hold together with (14c) ``nu_x c2 - c9 > 0``: both terms are ≥ 0.  The
    literal reading is therefore always infeasible; this is reported, not hidden.
``corrected``
    Re-derived from Eq. (13) for the regulator (``x_ref ≡ 0``, so ``x̂ = -e`` and
    ``||x̂|| = ||e||``, as in all the paper's toy problems): the ``||x̂||^2`` coefficient
    must be dominated by ``-c1 ||e||^2``.  Two cross terms the paper drops whenever the
    ideal gains do not match the observer exactly are kept, ``c11 = ||P B_c K_x*||`` and
    ``c12 = ||P (B_c K_y* + L) C_c||``:

        (14b')  c1 - 2 c11 - c12 - c8 - nu_x^2 c3^2 / (nu_x c2 - c9) > 0,
        (14c)   nu_x c2 - c9 > 0,
        (14d')  c4 - 2 c7 - c8 - c9 - c12 - (nu_y c6 + c10)^2 / (nu_y c5) > 0.

    With these, ``V' ≤ -α ||e||^2 - β ||e_p||^2`` (α, β > 0) for any choice of ``K_x*``,
    ``K_y*``, which is a certificate of stability for every learning rate.

Emptiness is decided with ``DEGENERATE_RTOL``: a tangent case (a quadratic that only
touches zero) is empty on every machine, never a 1-ulp range (docs/verified.md).

Ideal gains ``K_x*``, ``K_y*`` (not defined precisely in the paper; see
``docs/lyapunov_bounds.md``): by default (``ideal="observer"``) they are the model-matching
gains *between the controller and the observer*, i.e. those that make the observer
``x̂' = A_c x̂ + B_c u + L C_c e_p`` follow the reference model ``A_ref = A_c + B_c K_lqr``
exactly, which is what makes the ``e`` terms of Eq. (9) cancel:

    B_c K_x* = 0  →  K_x* = 0,        B_c K_y* = -L  →  K_y* = -B_c^+ L  (least squares).

``ideal="plant"`` uses plant matching ``A_p + B_p (K_lqr + K_x*) = A_ref`` instead
(``K_x* = -B_p^+ (ΔA + ΔB K_lqr)``, ``K_y* = 0``), and explicit gains may be given.

The analysis assumes ``n_p = n_c``, ``C_p = C_c``, ``D_p = D_c`` (stated after Eq. 14) and
all states adapted (``G_x = I``).  Violations of the last three are computed with the
model's ``C_c`` and flagged in ``assumptions_hold`` / ``notes``.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

import numpy as np
import scipy.linalg as sla

from ..errors import DesignError
from ..models.linear_model import LinearModel
from .ocm import OcmDesign

__all__ = [
    "IDEAL_GAIN_DEFINITIONS",
    "DEGENERATE_RTOL",
    "BoundReading",
    "LyapunovBounds",
    "observer_lyapunov_W",
    "ideal_gains",
    "lyapunov_bounds",
]

IDEAL_GAIN_DEFINITIONS = ("observer", "plant")
"""Names accepted by ``ideal`` in :func:`ideal_gains` and :func:`lyapunov_bounds`."""

DEGENERATE_RTOL = 1e-10
"""Relative tolerance of every emptiness decision of Eq. (14): a quantity that must be
positive (``c1``, ``c2``, ``c5``, ``c1 - 2c11 - c12 - c8``, ``c4 - 2c7 - c8 - c9 - c12``,
a discriminant) counts as positive only above this fraction of the terms it is computed
from; at or below it the inequality is tangent or fails, and the range is empty (None),
never a sliver decided by rounding (docs/verified.md)."""


@dataclass(frozen=True)
class BoundReading:
    """Feasible ``nu`` ranges of one reading of Eqs. (14a)-(14d).

    Attributes
    ----------
    name : str
        ``"literal"`` (Eq. 14 as printed) or ``"corrected"`` (Eqs. 14b', 14d').
    feasible : bool
        True when (14a) holds and both ``nu_x_range`` and ``nu_y_range`` are non-empty.
    nu_x_range : tuple of float or None
        Open interval ``(lo, hi)`` of ``nu_x`` satisfying (14b)/(14b') and (14c);
        ``hi`` may be ``inf``; None when empty (or tangent within ``DEGENERATE_RTOL``).
    nu_y_range : tuple of float or None
        Open interval ``(lo, hi)`` of ``nu_y > 0`` satisfying (14d)/(14d'); None when empty
        (or tangent within ``DEGENERATE_RTOL``).
    reason : str
        Plain statement of which inequality fails and why (empty when feasible).
    """

    name: str
    feasible: bool
    nu_x_range: tuple[float, float] | None
    nu_y_range: tuple[float, float] | None
    reason: str

    def diagonal_range(self) -> tuple[float, float] | None:
        """Open interval of ``nu`` with ``nu_x = nu_y = nu`` inside both ranges, or None."""
        if not self.feasible:
            return None
        lo = max(self.nu_x_range[0], self.nu_y_range[0])
        hi = min(self.nu_x_range[1], self.nu_y_range[1])
        return (lo, hi) if hi > lo else None

    def contains(self, nu_x: float, nu_y: float) -> bool:
        """Whether ``(nu_x, nu_y)`` lies in the certified (open) region.

        Parameters
        ----------
        nu_x : float
            Modification parameter of the ``K_x`` law, Eq. (6) [-].
        nu_y : float
            Modification parameter of the ``K_y`` law, Eq. (7) [-].

        Returns
        -------
        bool
            True when the reading is feasible and ``nu_x`` lies strictly inside
            ``nu_x_range`` and ``nu_y`` strictly inside ``nu_y_range``.

        Examples
        --------
        >>> import numpy as np
        >>> r = BoundReading("corrected", True, (0.5, np.inf), (0.0, 2.0), "")
        >>> r.contains(1.0, 1.0), r.contains(1.0, 2.0), r.contains(0.5, 1.0)
        (True, False, False)
        """
        return bool(self.feasible and _inside(nu_x, self.nu_x_range)
                    and _inside(nu_y, self.nu_y_range))


@dataclass(frozen=True)
class LyapunovBounds:
    """Constants of Eq. (11) and the ``nu`` ranges of Eq. (14), in two readings.

    Attributes
    ----------
    c : Mapping[str, float]
        ``c1 … c10`` as defined after Eq. (11) (read-only mapping).
    c_cross : Mapping[str, float]
        ``c11 = ||P B_c K_x*||`` and ``c12 = ||P (B_c K_y* + L) C_c||``: the ``e``–``x̂`` and
        ``e``–``e_p`` cross terms of ``V'`` that vanish only under exact observer matching.
    K_x_star : ndarray, shape (m, n)
    K_y_star : ndarray, shape (m, p)
        Ideal gains used.
    ideal : str
        ``"observer"``, ``"plant"`` or ``"given"``.
    W : ndarray, shape (n, n)
        Solution of the observer Lyapunov equation.
    Q, R : ndarray, shape (n, n)
        Weights of the ``P`` (recovered from ``design.P``) and ``W`` Lyapunov equations.
    literal, corrected : BoundReading
        Eq. (14) as printed, and the re-derived conditions (14b'), (14c), (14d').
    assumptions_hold : bool
        False when ``C_p ≠ C_c``, ``D_p ≠ D_c`` or ``G_x ≠ I``: the bounds are then computed
        with ``C_c`` but are not a stability certificate for that plant.
    notes : tuple of str
        One sentence per violated assumption.
    """

    c: Mapping[str, float]
    c_cross: Mapping[str, float]
    K_x_star: np.ndarray
    K_y_star: np.ndarray
    ideal: str
    W: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    literal: BoundReading
    corrected: BoundReading
    assumptions_hold: bool
    notes: tuple[str, ...]

    def reading(self, name: str) -> BoundReading:
        """The reading called ``"literal"`` or ``"corrected"``.

        Parameters
        ----------
        name : {"literal", "corrected"}
            ``"literal"``: Eqs. (14a)-(14d) as printed; ``"corrected"``: (14b'), (14c),
            (14d') (see the module docstring).

        Returns
        -------
        BoundReading
            ``self.literal`` or ``self.corrected``.

        Raises
        ------
        ValueError
            For any other name.

        Examples
        --------
        >>> import numpy as np
        >>> from ocmsweep.models.linear_model import LinearModel
        >>> from ocmsweep.core.ocm import design_ocm
        >>> m = LinearModel.from_matrices([[1.0]], [[-3.0]], [[1.0]])   # Eqs. (19)-(20)
        >>> I = np.eye(1)
        >>> b = lyapunov_bounds(design_ocm(m, Q_lqr=I, R_lqr=I, Q_est=I, R_est=I, Q_lyap=I), m)
        >>> b.reading("literal").feasible
        False
        >>> b.reading("corrected").nu_x_range, round(b.reading("corrected").nu_y_range[1], 4)
        ((0.0, inf), 6.8629)
        """
        if name not in ("literal", "corrected"):
            raise ValueError(f"unknown reading {name!r}; use 'literal' or 'corrected'")
        return getattr(self, name)

    def satisfies(self, nu_x: float, nu_y: float, reading: str = "corrected") -> bool:
        """Evaluate the inequalities of ``reading`` directly at ``(nu_x, nu_y)``.

        Independent of the closed-form ranges (used to cross-check them): (14a), (14c) and
        (14b) or (14b') for ``nu_x``, (14d) or (14d') for ``nu_y``, from the constants
        ``c`` and ``c_cross``.

        Parameters
        ----------
        nu_x : float
            Modification parameter of the ``K_x`` law, Eq. (6) [-]; must be > 0 to satisfy.
        nu_y : float
            Modification parameter of the ``K_y`` law, Eq. (7) [-]; must be > 0 to satisfy.
        reading : {"corrected", "literal"}
            Which conditions to evaluate (see :meth:`reading`).

        Returns
        -------
        bool
            True when every inequality of the reading holds strictly at ``(nu_x, nu_y)``.

        Raises
        ------
        ValueError
            For an unknown ``reading``.

        Examples
        --------
        >>> import numpy as np
        >>> from ocmsweep.models.linear_model import LinearModel
        >>> from ocmsweep.core.ocm import design_ocm
        >>> m = LinearModel.from_matrices([[1.0]], [[-3.0]], [[1.0]])   # Eqs. (19)-(20)
        >>> I = np.eye(1)
        >>> b = lyapunov_bounds(design_ocm(m, Q_lqr=I, R_lqr=I, Q_est=I, R_est=I, Q_lyap=I), m)
        >>> b.satisfies(1.0, 1.0), b.satisfies(1.0, 10.0)      # nu_y range is (0, 6.86)
        (True, False)
        >>> b.satisfies(1.0, 1.0, reading="literal")           # (14b) never holds
        False
        """
        self.reading(reading)
        c, x = self.c, self.c_cross
        c1, c2, c3, c4, c5, c6, c7, c8, c9, c10 = (c[f"c{i}"] for i in range(1, 11))
        extra_x = 2 * x["c11"] + x["c12"] if reading == "corrected" else 0.0
        extra_y = x["c12"] if reading == "corrected" else 0.0
        if not (nu_x > 0 and nu_y > 0 and c1 > 0):
            return False
        den = nu_x * c2 - c9
        if not den > 0:                                              # (14c)
            return False
        term_x = nu_x ** 2 * c3 ** 2 / den
        ok_x = (c1 - extra_x - c8 - term_x > 0) if reading == "corrected" else (c8 + term_x < 0)
        if not ok_x or not c5 > 0:
            return False
        return bool(c4 - 2 * c7 - c8 - c9 - extra_y
                    - (nu_y * c6 + c10) ** 2 / (nu_y * c5) > 0)      # (14d)


def observer_lyapunov_W(A_c, L, C_c, R=None) -> np.ndarray:
    """Solve ``W (A_c - L C_c) + (A_c - L C_c)^T W + R = 0`` (text after Eq. 8).

    Parameters
    ----------
    A_c : ndarray, shape (n, n)
    L : ndarray, shape (n, p)
        Observer gain (Eq. 2).
    C_c : ndarray, shape (p, n)
    R : ndarray, shape (n, n), optional
        Symmetric positive-definite weight; identity by default.

    Raises
    ------
    DesignError
        When ``R`` is not an n×n symmetric positive-definite matrix, or ``A_c - L C_c`` is
        not Hurwitz.
    """
    A_c, L, C_c = (np.asarray(v, dtype=float) for v in (A_c, L, C_c))
    n = A_c.shape[0]
    R = _check_R(R, n)
    A_o = A_c - L @ C_c
    ev = np.linalg.eigvals(A_o)
    if not np.all(ev.real < 0):
        raise DesignError("A_c - L C_c is not Hurwitz (max real part of eigenvalues "
                          f"{ev.real.max():.4g}); the observer Lyapunov equation has no "
                          "positive-definite solution", key="design.kalman")
    W = sla.solve_continuous_lyapunov(A_o.T, -R)
    return (W + W.T) / 2


def ideal_gains(design: OcmDesign, plant: LinearModel,
                ideal: str = "observer") -> tuple[np.ndarray, np.ndarray]:
    """Ideal gains ``(K_x*, K_y*)`` of Eq. (8) under a named model-matching condition.

    Parameters
    ----------
    design : OcmDesign
        Controller quantities on the model (``B_c``, ``K_lqr``, ``L``).
    plant : LinearModel
        True plant (``n_p = n_c`` states).
    ideal : {"observer", "plant"}
        ``"observer"``: the observer follows ``A_ref`` exactly (controller–observer
        matching, the condition under which the ``e`` terms of Eq. (9) cancel):
        ``K_x* = 0``, ``K_y* = -B_c^+ L`` (least squares; exact when ``L ∈ range(B_c)``).
        ``"plant"``: ``A_p + B_p (K_lqr + K_x*) = A_ref`` in least squares,
        ``K_x* = -B_p^+ (ΔA + ΔB K_lqr)``, ``K_y* = 0``.
        Both give ``K_x* = 0`` when ``ΔA = ΔB = 0``; only ``"plant"`` also gives ``K_y* = 0``.

    Returns
    -------
    K_x_star : ndarray, shape (m, n)
    K_y_star : ndarray, shape (m, p)

    Raises
    ------
    DesignError
        On an unknown ``ideal`` or mismatched plant dimensions.
    """
    mdl = design.model
    _check_plant(mdl, plant)
    m, n, p = mdl.n_inputs, mdl.n_states, mdl.n_outputs
    if ideal == "observer":
        return np.zeros((m, n)), -np.linalg.pinv(mdl.B) @ design.L
    if ideal == "plant":
        dA, dB = plant.A - mdl.A, plant.B - mdl.B
        return -np.linalg.pinv(plant.B) @ (dA + dB @ design.K_lqr), np.zeros((m, p))
    raise DesignError(f"unknown ideal-gain definition {ideal!r}; use one of "
                      f"{IDEAL_GAIN_DEFINITIONS} or give (K_x*, K_y*)", key="lyapunov.ideal")


def lyapunov_bounds(design: OcmDesign, plant: LinearModel, *, R=None,
                    ideal: str | tuple = "observer") -> LyapunovBounds:
    """Constants ``c1 … c10`` (Eq. 11) and the ``nu_x``, ``nu_y`` ranges of Eq. (14).

    Parameters
    ----------
    design : OcmDesign
        Baseline LQG/OCM design on the controller's model (``P``, ``A_ref``, ``L``,
        ``K_lqr``); ``Q`` is recovered as ``-(P A_ref + A_ref^T P)``.
    plant : LinearModel
        True plant, same state count, inputs and outputs as the model.
    R : array_like, shape (n, n), optional
        Weight of the observer Lyapunov equation for ``W``; identity by default.
    ideal : {"observer", "plant"} or (K_x*, K_y*)
        Ideal-gain definition (see :func:`ideal_gains`), or explicit arrays of shapes
        (m, n) and (m, p).

    Returns
    -------
    LyapunovBounds
        Both readings; ``literal.feasible`` is always False (see module docstring).

    Raises
    ------
    DesignError
        On a non-square or indefinite ``R``, mismatched plant dimensions, ill-shaped
        explicit gains, or a non-Hurwitz observer.
    """
    mdl = design.model
    _check_plant(mdl, plant)
    n, m, p = mdl.n_states, mdl.n_inputs, mdl.n_outputs
    A_c, B_c, C_c = mdl.A, mdl.B, mdl.C
    W = observer_lyapunov_W(A_c, design.L, C_c, R)
    R = _check_R(R, n)
    if isinstance(ideal, str):
        K_xs, K_ys = ideal_gains(design, plant, ideal)
        ideal_name = ideal
    else:
        K_xs, K_ys = _check_given_gains(ideal, m, n, p)
        ideal_name = "given"

    A_ref, P = design.A_ref, design.P
    Q = -(P @ A_ref + A_ref.T @ P)
    Q = (Q + Q.T) / 2
    Y = np.linalg.solve(A_ref, B_c)                          # A_ref^-1 B_c
    N = Y.T @ Q @ Y                                          # B^T A^-T Q A^-1 B
    M = B_c.T @ P @ Y                                        # B^T P A^-1 B
    dA, dB = plant.A - A_c, plant.B - B_c
    nM, nC = _norm(M), _norm(C_c)
    c2 = float(np.linalg.eigvalsh((N + N.T) / 2).min())
    c9 = _norm(W @ dB)
    c = {
        "c1": float(np.linalg.eigvalsh(Q).min()),
        "c2": c2,
        "c3": nM * _norm(K_xs),
        "c4": float(np.linalg.eigvalsh(R).min()),
        "c5": c2 * nC ** 2,
        "c6": nM * _norm(K_ys) * nC ** 2,
        "c7": _norm(W @ (dA + dB @ K_ys @ C_c)),             # ΔA_a
        "c8": _norm(W @ (dA + dB @ design.K_lqr + dB @ K_xs)),  # ΔA_b
        "c9": c9,
        "c10": c9 * nC,
    }
    scale = {"c1": float(np.abs(np.linalg.eigvalsh(Q)).max()),   # what c1, c2 are zero
             "c2": float(np.abs(np.linalg.eigvalsh((N + N.T) / 2)).max()),  # against
             "C": nC}
    c_cross = {"c11": _norm(P @ B_c @ K_xs),
               "c12": _norm(P @ (B_c @ K_ys + design.L) @ C_c)}

    notes = []
    if np.any(plant.C != C_c):
        notes.append("C_p ≠ C_c: Eq. (14) assumes C_p = C_c; bounds computed with C_c "
                     "(ΔC ignored), not a certificate for this plant")
    if np.any(plant.D != mdl.D):
        notes.append("D_p ≠ D_c: Eq. (14) assumes D_p = D_c; ΔD ignored")
    if not np.array_equal(design.G_x, np.eye(n)):
        notes.append("G_x ≠ I: Eqs. (8)-(14) are derived for all states adapted")

    return LyapunovBounds(
        c=MappingProxyType(c), c_cross=MappingProxyType(c_cross), K_x_star=K_xs,
        K_y_star=K_ys, ideal=ideal_name, W=W, Q=Q, R=R,
        literal=_reading("literal", c, c_cross, scale),
        corrected=_reading("corrected", c, c_cross, scale),
        assumptions_hold=not notes, notes=tuple(notes))


def _positive(value: float, *terms: float) -> bool:
    """``value > 0`` decided with :data:`DEGENERATE_RTOL`: it must exceed that fraction of
    the magnitudes it is computed from (``terms``), else it is zero to rounding."""
    return bool(value > DEGENERATE_RTOL * sum(abs(t) for t in terms))


def _reading(name: str, c: dict, x: dict, scale: dict) -> BoundReading:
    c1, c2, c3, c4, c5, c6, c7, c8, c9, c10 = (c[f"c{i}"] for i in range(1, 11))
    corrected = name == "corrected"
    reasons = []
    if not _positive(c1, scale["c1"]):
        reasons.append(f"(14a) fails: c1 = λmin(Q) = {c1:.4g} ≤ 0")

    # x: (14b)/(14b') with (14c), in d = nu_x c2 - c9 > 0:  (c3 d + c3 c9)² < a c2² d,
    #    a = c1 - 2c11 - c12 - c8 (corrected) or -c8 (literal).
    nu_x = None
    if not _positive(c2, scale["c2"]):
        reasons.append(f"(14c) fails for every nu_x: c2 = {c2:.4g} ≤ 0")
    else:
        terms = (c1, 2 * x["c11"], x["c12"], c8) if corrected else (c8,)
        a = c1 - 2 * x["c11"] - x["c12"] - c8 if corrected else -c8
        if not _positive(a, *terms):
            if not corrected:
                reasons.append(
                    f"(14b) cannot hold with (14c): c8 = {c8:.4g} ≥ 0 and "
                    "nu_x² c3²/(nu_x c2 - c9) ≥ 0 whenever nu_x c2 - c9 > 0, so the left "
                    "side of (14b) is never negative (misprint; see the corrected reading)")
            else:
                reasons.append(
                    f"(14b') fails for every nu_x: c1 = {c1:.4g} ≤ 2 c11 + c12 + c8 = "
                    f"{2 * x['c11'] + x['c12'] + c8:.4g}")
        else:
            d = _quadratic_gap(a * c2 ** 2, c3, c3 * c9)
            if d is None:
                reasons.append(
                    "(14b') fails for every nu_x: (c1 - 2c11 - c12 - c8) c2² ≤ 4 c3² c9 "
                    f"({a * c2 ** 2:.4g} ≤ {4 * c3 ** 2 * c9:.4g}; equality within "
                    f"{DEGENERATE_RTOL:g} is a tangency, at most one nu_x)")
            else:
                nu_x = ((d[0] + c9) / c2, (d[1] + c9) / c2)

    # y: (14d)/(14d') times nu_y c5 > 0:  (c6 ν + c10)² < b c5 ν, ν > 0.
    nu_y = None
    terms = (c4, 2 * c7, c8, c9) + ((x["c12"],) if corrected else ())
    b = c4 - 2 * c7 - c8 - c9 - (x["c12"] if corrected else 0.0)
    label = "(14d')" if corrected else "(14d)"
    if not _positive(c5, scale["c2"] * scale["C"] ** 2):
        reasons.append(f"{label} fails for every nu_y: c5 = {c5:.4g} ≤ 0")
    elif not _positive(b, *terms):
        names = "2c7 + c8 + c9" + (" + c12" if corrected else "")
        reasons.append(f"{label} fails for every nu_y: c4 = {c4:.4g} ≤ {names} = "
                       f"{c4 - b:.4g}")
    else:
        nu_y = _quadratic_gap(b * c5, c6, c10)
        if nu_y is None:
            reasons.append(f"{label} fails for every nu_y: (c6 ν + c10)² < b c5 ν has no "
                           f"solution (b = {b:.4g}, b c5 ≤ 4 c6 c10; equality within "
                           f"{DEGENERATE_RTOL:g} is a tangency, at most one nu_y)")
    feasible = not reasons
    return BoundReading(name=name, feasible=feasible, nu_x_range=nu_x, nu_y_range=nu_y,
                        reason="; ".join(reasons))


def _quadratic_gap(k: float, p: float, q: float):
    """Open interval ``{u > 0 : (p u + q)² < k u}`` for ``k > 0``, ``p, q ≥ 0``, or None.

    Both (14b')-(14c) (``u = nu_x c2 - c9``, ``k = a c2²``, ``p = c3``, ``q = c3 c9``) and
    (14d') (``u = nu_y``, ``k = b c5``, ``p = c6``, ``q = c10``) have this form.  The roots
    of ``p² u² + (2 p q - k) u + q² = 0`` have the discriminant ``k (k - 4 p q)``, formed
    without cancellation; it is decided positive only when ``k - 4 p q`` exceeds
    :data:`DEGENERATE_RTOL` ``· k`` (below that the parabola at most touches zero: a
    tangency, one point at most, reported empty).  The small root is computed as
    ``2 q² / (B + √disc)``, ``B = k - 2 p q`` (no cancellation), so ``p = 0`` gives
    ``(q² / k, ∞)`` and ``q = 0`` gives ``(0, k / p²)`` exactly.
    """
    rest = k - 4.0 * p * q
    if not rest > DEGENERATE_RTOL * k:
        return None
    B = k - 2.0 * p * q
    top = B + np.sqrt(k * rest)
    hi = top / (2.0 * p * p) if p > 0 else np.inf
    return (float(2.0 * q * q / top), float(hi))


def _inside(v, rng) -> bool:
    return rng is not None and rng[0] < v < rng[1]


def _norm(X) -> float:
    X = np.asarray(X, dtype=float)
    return float(np.linalg.norm(X, 2)) if X.size else 0.0


def _check_R(R, n) -> np.ndarray:
    if R is None:
        return np.eye(n)
    R = np.asarray(R, dtype=float)
    if R.ndim != 2 or R.shape != (n, n):
        raise DesignError(f"R must be a square {n}x{n} matrix, got shape {R.shape}",
                          key="lyapunov.R")
    if not np.all(np.isfinite(R)) or not np.allclose(R, R.T) \
            or np.linalg.eigvalsh((R + R.T) / 2).min() <= 0:
        raise DesignError("R must be symmetric positive definite", key="lyapunov.R")
    return (R + R.T) / 2


def _check_plant(mdl: LinearModel, plant: LinearModel) -> None:
    if plant.n_inputs != mdl.n_inputs or plant.n_outputs != mdl.n_outputs:
        raise DesignError(
            f"plant has {plant.n_inputs} inputs/{plant.n_outputs} outputs, the model "
            f"{mdl.n_inputs}/{mdl.n_outputs}; they must match", key="plant")
    if plant.n_states != mdl.n_states:
        raise DesignError(
            f"the Lyapunov analysis (Eqs. 8-14) needs e_p = x - x̂, so n_p = n_c; got "
            f"n_p = {plant.n_states}, n_c = {mdl.n_states}", key="plant")


def _check_given_gains(ideal, m, n, p):
    try:
        K_xs, K_ys = (np.asarray(k, dtype=float) for k in ideal)
    except (TypeError, ValueError):
        raise DesignError("ideal must be 'observer', 'plant' or a pair (K_x*, K_y*)",
                          key="lyapunov.ideal") from None
    if K_xs.shape != (m, n) or K_ys.shape != (m, p):
        raise DesignError(f"(K_x*, K_y*) must have shapes ({m}, {n}) and ({m}, {p}), got "
                          f"{K_xs.shape} and {K_ys.shape}", key="lyapunov.ideal")
    return K_xs, K_ys
