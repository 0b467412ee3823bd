"""Exact stable s-intervals, cross-checked by brute force and by a second algorithm."""

import numpy as np
import pytest
from conftest import unit_design

from ocmsweep.models.linear_model import perturb
from ocmsweep.core.ocm import asymptotic_closed_loop, s_from_nu
from ocmsweep.core.stability import (boundary_curve, crossing_candidates, in_intervals, nu_critical, nu_diagonal_intervals,
                                spectral_abscissa, spectral_abscissa_of_s, stable_s_intervals)

REL_BOUNDARY = 1e-9     # stated precision of exact boundaries (docs/verified.md)
REL_METHODS = 1e-9      # lowrank vs kronecker candidate algorithms


def _random_loop(seed, N, m):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((N, N)), rng.standard_normal((N, m)), rng.standard_normal((m, N))


def _brute_force_mask(F_0, U, Vt, s):
    """Independent: one eigenvalue problem per s, no candidates, no refinement."""
    return np.array([np.linalg.eigvals(F_0 - si * U @ Vt).real.max() < 0 for si in s])


def _assert_boundaries_are_sharp(F_0, U, Vt, boundaries):
    for b in boundaries:
        lo = spectral_abscissa(F_0 - b * (1 - REL_BOUNDARY) * U @ Vt)
        hi = spectral_abscissa(F_0 - b * (1 + REL_BOUNDARY) * U @ Vt)
        assert np.sign(lo) != np.sign(hi), f"boundary {b} not within {REL_BOUNDARY} relative"


def test_fig6b_critical_nu(fig5_loop):
    """Fig. 5 / 6(b): paper prints neutral stability at nu = 1.175 and instability at 1.5.

    The exact boundary is nu = 1.176743 (refined to 1e-9 below); 1.175 lies just inside the
    stable side, and 1.5 is unstable, as printed.
    """
    cl = fig5_loop
    si = stable_s_intervals(cl.F_0, cl.U, cl.Vt)
    nu_c = nu_critical(si.boundaries)
    assert nu_c.size == 1
    assert nu_c[0] == pytest.approx(1.175, abs=2.5e-3)      # paper, 3 decimals read off Fig. 6(b)
    _assert_boundaries_are_sharp(cl.F_0, cl.U, cl.Vt, si.boundaries)
    alpha = lambda nu: spectral_abscissa(cl.matrix(nu, nu))  # noqa: E731
    assert abs(alpha(nu_c[0])) < 1e-9
    assert alpha(1.5) > 0
    assert alpha(1.175) < 0
    np.testing.assert_allclose(nu_diagonal_intervals(si.intervals), [[0.0, nu_c[0]]])
    assert not si.stable_at_zero     # Fig. 3: the baseline is unstable


@pytest.mark.parametrize("case", ["fig5", "scalar", "ltr"])
def test_exact_intervals_match_dense_brute_force(case, two_state_model, scalar_model):
    if case == "scalar":
        cl = asymptotic_closed_loop(unit_design(scalar_model), scalar_model)
    elif case == "fig5":
        cl = asymptotic_closed_loop(unit_design(two_state_model),
                                    perturb(two_state_model, delta_A=0.05, delta_B=-0.05, delta_C=-0.05))
    else:
        cl = asymptotic_closed_loop(unit_design(two_state_model, rho=0.1),
                                    perturb(two_state_model, delta_A=0.15, delta_B=-0.15))
    si = stable_s_intervals(cl.F_0, cl.U, cl.Vt)
    s = np.concatenate([[0.0], np.logspace(-5, 5, 4001)])
    np.testing.assert_array_equal(in_intervals(s, si.intervals),
                                  _brute_force_mask(cl.F_0, cl.U, cl.Vt, s))
    assert si.n_missed == 0


@pytest.mark.parametrize("seed, N, m", [(s, 2 + s % 6, 1 + s % 3) for s in range(24)])
def test_lowrank_and_kronecker_agree_on_random_loops(seed, N, m):
    F_0, U, Vt = _random_loop(seed, N, m)
    a = stable_s_intervals(F_0, U, Vt, method="lowrank", scan_per_decade=0)
    b = stable_s_intervals(F_0, U, Vt, method="kronecker", scan_per_decade=0)
    assert a.boundaries.shape == b.boundaries.shape
    np.testing.assert_allclose(a.boundaries, b.boundaries, rtol=REL_METHODS)
    _assert_boundaries_are_sharp(F_0, U, Vt, a.boundaries)
    s = np.logspace(-3, 3, 601)
    np.testing.assert_array_equal(in_intervals(s, a.intervals), _brute_force_mask(F_0, U, Vt, s))


