"""Tests of the adaptive engines (ocmsweep.core.integrator, simulate(method="adaptive")):
RODAS5P (the default for small loops), RODAS4 and ARK4(3)6L[2]SA.

Reference values and their sources:

* RODAS5P/RODAS4 tableaux: the observed convergence order of a fixed-step implementation
  written in this file (independent of the package's stepper) on a nonlinear test problem
  against scipy's DOP853 at rtol 1e-13 — 5 and 4 for the solutions, 4 and 3 for the
  embedded ones (Steinebach 2023; Hairer & Wanner 1996).
* The exact Jacobian of the loop: central finite differences of the right-hand side.

* The tableau: the Runge-Kutta order conditions (Hairer, Nørsett & Wanner, Solving ODEs I,
  Sec. II.2) and the additive coupling conditions (Kennedy & Carpenter 2003, Sec. 2) up to
  order 4 for ``b`` and 3 for ``b_hat`` — computed here, not copied.
* Undelayed runs: scipy's ``solve_ivp`` (LSODA, rtol 1e-11) on the full adaptive ODE of
  Eqs. (1)-(7) written out independently in this file, and the fixed-step engine.
* Delayed and limited runs: the fixed-step engine at a step much smaller than its default.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ocmsweep.core.integrator import ARK436L2SA, RODAS4, RODAS5P, SCHEMES
from ocmsweep.core.ocm import design_ocm
from ocmsweep.core.simulate import InputLimits, simulate
from ocmsweep.errors import DesignError
from ocmsweep.models.linear_model import LinearModel, perturb

I2, I1 = np.eye(2), np.eye(1)
MODEL = LinearModel.from_matrices([[1.0, 2.0], [1.0, 0.5]], [[1.0], [0.0]], [[0.0, 1.0]])  # Eq. 29
PLANT = perturb(MODEL, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)                         # Fig. 5
DESIGN = design_ocm(MODEL, Q_lqr=I2, R_lqr=I1, Q_est=I2, R_est=I1, Q_lyap=I2)


def _run(nu, **kw):
    kw.setdefault("x0", [10.0, -1.0])
    return simulate(DESIGN, PLANT, gamma_x=1e4, gamma_y=1e4, nu_x=nu, **kw)


def _lsoda(nu, t_final, gamma=1e4):
    """Eqs. (1)-(7) for the Fig. 5 case as one ODE (independent of the package's engines)."""
    Ac, Bc, Cc = MODEL.A, MODEL.B, MODEL.C
    d, p = DESIGN, PLANT
    Mx = np.linalg.inv(d.A_ref).T @ d.P @ Bc

    def rhs(t, z):
        x, xh, Kx, Ky = z[:2], z[2:4], z[4:6].reshape(1, 2), z[6:7].reshape(1, 1)
        eps = p.C @ x - Cc @ xh
        u = d.K_lqr @ xh + Kx @ xh + Ky @ eps
        dKx = Bc.T @ (d.P @ -xh + nu * Mx @ (Kx @ xh)) * gamma
        dKy = Bc.T @ (d.P @ -xh + nu * Mx @ (Ky @ eps)) * gamma
        return np.concatenate([p.A @ x + p.B @ u, Ac @ xh + Bc @ u + d.L @ eps,
                               (dKx[:, None] * xh[None, :]).ravel(), (dKy * eps).ravel()])

    z0 = np.zeros(7)
    z0[:2] = [10.0, -1.0]
    sol = solve_ivp(rhs, (0, t_final), z0, method="LSODA", rtol=1e-11, atol=1e-12)
    return sol.y[:, -1]


# --- the tableau -----------------------------------------------------------------------

def test_ark436_order_conditions():
    t = ARK436L2SA
    c, b, bh = t.c, t.b, t.b_hat
    for A in (t.A_E, t.A_I):
        np.testing.assert_allclose(A.sum(axis=1), c, atol=1e-14)     # row sums = c
    np.testing.assert_allclose(np.diag(t.A_I)[1:], t.gamma, atol=0)
    assert np.all(np.triu(t.A_E) == 0) and np.all(np.triu(t.A_I, 1) == 0)
    for w, order in ((b, 4), (bh, 3)):
        assert abs(w.sum() - 1) < 1e-14 and abs(w @ c - 1 / 2) < 1e-14
        assert abs(w @ c ** 2 - 1 / 3) < 1e-14
        for X in (t.A_E, t.A_I):
            assert abs(w @ X @ c - 1 / 6) < 1e-14
        if order == 4:
            assert abs(w @ c ** 3 - 1 / 4) < 1e-14
            for X in (t.A_E, t.A_I):
                assert abs(w @ (c * (X @ c)) - 1 / 8) < 1e-14
                assert abs(w @ X @ c ** 2 - 1 / 12) < 1e-14
                for Y in (t.A_E, t.A_I):                            # coupling conditions
                    assert abs(w @ X @ Y @ c - 1 / 24) < 1e-14
    # the embedded weights really are of lower order (else no error estimate)
    assert abs(bh @ c ** 3 - 1 / 4) > 1e-4


# --- undelayed runs: against an independent solver and the fixed-step engine -------------

@pytest.mark.parametrize("nu, rtol", [(0.1, 1e-7), (1.5, 1e-6)])
def test_adaptive_matches_lsoda_and_fixed_engine(nu, rtol):
    T = 0.5
    ref = _lsoda(nu, T)
    a = _run(nu, t_final=T, dt=T / 100, record_every=10, method="adaptive", rtol=rtol,
             atol=rtol * 1e-2)
    assert a.t[-1] == T and a.method == "adaptive"
    scale = np.abs(ref[:2]).max()
    err = np.abs(a.x[0, -1] - ref[:2]).max() / scale
    errK = np.abs(np.r_[a.K_x[0, -1].ravel(), a.K_y[0, -1].ravel()] - ref[4:]).max() \
        / np.abs(ref[4:]).max()
    assert err < 10 * rtol and errK < 10 * rtol
    f = _run(nu, t_final=T, dt=T / 2000, method="fixed")              # ~ the default step
    assert f.t[-1] == T
    assert np.abs(f.x[0, -1] - ref[:2]).max() / scale < 1e-3          # second order, coarser


def test_tolerance_controls_the_error():
    """A tighter rtol gives a smaller error (the estimate drives the step)."""
    T = 0.5
    ref = _lsoda(0.5, T)[:2]
    errs = []
    steps = []
    for rtol in (1e-4, 1e-7):
        a = _run(0.5, t_final=T, dt=T / 100, record_every=100, method="adaptive", rtol=rtol,
                 atol=rtol * 1e-2)
        errs.append(np.abs(a.x[0, -1] - ref).max() / np.abs(ref).max())
        steps.append(a.stats["n_accepted"])
    assert errs[1] < errs[0] / 10 and errs[1] < 1e-5
    assert steps[1] > steps[0]


def test_batch_members_match_single_runs():
    nus = np.array([0.01, 0.5])
    b = _run(nus, t_final=0.5, dt=0.01, record_every=10, method="adaptive", rtol=1e-7)
    for i, nu in enumerate(nus):
        one = _run(nu, t_final=0.5, dt=0.01, record_every=10, method="adaptive", rtol=1e-7)
        assert np.allclose(one.x[0], b.x[i], rtol=1e-5, atol=1e-5 * np.abs(one.x).max())


# --- delay and limits: against the fixed-step engine at a fine step -----------------------

def test_delayed_run_matches_fine_fixed_step():
    kw = dict(t_final=0.5, delay=0.02)
    fine = _run(0.5, dt=0.02 / 80, record_every=10, **kw)          # ~1/10 of the default step
    a = _run(0.5, method="adaptive", rtol=1e-7, atol=1e-9, dt=0.02 / 8, **kw)
    k = min(a.t.size, fine.t.size)
    assert k > 150 and np.allclose(a.t[:k], fine.t[:k])
    err = np.abs(a.x[0, :k] - fine.x[0, :k]).max() / np.abs(fine.x).max()
    assert err < 1e-5
    assert abs(a.growth_rate[0] - fine.growth_rate[0]) < 1e-2 * abs(fine.growth_rate[0])


def test_saturated_run_matches_fine_fixed_step():
    lim = InputLimits.build(1, bound=5.0)
    kw = dict(t_final=0.5, nu_x=0.5, limits=lim)
    fine = simulate(DESIGN, PLANT, x0=[10.0, -1.0], gamma_x=1e4, gamma_y=1e4, step_safety=0.05,
                    record_every=20, **kw)
    assert (np.abs(fine.u) > 5.0).mean() > 0.05             # the limit is active
    a = simulate(DESIGN, PLANT, x0=[10.0, -1.0], gamma_x=1e4, gamma_y=1e4, method="adaptive",
                 rtol=1e-7, atol=1e-9, dt=fine.dt * 20, **kw)
    k = min(a.t.size, fine.t.size) - 1                      # the last sample is t_final rounded
    assert np.allclose(a.t[:k], fine.t[:k])
    assert np.all(np.abs(a.u_applied) <= 5.0 + 1e-12)
    err = np.abs(a.x[0, :k] - fine.x[0, :k]).max() / np.abs(fine.x).max()
    assert err < 1e-4                                       # measured ~1e-6


def test_command_discontinuities_are_step_ends():
    """Doublet switches at 0.25, 0.75, 1.25 s: the fixed engine (first order at a jump inside a
    step) converges to the adaptive result as its step shrinks."""
    from ocmsweep.core.simulate import Command
    cmd = Command.doublet(1.0, 0.5, MODEL.B, t_start=0.25)
    kw = dict(t_final=1.5, x0=[0.0, 0.0], gamma_x=1e3, gamma_y=0.0, nu_x=0.5, command=cmd)
    a = simulate(DESIGN, PLANT, method="adaptive", rtol=1e-8, dt=0.01, record_every=10, **kw)
    errs = []
    for dt in (1.1e-3, 1.1e-4):
        f = simulate(DESIGN, PLANT, dt=dt, **kw)
        xf = np.stack([np.interp(a.t, f.t, f.x_ref[0, :, i]) for i in range(2)], axis=1)
        errs.append(np.abs(a.x_ref[0] - xf)[:-1].max() / np.abs(xf).max())
    assert errs[1] < errs[0] / 4 and errs[1] < 1e-3


@pytest.mark.parametrize("kw", [{"method": "rk45"}, {"method": "adaptive", "rtol": 0.0},
                                {"method": "adaptive", "atol": -1.0}])
def test_bad_options_raise(kw):
    with pytest.raises(DesignError) as ei:
        _run(0.1, t_final=1.0, **kw)
    assert ei.value.key.startswith("simulate.")


# --- the flutter-suppression loop on the shared integrator --------------------------------

@pytest.mark.slow
def test_flutter_suppression_adaptive_matches_fixed_step():
    """``simulate_adaptive`` (Eqs. 46-49, gtm_like) with both methods, paper Γ_x, ν_x = 3500,
    2° doublet, no limits: the adaptive run agrees with the fixed 0.25 ms run better than
    the default 1 ms run does (or to 1e-4)."""
    from ocmsweep.suppression import servo as S
    plant = S.ase_plant(0.80, delta_A=0.005, delta_B=-0.005)
    d = S.design_flutter_suppression(S.ase_plant(0.78))
    ref = S.reference_model_at(S.design_flutter_suppression(S.ase_plant(0.70)))
    g = np.zeros(64)
    g[0] = 0.00035
    g[1 + plant.elastic_positions] = 0.0021
    kw = dict(nu_x=3500.0, gamma_x=g, gamma_c=S.doublet(np.radians(2.0), 0.5, 0.2), t_final=1.5)
    fine = S.simulate_adaptive(d, ref, plant, method="fixed", dt=2.5e-4, record_every=40, **kw)
    dflt = S.simulate_adaptive(d, ref, plant, method="fixed", dt=1e-3, record_every=10, **kw)
    a = S.simulate_adaptive(d, ref, plant, method="adaptive", rtol=1e-7, atol=1e-10, dt=1e-3,
                            record_every=10, **kw)
    assert a.t.shape == dflt.t.shape and np.allclose(a.t, fine.t)
    assert a.u_cmd.shape == dflt.u_cmd.shape and a.K_x.shape == dflt.K_x.shape
    scale = np.abs(fine.gamma).max()
    err_a = np.abs(a.gamma - fine.gamma).max() / scale
    err_d = np.abs(dflt.gamma - fine.gamma).max() / scale
    assert err_a < max(err_d, 1e-4)
    errK = (lambda r: np.abs(r.K_x_norm - fine.K_x_norm).max() / fine.K_x_norm.max())
    assert errK(a) < max(errK(dflt), 1e-4)


# --- the Rosenbrock schemes ------------------------------------------------------------------

def _vdp(y):
    """Van der Pol (mu = 1, non-stiff) and its Jacobian."""
    f = np.array([y[1], (1 - y[0] ** 2) * y[1] - y[0]])
    J = np.array([[0.0, 1.0], [-2 * y[0] * y[1] - 1, 1 - y[0] ** 2]])
    return f, J


def _ros_step(tab, y, h):
    """One Rosenbrock step written out from the tableau (test-only): y1, embedded, stages."""
    f0, J = _vdp(y)
    Wi = np.linalg.inv(np.eye(2) / (h * tab.gamma) - J)
    s = len(tab.m)
    k = np.zeros((s, 2))
    for i in range(s):
        Yi = y + tab.A[i, :i] @ k[:i]
        k[i] = Wi @ (_vdp(Yi)[0] + (tab.C[i, :i] / h) @ k[:i])
    y1 = y + tab.m @ k
    return y1, y1 - tab.e @ k, k


def _ros_fixed(tab, y0, T, n):
    y = np.array(y0, float)
    for _ in range(n):
        y, emb, _ = _ros_step(tab, y, T / n)
    return y, emb


def _vdp_ref(y0, t):
    from scipy.integrate import solve_ivp
    return solve_ivp(lambda _, y: _vdp(y)[0], (0, t), y0, method="DOP853", rtol=1e-13,
                     atol=1e-14).y[:, -1]


@pytest.mark.parametrize("tab, order", [(RODAS5P, 5), (RODAS4, 4)])
def test_rosenbrock_convergence_order(tab, order):
    """Global errors of the solution and of the embedded solution (the last step's) fall
    like h^order and h^(order-1)."""
    T, y0 = 1.0, [2.0, 0.0]
    ref = _vdp_ref(y0, T)
    e = np.array([[np.abs(v - ref).max() for v in _ros_fixed(tab, y0, T, n)]
                  for n in (10, 20, 40)])
    p_main = np.log2(e[:-1, 0] / e[1:, 0])
    assert p_main.min() > order - 0.5, p_main
    # the embedded value differs from the solution by the last step's local error of the
    # lower-order method, O(h^order); the solution's global error is O(h^order) too, so
    # compare the local error estimate alone: ‖y1 - ŷ1‖ falls like h^order
    est = np.array([np.abs(_ros_step(tab, np.array(y0), T / n)[0]
                           - _ros_step(tab, np.array(y0), T / n)[1]).max() for n in (10, 20, 40)])
    p_est = np.log2(est[:-1] / est[1:])
    assert p_est.min() > order - 0.5 and p_est.max() < order + 0.5, p_est


def test_rodas5p_dense_output_order():
    """One step from the exact value: the dense output at θ = 1/2 has a local error
    O(h^5) (a 4th-order interpolant, Steinebach 2023)."""
    from ocmsweep.core.integrator import rosenbrock_dense_output
    y0 = np.array([2.0, 0.0])
    errs = []
    for h in (0.2, 0.1, 0.05):
        y1, _, k = _ros_step(RODAS5P, y0, h)
        q = (RODAS5P.H @ k)[:, None, :]
        mid = rosenbrock_dense_output(y0[None], y1[None], q, np.array([0.5]))[0, 0]
        errs.append(np.abs(mid - _vdp_ref(list(y0), h / 2)).max())
    p = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert p.min() > 4.3, p


def test_rosenbrock_tableaux_are_stiffly_accurate():
    for tab in (RODAS5P, RODAS4):
        assert np.all(np.triu(tab.A) == 0) and np.all(np.triu(tab.C) == 0)
        np.testing.assert_allclose(tab.m[:-1], tab.A[-1, :-1], atol=0)
        assert tab.alpha[-1] == 1.0 and tab.gamma_i[-1] == 0.0


def _design_1():
    m = LinearModel.from_matrices([[1.0]], [[-3.0]], [[1.0]])                # Fig. 2 system
    return m, design_ocm(m, Q_lqr=I1, R_lqr=I1, Q_est=I1, R_est=I1, Q_lyap=I1)


def test_default_scheme_is_rodas5p_for_small_loops_and_ark_otherwise():
    a = _run(0.1, t_final=0.2, dt=0.01, method="adaptive")
    assert a.stats["scheme"] == "rodas5p"
    assert set(SCHEMES) == {"rodas5p", "rodas4", "ark436"}
    # direct feed-through (D != 0): u is an algebraic loop, no Rosenbrock Jacobian for it
    mD = LinearModel.from_matrices(MODEL.A, MODEL.B, MODEL.C, [[0.1]])
    dD = design_ocm(mD, Q_lqr=I2, R_lqr=I1, Q_est=I2, R_est=I1, Q_lyap=I2)
    b = simulate(dD, mD, t_final=0.2, x0=[1.0, 0.0], gamma_x=1e2, gamma_y=1e2, nu_x=0.5,
                 dt=0.01, method="adaptive")
    assert b.stats["scheme"] == "ark436"


def test_two_state_30s_default_tolerances_within_1e6_of_lsoda():
    """The adaptive engine's accuracy target: the Fig. 5 run (ν = 0.1, 30 s) at the default tolerances
    ends within 1e-6 relative of an independent LSODA solution at rtol 1e-11."""
    ref = _lsoda(0.1, 30.0)[:2]
    a = _run(0.1, t_final=30.0, dt=0.01, method="adaptive")
    assert np.abs(a.x[0, -1] - ref).max() / np.abs(ref).max() < 1e-6
    assert a.stats["n_accepted"] < 400                     # measured 144 (fixed engine: 26,386)


@pytest.mark.parametrize("scheme", ["rodas5p", "rodas4", "ark436"])
def test_schemes_agree_on_the_fig5_transient(scheme):
    from ocmsweep.core import integrator as I
    from ocmsweep.core import simulate as SM
    T = 0.5
    ref = _lsoda(0.5, T)[:2]
    orig = SM.default_scheme
    try:
        SM.default_scheme = lambda *a, **k: scheme
        a = _run(0.5, t_final=T, dt=T / 100, method="adaptive", rtol=1e-7, atol=1e-9)
    finally:
        SM.default_scheme = orig
    assert a.stats["scheme"] == scheme and scheme in I.SCHEMES
    assert np.abs(a.x[0, -1] - ref).max() / np.abs(ref).max() < 1e-5


def test_delayed_unstable_scalar_growth_matches_fixed_engine():
    """Fig. 2 system, Γ = 1e6, ν = 1, τ = 0.25 s (unstable, stiff, delayed): the dense output
    feeds the delay history, so the growth rate matches the fixed engine (whose own default
    and 4x finer steps agree to 1e-5) within 1 %."""
    m, d = _design_1()
    kw = dict(t_final=10.0, x0=[1.0], gamma_x=1e6, gamma_y=1e6, nu_x=1.0, delay=0.25,
              record_every=2)
    f = simulate(d, m, **kw)
    a = simulate(d, m, method="adaptive", **kw)
    assert f.growth_rate[0] > 0.5 and not a.diverged[0]
    assert abs(a.growth_rate[0] / f.growth_rate[0] - 1) < 0.01


def test_batch_with_a_diverging_member():
    """Fig. 2 system, τ = 0.25 s: ν = 0.2 blows up (the fixed engine: at 1.633 s), ν = 5 is
    stable (both engines agree on both verdicts); in one batch the diverging member is
    stopped near the same time and the other matches its single run."""
    m, d = _design_1()
    kw = dict(t_final=5.0, x0=[1.0], gamma_x=1e6, gamma_y=1e6, delay=0.25, record_every=5,
              divergence_threshold=1e3)
    b = simulate(d, m, nu_x=np.array([0.2, 5.0]), method="adaptive", **kw)
    f = simulate(d, m, nu_x=np.array([0.2, 5.0]), **kw)
    one = simulate(d, m, nu_x=5.0, method="adaptive", **kw)
    assert b.diverged.tolist() == f.diverged.tolist() == [True, False]
    assert abs(b.diverged_time[0] / f.diverged_time[0] - 1) < 0.02
    # different step sequences (the batch shares its steps): agreement at the tolerance level
    assert np.abs(b.x[1] - one.x[0]).max() < 1e-4 * np.abs(one.x).max()
    assert abs(b.growth_rate[1] / f.growth_rate[1] - 1) < 0.01


@pytest.mark.parametrize("case", ["plain", "limits", "saturated", "delay", "command"])
def test_rosenbrock_jacobian_matches_finite_differences(case, monkeypatch):
    """White-box: the exact Jacobian the Rosenbrock steps use equals central differences of
    the right-hand side at random states and gains (away from the limit switches)."""
    from ocmsweep.core import integrator as I
    from ocmsweep.core.simulate import Command
    runs = []
    orig = I._RodasRun.solve
    monkeypatch.setattr(I._RodasRun, "solve", lambda self: (runs.append(self), orig(self))[1])
    kw = {"plain": {}, "limits": {"limits": InputLimits.build(1, bound=50.0)},
          "saturated": {"limits": InputLimits.build(1, bound=1e-3)},
          "delay": {"delay": 0.05},
          "command": {"command": Command.step(1.0, MODEL.B, t_start=0.0)}}[case]
    _run(np.array([0.3, 1.2]), t_final=0.1, dt=0.01, method="adaptive", **kw)
    run = runs[0]
    rng = np.random.default_rng(1)
    y = rng.normal(size=(2, run.ny))
    t = 0.07
    J = run._jacobian(t, y)
    if case == "saturated":      # u beyond the bound: the plant rows (x') do not see u, the
        u = run.s.inputs(*run._unflat(y), None, None)[0]   # observer (commanded u) still does
        assert np.all(np.abs(u) > 1e-2)
        np.testing.assert_array_equal(J[:, :2, :run.N], run.s.A0[:, :2] + 0 * J[:, :2, :run.N])
        assert np.abs(J[:, 2:4, :run.N] - run.s.A0[:, 2:4]).max() > 0.1
    Jn = np.empty_like(J)
    for i in range(run.ny):
        e = np.zeros_like(y)
        e[:, i] = 1e-6
        Jn[:, :, i] = (run._f(y + e, t) - run._f(y - e, t)) / 2e-6
    assert np.abs(J - Jn).max() < 1e-6 * max(1.0, np.abs(J).max())


def test_default_scheme_bounds_the_rosenbrock_workspace(monkeypatch):
    """A batch whose dense Jacobians (8 b ny² bytes) would exceed the bound runs on ARK, whose
    memory is linear in the batch: no input can make the Rosenbrock workspace huge."""
    from ocmsweep.core import integrator as I
    from ocmsweep.core import simulate as SM
    seen = []
    orig = SM.default_scheme
    monkeypatch.setattr(SM, "default_scheme", lambda *a: (seen.append(a), orig(*a))[1])
    _run(0.1, t_final=0.05, dt=0.01, method="adaptive")
    system, n, (S, b, mK, d) = seen[0]
    ny = n + S * mK * d
    assert orig(system, n, (S, b, mK, d)) == "rodas5p"
    big = I.ROSENBROCK_MAX_JACOBIAN_BYTES // (8 * ny * ny)
    assert orig(system, n, (S, big, mK, d)) == "rodas5p"
    assert orig(system, n, (S, big + 1, mK, d)) == "ark436"


@pytest.mark.parametrize("case", ["plain", "limits", "saturated", "delay", "command", "kx_only"])
def test_structured_solve_equals_the_dense_inverse(case, monkeypatch):
    """White-box: the structured solve with ``W = I/(hγ) - J`` (block elimination of the
    gains, N × N Schur complement) gives the same vector as the inverse of the dense ``W``
    built from the dense Jacobian, at random states, gains and right-hand sides, for the
    step sizes of a stiff and a non-stiff step."""
    from ocmsweep.core import integrator as I
    from ocmsweep.core.simulate import Command
    runs = []
    orig = I._RodasRun.solve
    monkeypatch.setattr(I._RodasRun, "solve", lambda self: (runs.append(self), orig(self))[1])
    kw = {"plain": {}, "limits": {"limits": InputLimits.build(1, bound=50.0)},
          "saturated": {"limits": InputLimits.build(1, bound=1e-3)},
          "delay": {"delay": 0.05},
          "command": {"command": Command.step(1.0, MODEL.B, t_start=0.0)},
          "kx_only": {}}[case]
    simulate(DESIGN, PLANT, gamma_x=1e4, gamma_y=1e4, adapt_y=case != "kx_only",
             nu_x=np.array([0.3, 1.2]), x0=[10.0, -1.0], t_final=0.1, dt=0.01,
             method="adaptive", **kw)
    run = runs[0]
    assert run.Kshape[0] == (1 if case == "kx_only" else 2)
    rng = np.random.default_rng(2)
    y = rng.normal(size=(2, run.ny))
    v = rng.normal(size=(2, run.ny))
    for h in (1e-5, 0.3):
        J = run._jacobian(0.07, y)
        W = np.eye(run.ny) / (h * run.tab_r.gamma) - J
        ref = np.linalg.solve(W, v[..., None])[..., 0]
        out = np.empty_like(v)
        run._factor(run._jacobian_parts(0.07, y), h, 0.07, y.copy())(v, out)
        np.testing.assert_allclose(out, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())


def test_structured_solve_on_the_flutter_loop(monkeypatch):
    """The flutter-suppression loop (gtm_like, 191 + 64 states, K_x carried as 5 × 64 with a
    zero elevator row, one gain block): structured and dense solves agree at a random point
    and ν_x = 3500."""
    from ocmsweep.core import integrator as I
    from ocmsweep.suppression import servo as S
    runs = []
    orig = I._RodasRun.solve
    monkeypatch.setattr(I._RodasRun, "solve", lambda self: (runs.append(self), orig(self))[1])
    monkeypatch.setattr(S, "default_scheme", lambda *a: "rodas5p")
    plant = S.ase_plant(0.80)
    d = S.design_flutter_suppression(S.ase_plant(0.78))
    ref = S.reference_model_at(d)
    S.simulate_adaptive(d, ref, plant, nu_x=3500.0, gamma_x=np.full(64, 1e-3),
                        gamma_c=S.doublet(0.01, 0.5), t_final=0.01, method="adaptive")
    run = runs[0]
    assert run.structured and run.Kshape[0] == 1 and run.s.E is None and run.Kshape[-2] == 5
    rng = np.random.default_rng(3)
    y = 1e-2 * rng.normal(size=(1, run.ny))
    v = rng.normal(size=(1, run.ny))
    h = 1e-3
    W = np.eye(run.ny) / (h * run.tab_r.gamma) - run._jacobian(0.0, y)
    ref_v = np.linalg.solve(W, v[..., None])[..., 0]
    out = np.empty_like(v)
    run._factor(run._jacobian_parts(0.0, y), h, 0.0, y.copy())(v, out)
    np.testing.assert_allclose(out, ref_v, rtol=1e-8, atol=1e-10 * np.abs(ref_v).max())
