"""core.robust: the robust stable set over a perturbation box, worst cases, H2 tracking.

Every result is checked against an independent computation in the test: brute-force grids
over the box with the exact stable sets of core.stability, an analytic stable set with a
known interior worst case, impulse-response integration and python-control for the H2 norm.
"""

import warnings

import numpy as np
import pytest
import scipy.linalg as sla

from ocmsweep.core.ocm import asymptotic_closed_loop, design_ocm
from ocmsweep.core.robust import (PerturbationBox, RobustProblem, intersect_intervals,
                                  nu_to_s, robust_s_intervals, s_intervals_to_nu, s_to_nu,
                                  tracking_h2, worst_case)
from ocmsweep.core.stability import spectral_abscissa
from ocmsweep.errors import DesignError
from ocmsweep.models.linear_model import LinearModel, perturb

EQ29 = LinearModel.from_matrices([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]])   # Eq. (29)


@pytest.fixture(scope="module")
def design():
    I, I1 = np.eye(2), np.eye(1)
    return design_ocm(EQ29, Q_lqr=I, R_lqr=I1, Q_est=I, R_est=I1, Q_lyap=I)


def _brute_robust(problem, n):
    """Intersection of the exact stable sets on an n-per-axis grid (the brute force)."""
    return intersect_intervals(problem.intervals(u) for u in problem.box.grid(n))


def test_box_points_and_errors():
    box = PerturbationBox.from_ranges({"delta_B": (-0.1, 0.0), "delta_A": (0.0, 0.1),
                                       "delta_C": -0.05, "delta_D": (0.2, 0.2)})
    assert box.names == ("delta_A", "delta_B")          # canonical order
    assert box.fixed == {"delta_C": -0.05, "delta_D": 0.2}
    assert box.delta([1.0, 0.0]) == {"delta_A": 0.1, "delta_B": -0.1, "delta_C": -0.05,
                                     "delta_D": 0.2}
    assert len(box.vertices()) == 4 and len(box.grid(3)) == 9
    with pytest.raises(DesignError, match="lower <= upper"):
        PerturbationBox.from_ranges({"delta_A": (0.1, 0.0)})


def test_intersect_matches_pointwise_membership():
    rng = np.random.default_rng(0)
    for _ in range(50):
        sets = []
        for _ in range(3):
            e = np.sort(rng.uniform(0, 10, 4))
            sets.append(np.array([[0.0, e[0]], [e[1], e[2]], [e[3], np.inf]]))
        R = intersect_intervals(sets)
        s = rng.uniform(0, 12, 400)
        inside = lambda iv: np.any((s[:, None] > iv[:, 0]) & (s[:, None] < iv[:, 1]), axis=1)
        expected = np.all([inside(iv) for iv in sets], axis=0)
        assert np.array_equal(inside(R) if R.size else np.zeros(s.size, bool), expected)


def test_worst_case_is_an_attained_value():
    # min of (u0 - 0.3)^2 + (u1 - 0.8)^2 + 1 over the square: interior point (0.3, 0.8)
    f = lambda u: (u[0] - 0.3) ** 2 + (u[1] - 0.8) ** 2 + 1.0
    w = worst_case(f, 2, grid=3)
    assert w.source == "refined" and w.value == pytest.approx(1.0, abs=1e-10)
    assert w.value == f(w.u)                                  # evaluated, not interpolated
    assert w.grid_value == pytest.approx(1.0 + 0.2 ** 2 + 0.2 ** 2)   # best grid point (.5, 1)
    assert worst_case(lambda u: -u[0] - 2 * u[1], 2).source == "vertex"


@pytest.mark.parametrize("box", [
    {"delta_A": (0.0, 0.1), "delta_B": (-0.1, 0.0), "delta_C": -0.05},
    {"delta_A": (0.0, 0.05), "delta_B": (-0.05, 0.0), "delta_C": (-0.05, 0.0)},
])
def test_robust_set_against_brute_force(design, box):
    """The search's set equals the brute-force intersection on a dense grid (which holds
    the vertices); its end is an exact boundary at the reported worst delta."""
    p = RobustProblem(design, EQ29, PerturbationBox.from_ranges(box))
    r = robust_s_intervals(p, grid=3, audit=16)
    brute = _brute_robust(p, 11 if p.box.k == 2 else 6)
    assert r.intervals.shape == brute.shape
    np.testing.assert_allclose(r.intervals, brute, rtol=1e-12)
    (end,) = r.ends
    cl = asymptotic_closed_loop(design, perturb(EQ29, **end.delta))
    # marginal at the end (one tolerance for every exact boundary: 1e-9 1/s)
    assert abs(float(spectral_abscissa(cl.F_0 + end.s * cl.F_1))) <= 1e-9
    assert spectral_abscissa(cl.F_0 + end.s * (1 - 1e-6) * cl.F_1) > 0      # unstable below
    assert end.source == "vertex" and end.side == "lower"


