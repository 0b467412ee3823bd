"""Tests of the Lyapunov bounds of Eqs. (8)-(14) in ``ocmsweep.core.lyapunov``."""

import numpy as np
import pytest

from ocmsweep.errors import DesignError
from ocmsweep.models.linear_model import LinearModel, perturb
from ocmsweep.core.lyapunov import lyapunov_bounds
from ocmsweep.core.ocm import asymptotic_closed_loop, design_ocm
from ocmsweep.core.stability import nu_diagonal_intervals, stable_s_intervals

SCALAR = LinearModel.from_matrices([[1.0]], [[-3.0]], [[1.0]])                     # Eqs. (19)-(20)
TWO_STATE = LinearModel.from_matrices([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]])   # Eq. (29)


def design(model):
    n = model.n_states
    return design_ocm(model, Q_lqr=np.eye(n), R_lqr=np.eye(1), Q_est=np.eye(n),
                      R_est=np.eye(1), Q_lyap=np.eye(n))


def scalar_by_hand(dA_rel, dB_rel, ideal, a=1.0, b=-3.0, c=1.0, q=1.0, r=1.0, R=1.0):
    """c1..c12 of the scalar system from scalar formulas (no matrix code)."""
    a_p, b_p = (1 + dA_rel) * a, (1 + dB_rel) * b
    dA, dB = a_p - a, b_p - b
    p_ric = r * (a + np.sqrt(a * a + b * b * q / r)) / (b * b)   # 2ap - b²p²/r + q = 0
    k = -b * p_ric / r
    s_ric = (a + np.sqrt(a * a + c * c)) / (c * c)                # q_est = r_est = 1
    l = s_ric * c
    a_ref = a + b * k
    P = -q / (2 * a_ref)                                          # 2 a_ref P + q = 0
    W = -R / (2 * (a - l * c))                                    # 2 W (a - lc) + R = 0
    M = b * b * P / a_ref
    if ideal == "observer":
        kx, ky = 0.0, -l / b
    else:
        kx, ky = -(dA + dB * k) / b_p, 0.0
    c2 = b * b * q / a_ref ** 2
    c9 = W * abs(dB)
    return dict(k=k, l=l, c1=q, c2=c2, c3=abs(M) * abs(kx), c4=R, c5=c2 * c * c,
                c6=abs(M) * abs(ky) * c * c, c7=W * abs(dA + dB * ky * c),
                c8=W * abs(dA + dB * (k + kx)), c9=c9, c10=c9 * abs(c),
                c11=P * abs(b * kx), c12=P * abs((b * ky + l) * c))


def direct_conditions(cc, nu_x, nu_y, corrected):
    """(14a)-(14d) (or 14b', 14d') evaluated literally from the constants."""
    c1, c2, c3, c4, c5, c6, c7, c8, c9, c10 = (cc[f"c{i}"] for i in range(1, 11))
    ex, ey = (2 * cc["c11"] + cc["c12"], cc["c12"]) if corrected else (0.0, 0.0)
    den = nu_x * c2 - c9
    if not (c1 > 0 and den > 0):
        return False
    tx = nu_x ** 2 * c3 ** 2 / den
    okx = (c1 - ex - c8 - tx > 0) if corrected else (c8 + tx < 0)
    oky = c4 - 2 * c7 - c8 - c9 - ey - (nu_y * c6 + c10) ** 2 / (nu_y * c5) > 0
    return okx and oky


def asymptotic_nu_intervals(model, plant):
    cl = asymptotic_closed_loop(design(model), plant)
    return nu_diagonal_intervals(stable_s_intervals(cl.F_0, cl.U, cl.Vt).intervals), cl


def inside_union(lo, hi, intervals, rtol=1e-9):
    return any(a * (1 - rtol) <= lo and hi <= b * (1 + rtol) for a, b in intervals)


# --- the scalar system by hand ------------------------------------------------------------

