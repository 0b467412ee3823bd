"""Stability of ``A_cl∞ = A_0 + s A_1``: batched spectral abscissa and exact s-intervals.

Since ``K_ad∞`` depends on ``(nu_x, nu_y)`` only through ``s = 1/nu_x + 1/nu_y``, the set
of ``s ≥ 0`` where the asymptotic closed loop (Eq. 18) is stable is a union of intervals.
Its endpoints are values of ``s`` where an eigenvalue of the plant/observer block
``F(s) = F_0 - s U V^T`` touches the imaginary axis:

* at ``λ = 0``: ``det(F_0 - s U V^T) = 0``, i.e. ``s`` is a finite eigenvalue of the pencil
  ``(F_0, U V^T)``;
* at ``λ = jω, ω > 0``: ``-1/s`` is a real eigenvalue of the m×m transfer matrix
  ``G(jω) = V^T (jωI - F_0)^-1 U``.  A real eigenvalue of ``G(jω)`` is shared with
  ``conj(G(jω)) = G(-jω)``, so ``G(λ) ⊗ I - I ⊗ G(-λ)`` is singular at ``λ = jω``: such ω
  are imaginary-axis invariant zeros of a 2 N m-state square system, found with one
  generalized eigenvalue problem (method ``"lowrank"``).

A second, independent algorithm (method ``"kronecker"``) uses the Kronecker sum:
``F(s)`` has eigenvalues ``λ_i + λ_j = 0`` iff ``F(s) ⊕ F(s)`` is singular, a pencil of size
N².  Either way every candidate is kept only as a possible boundary; stability is then
decided by eigenvalues at test points between candidates, and each true boundary is
refined by Brent's method on the spectral abscissa to full precision.

Every sign is certified against rounding (``SIGN_MARGIN``, ``ON_AXIS``) and zero-width
pieces are decided with ``DEGENERATE_RTOL``, so the answer is the same on any CPU and under
1e-14 input perturbations (docs/verified.md, "Exact decisions").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq

SIGN_MARGIN = 1000.0
"""A fast (continuation/modal) spectral abscissa decides a sign only beyond this many
``N ε ||F(s)||_1``; closer to zero LAPACK decides (the fast methods converge to 1e-13
relative, below ``1000 ε``)."""
ON_AXIS = 8.0
"""A LAPACK spectral abscissa within this many ``N ε ||F(s)||_1`` of zero is on the
imaginary axis to rounding: the point is not used to decide a sign."""
DEGENERATE_RTOL = 1e-9
"""Relative width below which a stable interval is empty (tangency from above) and an
unstable gap a single point (tangency from below); also the stated precision of the
boundaries across machines and 1e-14 input perturbations (docs/verified.md)."""

__all__ = [
    "SIGN_MARGIN",
    "ON_AXIS",
    "DEGENERATE_RTOL",
    "StableIntervals",
    "spectral_abscissa",
    "spectral_abscissa_of_s",
    "stable_s_intervals",
    "nu_diagonal_intervals",
    "nu_critical",
    "boundary_curve",
    "in_intervals",
    "crossing_candidates",
]


@dataclass(frozen=True)
class StableIntervals:
    """Exact stable set of ``s = 1/nu_x + 1/nu_y ≥ 0`` for ``F(s)`` (and so A_cl∞).

    Attributes
    ----------
    intervals : ndarray, shape (k, 2)
        Disjoint, sorted open intervals ``(lo, hi)`` of stable ``s``; ``hi`` may be ``inf``;
        ``lo == 0`` with ``stable_at_zero`` means the baseline (``s = 0``) is included.
    boundaries : ndarray
        Sorted ``s > 0`` where stability changes (a single unstable point, an unstable gap
        narrower than ``DEGENERATE_RTOL``, is listed twice).
    stable_at_zero : bool
        Whether the baseline LQG loop (``nu → ∞``) is stable.
    method : str
        Candidate algorithm used (``"lowrank"`` or ``"kronecker"``).
    n_candidates : int
        Number of candidate crossings examined.
    n_missed : int
        Boundaries found only by the safety scan: no candidate in their bracket or within
        1e-8 of them (should be 0; reported for audit).
    candidates : ndarray
        The candidate crossings examined.
    abscissa_at : ndarray or None
        Spectral abscissa of ``F(s)`` at the ``abscissa_at`` points requested from
        :func:`stable_s_intervals` (same shape), else None.
    """

    intervals: np.ndarray
    boundaries: np.ndarray
    stable_at_zero: bool
    method: str
    n_candidates: int = 0
    n_missed: int = 0
    candidates: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    abscissa_at: Optional[np.ndarray] = field(default=None, repr=False)


def spectral_abscissa(M: np.ndarray) -> np.ndarray:
    """Largest real part of the eigenvalues of each matrix in a stack ``(..., N, N)``.

    The matrix is Hurwitz (e.g. A_cl∞ of Eq. (18) asymptotically stable) iff the result is
    negative.

    Parameters
    ----------
    M : ndarray, shape (..., N, N)
        One square matrix or a stack of them (any leading shape); a state matrix, so its
        eigenvalues are in [1/s].

    Returns
    -------
    ndarray, shape (...)
        ``max Re λ(M[i])`` for each matrix of the stack [1/s] (a 0-d NumPy scalar for a
        single matrix).

    Examples
    --------
    >>> import numpy as np
    >>> float(spectral_abscissa(np.array([[-1.0, 5.0], [0.0, -2.0]])))
    -1.0
    >>> spectral_abscissa(np.stack([-np.eye(2), np.array([[0.0, 1.0], [0.0, 0.5]])]))
    array([-1. ,  0.5])
    """
    return np.linalg.eigvals(M).real.max(axis=-1)


def spectral_abscissa_of_s(F_0: np.ndarray, F_1: np.ndarray, s, *,
                           method: str = "auto", max_bytes: int = 64 * 2**20) -> np.ndarray:
    """Spectral abscissa of ``F_0 + s F_1`` at every ``s`` of an array (any shape).

    Each distinct value of ``s`` is evaluated once (a symmetric (nu_x, nu_y) grid has
    about half as many distinct ``s`` as points).

    Parameters
    ----------
    F_0, F_1 : ndarray, shape (N, N)
        ``F(s) = F_0 + s F_1`` (for A_cl∞, Eq. 18: ``F_1 = -U V^T``, rank m).
    s : array_like
        Values of ``s = 1/nu_x + 1/nu_y`` (any shape; the result has the same shape).
    max_bytes : int
        Upper bound on the matrices per batched LAPACK call [bytes].
    method : {"auto", "eig", "continuation", "modal"}
        ``"eig"``: batched LAPACK eigenvalue problems (at most ``max_bytes`` of matrices per
        call).  ``"continuation"`` (rank-one ``F_1``, i.e. one input): LAPACK eigenvalues at
        every 16th sorted ``s`` seed vectorised Newton iterations on the exact characteristic
        polynomial ``p(λ) + s q(λ)`` at the other points; a point whose roots do not converge
        to 1e-13 relative or are not well separated is recomputed with ``"eig"``.
        ``"modal"`` (low-rank ``F_1``, any N): the same idea for large models, reusing one
        eigendecomposition of ``F_0`` for all ``s``: LAPACK at every 32nd sorted ``s``,
        Aberth iterations on all N roots of ``det(λI − F_0 − s F_1)`` (O(N² r²) per point
        instead of O(N³)) started from the previous ``s``; unconverged or clustered points
        are recomputed with ``"eig"``, and the whole call falls back to ``"eig"`` when
        ``rank F_1 > 6``, the eigenvectors of ``F_0`` are ill-conditioned (cond > 1e6),
        ``F_0`` has near-double eigenvalues, or the two evaluations disagree at an anchor
        (docs/performance.md).  ``"auto"`` uses continuation for one input, N ≤ 8 and many
        points; ``"modal"`` for N ≥ 40 and at least 32 distinct ``s``; ``"eig"`` otherwise.

    Returns
    -------
    ndarray
        ``max Re λ(F_0 + s F_1)`` at each ``s`` [1/s], same shape as ``s``.

    Raises
    ------
    ValueError
        For an unknown ``method``.

    Examples
    --------
    >>> import numpy as np
    >>> F_0, F_1 = -np.eye(2), np.array([[0.0, 1.0], [0.0, 0.0]])
    >>> spectral_abscissa_of_s(F_0, F_1, [0.0, 1.0, 10.0])
    array([-1., -1., -1.])
    """
    s = np.asarray(s, dtype=float)
    uniq, inverse = np.unique(s.ravel(), return_inverse=True)
    N = F_0.shape[0]
    if method == "auto":
        if N >= 40 and uniq.size >= 32:
            method = "modal"
        else:
            rank_one = np.linalg.matrix_rank(F_1) == 1
            method = "continuation" if (rank_one and N <= 8 and uniq.size >= 2048) else "eig"
    if method == "continuation":
        out = _abscissa_continuation(F_0, F_1, uniq, max_bytes)
    elif method == "modal":
        out = _abscissa_modal(F_0, F_1, uniq)
        if out is None:
            out = _abscissa_eig(F_0, F_1, uniq, max_bytes)
    elif method == "eig":
        out = _abscissa_eig(F_0, F_1, uniq, max_bytes)
    else:
        raise ValueError(f"unknown method {method!r}")
    return out[inverse].reshape(s.shape)


def crossing_candidates(F_0, U, Vt, *, method: str = "lowrank") -> np.ndarray:
    """Sorted ``s > 0`` at which an eigenvalue of ``F_0 - s U Vt`` may lie on the imaginary axis.

    A superset of the true crossings; see the module docstring for the two algorithms.
    ``U Vt`` is first refactored to its numerical rank, so ``U`` and ``Vt`` need not have
    full rank.

    Parameters
    ----------
    F_0 : array_like, shape (N, N)
        Plant/observer block of A_cl∞ (Eq. 18) at ``s = 0``, i.e. the baseline LQG loop
        (``AsymptoticClosedLoop.F_0``) [1/s].
    U, Vt : array_like, shapes (N, m), (m, N)
        Low-rank factors of ``-dF/ds``: ``F(s) = F_0 - s U Vt`` (``AsymptoticClosedLoop.U``
        and ``.Vt``; ``m`` is the number of inputs).
    method : {"lowrank", "kronecker"}
        ``"lowrank"``: a generalized eigenvalue problem of the pencil ``(F_0, U Vt)`` for
        crossings at ``λ = 0`` plus the invariant zeros of a 2 N m-state system for
        crossings at ``λ = ±jω``; ``"kronecker"``: the pencil of the Kronecker sum
        ``F(s) ⊕ F(s)`` (size N², an independent cross-check).

    Returns
    -------
    ndarray, shape (k,)
        Sorted, deduplicated, finite candidate values ``s = 1/nu_x + 1/nu_y > 0`` [-] (may be
        empty).

    Raises
    ------
    ValueError
        For an unknown ``method``.

    Examples
    --------
    ``F(s) = [[0, 1], [s - 3, 1 - s]]`` has characteristic polynomial
    ``λ² + (s - 1) λ + (3 - s)``: an eigenvalue pair crosses at ``λ = ±j√2`` for ``s = 1``
    and an eigenvalue crosses ``λ = 0`` at ``s = 3``.

    >>> import numpy as np
    >>> F_0 = np.array([[0.0, 1.0], [-3.0, 1.0]])
    >>> U, Vt = np.array([[0.0], [1.0]]), np.array([[-1.0, 1.0]])
    >>> crossing_candidates(F_0, U, Vt).round(12)
    array([1., 3.])
    >>> crossing_candidates(F_0, U, Vt, method="kronecker").round(12)
    array([1., 3.])
    """
    return _candidates(F_0, U, Vt, method)[0]


def _candidates(F_0, U, Vt, method):
    """(all candidates, those at λ = 0), each sorted, finite and > 0."""
    F_0, U, Vt = (np.asarray(x, dtype=float) for x in (F_0, U, Vt))
    U, Vt = _compress(U, Vt)
    real = _real_axis_candidates(F_0, U, Vt)
    if method == "lowrank":
        cands = np.concatenate([real, _imag_axis_candidates(F_0, U, Vt)])
    elif method == "kronecker":
        cands = _kronecker_candidates(F_0, U @ Vt)
    else:
        raise ValueError(f"unknown method {method!r}; use 'lowrank' or 'kronecker'")
    cands, real = (c[np.isfinite(c) & (c > 0)] for c in (cands, real))
    return _dedupe(np.sort(cands)), np.sort(real)


def stable_s_intervals(F_0, U, Vt, *, method: str = "auto", scan_per_decade: int = 4,
                       scan_range: tuple[float, float] = (1e-8, 1e8),
                       abscissa_method: str = "auto",
                       abscissa_at=None) -> StableIntervals:
    """Exact stable intervals of ``s ≥ 0`` for ``F(s) = F_0 - s U Vt`` (to ~1e-12 relative).

    ``s = 1/nu_x + 1/nu_y`` (Eq. 17) and ``F(s)`` is the plant/observer block of A_cl∞
    (Eq. 18), so A_cl∞ is stable exactly for ``s`` in the returned intervals when ``A_ref``
    is Hurwitz.  Stability is decided by eigenvalues at ``s = 0``, between consecutive
    candidates of :func:`crossing_candidates` and at the scan points; each change of sign
    of the spectral abscissa is refined by Brent's method.

    Decisions do not depend on rounding: a fast abscissa decides a sign only beyond
    ``SIGN_MARGIN · N ε ||F(s)||_1``, LAPACK inside it; a point whose LAPACK abscissa is
    within ``ON_AXIS · N ε ||F(s)||_1`` of zero is on a boundary and decides nothing (at
    ``s = 0`` the baseline is then marginal, not stable); every bracket is checked with the
    LAPACK abscissa Brent's method evaluates before it is refined (never a bracket without
    a sign change); a boundary where a real eigenvalue crosses 0 is the pencil eigenvalue
    of ``det(F(s)) = 0``; a stable interval narrower than ``DEGENERATE_RTOL`` (relative) is
    empty, an unstable gap that narrow a single point.

    Parameters
    ----------
    F_0 : ndarray, shape (N, N)
        Plant/observer block of A_cl∞ at ``s = 0`` (the baseline LQG loop) [1/s].
    U, Vt : ndarray, shapes (N, m), (m, N)
        Low-rank factors with ``F(s) = F_0 - s U Vt`` (see
        :class:`ocmsweep.core.ocm.AsymptoticClosedLoop`; ``m`` is the number of inputs).
    method : {"auto", "lowrank", "kronecker"}
        Candidate algorithm of :func:`crossing_candidates`; ``"auto"`` is ``"lowrank"``.
    scan_per_decade : int
        Extra test points per decade of ``s`` over ``scan_range``: a safety net that can only
        add boundaries the algebra missed (counted in ``n_missed``); 0 disables it.
    scan_range : tuple of float
        ``(lo, hi)``, both > 0: the range of ``s`` [-] covered by the log-spaced safety-scan
        points (ignored when ``scan_per_decade`` is 0).
    abscissa_method : {"auto", "eig", "continuation", "modal"}
        How the spectral abscissa at the test points is evaluated (see
        :func:`spectral_abscissa_of_s`); only its sign is used, and only beyond
        ``SIGN_MARGIN``.  Each boundary is then refined by Brent's method on LAPACK
        eigenvalues whatever this is.
    abscissa_at : array_like, optional
        Also return the spectral abscissa of ``F(s)`` [1/s] at these ``s`` (any shape) in
        ``StableIntervals.abscissa_at``; they are evaluated in one call together with the
        test points, so a continuation method shares its set-up and anchors.

    Returns
    -------
    StableIntervals
        Stable intervals and boundaries in ``s`` [-]; an interval that contains the
        baseline starts at ``0.0``, an unbounded one ends at ``inf``.

    Examples
    --------
    >>> import numpy as np
    >>> si = stable_s_intervals(np.array([[1.0]]), np.array([[1.0]]), np.array([[1.0]]))
    >>> si.intervals            # F(s) = 1 - s is stable for s > 1
    array([[ 1., inf]])

    ``F(s) = [[0, 1], [s - 3, 1 - s]]`` (characteristic polynomial
    ``λ² + (s - 1) λ + (3 - s)``) is stable for ``1 < s < 3`` only:

    >>> F_0 = np.array([[0.0, 1.0], [-3.0, 1.0]])
    >>> U, Vt = np.array([[0.0], [1.0]]), np.array([[-1.0, 1.0]])
    >>> si = stable_s_intervals(F_0, U, Vt, abscissa_at=[0.0, 2.0])
    >>> si.intervals.round(12), si.stable_at_zero, si.n_missed
    (array([[1., 3.]]), False, 0)
    >>> si.abscissa_at          # eigenvalues (1 ± j√11)/2 at s = 0, (-1 ± j√3)/2 at s = 2
    array([ 0.5, -0.5])
    """
    F_0, U, Vt = (np.asarray(x, dtype=float) for x in (F_0, U, Vt))
    method = "lowrank" if method == "auto" else method
    F_1 = -U @ Vt
    cands, at_zero = _candidates(F_0, U, Vt, method)
    tests = [np.zeros(1)]
    if cands.size:
        tests += [cands[:1] / 2, np.sqrt(cands[:-1] * cands[1:]), cands[-1:] * 2]
    if scan_per_decade > 0:
        lo, hi = np.log10(scan_range[0]), np.log10(scan_range[1])
        tests.append(np.logspace(lo, hi, int((hi - lo) * scan_per_decade) + 1))
    t = np.unique(np.concatenate(tests))
    at = None
    if abscissa_at is None:
        a = spectral_abscissa_of_s(F_0, F_1, t, method=abscissa_method)
    else:
        extra = np.asarray(abscissa_at, dtype=float)
        both = spectral_abscissa_of_s(F_0, F_1, np.concatenate([t, extra.ravel()]),
                                      method=abscissa_method)
        a, at = both[:t.size], both[t.size:].reshape(extra.shape)
    alpha = _LapackAbscissa(F_0, F_1)
    t, stable, stable_at_zero = _classify(t, a, alpha)

    boundaries, missed = [], 0
    for i in np.nonzero(stable[:-1] != stable[1:])[0]:
        lo, hi = t[i], t[i + 1]
        root = brentq(alpha, lo, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=200)
        near = (cands >= lo) & (cands <= hi) | (np.abs(cands - root) <= 1e-8 * root)
        missed += int(not near.any())
        boundaries.append(_polish_at_zero(root, lo, hi, at_zero, F_0, F_1))
    # No kept point at all: F(s) is on the axis at every test point (marginal, never stable).
    intervals, boundaries = _intervals(np.array(boundaries), bool(stable.size and stable[0]))
    return StableIntervals(intervals=intervals, boundaries=boundaries,
                           stable_at_zero=stable_at_zero, method=method,
                           n_candidates=int(cands.size), n_missed=missed,
                           candidates=cands, abscissa_at=at)


def _polish_at_zero(root, lo, hi, at_zero, F_0, F_1):
    """A boundary where a real eigenvalue crosses ``λ = 0``: the pencil's eigenvalue.

    Brent's root of the LAPACK abscissa is only as exact as ``N ε ||F(s)||_1 / |dα/ds|``,
    poor when a slow real eigenvalue crosses at large ``s`` (``||F(s)||`` large, the slope
    small).  There ``det(F_0 + s F_1) = 0`` exactly, and the finite eigenvalue of the pencil
    ``(F_0, U Vt)`` (QZ, backward stable in ``F_0`` and ``U Vt`` separately) is the
    better-conditioned value: it replaces the root when the eigenvalue of largest real part
    at the root is real and one such candidate lies in the bracket within 1e-6 of the root.
    """
    lam = np.linalg.eigvals(F_0 + root * F_1)
    top = lam[np.argmax(lam.real)]
    if abs(top.imag) > 1e-8 * (np.linalg.norm(F_0, 1) + root * np.linalg.norm(F_1, 1)):
        return root
    c = at_zero[(at_zero > lo) & (at_zero < hi) & (np.abs(at_zero - root) <= 1e-6 * root)]
    return float(c[np.argmin(np.abs(c - root))]) if c.size else root


class _LapackAbscissa:
    """``s ↦ max Re λ(F_0 + s F_1)`` by LAPACK, memoised: every sign that decides a bracket
    and every value Brent's method sees come from this one function, evaluated once per
    ``s`` (so a bracket checked here is the bracket Brent gets)."""

    def __init__(self, F_0, F_1):
        self.F_0, self.F_1, self.values = F_0, F_1, {}
        self.n0, self.n1 = np.linalg.norm(F_0, 1), np.linalg.norm(F_1, 1)

    def __call__(self, s: float) -> float:
        s = float(s)
        if s not in self.values:
            self.values[s] = float(spectral_abscissa(self.F_0 + s * self.F_1))
        return self.values[s]

    def scale(self, s):
        """``N ε ||F(s)||_1`` bound [1/s]: the size of LAPACK's backward error."""
        return self.F_0.shape[0] * np.finfo(float).eps * (self.n0 + np.abs(s) * self.n1)


