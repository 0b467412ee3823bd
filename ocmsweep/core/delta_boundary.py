"""Exact stability boundaries of A_cl∞ in a plane of two perturbations, at a fixed ν.

At fixed ``s = 1/nu_x + 1/nu_y`` (Eq. 17) the plant/observer block ``F(s, δ)`` of A_cl∞
(Eq. 18) is affine in each multiplicative perturbation ``δ`` (Section III.B): plant ``A``,
``B K``, ``L C`` and ``B_c + L ΔD`` each carry one ``δ``.  The boundary of the stable set in a
``(δ_a, δ_b)`` plane is the zero set of the spectral abscissa ``α(δ) = max Re λ(F(s, δ))``:
where an eigenvalue crosses the imaginary axis (at ``λ = 0`` or ``λ = ±jω``).

:func:`delta_plane_boundary` traces it by arclength continuation: seeds where the stability
of neighbouring grid points differs (refined by Brent's method on the grid edge), then
predictor steps along the tangent ``⊥ ∇α`` and Newton corrections on ``α = 0`` along
``∇α``, with ``∇α = Re(yᴴ ∂F/∂δ x / yᴴ x)`` from the left and right eigenvectors of the
critical eigenvalue (``∂F/∂δ`` exact: F is affine).  Turning points need nothing special (the
curve is parametrised by arclength, not by a coordinate); where another eigenvalue takes over
(a corner of the boundary, a branch change) the step is halved until the corrector converges
on the new branch, and a point is accepted only when ``|α| ≤ 1e-10``, else Brent's method on
the normal line finishes it.  Curves end on the edges of the box (the exit point solved on
the edge) or close on themselves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq

from ..models.linear_model import LinearModel, perturb
from .ocm import OcmDesign, asymptotic_closed_loop

__all__ = ["DeltaPlane", "delta_plane_boundary"]

_ACCEPT = 1e-10        # |α| [1/s] of an accepted curve point (the tests demand 1e-9)


@dataclass(frozen=True)
class DeltaPlane:
    """A_cl∞ over a plane of two perturbations at fixed ``s`` (Eq. 18, Section III.B).

    Attributes
    ----------
    design : OcmDesign
    plant_base : LinearModel
        The unperturbed plant.
    base : dict
        Values of all four ``delta_*`` (the two axes are overridden).
    names : tuple of str
        The two axes, e.g. ``("delta_A", "delta_B")``.
    lower, upper : tuple of float
        The box of the plane [-].
    s : float
        ``s = 1/nu_x + 1/nu_y`` [-] (Eq. 17).
    """

    design: OcmDesign
    plant_base: LinearModel
    base: dict
    names: tuple
    lower: tuple
    upper: tuple
    s: float

    def matrix(self, d) -> np.ndarray:
        """``F(s, δ)`` at ``δ = (d_a, d_b)`` (the eigenvalues of A_cl∞ besides ``A_ref``).

        Parameters
        ----------
        d : array_like, shape (2,)
            Values of the two axes [-].

        Returns
        -------
        ndarray
        """
        pert = dict(self.base)
        pert.update({self.names[0]: float(d[0]), self.names[1]: float(d[1])})
        cl = asymptotic_closed_loop(self.design, perturb(self.plant_base, **pert))
        return cl.F_0 - self.s * (cl.U @ cl.Vt)

    def abscissa(self, d) -> float:
        """``α(δ) = max Re λ(F(s, δ))`` [1/s] (negative: stable, with a Hurwitz ``A_ref``).

        Parameters
        ----------
        d : array_like, shape (2,)

        Returns
        -------
        float
        """
        return float(np.linalg.eigvals(self.matrix(d)).real.max())

    def abscissa_gradient(self, d):
        """``α(δ)`` and ``∇α`` [1/s per unit δ] from the critical eigenvalue's eigenvectors.

        Parameters
        ----------
        d : array_like, shape (2,)

        Returns
        -------
        alpha : float
        grad : ndarray, shape (2,)
        """
        F = self.matrix(d)
        w, vl, vr = sla.eig(F, left=True, right=True)
        i = int(np.argmax(w.real))
        x, y = vr[:, i], vl[:, i]
        den = np.vdot(y, x)
        grad = np.empty(2)
        for k in range(2):
            e = np.array(d, dtype=float)
            e[k] += 1.0
            G = self.matrix(e) - F                    # exact derivative: F is affine in δ
            grad[k] = (np.vdot(y, G @ x) / den).real if abs(den) > 0 else 0.0
        return float(w[i].real), grad


def delta_plane_boundary(plane: DeltaPlane, grid_a, grid_b, stable, *, step: float = 0.01,
                         max_points: int = 5000) -> list:
    """Curves ``α(δ) = 0`` of A_cl∞ in the ``(δ_a, δ_b)`` box (see the module docstring).

    Parameters
    ----------
    plane : DeltaPlane
    grid_a, grid_b : array_like
        Grid values of the two axes (sorted; their ranges are the box).
    stable : array_like of bool, shape (len(grid_a), len(grid_b))
        Exact stability at the grid points (seeds are placed on every grid edge whose ends
        differ).
    step : float
        Initial arclength step as a fraction of the box (unit coordinates); the step adapts
        between ``step / 1000`` and ``2 step``.
    max_points : int
        Most points over all curves.

    Returns
    -------
    list of ndarray, each shape (k, 2)
        The curves as ``(δ_a, δ_b)`` points, every one with ``|α| ≤ 1e-10``.

    Examples
    --------
    Eq. (29) at ν = 1 (``s = 2``) over ``δ_A ∈ [0, 0.2]``, ``δ_B ∈ [-0.2, 0]``: one curve
    from the ``δ_B = 0`` edge to the ``δ_A = 0`` edge... here the loss of stability as
    ``δ_A`` grows and ``δ_B`` shrinks.

    >>> import numpy as np
    >>> from ocmsweep.core.ocm import design_ocm
    >>> from ocmsweep.models.linear_model import LinearModel
    >>> m = LinearModel.from_matrices([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]])
    >>> I, I1 = np.eye(2), np.eye(1)
    >>> d = design_ocm(m, Q_lqr=I, R_lqr=I1, Q_est=I, R_est=I1, Q_lyap=I)
    >>> base = {"delta_A": 0.0, "delta_B": 0.0, "delta_C": -0.05, "delta_D": 0.0}
    >>> plane = DeltaPlane(d, m, base, ("delta_A", "delta_B"), (0.0, -0.2), (0.2, 0.0), 2.0)
    >>> a, b = np.linspace(0, 0.2, 5), np.linspace(-0.2, 0, 5)
    >>> st = np.array([[plane.abscissa((x, y)) < 0 for y in b] for x in a])
    >>> curves = delta_plane_boundary(plane, a, b, st)
    >>> len(curves), max(abs(plane.abscissa(p)) for p in curves[0]) <= 1e-10
    (1, True)
    """
    lo = np.array(plane.lower, dtype=float)
    hi = np.array(plane.upper, dtype=float)
    span = hi - lo
    ga, gb = np.asarray(grid_a, float), np.asarray(grid_b, float)
    st = np.asarray(stable, bool)

    def alpha_u(u):
        return plane.abscissa(lo + u * span)

    def ag_u(u):
        a, g = plane.abscissa_gradient(lo + u * span)
        return a, g * span

    seeds = []
    for i in range(ga.size):
        for j in range(gb.size):
            for di, dj in ((1, 0), (0, 1)):
                i2, j2 = i + di, j + dj
                if i2 >= ga.size or j2 >= gb.size or st[i, j] == st[i2, j2]:
                    continue
                p = (np.array([ga[i], gb[j]]) - lo) / span
                q = (np.array([ga[i2], gb[j2]]) - lo) / span
                r = _root_on_segment(alpha_u, p, q)
                if r is not None:
                    seeds.append((r, p, q))
    curves: list = []
    budget = [int(max_points)]
    for seed, p, q in seeds:
        if any(_crosses(c, p, q) for c in curves):      # a traced curve crosses this edge
            continue
        fwd = _trace(seed, +1.0, alpha_u, ag_u, step, budget)
        closed = len(fwd) > 1 and np.array_equal(fwd[-1], seed)
        bwd = np.empty((0, 2)) if closed else _trace(seed, -1.0, alpha_u, ag_u, step, budget)
        pts = np.vstack([bwd[::-1], seed[None], fwd])
        ends_inside = np.all((pts[[0, -1]] > 1e-12) & (pts[[0, -1]] < 1 - 1e-12))
        if not closed and ends_inside and np.linalg.norm(pts[0] - pts[-1]) < 2 * step:
            pts = np.vstack([pts, pts[:1]])        # both ends stopped at one sharp corner
        keep = np.concatenate([[True], np.linalg.norm(pts[1:] - pts[:-1], axis=1) > 1e-12])
        curves.append(pts[keep])
    return [lo + c * span for c in curves]


def _crosses(curve, p, q) -> bool:
    """Whether the polyline ``curve`` meets the grid edge ``p``–``q`` (unit coordinates)."""
    if len(curve) < 2:
        return bool(len(curve)) and _on_segment(curve[0], p, q)
    a, b = curve[:-1], curve[1:]
    keep = np.linalg.norm(a - b, axis=1) > 1e-12   # zero-length segments cross nothing
    a, b = a[keep], b[keep]
    d1 = _cross(q - p, a - p)
    d2 = _cross(q - p, b - p)
    d3 = _cross(b - a, p - a)
    d4 = _cross(b - a, q - a)
    hit = (d1 * d2 <= 0) & (d3 * d4 <= 0)
    return bool(np.any(hit)) or any(_on_segment(x, p, q) for x in curve)


def _cross(u, v):
    u = np.broadcast_to(u, np.broadcast_shapes(np.shape(u), np.shape(v)))
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _on_segment(x, p, q, tol=1e-9) -> bool:
    d = q - p
    t = float(np.clip((x - p) @ d / (d @ d), 0.0, 1.0))
    return float(np.linalg.norm(p + t * d - x)) <= tol


def _root_on_segment(f, p, q):
    fp, fq = f(p), f(q)
    if not (np.sign(fp) != np.sign(fq)) or fp == 0 or fq == 0:
        return p if fp == 0 else (q if fq == 0 else None)
    t = brentq(lambda t: f(p + t * (q - p)), 0.0, 1.0, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
    return p + t * (q - p)


def _correct(u0, f, fg, h):
    """Newton on α = 0 along ∇α from ``u0``; Brent on the normal line if Newton stalls."""
    u = np.array(u0, dtype=float)
    g = None
    for _ in range(8):
        a, g = fg(u)
        if abs(a) <= _ACCEPT * 1e-2:
            return u, a
        n2 = float(g @ g)
        if not n2 > 0:
            return None, np.inf
        u = u - a * g / n2
        if np.linalg.norm(u - u0) > 3 * h:
            break
    a = f(u)
    if abs(a) <= _ACCEPT:
        return u, a
    if g is None or not float(g @ g) > 0:
        return None, np.inf
    nrm = g / np.linalg.norm(g)
    base = np.array(u0, dtype=float)
    line = lambda t: f(base + t * nrm)
    for w in (h, 2 * h, 4 * h):
        fa, fb = line(-w), line(w)
        if np.sign(fa) != np.sign(fb):
            t = brentq(line, -w, w, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
            u = base + t * nrm
            return u, f(u)
    return None, np.inf


def _exit_point(u_in, u_out, f):
    """Where the segment leaves the unit box, then the boundary point on that box edge."""
    d = u_out - u_in
    t_exit = 1.0
    for k in range(2):
        if d[k] > 0 and u_out[k] > 1:
            t_exit = min(t_exit, (1 - u_in[k]) / d[k])
        if d[k] < 0 and u_out[k] < 0:
            t_exit = min(t_exit, (0 - u_in[k]) / d[k])
    e = np.clip(u_in + t_exit * d, 0.0, 1.0)
    k = int(np.argmin(np.minimum(np.abs(e), np.abs(1 - e))))      # the edge it lies on
    fixed = 0.0 if abs(e[k]) < abs(1 - e[k]) else 1.0
    e[k] = fixed
    other = 1 - k
    w = max(abs(d[other]), 1e-6)
    a0, a1 = max(0.0, e[other] - 2 * w), min(1.0, e[other] + 2 * w)

    def on_edge(x):
        v = e.copy()
        v[other] = x
        return f(v)
    fa, fb = on_edge(a0), on_edge(a1)
    if np.sign(fa) == np.sign(fb):
        return None
    x = brentq(on_edge, a0, a1, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
    e[other] = x
    return e


def _trace(seed, sign, f, fg, step, budget):
    pts = []
    u = np.array(seed, dtype=float)
    t_prev = None
    h, hmin, hmax = step, step * 1e-3, step * 2
    while budget[0] > 0:
        a, g = fg(u)
        ng = np.linalg.norm(g)
        if not ng > 0:
            break
        t = np.array([-g[1], g[0]]) / ng * sign
        if t_prev is not None and float(t @ t_prev) < 0:
            t = -t
        pred = u + h * t
        if np.any(pred < 0) or np.any(pred > 1):
            e = _exit_point(u, pred, f)
            if e is not None and abs(f(e)) <= _ACCEPT:
                pts.append(e)
                budget[0] -= 1
            break
        new, a_new = _correct(pred, f, fg, h)
        ok = new is not None and np.all(new >= 0) and np.all(new <= 1)
        if ok:
            dist = np.linalg.norm(new - u)
            ok = 0.2 * h <= dist <= 2.0 * h
        if ok:
            # a smooth branch turns little per step; at a corner of the boundary (another
            # eigenvalue takes over) the step shrinks until the turn is accepted as a corner
            turn = (new - u) / np.linalg.norm(new - u)
            ok = float(turn @ t) > (np.cos(0.5) if h > 0.05 * step else np.cos(2.6))
        if not ok:
            h /= 2
            if h < hmin:
                break
            continue
        if len(pts) > 5 and np.linalg.norm(new - seed) < h:      # closed curve
            pts.append(np.array(seed, dtype=float))
            budget[0] -= 1
            break
        pts.append(new)
        budget[0] -= 1
        t_prev = (new - u) / np.linalg.norm(new - u)
        u = new
        h = min(h * 1.5, hmax)
    return np.array(pts, dtype=float).reshape(-1, 2)