def test_scalar_design_matches_printed_gains():
    d = design(SCALAR)
    assert d.K_lqr[0, 0] == pytest.approx(1.3874, abs=5e-5)
    assert d.L[0, 0] == pytest.approx(2.4142, abs=5e-5)
    h = scalar_by_hand(0, 0, "observer")
    assert h["k"] == pytest.approx(d.K_lqr[0, 0], rel=1e-12)
    assert h["l"] == pytest.approx(d.L[0, 0], rel=1e-12)


@pytest.mark.parametrize("ideal", ["observer", "plant"])
@pytest.mark.parametrize("dA,dB", [(0.0, 0.0), (0.1, -0.1), (-0.2, 0.3), (0.4, -0.25)])
def test_scalar_constants_by_hand(ideal, dA, dB):
    res = lyapunov_bounds(design(SCALAR), perturb(SCALAR, delta_A=dA, delta_B=dB), ideal=ideal)
    h = scalar_by_hand(dA, dB, ideal)
    for key in [f"c{i}" for i in range(1, 11)]:
        assert res.c[key] == pytest.approx(h[key], rel=1e-10, abs=1e-13), key
    for key in ("c11", "c12"):
        assert res.c_cross[key] == pytest.approx(h[key], rel=1e-10, abs=1e-13), key
    assert res.assumptions_hold and res.notes == ()


def test_scalar_unperturbed_ranges_by_hand():
    """ΔA = ΔB = 0: K_x* = 0, c7..c10 = 0, so ν_x ∈ (0, ∞) and ν_y < c4 c5 / c6²."""
    res = lyapunov_bounds(design(SCALAR), SCALAR)
    h = scalar_by_hand(0, 0, "observer")
    assert np.all(res.K_x_star == 0)
    assert res.K_y_star[0, 0] == pytest.approx(-h["l"] / -3.0)
    cor = res.corrected
    assert cor.feasible and cor.reason == ""
    assert cor.nu_x_range == (0.0, np.inf)
    assert cor.nu_y_range[0] == 0.0
    assert cor.nu_y_range[1] == pytest.approx(h["c4"] * h["c5"] / h["c6"] ** 2, rel=1e-12)
    assert cor.nu_y_range[1] == pytest.approx(6.862915, rel=1e-6)
    assert cor.diagonal_range() == pytest.approx((0.0, 6.862915), rel=1e-6)


def test_scalar_perturbed_ranges_by_hand():
    dA, dB = 0.1, -0.1
    res = lyapunov_bounds(design(SCALAR), perturb(SCALAR, delta_A=dA, delta_B=dB))
    h = scalar_by_hand(dA, dB, "observer")
    cor = res.corrected
    # c3 = c11 = c12 = 0: (14b') is c1 > c8 and (14c) gives ν_x > c9 / c2
    assert cor.nu_x_range[0] == pytest.approx(h["c9"] / h["c2"], rel=1e-12)
    assert cor.nu_x_range[1] == np.inf
    # (14d) × ν c5: c6² ν² + (2 c6 c10 - b c5) ν + c10² < 0, roots by numpy
    b = h["c4"] - 2 * h["c7"] - h["c8"] - h["c9"]
    roots = np.sort(np.roots([h["c6"] ** 2, 2 * h["c6"] * h["c10"] - b * h["c5"], h["c10"] ** 2]).real)
    assert cor.nu_y_range == pytest.approx(tuple(roots), rel=1e-10)
    assert res.literal.nu_y_range == pytest.approx(tuple(roots), rel=1e-10)  # c12 = 0 here


# --- the literal reading is infeasible, and says so ----------------------------------------

@pytest.mark.parametrize("model,plant", [
    (SCALAR, SCALAR), (SCALAR, perturb(SCALAR, delta_A=0.1, delta_B=-0.1)),
    (TWO_STATE, TWO_STATE), (TWO_STATE, perturb(TWO_STATE, delta_A=0.05, delta_B=-0.05))])