def _classify(t, a, alpha):
    """Signs of the spectral abscissa at the test points ``t``, certified against rounding.

    A fast value ``a`` decides the sign only when ``|a| > SIGN_MARGIN · N ε ||F(s)||_1``;
    inside that margin (or NaN) the point is evaluated by ``alpha`` (LAPACK).  A point whose
    LAPACK value is within ``ON_AXIS · N ε ||F(s)||_1`` of zero lies on the imaginary axis to
    rounding (a boundary or tangency through the test point itself): it is dropped, its
    neighbours bracket the boundary.  Every bracket endpoint is then checked with ``alpha``
    and re-classified until all brackets have a LAPACK sign change.  Returns the kept points,
    their stability and whether ``s = 0`` is stable (False when on the axis: marginal).
    """
    a = np.array(a, dtype=float)
    scale = alpha.scale(t)
    lapack = np.zeros(t.size, dtype=bool)
    for i in np.nonzero(~(np.abs(a) > SIGN_MARGIN * scale))[0]:
        a[i], lapack[i] = alpha(t[i]), True
    while True:
        keep = ~(lapack & (np.abs(a) <= ON_AXIS * scale))
        stable_at_zero = bool(keep[0] and a[0] < 0)
        tk, ak, lk = t[keep], a[keep], np.nonzero(keep)[0]
        st = ak < 0
        ends = np.unique(np.concatenate([(i, i + 1) for i in np.nonzero(st[:-1] != st[1:])[0]]
                                        + [np.empty(0, dtype=int)])).astype(int)
        todo = lk[ends][~lapack[lk[ends]]]
        if todo.size == 0:
            return tk, st, stable_at_zero
        for i in todo:
            a[i], lapack[i] = alpha(t[i]), True