@pytest.mark.parametrize("seed, N, m", [(s, 3 + s % 5, 2 + s % 2)  # the seeds of range(20)
                                         for s in (2, 5, 7, 12, 13, 17, 18, 19)])  # crossing iR
def test_lowrank_agrees_with_kronecker_when_VtU_is_singular(seed, N, m):
    """``Vt U`` singular (as on the flutter loop: ``cond(CB)`` ~ 1e16), so the low-rank
    algebra's zeros come from the shift-and-invert pencil path.  Every crossing of the
    Kronecker algorithm where ``F(s)`` has an eigenvalue on the imaginary axis (checked by
    ``eigvals`` here) is a low-rank candidate, and the intervals agree with brute force."""
    F_0, U, Vt = _random_loop(seed, N, m)
    u = U[:, 0]
    Vt = Vt - np.outer(Vt @ u, u) / (u @ u)          # Vt U e_1 = 0
    assert np.linalg.matrix_rank(Vt @ U) < m
    low = crossing_candidates(F_0, U, Vt)
    def on_imaginary_axis(s):
        lam = np.linalg.eigvals(F_0 - s * U @ Vt)
        lam = lam[np.abs(lam.imag) > 1e-6]
        return bool(np.any(np.abs(lam.real) < 1e-8 * np.maximum(1.0, np.abs(lam))))

    on_axis = [s for s in crossing_candidates(F_0, U, Vt, method="kronecker")
               if on_imaginary_axis(s)]
    assert on_axis, "the case has no crossing to compare"
    for s in on_axis:
        assert np.abs(low / s - 1).min() < REL_METHODS, f"crossing s = {s} not a candidate"
    a = stable_s_intervals(F_0, U, Vt, method="lowrank", scan_per_decade=0)
    b = stable_s_intervals(F_0, U, Vt, method="kronecker", scan_per_decade=0)
    np.testing.assert_allclose(a.boundaries, b.boundaries, rtol=REL_METHODS)
    s = np.logspace(-3, 3, 601)
    np.testing.assert_array_equal(in_intervals(s, a.intervals), _brute_force_mask(F_0, U, Vt, s))


def test_larger_loop_without_safety_scan_matches_brute_force():
    """N = 40, m = 3: the low-rank algebra alone finds every boundary."""
    rng = np.random.default_rng(0)     # seed with two boundaries (stable, then unstable)
    N, m = 40, 3
    F_0 = rng.standard_normal((N, N)) / np.sqrt(N) - 0.9 * np.eye(N)
    U, Vt = rng.standard_normal((N, m)), rng.standard_normal((m, N))
    si = stable_s_intervals(F_0, U, Vt, scan_per_decade=0)
    s = np.logspace(-4, 2, 1201)
    np.testing.assert_array_equal(in_intervals(s, si.intervals), _brute_force_mask(F_0, U, Vt, s))
    assert si.boundaries.size == 2
    _assert_boundaries_are_sharp(F_0, U, Vt, si.boundaries)


def test_grid_map_agrees_with_exact_intervals(fig5_loop):
    cl = fig5_loop
    nu = np.logspace(-3, 3, 201)
    s = s_from_nu(nu[:, None], nu[None, :])
    alpha = spectral_abscissa_of_s(cl.F_0, cl.F_1, s)
    si = stable_s_intervals(cl.F_0, cl.U, cl.Vt)
    np.testing.assert_array_equal(alpha < 0, in_intervals(s, si.intervals))
    # Batched/deduplicated evaluation equals a per-point eigenvalue problem on the full A_cl∞.
    for i, j in [(0, 0), (57, 190), (120, 121), (200, 3)]:
        full = spectral_abscissa(cl.matrix(nu[i], nu[j]))
        assert max(alpha[i, j], spectral_abscissa(cl.A_ref)) == pytest.approx(full, abs=1e-10)


