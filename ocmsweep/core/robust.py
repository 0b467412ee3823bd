"""Robust analysis of the asymptotic OCM loop over a box of plant perturbations.

The true plant is the model perturbed multiplicatively, ``A_p = (1 + δ_A) A`` and so on
(Section III.B, Eq. 29); here each ``δ`` ranges over an interval (a *box*) instead of being
one number.  A_cl∞ (Eq. 18) depends on ``(nu_x, nu_y)`` only through
``s = 1/nu_x + 1/nu_y`` (Eq. 17), so everything below is a function of ``(s, δ)``:

* the **robust stable set** in ``s``: the ``s`` stable for every ``δ`` of the box, the
  intersection of the exact stable sets ``S(δ)`` (:func:`ocmsweep.core.stability.stable_s_intervals`).
  Each end of it is an extremum over the box of one exact boundary ``s_b(δ)``.  The worst
  ``δ`` is searched (:func:`robust_s_intervals`): the box's vertices and a grid, then local
  refinement (L-BFGS-B in the box) from the best points with the exact boundary as the
  objective, repeated until the ends stop moving, then an audit at quasi-random points.
  Every end is *attained*: the loop is exactly marginally stable at the reported worst
  ``δ``, so the true robust set can only be smaller than the sampled one where the search
  missed a worse ``δ`` (what is certified and what is sampled: docs/tune.md);
* the **worst-case delay margin** ``min_δ t_d(s, δ)`` (Eq. 22) and the worst **tracking**
  measure ``max_δ ||T_{r→e}||_2 / ||T_{r→y_ref}||_2`` by the same search
  (:func:`worst_case`).

Everything here is numerics on arrays and dataclasses: no config, no files.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize

from ..errors import DesignError
from ..models.linear_model import LinearModel, perturb
from .delay import delay_margin, delayed_closed_loop
from .ocm import OcmDesign, asymptotic_closed_loop
from .stability import spectral_abscissa, stable_s_intervals

__all__ = [
    "PERTURBATION_NAMES",
    "PerturbationBox",
    "RobustProblem",
    "WorstCase",
    "RobustEnd",
    "RobustSet",
    "intersect_intervals",
    "worst_case",
    "robust_s_intervals",
    "tracking_h2",
    "s_to_nu",
    "nu_to_s",
    "s_intervals_to_nu",
]

PERTURBATION_NAMES = ("delta_A", "delta_B", "delta_C", "delta_D")


@dataclass(frozen=True)
class PerturbationBox:
    """A box of multiplicative perturbations (Section III.B): free axes and fixed values.

    Points of the box are addressed by unit coordinates ``u ∈ [0, 1]^k`` (``k`` free axes),
    ``δ_i = lower_i + u_i (upper_i - lower_i)``.

    Attributes
    ----------
    names : tuple of str
        The free axes (``delta_A`` … ``delta_D``), in canonical order.
    lower, upper : ndarray, shape (k,)
        Bounds of the free axes [-], ``lower < upper``.
    fixed : dict
        The other perturbations (fixed values [-]); together with the free axes all four.

    Examples
    --------
    >>> box = PerturbationBox.from_ranges({"delta_A": (0.0, 0.1), "delta_C": -0.05})
    >>> box.names, box.k
    (('delta_A',), 1)
    >>> box.delta([0.5])
    {'delta_A': 0.05, 'delta_B': 0.0, 'delta_C': -0.05, 'delta_D': 0.0}
    >>> box.vertices().tolist()
    [[0.0], [1.0]]
    """

    names: tuple
    lower: np.ndarray
    upper: np.ndarray
    fixed: dict

    @classmethod
    def from_ranges(cls, ranges: dict, base: Optional[dict] = None) -> "PerturbationBox":
        """Build a box from ``{name: (lo, hi) or value}`` over ``base`` values.

        Parameters
        ----------
        ranges : dict
            ``delta_*`` → a pair ``(lo, hi)`` (a free axis; ``lo == hi`` is fixed) or a number
            (fixed).
        base : dict, optional
            Values of the perturbations not in ``ranges`` (default 0).

        Returns
        -------
        PerturbationBox

        Raises
        ------
        DesignError
            For an unknown name or a pair with ``lo > hi``.

        Examples
        --------
        >>> PerturbationBox.from_ranges({"delta_B": [-0.1, 0.0]}).lower
        array([-0.1])
        """
        fixed = {n: float((base or {}).get(n, 0.0)) for n in PERTURBATION_NAMES}
        names, lo, hi = [], [], []
        for n in PERTURBATION_NAMES:
            if n not in ranges:
                continue
            v = ranges[n]
            if np.ndim(v) == 0:
                fixed[n] = float(v)
                continue
            a, b = (float(x) for x in v)
            if not a <= b:
                raise DesignError(f"needs lower <= upper, got [{a:g}, {b:g}]",
                                  key=f"tune.perturbations.{n}")
            if a == b:
                fixed[n] = a
                continue
            names.append(n)
            lo.append(a)
            hi.append(b)
            fixed.pop(n)
        unknown = sorted(set(ranges) - set(PERTURBATION_NAMES))
        if unknown:
            raise DesignError(f"unknown perturbation {unknown[0]!r}", key="tune.perturbations")
        return cls(tuple(names), np.array(lo, dtype=float), np.array(hi, dtype=float), fixed)

    @property
    def k(self) -> int:
        """Number of free axes."""
        return len(self.names)

    def values(self, u) -> np.ndarray:
        """Free-axis values ``δ`` [-] at unit coordinates ``u``.

        Parameters
        ----------
        u : array_like, shape (k,)
            Unit coordinates in ``[0, 1]`` (clipped).

        Returns
        -------
        ndarray, shape (k,)
        """
        u = np.clip(np.asarray(u, dtype=float).reshape(self.k), 0.0, 1.0)
        return self.lower + u * (self.upper - self.lower)

    def delta(self, u) -> dict:
        """All four perturbations at unit coordinates ``u`` (canonical order).

        Parameters
        ----------
        u : array_like, shape (k,)
            Unit coordinates in ``[0, 1]``.

        Returns
        -------
        dict
            ``delta_A`` … ``delta_D`` [-].
        """
        free = dict(zip(self.names, map(float, self.values(u))))
        return {n: free.get(n, self.fixed.get(n, 0.0)) for n in PERTURBATION_NAMES}

    def vertices(self) -> np.ndarray:
        """The ``2^k`` corners in unit coordinates, shape (2^k, k)."""
        return np.array(list(itertools.product((0.0, 1.0), repeat=self.k)), dtype=float
                        ).reshape(-1, self.k)

    def grid(self, n: int) -> np.ndarray:
        """``n`` points per axis (ends included), in unit coordinates.

        Parameters
        ----------
        n : int
            Points per axis (at least 2 are used).

        Returns
        -------
        ndarray, shape (n^k, k)
        """
        ax = np.linspace(0.0, 1.0, max(int(n), 2))
        return np.array(list(itertools.product(ax, repeat=self.k)), dtype=float
                        ).reshape(-1, self.k)


@dataclass(frozen=True)
class RobustProblem:
    """One OCM design against the plants of a perturbation box.

    Attributes
    ----------
    design : OcmDesign
        The controller (designed on the model, the same for every plant of the box).
    plant_base : LinearModel
        The unperturbed plant; ``perturb(plant_base, **box.delta(u))`` is the plant at ``u``.
    box : PerturbationBox
    at : {"both", "plant"}
        Where a delay acts (Eq. 22; :func:`ocmsweep.core.delay.delayed_closed_loop`).
    method : {"auto", "pencil", "frequency"}
        Delay-margin algorithm (:func:`ocmsweep.core.delay.delay_margin`).
    max_pencil_states : int
        See :func:`ocmsweep.core.delay.delay_margin`.
    """

    design: OcmDesign
    plant_base: LinearModel
    box: PerturbationBox
    at: str = "both"
    method: str = "auto"
    max_pencil_states: int = 20

    def plant(self, u) -> LinearModel:
        """The true plant at unit coordinates ``u`` (Section III.B).

        Parameters
        ----------
        u : array_like, shape (k,)
            Unit coordinates in the box.

        Returns
        -------
        LinearModel
        """
        return perturb(self.plant_base, **self.box.delta(u))

    def intervals(self, u) -> np.ndarray:
        """Exact stable ``s`` intervals of A_cl∞ (Eq. 18) at ``u``.

        Parameters
        ----------
        u : array_like, shape (k,)
            Unit coordinates in the box.

        Returns
        -------
        ndarray, shape (j, 2)
            :func:`~ocmsweep.core.stability.stable_s_intervals` of the plant at ``u``.
        """
        cl = asymptotic_closed_loop(self.design, self.plant(u))
        if spectral_abscissa(self.design.A_ref) >= 0:
            return np.empty((0, 2))
        return stable_s_intervals(cl.F_0, cl.U, cl.Vt).intervals

    def delay_margin(self, u, s: float) -> float:
        """Delay margin ``t_d`` [s] at ``(s, u)`` (Eq. 22).

        Parameters
        ----------
        u : array_like, shape (k,)
            Unit coordinates in the box.
        s : float
            ``s = 1/nu_x + 1/nu_y`` [-] (Eq. 17).

        Returns
        -------
        float
            0 when unstable without delay, ``inf`` when stable for every delay.
        """
        loop = delayed_closed_loop(self.design, self.plant(u), s, at=self.at,
                                   include_reference=False)
        return delay_margin(loop.A0, B_u=loop.B_u, K_u=loop.K_u, method=self.method,
                            max_pencil_states=self.max_pencil_states).tau

    def tracking(self, u, s: float) -> float:
        """Tracking measure at ``(s, u)``: :func:`tracking_h2` (inf where unstable).

        Parameters
        ----------
        u : array_like, shape (k,)
            Unit coordinates in the box.
        s : float
            ``s = 1/nu_x + 1/nu_y`` [-] (Eq. 17).

        Returns
        -------
        float
        """
        return tracking_h2(self.design, self.plant(u), s)

    def abscissa(self, u, s: float) -> float:
        """Spectral abscissa of A_cl∞ (Eq. 18) at ``(s, u)`` [1/s].

        Parameters
        ----------
        u : array_like, shape (k,)
            Unit coordinates in the box.
        s : float
            ``s = 1/nu_x + 1/nu_y`` [-] (Eq. 17).

        Returns
        -------
        float
        """
        cl = asymptotic_closed_loop(self.design, self.plant(u))
        return float(spectral_abscissa(cl.A_0 + s * cl.A_1))


def tracking_h2(design: OcmDesign, plant: LinearModel, s: float) -> float:
    """Relative H2 tracking error of the asymptotic loop: ``||T_{r→e}||_2 / ||T_{r→y_ref}||_2``.

    The command ``r`` drives the reference model, ``x_ref' = A_ref x_ref + B_c r`` (Eq. 4;
    the default command of :mod:`ocmsweep.core.simulate`), and the tracking error is
    ``e = y_ref - y = C_c x_ref - (C_p x + D_p u∞)`` with the asymptotic control
    ``u∞ = K_lqr x̂ + K_ad∞ (x_ref - x̂)``, ``K_ad∞ = s K_unit`` (Eq. 17), in A_cl∞ (Eq. 18).
    The H2 norm of ``r → e`` is divided by that of ``r → y_ref`` (the reference model's own
    response), so 0 is perfect tracking and 1 an error as large as the reference output
    (``s = 0``: no adaptation, the plant does not follow the command at all).

    Parameters
    ----------
    design : OcmDesign
    plant : LinearModel
        The true plant.
    s : float
        ``s = 1/nu_x + 1/nu_y ≥ 0`` [-] (Eq. 17).

    Returns
    -------
    float
        The ratio [-]; ``inf`` when A_cl∞ is not Hurwitz.

    Examples
    --------
    The scalar system of Eqs. (19)-(20), plant = model: at ``s = 0`` the plant ignores the
    command (ratio 1); adaptation (``s = 2``, ν = 1) tracks better.

    >>> import numpy as np
    >>> from ocmsweep.core.ocm import design_ocm
    >>> from ocmsweep.models.linear_model import LinearModel
    >>> m = LinearModel.from_matrices([[1.0]], [[-3.0]], [[1.0]])
    >>> I = np.eye(1)
    >>> d = design_ocm(m, Q_lqr=I, R_lqr=I, Q_est=I, R_est=I, Q_lyap=I)
    >>> round(tracking_h2(d, m, 0.0), 12), round(tracking_h2(d, m, 2.0), 5)
    (1.0, 0.57735)
    """
    mdl = design.model
    cl = asymptotic_closed_loop(design, plant)
    A = cl.A_0 + s * cl.A_1
    if spectral_abscissa(A) >= 0:
        return float("inf")
    n_p, n_c, m = plant.n_states, mdl.n_states, mdl.n_inputs
    K_ad = s * design.K_unit
    K_u = np.hstack([np.zeros((m, n_p)), design.K_lqr - K_ad, K_ad])
    B = np.vstack([np.zeros((n_p + n_c, m)), mdl.B])
    C = np.hstack([-plant.C, np.zeros((mdl.n_outputs, n_c)), mdl.C]) - plant.D @ K_u
    num = _h2(A, B, C)
    ref = _h2(design.A_ref, mdl.B, mdl.C)
    if not ref > 0:
        raise DesignError("the reference model's output does not respond to the command "
                          "(C_c (sI - A_ref)^-1 B_c = 0): no tracking measure", key="tune")
    return num / ref


def _h2(A, B, C) -> float:
    W = sla.solve_continuous_lyapunov(A, -B @ B.T)
    return float(np.sqrt(max(float(np.trace(C @ W @ C.T)), 0.0)))


@dataclass(frozen=True)
class WorstCase:
    """The worst value of an exact objective over a box, and where it was found.

    Attributes
    ----------
    value : float
        The worst value found (an evaluated, attained value).
    u : ndarray, shape (k,)
        Its unit coordinates in the box.
    source : str
        ``"vertex"``, ``"grid"`` or ``"refined"``: which stage found it.
    vertex_value, grid_value : float
        Worst over the vertices only / over vertices and grid (before refinement).
    n_evaluations : int
        Objective evaluations used.
    """

    value: float
    u: np.ndarray
    source: str
    vertex_value: float
    grid_value: float
    n_evaluations: int


def worst_case(f: Callable, k: int, *, grid: int = 3, starts: int = 2, sense: str = "min",
               maxiter: int = 40, points: Optional[np.ndarray] = None) -> WorstCase:
    """Minimise (``sense="min"``) or maximise ``f(u)`` over ``u ∈ [0, 1]^k``.

    The search evaluates the ``2^k`` vertices and a grid of ``grid`` points per axis, then
    runs L-BFGS-B inside the box (finite-difference gradients) from the ``starts`` best
    distinct points.  The result is the best *evaluated* point, so its value is attained
    (a bound on the true worst case from the right side), never an interpolation.

    Parameters
    ----------
    f : callable
        ``f(u) -> float``, the exact objective (``inf`` allowed).
    k : int
        Dimension of the box (0: a single point).
    grid : int
        Points per axis of the grid (ends included; ``2``: vertices only).
    starts : int
        Local refinements (0: none).
    sense : {"min", "max"}
    maxiter : int
        Iterations per refinement.
    points : ndarray, shape (p, k), optional
        Extra points to evaluate with the grid.

    Returns
    -------
    WorstCase

    Examples
    --------
    An interior minimum of a smooth function is found by the refinement, a vertex
    minimum by the vertices:

    >>> w = worst_case(lambda u: (u[0] - 0.3) ** 2 + 1.0, 1, grid=3)
    >>> w.source, round(float(w.u[0]), 4), round(w.value, 8)
    ('refined', 0.3, 1.0)
    >>> worst_case(lambda u: u[0] + u[1], 2, sense="max").source
    'vertex'
    """
    sign = 1.0 if sense == "min" else -1.0
    seen_u, seen_v = [], []

    def g(u):
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        v = float(f(u))
        seen_u.append(u.copy())
        seen_v.append(v)
        return sign * v if np.isfinite(v) else (1e300 if sign * v > 0 else -1e300)

    if k == 0:
        g(np.zeros(0))
        v = seen_v[0]
        return WorstCase(v, np.zeros(0), "vertex", v, v, 1)
    verts = np.array(list(itertools.product((0.0, 1.0), repeat=k)), dtype=float)
    ax = np.linspace(0.0, 1.0, max(int(grid), 2))
    pts = np.array(list(itertools.product(ax, repeat=k)), dtype=float)
    is_vertex = np.all((pts == 0.0) | (pts == 1.0), axis=1)
    pts = np.concatenate([pts[is_vertex], pts[~is_vertex]])
    if points is not None and len(points):
        pts = np.concatenate([pts, np.asarray(points, dtype=float).reshape(-1, k)])
    for u in pts:
        g(u)
    n_v = int(is_vertex.sum())
    vals = sign * np.array(seen_v)
    vertex_value = sign * float(np.min(vals[:n_v]))
    grid_value = sign * float(np.min(vals))
    order = np.argsort(vals, kind="stable")
    chosen = []
    for i in order:
        if len(chosen) >= starts:
            break
        if all(np.max(np.abs(pts[i] - pts[j])) > 1e-9 for j in chosen):
            chosen.append(i)
    n_grid = len(seen_v)
    for i in chosen:
        if not np.isfinite(vals[i]):
            continue
        minimize(g, pts[i], method="L-BFGS-B", bounds=[(0.0, 1.0)] * k,
                 options={"maxiter": maxiter, "eps": 1e-7, "ftol": 1e-15, "gtol": 1e-12})
    allv = sign * np.array(seen_v)
    best = int(np.argmin(allv))
    source = "vertex" if best < n_v else ("grid" if best < n_grid else "refined")
    # a refined point equal in value to a grid/vertex point counts as found there
    if source == "refined" and allv[best] == np.min(allv[:n_grid]):
        best = int(np.argmin(allv[:n_grid]))
        source = "vertex" if best < n_v else "grid"
    return WorstCase(float(seen_v[best]), seen_u[best], source, vertex_value, grid_value,
                     len(seen_v))


def intersect_intervals(sets) -> np.ndarray:
    """Intersection of unions of open intervals ``(lo, hi)`` of ``s ≥ 0``.

    An interval starting at ``0`` also contains ``s = 0`` (as in
    :class:`ocmsweep.core.stability.StableIntervals`); that closed end survives only if it
    does in every set.

    Parameters
    ----------
    sets : iterable of array_like, each shape (k_i, 2)

    Returns
    -------
    ndarray, shape (k, 2)
        Sorted, disjoint intervals (``hi`` may be ``inf``).

    Examples
    --------
    >>> import numpy as np
    >>> intersect_intervals([np.array([[0.0, 3.0], [5.0, np.inf]]), np.array([[1.0, 6.0]])])
    array([[1., 3.],
           [5., 6.]])
    >>> intersect_intervals([np.array([[0.0, 1.0]]), np.array([[2.0, 3.0]])]).shape
    (0, 2)
    """
    out = None
    for iv in sets:
        iv = np.asarray(iv, dtype=float).reshape(-1, 2)
        if out is None:
            out = iv
            continue
        res = []
        for a0, a1 in out:
            for b0, b1 in iv:
                lo, hi = max(a0, b0), min(a1, b1)
                if lo < hi:
                    res.append((lo, hi))
        out = np.array(sorted(res), dtype=float).reshape(-1, 2)
    return np.empty((0, 2)) if out is None else out


@dataclass(frozen=True)
class RobustEnd:
    """One finite end of the robust stable set in ``s``, and the ``δ`` that sets it.

    Attributes
    ----------
    s : float
        The end [-] (``s = 1/nu_x + 1/nu_y``, Eq. 17): the exact stability boundary of
        A_cl∞ at ``delta``.
    side : {"lower", "upper"}
        Lower or upper end of its interval in ``s``.
    u : ndarray, shape (k,)
        Unit coordinates of the worst ``δ``.
    delta : dict
        The worst perturbation (all four ``delta_*``).
    source : str
        ``"vertex"``, ``"grid"``, ``"refined"`` or ``"audit"``: where it was found.
    vertex_value, coarse_value, grid_value : float
        The same end from the vertices alone, from the coarse grid (every second grid
        point, with the vertices), and from the whole grid, before refinement; ``nan``
        where that stage saw no such end.
    """

    s: float
    side: str
    u: np.ndarray
    delta: dict
    source: str
    vertex_value: float
    coarse_value: float
    grid_value: float


@dataclass(frozen=True)
class RobustSet:
    """The robust stable set of ``s`` over a box (see :func:`robust_s_intervals`).

    Attributes
    ----------
    intervals : ndarray, shape (k, 2)
        Intervals of ``s`` stable at every evaluated ``δ`` (``hi`` may be ``inf``; ``lo = 0``
        includes the baseline ``s = 0``).
    ends : list of RobustEnd
        The finite ends ``> 0``, ascending in ``s``, each with its worst ``δ``.
    n_evaluations : int
        Exact stable-set evaluations (each one :func:`stable_s_intervals`).
    n_grid : int
        Vertices and grid points evaluated.
    n_audit : int
        Quasi-random audit points evaluated after the search.
    audit_changed : bool
        Whether an audit point moved an end (then the search was resumed from it).
    rounds : int
        Refinement rounds until the ends stopped moving.
    grid : int
        Grid points per axis.
    samples : list of (ndarray, ndarray)
        Every evaluated point: unit coordinates and its exact stable ``s`` intervals.
    """

    intervals: np.ndarray
    ends: list
    n_evaluations: int
    n_grid: int
    n_audit: int
    audit_changed: bool
    rounds: int
    grid: int
    samples: list = field(default_factory=list, repr=False)


def robust_s_intervals(problem: RobustProblem, *, grid: int = 5, starts: int = 3,
                       audit: int = 64, max_rounds: int = 4, seed: int = 0) -> RobustSet:
    """Robust stable set of ``s`` over the box: ``∩_δ S(δ)``, each end with its worst ``δ``.

    ``S(δ)`` is the exact stable set of A_cl∞ (Eq. 18) at one ``δ``
    (:func:`ocmsweep.core.stability.stable_s_intervals`).  The search evaluates the vertices
    and a grid of ``grid`` points per axis; the intersection of the evaluated sets gives
    the current robust set.  Each finite end is then pushed by L-BFGS-B inside the box from
    the ``starts`` points whose own boundary is closest to it, with the exact boundary as
    the objective (for a lower end ``ℓ`` with a probe ``s_p`` inside its interval: the
    largest unstable ``s ≤ s_p``; for an upper end the smallest unstable ``s ≥ s_p``).  Every
    evaluated ``δ`` joins the intersection; rounds repeat until no end moves.  Finally
    ``audit`` scrambled-Halton points (seeded: reproducible) are evaluated; if one moves an
    end, the refinement resumes from it.

    Parameters
    ----------
    problem : RobustProblem
    grid : int
        Points per axis of the grid (>= 2; ends included).
    starts : int
        Local refinements per end and round.
    audit : int
        Quasi-random audit points (0: none).
    max_rounds : int
        Most refinement rounds.
    seed : int
        Seed of the audit points.

    Returns
    -------
    RobustSet

    Examples
    --------
    Eq. (29) with ``δ_A ∈ [0, 0.1]``, ``δ_B = -0.05``, ``δ_C = -0.05``: the loop is stable
    for ``s`` above one boundary (``s = 1.6996`` at ``δ_A = 0.05``, the paper's Fig. 5
    plant), which grows with ``δ_A``: the worst case is the vertex ``δ_A = 0.1``.

    >>> import numpy as np
    >>> from ocmsweep.core.ocm import design_ocm
    >>> from ocmsweep.models.linear_model import LinearModel
    >>> m = LinearModel.from_matrices([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]])
    >>> I, I1 = np.eye(2), np.eye(1)
    >>> d = design_ocm(m, Q_lqr=I, R_lqr=I1, Q_est=I, R_est=I1, Q_lyap=I)
    >>> box = PerturbationBox.from_ranges({"delta_A": (0.0, 0.1), "delta_B": -0.05,
    ...                                    "delta_C": -0.05})
    >>> r = robust_s_intervals(RobustProblem(d, m, box), grid=3, audit=4)
    >>> r.intervals.round(6)
    array([[5.403453,      inf]])
    >>> e = r.ends[0]
    >>> e.side, e.delta["delta_A"], e.source
    ('lower', 0.1, 'vertex')
    """
    box = problem.box
    k = box.k
    cache: dict = {}

    def ev(u):
        u = np.clip(np.asarray(u, dtype=float).reshape(k), 0.0, 1.0)
        key = tuple(u.tolist())
        if key not in cache:
            cache[key] = problem.intervals(u)
        return cache[key]

    grid = max(int(grid), 2)
    pts = box.grid(grid)
    for u in pts:
        ev(u)
    n_grid = len(cache)
    ax = np.linspace(0.0, 1.0, grid)
    coarse_ax = set(ax[::2].tolist()) | {1.0}
    stage = {"vertex": [key for key in cache if all(x in (0.0, 1.0) for x in key)],
             "coarse": [key for key in cache if all(x in coarse_ax for x in key)],
             "grid": list(cache)}

    def current(keys=None):
        keys = list(cache) if keys is None else keys
        return intersect_intervals(cache[key] for key in keys)

    def probe_of(iv, side, lo, hi):
        if side == "lower":
            return np.sqrt(lo * hi) if np.isfinite(hi) else 2.0 * lo
        return np.sqrt(lo * hi) if lo > 0 else 0.5 * hi

    def end_value(iv_u, side, s_p):
        """Largest unstable s <= s_p (lower) / smallest unstable s >= s_p (upper)."""
        iv_u = np.asarray(iv_u).reshape(-1, 2)
        inside = [(a, b) for a, b in iv_u if (a < s_p or (a == 0 and s_p == 0)) and s_p < b]
        if not inside:
            return s_p
        a, b = inside[0]
        return a if side == "lower" else b

    rounds = 0
    audit_keys: set = set()
    audit_changed = False
    n_audit = 0
    for phase in ("search", "audit"):
        if phase == "audit":
            if audit <= 0 or k == 0:
                break
            from scipy.stats import qmc
            before = current()
            hal = qmc.Halton(d=k, scramble=True, seed=seed).random(int(audit))
            for u in hal:
                ev(u)
                audit_keys.add(tuple(np.clip(u, 0.0, 1.0).tolist()))
            n_audit = len(hal)
            after = current()
            audit_changed = not (before.shape == after.shape and np.array_equal(before, after))
            if not audit_changed:
                break
        for _ in range(max_rounds):
            R = current()
            if k == 0 or R.size == 0:
                break
            before = R.copy()
            for lo, hi in R:
                for side, e in (("lower", lo), ("upper", hi)):
                    if not (np.isfinite(e) and e > 0):
                        continue
                    s_p = probe_of(R, side, lo, hi)
                    keys = list(cache)
                    vals = np.array([end_value(cache[q], side, s_p) for q in keys])
                    order = np.argsort(-vals if side == "lower" else vals, kind="stable")
                    sign = -1.0 if side == "lower" else 1.0
                    for i in order[:max(int(starts), 0)]:
                        u0 = np.array(keys[i])
                        minimize(lambda u: sign * end_value(ev(u), side, s_p), u0,
                                 method="L-BFGS-B", bounds=[(0.0, 1.0)] * k,
                                 options={"maxiter": 30, "eps": 1e-7, "ftol": 1e-15,
                                          "gtol": 1e-12})
            rounds += 1
            after = current()
            if before.shape == after.shape and np.array_equal(before, after):
                break
    R = current()
    grid_keys = set(stage["grid"])
    ends = []
    for lo, hi in R:
        for side, e in (("lower", lo), ("upper", hi)):
            if not (np.isfinite(e) and e > 0):
                continue
            setter = next(q for q in cache if _has_end(cache[q], e, side))
            if setter in stage["vertex"]:
                src = "vertex"
            elif setter in grid_keys:
                src = "grid"
            elif setter in audit_keys:
                src = "audit"
            else:
                src = "refined"
            vals = {}
            for name in ("vertex", "coarse", "grid"):
                Rs = current(stage[name])
                vals[name] = _matching_end(Rs, e, side)
            u = np.array(setter)
            ends.append(RobustEnd(s=float(e), side=side, u=u, delta=box.delta(u), source=src,
                                  vertex_value=vals["vertex"], coarse_value=vals["coarse"],
                                  grid_value=vals["grid"]))
    return RobustSet(intervals=R, ends=ends, n_evaluations=len(cache), n_grid=n_grid,
                     n_audit=n_audit, audit_changed=audit_changed, rounds=rounds, grid=grid,
                     samples=[(np.array(q), cache[q]) for q in cache])


def _has_end(iv, e, side):
    iv = np.asarray(iv).reshape(-1, 2)
    col = iv[:, 0] if side == "lower" else iv[:, 1]
    return bool(np.any(col == e))


def _matching_end(R, e, side):
    """The end of ``R`` on ``side`` nearest to ``e`` (nan when there is none)."""
    R = np.asarray(R).reshape(-1, 2)
    col = R[:, 0] if side == "lower" else R[:, 1]
    col = col[np.isfinite(col) & (col > 0)]
    if col.size == 0:
        return float("nan")
    return float(col[np.argmin(np.abs(col - e))])


def nu_to_s(nu, *, mode: str = "diagonal", nu_y: Optional[float] = None):
    """``s`` (Eq. 17) along a candidate line of ν.

    Parameters
    ----------
    nu : float or array_like
        Candidate values (> 0) [-].
    mode : {"diagonal", "fixed_nu_y", "no_K_y"}
        ``nu_x = nu_y = nu`` (``s = 2/nu``); ``nu_x = nu`` with a fixed ``nu_y``
        (``s = 1/nu + 1/nu_y``); or no ``K_y`` adaptation (``s = 1/nu``).
    nu_y : float, optional
        The fixed ``nu_y`` of ``mode="fixed_nu_y"``.

    Returns
    -------
    float or ndarray

    Examples
    --------
    >>> float(nu_to_s(1.0)), float(nu_to_s(1.0, mode="fixed_nu_y", nu_y=2.0))
    (2.0, 1.5)
    """
    a, c = _line(mode, nu_y)
    return a / np.asarray(nu, dtype=float) + c


def s_to_nu(s, *, mode: str = "diagonal", nu_y: Optional[float] = None):
    """Inverse of :func:`nu_to_s` (``inf`` for ``s`` at or below the line's smallest ``s``).

    Parameters
    ----------
    s : float or array_like
        ``s = 1/nu_x + 1/nu_y`` [-].
    mode, nu_y
        As :func:`nu_to_s`.

    Returns
    -------
    float or ndarray

    Examples
    --------
    >>> float(s_to_nu(2.0)), float(s_to_nu(0.25, mode="fixed_nu_y", nu_y=2.0))
    (1.0, inf)
    """
    a, c = _line(mode, nu_y)
    d = np.asarray(s, dtype=float) - c
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(d > 0, a / np.where(d > 0, d, 1.0), np.inf)


def s_intervals_to_nu(intervals, *, mode: str = "diagonal", nu_y: Optional[float] = None
                      ) -> np.ndarray:
    """Intervals of ``s`` → intervals of the candidate ν (ascending; ``inf`` unbounded).

    Parameters
    ----------
    intervals : array_like, shape (k, 2)
    mode, nu_y
        As :func:`nu_to_s`.

    Returns
    -------
    ndarray, shape (k', 2)
        Empty intervals (beyond the line's reach) are dropped.

    Examples
    --------
    >>> import numpy as np
    >>> s_intervals_to_nu(np.array([[1.0, 4.0], [8.0, np.inf]]))
    array([[0.  , 0.25],
           [0.5 , 2.  ]])
    """
    iv = np.asarray(intervals, dtype=float).reshape(-1, 2)
    out = []
    for lo, hi in iv:
        a, b = float(s_to_nu(hi, mode=mode, nu_y=nu_y)), float(s_to_nu(lo, mode=mode, nu_y=nu_y))
        if hi == np.inf:
            a = 0.0
        if a < b:
            out.append((a, b))
    return np.array(sorted(out), dtype=float).reshape(-1, 2)


def _line(mode, nu_y):
    if mode == "diagonal":
        return 2.0, 0.0
    if mode == "no_K_y":
        return 1.0, 0.0
    if mode == "fixed_nu_y":
        return 1.0, 1.0 / float(nu_y)
    raise ValueError(f"unknown mode {mode!r}")