def _intervals(boundaries, stable_first):
    """Stable intervals from the sorted boundaries, degenerate (zero-width) pieces decided.

    A stable piece narrower than ``DEGENERATE_RTOL`` (relative) is a tangency from above:
    it is removed with its two boundaries (empty).  An unstable piece that narrow is a
    tangency from below: its two boundaries become their mean ``t``, listed twice, so the
    stable set is ``(…, t) ∪ (t, …)`` with a single-point hole.
    """
    edges = [float(b) for b in boundaries]
    i = 0
    while i + 1 < len(edges):
        lo, hi = edges[i], edges[i + 1]
        if hi - lo <= DEGENERATE_RTOL * hi:
            if (i % 2 == 1) == stable_first:                  # (lo, hi) is a stable piece
                del edges[i:i + 2]
                continue
            edges[i] = edges[i + 1] = lo + (hi - lo) / 2
        i += 1
    intervals, start = [], (0.0 if stable_first else None)
    for b in edges:
        if start is None:
            start = b
        else:
            intervals.append((start, b))
            start = None
    if start is not None:
        intervals.append((start, np.inf))
    return np.array(intervals, dtype=float).reshape(-1, 2), np.array(edges, dtype=float)


def nu_diagonal_intervals(intervals: np.ndarray, *, adapt_y: bool = True) -> np.ndarray:
    """Stable intervals of ``nu`` on the diagonal ``nu_x = nu_y = nu`` (``s = 2/nu``).

    With ``adapt_y=False`` (no ``K_y`` term) ``s = 1/nu_x`` and this maps to ``nu_x``.
    Bounds ``0`` and ``inf`` mean unbounded (``nu → 0`` / ``nu → ∞``).  Sorted ascending.

    Parameters
    ----------
    intervals : array_like, shape (k, 2)
        Sorted, disjoint intervals ``(lo, hi)`` of stable ``s = 1/nu_x + 1/nu_y`` [-]
        (Eq. 17), as in ``StableIntervals.intervals``; ``lo = 0`` (the baseline) maps to
        ``nu = inf`` and ``hi = inf`` to ``nu = 0``.
    adapt_y : bool
        ``True``: both OCM terms adapt, ``s = 2/nu``; ``False``: only ``K_x`` adapts,
        ``s = 1/nu_x`` (``nu_y`` plays no part).

    Returns
    -------
    ndarray, shape (k, 2)
        Intervals ``(lo, hi)`` of stable ``nu`` [-] (the OCM modification parameter of
        Eqs. 6-7), in ascending order.

    Examples
    --------
    >>> import numpy as np
    >>> nu_diagonal_intervals(np.array([[1.0, 4.0], [8.0, np.inf]]))
    array([[0.  , 0.25],
           [0.5 , 2.  ]])
    >>> nu_diagonal_intervals(np.array([[0.0, 4.0]]), adapt_y=False)
    array([[0.25,  inf]])
    """
    k = 2.0 if adapt_y else 1.0
    iv = np.asarray(intervals, dtype=float).reshape(-1, 2)
    with np.errstate(divide="ignore"):
        nu = np.column_stack([k / iv[:, 1], k / iv[:, 0]])
    return nu[::-1].copy()