@pytest.mark.parametrize("seed, N", [(s, 2 + s % 7) for s in range(14)])
def test_continuation_abscissa_matches_lapack(seed, N):
    """The rank-one Newton continuation fast path equals batched LAPACK eigenvalues."""
    rng = np.random.default_rng(100 + seed)
    F_0 = rng.standard_normal((N, N))
    F_1 = np.outer(rng.standard_normal(N), rng.standard_normal(N))
    s = np.logspace(-3, 3, 6000)
    ref = spectral_abscissa_of_s(F_0, F_1, s, method="eig")
    fast = spectral_abscissa_of_s(F_0, F_1, s, method="continuation")
    np.testing.assert_allclose(fast, ref, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(fast < 0, ref < 0)


def test_nu_interval_mapping():
    iv = np.array([[0.0, 1.0], [4.0, np.inf]])
    np.testing.assert_allclose(nu_diagonal_intervals(iv), [[0.0, 0.5], [2.0, np.inf]])
    np.testing.assert_allclose(nu_diagonal_intervals(iv, adapt_y=False), [[0.0, 0.25], [1.0, np.inf]])
    np.testing.assert_allclose(nu_critical(np.array([1.0, 4.0])), [0.5, 2.0])


def test_boundary_curve_satisfies_definition():
    nu_x = np.array([0.1, 1.0, 10.0])
    nu_y = boundary_curve(2.0, nu_x)
    assert np.isnan(nu_y[0])
    np.testing.assert_allclose(1 / nu_x[1:] + 1 / nu_y[1:], 2.0)


def _count_lapack_matrices(monkeypatch):
    """Wrap ``numpy.linalg.eigvals``; returns the list of matrices-per-call it sees."""
    calls, real = [], np.linalg.eigvals

    def counting(a):
        calls.append(1 if np.ndim(a) == 2 else np.shape(a)[0])
        return real(a)
    monkeypatch.setattr(np.linalg, "eigvals", counting)
    return calls


@pytest.mark.parametrize("seed, N, m", [(0, 40, 1), (1, 60, 2), (2, 90, 3), (3, 120, 2),
                                        (4, 80, 2)])
def test_modal_abscissa_matches_lapack_on_large_loops(seed, N, m, monkeypatch):
    """The modal continuation (eigenbasis of F_0, Aberth steps from the previous s) equals
    batched LAPACK ``eigvals`` at every s to 1e-9, doing at most a fifth of the LAPACK work."""
    rng = np.random.default_rng(200 + seed)
    F_0 = rng.standard_normal((N, N)) / np.sqrt(N) - 0.9 * np.eye(N)
    U, Vt = rng.standard_normal((N, m)), rng.standard_normal((m, N))
    F_1 = -U @ Vt
    s = np.concatenate([[0.0], np.logspace(-3, 3, 301)])
    ref = spectral_abscissa_of_s(F_0, F_1, s, method="eig")
    calls = _count_lapack_matrices(monkeypatch)
    fast = spectral_abscissa_of_s(F_0, F_1, s, method="modal")
    monkeypatch.undo()
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-9)
    assert sum(calls) <= s.size // 5, f"{sum(calls)} LAPACK problems for {s.size} points"
    # The sign (what the stable mask uses) equals the exact intervals at every point.
    si = stable_s_intervals(F_0, U, Vt)
    np.testing.assert_array_equal(fast < 0, in_intervals(s, si.intervals))


@pytest.mark.parametrize("s", [
    pytest.param(np.concatenate([[0.0], np.logspace(-3, 3, 120)]), id="from-zero"),
    pytest.param(np.logspace(-3, 3, 120), id="positive"),
    pytest.param(np.concatenate([-np.logspace(-3, -1, 20), [0.0], np.logspace(-3, 3, 100)]),
                 id="negative-and-zero"),
])
def test_modal_abscissa_anchors_with_and_without_zero(s, monkeypatch):
    """Whether or not ``s`` starts at 0 (where the roots are F_0's eigenvalues, reused from
    its eigendecomposition instead of a LAPACK anchor), the modal continuation equals
    LAPACK at every point to 1e-9, and at s = 0 it is F_0's own spectral abscissa."""
    rng = np.random.default_rng(11)
    N, m = 60, 2
    F_0 = rng.standard_normal((N, N)) / np.sqrt(N) - 0.9 * np.eye(N)
    F_1 = -rng.standard_normal((N, m)) @ rng.standard_normal((m, N))
    ref = spectral_abscissa_of_s(F_0, F_1, s, method="eig")
    calls = _count_lapack_matrices(monkeypatch)
    fast = spectral_abscissa_of_s(F_0, F_1, s, method="modal")
    monkeypatch.undo()
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-9)
    n_anchors = np.unique(np.concatenate([np.arange(0, s.size, 32), [s.size - 1]])).size
    assert calls[0] == n_anchors - (np.sort(s)[0] == 0)      # first call: the anchors
    if np.any(s == 0):
        np.testing.assert_allclose(fast[s == 0], np.linalg.eigvals(F_0).real.max(),
                                   rtol=0, atol=1e-12)