def test_fig5_plant_is_the_worst_corner(design):
    # The Fig. 5 / 6(b) plant (delta_A = 0.05, delta_B = delta_C = -0.05) is a corner of the
    # box; its exact boundary s = 1.6996059 (nu = 1.1767434, docs/verified.md) sets the end.
    p = RobustProblem(design, EQ29, PerturbationBox.from_ranges(
        {"delta_A": (0.0, 0.05), "delta_B": (-0.05, 0.0), "delta_C": -0.05}))
    r = robust_s_intervals(p, grid=5, audit=32)
    assert r.ends[0].delta == {"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05,
                               "delta_D": 0.0}
    assert float(s_to_nu(r.ends[0].s)) == pytest.approx(1.1767434, abs=1e-7)


class _AnalyticProblem:
    """A stable set S(u) = (l(u), inf) with a known interior maximum of l (the refinement's
    objective is checked against the analytic answer, independent of the search)."""

    def __init__(self):
        self.box = PerturbationBox.from_ranges({"delta_A": (0.0, 1.0), "delta_B": (0.0, 1.0)})
        self.calls = 0

    def intervals(self, u):
        self.calls += 1
        lo = 2.0 - (u[0] - 0.37) ** 2 - 2.0 * (u[1] - 0.61) ** 2
        return np.array([[lo, np.inf]])


def test_interior_worst_case_is_refined_and_reported():
    p = _AnalyticProblem()
    r = robust_s_intervals(p, grid=5, audit=8)
    (end,) = r.ends
    assert end.s == pytest.approx(2.0, abs=1e-9) and end.source == "refined"
    np.testing.assert_allclose(end.u, [0.37, 0.61], atol=1e-4)
    # the grid alone under-estimates the end; the refinement improved on it
    grid_best = max(p.intervals(u)[0, 0] for u in p.box.grid(5))
    assert end.grid_value == pytest.approx(grid_best) and end.grid_value < end.s
    assert end.vertex_value < end.coarse_value <= end.grid_value


def test_ends_survive_rounding_perturbations(design):
    """Exact decisions are stable under 1e-14 relative changes of the plant."""
    box = {"delta_A": (0.0, 0.05), "delta_B": (-0.05, 0.0), "delta_C": -0.05}
    a = robust_s_intervals(RobustProblem(design, EQ29, PerturbationBox.from_ranges(box)),
                           grid=3, audit=0)
    plant = LinearModel(EQ29.A * (1 + 1e-14), EQ29.B, EQ29.C * (1 - 1e-14), EQ29.D)
    b = robust_s_intervals(RobustProblem(design, plant, PerturbationBox.from_ranges(box)),
                           grid=3, audit=0)
    np.testing.assert_allclose(a.intervals, b.intervals, rtol=1e-10)
    assert a.ends[0].delta == b.ends[0].delta


def test_tracking_h2_against_impulse_response_and_python_control(design):
    """||T_r->e||_2 / ||T_r->y_ref||_2 from the energy of the impulse responses (integrated
    with the matrix exponential) and from python-control's H2 norm."""
    import control as ct
    plant = perturb(EQ29, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
    s = 2.0 / 0.5
    cl = asymptotic_closed_loop(design, plant)
    A = cl.A_0 + s * cl.A_1
    B = np.vstack([np.zeros((4, 1)), EQ29.B])
    C = np.hstack([-plant.C, np.zeros((1, 2)), EQ29.C])
    dt, T = 2e-3, 60.0
    E = sla.expm(A * dt)
    x, e2 = B[:, 0].copy(), []
    for _ in range(int(T / dt) + 1):
        e2.append(float((C @ x)[0]) ** 2)
        x = E @ x
    Er = sla.expm(design.A_ref * dt)
    xr, r2 = EQ29.B[:, 0].copy(), []
    for _ in range(int(T / dt) + 1):
        r2.append(float((EQ29.C @ xr)[0]) ** 2)
        xr = Er @ xr
    ratio = np.sqrt(np.trapezoid(e2, dx=dt) / np.trapezoid(r2, dx=dt))
    got = tracking_h2(design, plant, s)
    assert got == pytest.approx(ratio, rel=1e-5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = ct.norm(ct.ss(A, B, C, 0), 2) / ct.norm(ct.ss(design.A_ref, EQ29.B, EQ29.C, 0), 2)
    assert got == pytest.approx(ref, rel=1e-9)
    assert tracking_h2(design, plant, 2.0 / 1.5) == np.inf          # nu = 1.5: unstable (Fig. 5)
    assert tracking_h2(design, EQ29, 0.0) == pytest.approx(1.0, abs=1e-12)   # no adaptation


def test_nu_maps():
    s = nu_to_s([0.5, 2.0])
    np.testing.assert_allclose(s_to_nu(s), [0.5, 2.0])
    np.testing.assert_allclose(s_to_nu(nu_to_s(3.0, mode="fixed_nu_y", nu_y=2.0),
                                       mode="fixed_nu_y", nu_y=2.0), 3.0)
    # fixed nu_y = 2: s >= 1/2 only; (0.2, 1.5) of s is nu_x in (1, inf)
    np.testing.assert_allclose(s_intervals_to_nu(np.array([[0.2, 1.5]]), mode="fixed_nu_y",
                                                 nu_y=2.0), [[1.0, np.inf]])
    assert s_intervals_to_nu(np.array([[0.1, 0.4]]), mode="fixed_nu_y", nu_y=2.0).shape == (0, 2)