def nu_critical(boundaries: np.ndarray, *, adapt_y: bool = True) -> np.ndarray:
    """Diagonal ``nu`` at which stability changes (``nu = 2/s`` at each boundary), ascending.

    Parameters
    ----------
    boundaries : array_like, shape (k,)
        Values of ``s = 1/nu_x + 1/nu_y > 0`` [-] (Eq. 17) where stability changes, as in
        ``StableIntervals.boundaries``.
    adapt_y : bool
        ``True``: ``nu_x = nu_y = nu = 2/s``; ``False`` (only ``K_x`` adapts):
        ``nu_x = 1/s``.

    Returns
    -------
    ndarray, shape (k,)
        Critical ``nu`` [-], sorted ascending.

    Examples
    --------
    >>> import numpy as np
    >>> nu_critical(np.array([1.0, 4.0]))
    array([0.5, 2. ])
    >>> nu_critical(np.array([1.0, 4.0]), adapt_y=False)
    array([0.25, 1.  ])
    """
    k = 2.0 if adapt_y else 1.0
    return np.sort(k / np.asarray(boundaries, dtype=float))


def boundary_curve(s_boundary: float, nu_x) -> np.ndarray:
    """``nu_y`` on the boundary ``1/nu_x + 1/nu_y = s_boundary``; NaN where none exists.

    A boundary ``s_b`` of the stable set in ``s`` (Eq. 17) is the curve
    ``nu_y = 1 / (s_b - 1/nu_x)`` in the ``(nu_x, nu_y)`` plane; it exists only for
    ``nu_x > 1/s_b``.

    Parameters
    ----------
    s_boundary : float
        A boundary ``s_b > 0`` [-] (an entry of ``StableIntervals.boundaries``).
    nu_x : array_like
        Values of the OCM modification parameter ``nu_x > 0`` [-] (any shape; ``inf``
        allowed).

    Returns
    -------
    ndarray
        ``nu_y`` on the curve [-], same shape as ``nu_x``; NaN where
        ``1/nu_x ≥ s_boundary``.

    Examples
    --------
    >>> boundary_curve(1.0, [0.5, 2.0, 4.0, float("inf")])
    array([       nan, 2.        , 1.33333333, 1.        ])
    """
    nu_x = np.asarray(nu_x, dtype=float)
    rest = s_boundary - 1.0 / nu_x
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(rest > 0, 1.0 / rest, np.nan)