def test_modal_abscissa_on_the_safety_scan_range():
    """Up to s = 1e8 both evaluations are backward stable: they agree to 1e-12 ||F(s)||_1
    (LAPACK's own error grows with ||F(s)||), and their signs agree."""
    rng = np.random.default_rng(7)
    N, m = 60, 2
    F_0 = rng.standard_normal((N, N)) / np.sqrt(N) - 0.9 * np.eye(N)
    F_1 = -rng.standard_normal((N, m)) @ rng.standard_normal((m, N))
    s = np.concatenate([[0.0], np.logspace(-8, 8, 65)])
    ref = spectral_abscissa_of_s(F_0, F_1, s, method="eig")
    fast = spectral_abscissa_of_s(F_0, F_1, s, method="modal")
    scale = np.linalg.norm(F_0, 1) + s * np.linalg.norm(F_1, 1)
    assert np.all(np.abs(fast - ref) <= 1e-9 + 1e-12 * scale)
    np.testing.assert_array_equal(fast < 0, ref < 0)


def test_modal_abscissa_falls_back_to_lapack_on_double_eigenvalues():
    """F_0 with a repeated eigenvalue (two copies of one block): the continuation is not
    attempted and the result is LAPACK's, bit for bit."""
    rng = np.random.default_rng(3)
    n = 25
    B = rng.standard_normal((n, n)) / np.sqrt(n) - np.eye(n)
    F_0 = np.block([[B, np.zeros((n, n))], [np.zeros((n, n)), B]])
    F_1 = -np.outer(rng.standard_normal(2 * n), rng.standard_normal(2 * n))
    s = np.logspace(-2, 2, 101)
    np.testing.assert_array_equal(spectral_abscissa_of_s(F_0, F_1, s, method="modal"),
                                  spectral_abscissa_of_s(F_0, F_1, s, method="eig"))


# --- decisions robust to rounding -------------------------------------------------------

def _chunkstore_loop(two_state_model):
    """Eq. (29), delta_A = 0.1, delta_B = -0.1018..., delta_C = -0.05: its two candidates
    coincide to 1e-12, so their mean is a test point exactly on the boundary (brentq crashed
    there on an AVX2-only machine)."""
    return asymptotic_closed_loop(unit_design(two_state_model),
                                  perturb(two_state_model, delta_A=0.1,
                                          delta_B=np.linspace(-0.02, -0.12, 12)[9], delta_C=-0.05))


def test_fast_signs_flipped_inside_the_margin_change_nothing(monkeypatch, two_state_model):
    """A fast abscissa decides a sign only beyond SIGN_MARGIN · N ε ||F(s)||_1.  An evaluation
    that gets the sign wrong anywhere inside that margin (as another CPU's rounding may)
    gives the same intervals, never a crash: those points are re-decided by LAPACK."""
    from ocmsweep.core import stability
    real = stability.spectral_abscissa_of_s
    cl = _chunkstore_loop(two_state_model)
    cases = [(cl.F_0, cl.U, cl.Vt), (np.array([[0.0, 1.0], [-3.0, 1.0]]), np.array([[0.0], [1.0]]),
                                     np.array([[-1.0, 1.0]]))]
    cases += [_random_loop(seed, 2 + seed % 6, 1 + seed % 3) for seed in range(8)]
    n_flipped = []

    def flipped(F_0, F_1, s, **kw):
        a = real(F_0, F_1, s, **kw)
        margin = stability.SIGN_MARGIN * F_0.shape[0] * np.finfo(float).eps * (
            np.linalg.norm(F_0, 1) + np.abs(s) * np.linalg.norm(F_1, 1))
        near = np.abs(a) <= margin / 2
        n_flipped.append(int(near.sum()))
        return np.where(near, -a - np.copysign(margin / 4, a), a)

    grid = s_from_nu(*np.meshgrid(np.logspace(-2, 2, 101), np.logspace(-2, 2, 101)))
    for F_0, U, Vt in cases:
        ref = stable_s_intervals(F_0, U, Vt, abscissa_method="eig")
        monkeypatch.setattr(stability, "spectral_abscissa_of_s", flipped)
        got = stable_s_intervals(F_0, U, Vt, abscissa_at=grid)
        monkeypatch.undo()
        np.testing.assert_array_equal(got.boundaries, ref.boundaries)
        np.testing.assert_array_equal(got.intervals, ref.intervals)
        assert (got.stable_at_zero, got.n_missed) == (ref.stable_at_zero, ref.n_missed)
    assert sum(n_flipped) >= 2            # the on-boundary test points of the first two cases