@pytest.mark.parametrize("ideal", ["observer", "plant"])
def test_literal_14b_never_holds(model, plant, ideal):
    res = lyapunov_bounds(design(model), plant, ideal=ideal)
    lit = res.literal
    assert not lit.feasible and lit.nu_x_range is None and lit.diagonal_range() is None
    assert "(14b) cannot hold with (14c)" in lit.reason
    for nu in np.logspace(-4, 4, 81):
        assert not res.satisfies(nu, nu, "literal")


def test_two_state_fig5_case_is_infeasible_and_says_why():
    plant = perturb(TWO_STATE, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
    res = lyapunov_bounds(design(TWO_STATE), plant)
    assert not res.assumptions_hold and "C_p ≠ C_c" in res.notes[0]
    cor = res.corrected
    assert not cor.feasible and cor.nu_x_range is None and cor.nu_y_range is None
    assert "(14b') fails for every nu_x" in cor.reason
    assert "(14d') fails for every nu_y" in cor.reason
    # the culprit is the observer residual (I - B B^+) L that K_y* cannot cancel
    assert res.c_cross["c12"] == pytest.approx(11.7718, rel=1e-4)
    assert res.c["c1"] == pytest.approx(1.0) and res.c["c4"] == pytest.approx(1.0)
    # even the paper's (14d) without c12 fails: c4 < 2 c7 + c8 + c9
    assert res.literal.nu_y_range is None and "(14d) fails" in res.literal.reason


# --- Lyapunov never less conservative than the asymptotic analysis -------------------------

def test_two_state_lyapunov_inside_asymptotic_interval():
    """Eq. (29) with δA = 0.05, δB = -0.05, δC = -0.05 (Figs. 5, 6b).

    The asymptotic diagonal interval is ν ∈ (0, 1.1767) (the paper's 1.175); both Lyapunov
    readings are empty, so inclusion holds trivially.  Note C_p ≠ C_c here, which the
    Lyapunov analysis excludes: for such plants inclusion is not a theorem (the bounds
    ignore ΔC), it merely happens to hold.
    """
    plant = perturb(TWO_STATE, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
    nu_iv, _ = asymptotic_nu_intervals(TWO_STATE, plant)
    assert nu_iv.shape == (1, 2) and nu_iv[0, 0] == 0 and nu_iv[0, 1] == pytest.approx(1.1767, abs=1e-4)
    for ideal in ("observer", "plant"):
        res = lyapunov_bounds(design(TWO_STATE), plant, ideal=ideal)
        for reading in (res.literal, res.corrected):
            rng = reading.diagonal_range()
            assert rng is None or inside_union(*rng, nu_iv)


@pytest.mark.parametrize("ideal", ["observer", "plant"])
@pytest.mark.parametrize("dA,dB", [(0.0, 0.0), (0.1, -0.1), (0.3, -0.2), (-0.2, 0.3), (0.5, 0.4)])
def test_corrected_region_is_asymptotically_stable(ideal, dA, dB):
    """With C_p = C_c the corrected bound is a Lyapunov function e^T P e + e_p^T W e_p for
    A_cl∞ too (Eq. 15-16 replace the adaptive laws), so its region must be stable there."""
    plant = perturb(SCALAR, delta_A=dA, delta_B=dB)
    res = lyapunov_bounds(design(SCALAR), plant, ideal=ideal)
    nu_iv, cl = asymptotic_nu_intervals(SCALAR, plant)
    cor = res.corrected
    rng = cor.diagonal_range()
    if rng is not None:
        assert inside_union(*rng, nu_iv)
    if cor.feasible:
        for fx in np.linspace(0.02, 0.98, 7):
            for fy in np.linspace(0.02, 0.98, 7):
                nx = _interp(cor.nu_x_range, fx)
                ny = _interp(cor.nu_y_range, fy)
                assert cor.contains(nx, ny)
                s = 1 / nx + 1 / ny
                assert np.linalg.eigvals(cl.reduced(s)).real.max() < 0


@pytest.mark.parametrize("a,b,c,dA,dB,nu_asym", [
    (2.311, -0.2921, 0.2131, 0.3005, -0.0373, 29.4573),
    (1.0566, 0.19146, 0.13351, 0.2885, -0.0814, 6.3603)])
def test_bounded_asymptotic_interval_contains_lyapunov_range(a, b, c, dA, dB, nu_asym):
    """Scalar plants where the asymptotic analysis *does* bound ν (stable for ν < nu_asym)
    and the corrected Lyapunov range is non-empty: the Lyapunov range is far smaller."""
    model = LinearModel.from_matrices([[a]], [[b]], [[c]])
    plant = perturb(model, delta_A=dA, delta_B=dB)
    nu_iv, cl = asymptotic_nu_intervals(model, plant)
    assert nu_iv.tolist() == [[0.0, pytest.approx(nu_asym, rel=1e-5)]]
    cor = lyapunov_bounds(design(model), plant).corrected
    lo, hi = cor.diagonal_range()
    assert 0 < lo < hi < nu_asym / 10
    assert inside_union(lo, hi, nu_iv)
    # off the diagonal too: ν_x → ∞ is certified only with small ν_y, where s stays large
    for nx in (cor.nu_x_range[0] * 1.01, 10.0, 1e6):
        for ny in np.linspace(*cor.nu_y_range, 9)[1:-1]:
            assert np.linalg.eigvals(cl.reduced(1 / nx + 1 / ny)).real.max() < 0


def test_random_plants_corrected_region_never_exceeds_asymptotic():
    """Randomized check of the inclusion theorem (C_p = C_c, scalar and 2-state, B square)."""
    rng = np.random.default_rng(0)
    n_feasible = 0
    for _ in range(150):
        n = int(rng.choice([1, 2]))
        model = LinearModel.from_matrices(rng.normal(size=(n, n)), rng.normal(size=(n, n)),
                                          rng.normal(size=(1, n)))
        try:
            d = design_ocm(model, Q_lqr=np.eye(n), R_lqr=np.eye(n), Q_est=np.eye(n),
                           R_est=np.eye(1), Q_lyap=np.eye(n))
        except DesignError:
            continue
        dA, dB = rng.uniform(-0.5, 0.5, 2)
        plant = perturb(model, delta_A=dA, delta_B=dB)
        cl = asymptotic_closed_loop(d, plant)
        nu_iv = nu_diagonal_intervals(stable_s_intervals(cl.F_0, cl.U, cl.Vt).intervals)
        for ideal in ("observer", "plant"):
            cor = lyapunov_bounds(d, plant, ideal=ideal).corrected
            rng_d = cor.diagonal_range()
            if rng_d is not None:
                n_feasible += 1
                assert inside_union(*rng_d, nu_iv)
    assert n_feasible > 50


def test_scalar_cases_exercise_feasibility():
    feas = [lyapunov_bounds(design(SCALAR), perturb(SCALAR, delta_A=a, delta_B=b)).corrected.feasible
            for a, b in [(0.0, 0.0), (0.1, -0.1), (0.05, 0.05)]]
    assert all(feas)
    big = lyapunov_bounds(design(SCALAR), perturb(SCALAR, delta_A=3.0, delta_B=-0.5)).corrected
    assert not big.feasible and "fails" in big.reason


# --- closed form vs brute-force scan ------------------------------------------------------

@pytest.mark.parametrize("case", range(6))
def test_closed_form_ranges_match_scan(case):
    rng = np.random.default_rng(case)
    dA, dB = rng.uniform(-0.3, 0.3, 2)
    plant = perturb(SCALAR, delta_A=dA, delta_B=dB)
    # explicit (small) ideal gains make c3, c6, c11, c12 all nonzero
    d = design(SCALAR)
    ideal = (rng.uniform(-0.05, 0.05, (1, 1)), -d.L / -3.0 + rng.uniform(-0.02, 0.02, (1, 1)))
    if case == 0:
        ideal = "plant"
    res = lyapunov_bounds(d, plant, ideal=ideal)
    cc = {**res.c, **res.c_cross}
    grid = np.logspace(-4, 4, 8001)
    for reading in (res.literal, res.corrected):
        corrected = reading.name == "corrected"
        # x part: scan ν_x at a ν_y known to satisfy the y part (or check emptiness)
        if reading.nu_y_range is not None:
            ny = _interp(reading.nu_y_range, 0.5)
            scan = np.array([direct_conditions(cc, v, ny, corrected) for v in grid])
            _assert_matches(scan, grid, reading.nu_x_range)
            assert all(res.satisfies(v, ny, reading.name) == s for v, s in zip(grid[::50], scan[::50]))
        if reading.nu_x_range is not None:
            nx = _interp(reading.nu_x_range, 0.5)
            scan = np.array([direct_conditions(cc, nx, v, corrected) for v in grid])
            _assert_matches(scan, grid, reading.nu_y_range)


def test_c3_positive_range_has_both_ends():
    plant = perturb(SCALAR, delta_A=0.1, delta_B=-0.1)
    cor = lyapunov_bounds(design(SCALAR), plant, ideal="plant").corrected
    assert cor.feasible
    lo, hi = cor.nu_x_range
    assert 0 < lo < hi < np.inf                      # bounded: c3 > 0
    assert cor.nu_y_range[1] == np.inf               # c6 = 0 (K_y* = 0)


# --- bad input ------------------------------------------------------------------------------

def test_bad_R_is_design_error():
    d = design(TWO_STATE)
    with pytest.raises(DesignError, match="square"):
        lyapunov_bounds(d, TWO_STATE, R=np.ones((2, 3)))
    with pytest.raises(DesignError, match="square"):
        lyapunov_bounds(d, TWO_STATE, R=np.eye(3))
    with pytest.raises(DesignError, match="positive definite"):
        lyapunov_bounds(d, TWO_STATE, R=-np.eye(2))


def test_other_bad_input():
    d = design(TWO_STATE)
    three = LinearModel.from_matrices(np.eye(3), np.ones((3, 1)), np.ones((1, 3)))
    with pytest.raises(DesignError, match="n_p = n_c"):
        lyapunov_bounds(d, three)
    with pytest.raises(DesignError, match="unknown ideal"):
        lyapunov_bounds(d, TWO_STATE, ideal="nonsense")
    with pytest.raises(DesignError, match="shapes"):
        lyapunov_bounds(d, TWO_STATE, ideal=(np.zeros((1, 3)), np.zeros((1, 1))))


def test_R_scales_W():
    d = design(TWO_STATE)
    plant = perturb(TWO_STATE, delta_A=0.05, delta_B=-0.05)
    r1 = lyapunov_bounds(d, plant)
    r2 = lyapunov_bounds(d, plant, R=2 * np.eye(2))
    np.testing.assert_allclose(r2.W, 2 * r1.W, rtol=1e-12)
    for k in ("c4", "c7", "c8", "c9", "c10"):
        assert r2.c[k] == pytest.approx(2 * r1.c[k], rel=1e-12)


def _interp(rng, f):
    lo, hi = rng
    if np.isinf(hi):
        return lo + (f + 0.1) * max(1.0, lo) * 10
    return lo + f * (hi - lo)


def _assert_matches(scan, grid, rng):
    """Scan membership equals closed-form membership, away from the endpoints."""
    if rng is None:
        assert not scan.any()
        return
    lo, hi = rng
    near = (np.abs(grid - lo) <= 1e-9 * max(lo, 1e-300)) | (np.abs(grid - hi) <= 1e-9 * hi)
    closed = (grid > lo) & (grid < hi)
    assert np.array_equal(scan[~near], closed[~near])
    assert closed.any() or hi / max(lo, 1e-300) < 1.003   # the grid resolves the interval


# --- degenerate (tangent) cases decided with the stated tolerance ------------------------

def _x_margin(res):
    """(c1 - 2c11 - c12 - c8) c2² - 4 c3² c9: (14b')-(14c) have solutions iff > 0."""
    c, x = res.c, res.c_cross
    a = c["c1"] - 2 * x["c11"] - x["c12"] - c["c8"]
    return a * c["c2"] ** 2 - 4 * c["c3"] ** 2 * c["c9"], a * c["c2"] ** 2


def test_tangent_14b_is_empty_and_says_so_just_off_it_is_not():
    """Scalar Eqs. (19)-(20), δA = 0.1, δB = -0.1, given K_y* = observer matching (c12 = 0)
    and K_x* = k: at the k where the (14b') parabola touches zero (found by Brent's method
    on the margin itself) the range is empty on every machine, with a tangency note; 1e-6
    (relative) inside it the range is non-empty and its midpoint satisfies the inequalities
    evaluated directly."""
    from scipy.optimize import brentq

    from ocmsweep.core.lyapunov import DEGENERATE_RTOL
    d, plant = design(SCALAR), perturb(SCALAR, delta_A=0.1, delta_B=-0.1)
    K_y = -d.L / -3.0

    def at(k):
        return lyapunov_bounds(d, plant, ideal=(np.array([[k]]), K_y))

    def rel_margin(k):                  # normalised by the gap at k = 0 (c3 = 0)
        return _x_margin(at(k))[0] / _x_margin(at(0.0))[0]

    k_hi = 1e-3
    while rel_margin(k_hi) > 0:
        k_hi *= 2
    k_t = brentq(rel_margin, 0.0, k_hi, xtol=1e-300, rtol=4 * np.finfo(float).eps)
    gap, scale = _x_margin(at(k_t))
    assert scale > 0 and abs(gap) < 1e-3 * DEGENERATE_RTOL * scale    # tangent to rounding
    tangent = at(k_t).corrected
    assert tangent.nu_x_range is None and not tangent.feasible
    assert "tangency" in tangent.reason and "(14b') fails for every nu_x" in tangent.reason
    k_in = brentq(lambda k: np.divide(*_x_margin(at(k))) - 1e-6, 0.0, k_t, xtol=1e-300,
                  rtol=1e-14)
    near = at(k_in)
    lo, hi = near.corrected.nu_x_range
    assert 0 < lo < hi and hi / lo - 1 == pytest.approx(2 * np.sqrt(1e-6), rel=1e-2)
    ny = _interp(near.corrected.nu_y_range, 0.5)
    assert near.satisfies((lo + hi) / 2, ny) and not near.satisfies(lo * (1 - 1e-3), ny)


def test_zero_cross_terms_give_exact_range_ends():
    """K_x* = 0 (observer matching): c3 = c11 = 0, so (14b') is c1 - c12 - c8 > 0 and the
    ν_x range is exactly (c9/c2, ∞); (14b) as printed is exactly empty (c8 ≥ 0), never a
    1-ulp interval (which AVX2 rounding would otherwise produce)."""
    for dA, dB in [(0.1, -0.1), (0.05, 0.05), (-0.2, 0.3)]:
        res = lyapunov_bounds(design(SCALAR), perturb(SCALAR, delta_A=dA, delta_B=dB))
        assert res.c["c3"] == 0 and res.c_cross["c11"] == 0
        assert res.corrected.nu_x_range == (res.c["c9"] / res.c["c2"], np.inf)
        assert res.literal.nu_x_range is None
    plant = perturb(TWO_STATE, delta_A=0.05, delta_B=-0.05)
    assert lyapunov_bounds(design(TWO_STATE), plant).literal.nu_x_range is None