def in_intervals(s, intervals: np.ndarray) -> np.ndarray:
    """Boolean mask: ``s`` lies strictly inside one of ``intervals`` (``lo == 0`` closed).

    Parameters
    ----------
    s : array_like
        Values of ``s = 1/nu_x + 1/nu_y ≥ 0`` [-] (Eq. 17), any shape.
    intervals : array_like, shape (k, 2)
        Open intervals ``(lo, hi)`` of ``s``, as in ``StableIntervals.intervals``; an
        interval with ``lo == 0`` also contains ``s = 0`` (the stable baseline).

    Returns
    -------
    ndarray of bool
        Same shape as ``s``: ``True`` where ``lo < s < hi`` for some interval (or
        ``s == 0 == lo``).  Points on a boundary are ``False``.

    Examples
    --------
    >>> import numpy as np
    >>> in_intervals([0.0, 0.5, 1.0, 2.0, 3.0], np.array([[0.0, 1.0], [2.0, np.inf]]))
    array([ True,  True, False, False,  True])
    >>> in_intervals([0.0, 1.5], np.array([[1.0, 2.0]]))
    array([False,  True])
    """
    s = np.asarray(s, dtype=float)
    out = np.zeros(s.shape, dtype=bool)
    for lo, hi in np.asarray(intervals).reshape(-1, 2):
        out |= ((s > lo) | ((lo == 0) & (s == 0))) & (s < hi)
    return out