def test_test_point_on_a_boundary_is_not_a_missed_boundary():
    """F(s) = [[0, 1], [s - 3, 1 - s]]: the safety scan's s = 1 is a boundary (eigenvalues
    ±j√2 exactly); it decides no sign, so the boundaries are the algebra's 1 and 3."""
    F_0, U, Vt = np.array([[0.0, 1.0], [-3.0, 1.0]]), np.array([[0.0], [1.0]]), np.array([[-1.0, 1.0]])
    si = stable_s_intervals(F_0, U, Vt)
    assert 1.0 in np.logspace(-8, 8, 65)
    np.testing.assert_allclose(si.boundaries, [1.0, 3.0], rtol=1e-14)
    assert si.n_missed == 0


@pytest.mark.parametrize("width, kept", [(1e-12, False), (1e-6, True)])
def test_stable_sliver_below_the_stated_tolerance_is_empty(width, kept):
    """Abscissa max(1 - s, s - 1 - w): stable exactly on (1, 1 + w).  Narrower than
    DEGENERATE_RTOL it is a tangency to rounding and reported empty; wider it is kept."""
    from ocmsweep.core.stability import DEGENERATE_RTOL
    assert (width > DEGENERATE_RTOL) == kept
    F_0, U, Vt = np.diag([1.0, -1.0 - width]), np.eye(2), np.diag([1.0, -1.0])
    si = stable_s_intervals(F_0, U, Vt)
    if kept:
        np.testing.assert_allclose(si.intervals, [[1.0, 1.0 + width]], rtol=1e-14)
    else:
        assert si.intervals.shape == (0, 2) and si.boundaries.size == 0
    s = np.array([1 + width / 2])
    assert _brute_force_mask(F_0, U, Vt, s)[0]      # the sliver exists, below the tolerance


def test_unstable_gap_below_the_stated_tolerance_is_a_single_point():
    """Boundaries 1 and 1 + 1e-12 around an unstable gap: one point ``t``, listed twice,
    so the stable set is (0, t) ∪ (t, ∞) (what ``_intervals`` is for; such a gap needs a
    test point inside it, so it is exercised directly)."""
    from ocmsweep.core.stability import _intervals
    iv, b = _intervals(np.array([1.0, 1.0 + 1e-12]), True)
    assert b[0] == b[1] and 1.0 < b[0] < 1.0 + 1e-12
    np.testing.assert_array_equal(iv, [[0.0, b[0]], [b[0], np.inf]])
    iv, b = _intervals(np.array([1.0, 2.0, 2.0 + 1e-12, 3.0]), False)
    assert b[1] == b[2]
    np.testing.assert_array_equal(iv, [[1.0, b[1]], [b[1], 3.0]])
    iv, b = _intervals(np.array([1.0, 1.0 + 1e-12, 5.0]), False)      # stable sliver: empty
    np.testing.assert_array_equal(iv, [[5.0, np.inf]])
    np.testing.assert_array_equal(b, [5.0])


def test_marginal_everywhere_is_stable_nowhere():
    """F(s) = [[0]] for every s (U = 0): every test point is on the imaginary axis, so no
    point decides a sign; the answer is 'never asymptotically stable', not a crash."""
    si = stable_s_intervals(np.zeros((1, 1)), np.zeros((1, 1)), np.ones((1, 1)))
    assert si.intervals.shape == (0, 2) and si.boundaries.size == 0 and not si.stable_at_zero