def _eigvals_batched(F_0, F_1, s, max_bytes=64 * 2**20):
    """Eigenvalues of ``F_0 + s F_1`` for each ``s`` (at most ``max_bytes`` of matrices per call)."""
    N = F_0.shape[0]
    chunk = max(1, int(max_bytes // (8 * N * N)))
    out = np.empty((s.size, N), dtype=complex)
    for i in range(0, s.size, chunk):
        out[i:i + chunk] = np.linalg.eigvals(F_0[None] + s[i:i + chunk, None, None] * F_1[None])
    return out


def _abscissa_eig(F_0, F_1, s, max_bytes):
    N = F_0.shape[0]
    chunk = max(1, int(max_bytes // (8 * N * N)))
    out = np.empty(s.size)
    for i in range(0, s.size, chunk):
        u = s[i:i + chunk]
        out[i:i + chunk] = spectral_abscissa(F_0[None] + u[:, None, None] * F_1[None])
    return out


def _abscissa_continuation(F_0, F_1, s, max_bytes, stride=16, iters=4):
    """Rank-one ``F_1``: Newton on ``det(λI − F_0 − s F_1) = p(λ) + s q(λ)`` seeded by anchors.

    ``p`` and ``q`` are exact (the determinant is affine in ``s`` for a rank-one ``F_1``, by the
    matrix determinant lemma).  Every ``stride``-th sorted ``s`` is an anchor solved with LAPACK;
    the others start from the nearest anchor's eigenvalues.  Points whose last Newton step is
    not below 1e-13 relative, or whose roots are not well separated, are recomputed with LAPACK.
    """
    N = F_0.shape[0]
    anchors = np.unique(np.concatenate([np.arange(0, s.size, stride), [s.size - 1]]))
    lam_anchor = np.linalg.eigvals(F_0[None] + s[anchors, None, None] * F_1[None])
    pos = np.clip(np.searchsorted(anchors, np.arange(s.size) - stride // 2), 0, anchors.size - 1)
    z = lam_anchor[pos].astype(complex)                                     # (n, N) seeds
    t1 = np.linalg.norm(F_0, 2) / np.linalg.norm(F_1, 2)
    p0 = np.poly(F_0).real
    q0 = (np.poly(F_0 + t1 * F_1).real - p0) / t1
    ok = np.empty(s.size, dtype=bool)
    block = 4096                     # rows per block: keeps the Newton arrays in cache
    for i in range(0, s.size, block):
        zb = z[i:i + block]
        cols = [p0[k] + s[i:i + block, None] * q0[k] for k in range(N + 1)]
        ok[i:i + block] = _newton_block(zb, cols, iters)
    out = np.where(ok, z.real.max(-1), np.nan)
    out[anchors] = lam_anchor.real.max(-1)
    bad = np.nonzero(np.isnan(out))[0]
    if bad.size:
        out[bad] = _abscissa_eig(F_0, F_1, s[bad], max_bytes)
    return out


def _abscissa_modal(F_0, F_1, s, stride=32, iters=8):
    """Low-rank ``F_1``: Aberth continuation on ``det(λI − F_0 − s F_1)`` in the eigenbasis of F_0.

    With ``F_0 = X Λ X^-1`` and ``F_1 = W Z`` (rank ``r``), the characteristic polynomial is
    ``P_s(λ) = Π_k (λ − λ_k) · det(I_r − s Z X (λI − Λ)^-1 X^-1 W)``, so ``P_s'/P_s`` at all N
    roots costs O(N² r²) instead of the O(N³) of a QR iteration.  Every ``stride``-th sorted
    ``s`` (``s`` ascending, distinct) is an anchor solved with LAPACK; each following point
    starts from the previous point's roots moved along the tangent ``dλ/ds`` (one wavefront
    over all segments at once).  A point is accepted only when all N roots converged (last
    Aberth step below 1e-13 relative to ``|λ| + ||F(s)||_1``) and are pairwise separated by
    more than 1e-8 of that; otherwise it is recomputed with LAPACK.  Returns None (the caller
    then uses LAPACK everywhere) when the eigenvectors of F_0 are ill-conditioned
    (cond > 1e6), when F_0 has near-double eigenvalues, or when, at any anchor, one Aberth
    step from LAPACK's roots is not negligible (the two evaluations of the spectrum
    disagree).  When more than half of the first wavefront fails, the remaining points are
    computed with LAPACK directly.
    """
    N = F_0.shape[0]
    Wsv, sv, Zh = np.linalg.svd(F_1)
    r = int(np.sum(sv > 1e-13 * max(sv.max(initial=0.0), np.finfo(float).tiny)))
    if r == 0 or r > 6 or 4 * r > N:
        return None
    lam0, X = np.linalg.eig(F_0)
    if not np.all(np.isfinite(lam0)) or np.linalg.cond(X) > 1e6:
        return None
    gap = np.abs(lam0[:, None] - lam0[None, :]) + np.diag(np.full(N, np.inf))
    if np.any(gap.min(-1) <= 1e-8 * (np.abs(lam0) + np.linalg.norm(F_0, 1))):
        return None              # near-double eigenvalues of F_0 stay clustered: use LAPACK
    Ut = np.linalg.solve(X, Wsv[:, :r] * sv[:r])                  # (N, r): X^-1 W
    Vh = Zh[:r] @ X                                                # (r, N): Z X
    R = (Vh.T[:, :, None] * Ut[:, None, :]).reshape(N, r * r)      # row k: vec(Vh_k Ut_k^T)
    nrm0 = np.linalg.norm(F_0, 1)
    nrm = nrm0 + s * np.linalg.norm(F_1, 1)                        # scale of F(s)
    anchors = np.unique(np.concatenate([np.arange(0, s.size, stride), [s.size - 1]]))
    roots = np.empty((s.size, N), dtype=complex)
    slope = np.zeros((s.size, N), dtype=complex)                   # dλ/ds (predictor)
    solved = anchors[1:] if s[0] == 0 else anchors   # s = 0: roots[0] = λ_k (below)
    roots[solved] = np.linalg.eigvals(F_0[None] + s[solved, None, None] * F_1[None])
    pos = anchors[s[anchors] > 0]          # at s = 0 the roots are the poles λ_k themselves
    zp = roots[pos]
    b, i = np.divmod(np.arange(zp.size), N)
    step, tg, _ = _aberth_step(zp.ravel(), zp, b, i, lam0, R, s[pos], r)
    if not np.all(np.abs(step) <= 1e-10 * (np.abs(zp.ravel()) + nrm[pos][b])):
        return None
    slope[pos] = np.where(np.isfinite(tg), tg, 0.0).reshape(zp.shape)
    if s[0] == 0:
        roots[0] = lam0
        slope[0] = np.einsum("kp,pk->k", Ut, Vh)                  # dλ_k/ds = (X^-1 F_1 X)_kk
    tracked = np.zeros(s.size, dtype=bool)     # roots[k] continued from roots[k − 1]
    start, end = anchors[:-1], anchors[1:]
    for j in range(1, stride):
        idx = start + j
        idx = idx[idx < end]
        if idx.size == 0:
            break
        h = (s[idx] - s[idx - 1])[:, None]
        z = roots[idx - 1] + h * slope[idx - 1]                    # tangent predictor
        two = tracked[idx - 1]                                     # + curvature from k − 2
        if two.any():
            k = idx[two]
            h2 = (s[k - 2] - s[k - 1])[:, None]
            c = (roots[k - 2] - roots[k - 1] - h2 * slope[k - 1]) / h2 ** 2
            z[two] += c * h[two] ** 2
        ok, slope[idx] = _aberth(z, lam0, R, s[idx], nrm[idx], nrm0, r, iters)
        roots[idx] = z
        tracked[idx] = ok
        bad = idx[~ok]
        if j == 1 and 2 * bad.size > idx.size:
            # Mostly clustered or unconverged (e.g. near-double eigenvalues of F_0): LAPACK
            # for every remaining point rather than paying for both.
            rest = np.setdiff1d(np.arange(s.size), np.concatenate([anchors, idx[ok]]))
            roots[rest] = _eigvals_batched(F_0, F_1, s[rest])
            return roots.real.max(-1)
        if bad.size:             # LAPACK instead; no tangent (its root order is unrelated)
            roots[bad] = np.linalg.eigvals(F_0[None] + s[bad, None, None] * F_1[None])
            slope[bad] = 0.0
    return roots.real.max(-1)


def _aberth_step(zp, z, b, i, lam0, R, s, r):
    """Aberth corrections and tangents ``dλ/ds`` for roots ``zp = z[b, i]`` of ``P_{s[b]}``.

    ``w = P/P'`` is formed as ``det M / (det M · Σ_k 1/(z − λ_k) + adj(M) : M')`` so that it
    stays finite (zero) at an exact root; the Aberth correction is
    ``δ = w / (1 − w Σ_{j≠i} 1/(z_i − z_j))``.  Non-finite entries mark failures.  Also
    returns ``Σ_{j≠i} 1/(z_i − z_j)`` (``P''/2P'`` near a root: the Newton error constant).
    """
    P = zp.size
    block = max(1, 8192 // lam0.size)         # pairs per block: keeps (P, N) arrays in cache
    if P > block:
        parts = [_aberth_step(zp[k:k + block], z, b[k:k + block], i[k:k + block], lam0, R, s, r)
                 for k in range(0, P, block)]
        return tuple(np.concatenate(x) for x in zip(*parts))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        D = np.subtract.outer(zp, lam0)                                   # (P, N)
        np.reciprocal(D, out=D)
        G = (D @ R).reshape(P, r, r)                                      # Z X (z − Λ)^-1 X^-1 W
        sum_D = D.sum(-1)
        np.multiply(D, D, out=D)
        dG = (D @ R).reshape(P, r, r)                                     # −dG/dz
        sb = s[b][:, None, None]
        M = np.eye(r) - sb * G
        dM = sb * dG                                                       # dM/dz
        if r == 1:
            det, adj_dM, adj_G = M[:, 0, 0], dM[:, 0, 0], G[:, 0, 0]
        elif r == 2:
            det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]

            def adj(B):
                return (M[:, 1, 1] * B[:, 0, 0] - M[:, 0, 1] * B[:, 1, 0]
                        - M[:, 1, 0] * B[:, 0, 1] + M[:, 0, 0] * B[:, 1, 1])
            adj_dM, adj_G = adj(dM), adj(G)
        else:
            det = np.linalg.det(M)
            A = _adjugate(M)                                               # finite at det = 0
            adj_dM = np.einsum("pij,pji->p", A, dM)
            adj_G = np.einsum("pij,pji->p", A, G)
        den = det * sum_D + adj_dM
        w = det / den
        tangent = adj_G / den
        E = zp[:, None] - z[b]                                            # (P, N)
        E[np.arange(P), i] = np.inf
        np.reciprocal(E, out=E)
        sum_E = E.sum(-1)
        step = w / (1.0 - w * sum_E)
    return step, tangent, sum_E


def _aberth(z, lam0, R, s, nrm, nrm0, r, iters):
    """In-place Aberth iterations on ``z`` (n, N); returns (per point ok, dλ/ds).

    A root counts as converged when its last correction ``δ`` is below 1e-13 of
    ``|z| + ||F(s)||_1``, or when the Newton error estimate ``|δ|² |Σ_{j≠i} 1/(z_i − z_j)|``
    (``|P''/2P'| δ²``) left after applying it is below 1e-15 of that (Aberth iterations
    converge even faster, cubically).  Only
    unconverged roots are iterated again (the others stay fixed).  A point is ok when all its
    roots converged and each is separated from the others by more than 1e-8 of
    ``|z| + ||F_0||_1`` (``nrm0``: at large ``s`` the finite roots stay finite while
    ``||F(s)||`` grows).
    """
    n, N = z.shape
    tangent = np.zeros(z.shape, dtype=complex)
    done = np.zeros(z.shape, dtype=bool)
    b, i = np.divmod(np.arange(n * N), N)
    for _ in range(iters):
        zp = z[b, i]
        step, tg, sum_E = _aberth_step(zp, z, b, i, lam0, R, s, r)
        fin = np.isfinite(step)
        z[b, i] = np.where(fin, zp - step, zp)
        tangent[b, i] = tg
        scale = np.abs(zp) + nrm[b]
        a = np.abs(step)
        conv = fin & ((a <= 1e-13 * scale) | (a * a * np.abs(sum_E) <= 1e-15 * scale))
        done[b[conv], i[conv]] = True
        b, i = b[~conv], i[~conv]
        if b.size == 0:
            break
    ok = np.all(done, axis=-1)
    for k in np.nonzero(ok)[0]:          # separation of the accepted roots
        gap = np.abs(np.subtract.outer(z[k], z[k]))
        np.fill_diagonal(gap, np.inf)
        ok[k] = np.all(gap.min(-1) > 1e-8 * (np.abs(z[k]) + nrm0))
    return ok, np.where(np.isfinite(tangent), tangent, 0.0)

def _adjugate(M):
    """Adjugates of a stack of small square matrices (cofactors; defined when singular)."""
    r = M.shape[-1]
    out = np.empty_like(M)
    idx = np.arange(r)
    for i in range(r):
        for j in range(r):
            minor = M[..., idx != i, :][..., :, idx != j]
            out[..., j, i] = (-1) ** (i + j) * np.linalg.det(minor)
    return out


def _newton_block(z, cols, iters):
    """In-place Newton on monic polynomials (coefficient columns ``cols``) from seeds ``z``.

    Returns, per row, whether the last step was below 1e-13 relative and the roots are
    separated by more than 1e-6 relative (simple roots, no two seeds on one root).
    """
    N = z.shape[1]
    p, dp, step = np.empty_like(z), np.empty_like(z), np.empty_like(z)
    for _ in range(iters):
        p[...] = 1.0
        dp[...] = 0.0
        for k in range(1, N + 1):
            dp *= z
            dp += p
            p *= z
            p += cols[k]
        with np.errstate(divide="ignore", invalid="ignore"):
            np.divide(p, dp, out=step)
        z -= step
    size = np.abs(z).max(-1) + 1.0
    ok = np.all(np.abs(step) <= 1e-13 * size[:, None], axis=-1)
    for i in range(N):
        for j in range(i + 1, N):
            ok &= np.abs(z[:, i] - z[:, j]) > 1e-6 * size
    return ok


def _real_axis_candidates(F_0, U, Vt):
    alpha, beta = sla.eigvals(F_0, U @ Vt, homogeneous_eigvals=True)
    finite = np.abs(beta) > 1e-13 * np.abs(alpha)
    s = alpha[finite] / beta[finite]
    return s.real[np.abs(s.imag) <= 1e-6 * np.abs(s)]


def _imag_axis_candidates(F_0, U, Vt):
    N, m = U.shape
    I_m, I_N = np.eye(m), np.eye(N)
    # Φ(λ) = G(λ) ⊗ I_m − I_m ⊗ G(−λ), G(λ) = Vt (λI − F_0)^-1 U.
    A = sla.block_diag(np.kron(F_0, I_m), -np.kron(I_m, F_0))
    B = np.vstack([np.kron(U, I_m), np.kron(I_m, U)])
    C = np.hstack([np.kron(Vt, I_m), np.kron(I_m, Vt)])
    mags = np.abs(np.linalg.eigvals(F_0))
    lam = _invariant_zeros(A, B, C, shift=float(np.median(mags[mags > 0])) if mags.any() else 1.0)
    scale = max(1.0, np.linalg.norm(F_0, 1))
    omegas = np.abs(lam.imag[(np.abs(lam.real) <= 1e-4 * np.abs(lam) + 1e-9 * scale)
                             & (np.abs(lam.imag) > 0)])
    out = []
    for w in _dedupe(np.sort(omegas)):
        try:
            G = Vt @ np.linalg.solve(1j * w * I_N - F_0, U)
        except np.linalg.LinAlgError:
            continue
        for mu in np.linalg.eigvals(G):
            if abs(mu.imag) <= 1e-4 * abs(mu) and mu.real < 0:
                out.append(-1.0 / mu.real)
    return np.array(out)


def _invariant_zeros(A, B, C, shift: float = 1.0):
    """Finite invariant zeros of the square, strictly proper system (A, B, C).

    With ``CB`` invertible they are the eigenvalues of ``(I − B (CB)^-1 C) A`` other than the
    ``dim(CB)`` zeros it adds (``C`` annihilates its range).  Otherwise they are the finite
    eigenvalues of the Rosenbrock pencil ``(M, E)``, found by shift and invert as
    ``λ = σ + 1/μ``, ``μ`` the eigenvalues of ``(M − σE)^-1 E`` (``μ = 0``: the infinite
    zeros), ``σ = shift`` moved by the golden ratio while ``M − σE`` is near singular (the
    QZ algorithm only if that fails).  Both are standard eigenvalue problems, several times
    cheaper than QZ on the pencil.
    """
    n, k = A.shape[0], B.shape[1]
    CB = C @ B
    if np.linalg.cond(CB) < 1e8:
        return np.linalg.eigvals(A - B @ np.linalg.solve(CB, C @ A))
    M = np.block([[A, B], [C, np.zeros((k, k))]])
    E = sla.block_diag(np.eye(n), np.zeros((k, k)))
    sigma = shift
    for _ in range(4):
        # equilibrated, S = R (M − σE) C: S^-1 (R E C) is similar to (M − σE)^-1 E
        r, c, _, _, _, info = sla.lapack.dgeequ(M - sigma * E)
        if info == 0:
            S = (r[:, None] * (M - sigma * E)) * c
            lu, piv, info = sla.lapack.dgetrf(S)
            rcond = sla.lapack.dgecon(lu, np.abs(S).sum(axis=0).max(), norm="1")[0] \
                if info == 0 else 0.0
            if rcond > 1e-12:
                mu = np.linalg.eigvals(sla.lu_solve((lu, piv), (r[:, None] * E) * c))
                finite = np.abs(mu) > 1e-13 * np.abs(mu).max()
                return sigma + 1.0 / mu[finite]
        sigma *= -1.618033988749895
    alpha, beta = sla.eigvals(M, E, homogeneous_eigvals=True)
    finite = np.abs(beta) > 1e-13 * np.abs(alpha)
    return alpha[finite] / beta[finite]


def _kronecker_candidates(F_0, UV):
    I = np.eye(F_0.shape[0])
    K0 = np.kron(F_0, I) + np.kron(I, F_0)
    K1 = np.kron(UV, I) + np.kron(I, UV)
    alpha, beta = sla.eigvals(K0, K1, homogeneous_eigvals=True)
    finite = np.abs(beta) > 1e-13 * np.abs(alpha)
    s = alpha[finite] / beta[finite]
    return s.real[np.abs(s.imag) <= 1e-6 * np.abs(s)]


def _compress(U, Vt):
    """Rank-revealing refactorisation of ``U Vt`` (so that ``m ≤ rank ≤ N`` holds)."""
    W, sv, Zh = np.linalg.svd(U @ Vt)
    r = int(np.sum(sv > 1e-13 * max(sv.max(initial=0.0), np.finfo(float).tiny)))
    r = max(r, 1)
    return W[:, :r] * sv[:r], Zh[:r]


def _dedupe(x, rtol=1e-12):
    if x.size < 2:
        return x
    keep = np.concatenate([[True], np.diff(x) > rtol * np.abs(x[1:])])
    return x[keep]
