"""Aeroservoelastic flutter suppression on gtm_like (Sections IV.B-E, V; ocmsweep.suppression.servo).

Reference values: the paper prints numbers for its proprietary GTM model (0.1848 ± 39.69j,
stable for nu_x > 32); gtm_like is a different model, so those are not asserted.  The
gtm_like numbers below are *independent computations*: zero steady-state error from the
integral action (the exact DC gain must be 1), the stable nu_x set from
``stable_s_intervals`` re-checked by brute-force eigenvalues over a nu_x grid, and the
open-loop flutter pair of the plant from ``gtm_structural_eigenvalues``.
"""

import numpy as np
import pytest
import scipy.linalg

from ocmsweep.suppression import servo as S
from ocmsweep.errors import DesignError
from ocmsweep.models.ase.aircraft import gtm_like, gtm_structural_eigenvalues
from ocmsweep.core.simulate import eq33_limits
from ocmsweep.core.stability import spectral_abscissa

RTOL_DC = 1e-8          # DC gain of gamma_c -> gamma (exactly 1 with integral action)
NU_B_GTM = 2.96         # gtm_like stable nu_x lower bound (this design; paper model: 32)


@pytest.fixture(scope="module")
def setup():
    ctl = S.ase_plant(0.78)
    plant = S.ase_plant(0.80, delta_A=0.005, delta_B=-0.005)
    ref_plant = S.ase_plant(0.70)
    design = S.design_flutter_suppression(ctl)
    ref = S.reference_model_at(S.design_flutter_suppression(ref_plant))
    loop = S.closed_loop(design, ref, plant)
    return {"ctl": ctl, "plant": plant, "design": design, "ref": ref, "loop": loop}


@pytest.fixture(scope="module")
def nu_set(setup):
    return S.stable_nu_x(setup["loop"])


def _dc_gamma(A, E, c):
    """DC gain gamma_c -> gamma of z' = A z + E gamma_c, gamma = c z."""
    return -(c @ np.linalg.solve(A, E)).item()


# --- model, augmentation and tracking ----------------------------------------------------

def test_plant_channels_and_perturbation():
    ac = gtm_like(0.80)
    p = S.ase_plant(0.80, delta_A=0.005, delta_B=-0.005)
    T = S.flap_channel_map(4)
    np.testing.assert_allclose(p.model.A, 1.005 * ac.model.A, rtol=0, atol=0)
    np.testing.assert_allclose(p.B_f, 0.995 * ac.model.B[:, 1:] @ T, rtol=1e-14)
    # channel [u1, d2, d3, d4] = [1, 1, 0, 0] deflects flaps 1, 2 by 1 and 2 rad
    np.testing.assert_allclose(T @ [1, 1, 0, 0], [1, 2, 2, 2])
    assert p.model.n_states == 63 and p.model.n_inputs == 5 and p.model.n_outputs == 3
    assert p.elastic_positions.tolist() == list(range(3, 13))


def test_servo_augmentation_eq36(setup):
    ctl = setup["ctl"]
    sv = S.servo_augmentation(ctl.model.A, ctl.B_rb, ctl.C_t)
    assert sv.A_w.shape == (64, 64)
    np.testing.assert_array_equal(sv.A_w[0, 1:], ctl.C_t[0])
    np.testing.assert_array_equal(sv.A_w[:, 0], 0.0)
    np.testing.assert_array_equal(sv.B_r[:, 0], np.r_[-1.0, np.zeros(63)])
    np.testing.assert_array_equal(sv.B_w[1:], ctl.B_rb)


def test_tracking_lqr_eq40_residual_and_sign(setup):
    d = setup["design"]
    trk, sv, w = d.tracking, d.servo, d.weights
    assert np.all(trk.poles.real < 0)                       # A_w + B_w K Hurwitz (u = K x)
    Rinv = 1.0 / w.r_rb
    lhs = (sv.A_w.T - trk.P @ sv.B_w * Rinv @ sv.B_w.T) @ trk.V
    rhs = w.q_p * sv.C_w.T - trk.P @ sv.B_r
    np.testing.assert_allclose(lhs, rhs, atol=1e-9 * np.abs(rhs).max())
    np.testing.assert_allclose(trk.K_r, -Rinv * sv.B_w.T @ trk.V, rtol=1e-14)


def test_state_feedback_tracking_zero_steady_state_error(setup):
    d = setup["design"]
    A = d.A_wf + d.B_wf @ d.K_f
    E = d.servo.B_r + d.servo.B_w @ d.tracking.K_r
    assert abs(_dc_gamma(A, E, d.servo.C_w) - 1.0) < RTOL_DC
    # also the step response itself at t = 60 s: x(t) = A^-1 (e^{At} - I) E
    x = np.linalg.solve(A, (scipy.linalg.expm(60.0 * A) - np.eye(A.shape[0])) @ E)
    assert abs((d.servo.C_w @ x).item() - 1.0) < 1e-3


def test_lqg_tracking_zero_steady_state_error_on_true_plant(setup):
    """Plant at M 0.80 (+perturbation), integrator on the true gamma, OCM at nu_x = 35."""
    loop, plant = setup["loop"], setup["plant"]
    A = loop.matrix(35.0)
    c = np.zeros((1, A.shape[0]))
    c[0, :loop.n_p] = plant.C_t[0]
    assert spectral_abscissa(A) < 0
    assert abs(_dc_gamma(A, loop.E, c) - 1.0) < RTOL_DC


# --- checks (a)-(d) -----------------------------------------------------------------------

def test_a_no_flutter_control_is_unstable_near_39_rad_s(setup):
    lp = S.closed_loop(setup["design"], setup["ref"], setup["plant"], flutter_control=False)
    ev = np.linalg.eigvals(lp.F_0)
    unstable = ev[(ev.real > 0) & (ev.imag >= 0)]
    assert unstable.size == 1                               # exactly one unstable pair
    lam = unstable[0]
    # gtm_like: 1.6438 + 38.894j (paper's own model: 0.1848 + 39.69j)
    assert 35.0 < lam.imag < 43.0 and lam.real > 0
    assert lam in S.elastic_poles(lp.F_0, setup["plant"])
    # the open-loop flutter pair of the plant (independent: gtm_structural_eigenvalues)
    st = gtm_structural_eigenvalues(gtm_like(0.80))
    ol = st[np.argmax(st.real)]
    assert abs(lam - ol) < 0.5
    np.testing.assert_allclose([lam.real, lam.imag], [1.6438, 38.894], atol=2e-3)


def test_b_nominal_flutter_control_with_ltr_is_stable(setup):
    d, loop = setup["design"], setup["loop"]
    assert d.weights.rho == 0.5
    a = float(spectral_abscissa(loop.F_0))
    assert a < 0                                            # paper: stable (Fig. 13)
    np.testing.assert_allclose(a, -0.2157, atol=2e-3)       # slowest: rigid/integrator root


def test_b_design_is_sensitive_to_flutter_weight(setup):
    """The flap feed-through mismatch L (D_p - D_c) limits the flutter LQR gain."""
    from dataclasses import replace
    w = replace(setup["design"].weights, q_eta=1e-5, q_eta_dot=1e-5)
    d = S.design_flutter_suppression(setup["ctl"], w)
    lp = S.closed_loop(d, setup["ref"], setup["plant"])
    assert spectral_abscissa(lp.F_0) > 0


def test_c_exact_stable_nu_set(nu_set):
    assert nu_set.s.n_missed == 0
    assert nu_set.s.stable_at_zero                          # s = 0 is the nominal loop
    assert nu_set.nu_intervals.shape == (1, 2)
    lo, hi = nu_set.nu_intervals[0]
    assert np.isinf(hi)
    np.testing.assert_allclose(lo, NU_B_GTM, rtol=2e-3)     # paper model: nu_x > 32
    assert nu_set.contains(35.0) and not nu_set.contains(0.5 * lo)


def test_c_brute_force_scan_agrees(setup, nu_set):
    loop = setup["loop"]
    lo = nu_set.nu_intervals[0, 0]
    nus = np.concatenate([np.geomspace(0.3, 300.0, 25), lo * np.array([1 - 1e-6, 1 + 1e-6])])
    a = np.array([spectral_abscissa(loop.matrix(nu)) for nu in nus])
    np.testing.assert_array_equal(a < 0, np.array([nu_set.contains(nu) for nu in nus]))
    # full A_cl∞ = reduced block plus A_ref
    ev_full = np.linalg.eigvals(loop.matrix(35.0))
    ev_blocks = np.concatenate([np.linalg.eigvals(loop.reduced(1 / 35.0)),
                                np.linalg.eigvals(loop.A_ref)])
    np.testing.assert_allclose(np.sort(ev_full.real), np.sort(ev_blocks.real), atol=1e-6)


def test_d_reference_model_hurwitz(setup):
    ref = setup["ref"]
    assert ref.design.plant.mach == 0.70
    a = np.linalg.eigvals(ref.A_ref).real.max()
    assert a < 0
    np.testing.assert_allclose(a, -0.2715, atol=2e-3)
    res = ref.P @ ref.A_ref + ref.A_ref.T @ ref.P + np.eye(64)
    assert np.abs(res).max() < 1e-8 * np.abs(ref.P).max()
    assert np.linalg.eigvalsh(ref.P).min() > 0


def test_asymptotic_gain_mask(setup):
    loop = setup["loop"]
    g = S.adaptation_mask(setup["ctl"])
    assert g.sum() == 11 and g[0] == 1 and np.all(g[4:14] == 1)
    np.testing.assert_array_equal(loop.K_unit[:, g == 0], 0.0)


def test_reference_not_hurwitz_raises():
    """An open servo loop (x_int integrator, flutter pair at M 0.80) is rejected."""
    from dataclasses import replace
    d = S.design_flutter_suppression(S.ase_plant(0.80))
    with pytest.raises(DesignError) as ei:
        S.reference_model_at(replace(d, A_wf=d.servo.A_w, K_f=np.zeros_like(d.K_f)))
    assert ei.value.key == "design.reference"


# --- stretch: finite learning rate --------------------------------------------------------

def test_adaptive_run_bounded_without_limits(setup):
    """Finite Γ_x (the paper's entries mapped to physical deflection, Section V.B), nu_x = 35,
    2° doublet, no Eq. 33 limits, at the automatic step (gain oscillation resolved): the gains
    stay bounded and gamma returns to 0 (integral action), tracking the reference model."""
    from ocmsweep.suppression import runs as R
    d, ref, plant = setup["design"], setup["ref"], setup["plant"]
    st = R.RunSettings(t_final=10.0, t_start=1.0, limits=False, check=False)
    nominal = R.run_case("nominal_flutter", d, ref, plant, st)
    system = S.flutter_loop_system(d, ref, plant, nu_x=35.0, gamma_x=np.zeros(64))
    g = R.case_gamma_x(d.plant, st)
    dt = R.case_step("adaptive", d, ref, plant, st,
                     sigma=R.nominal_sigma(nominal.run, system, g))
    run = S.simulate_adaptive(d, ref, plant, nu_x=35.0, gamma_x=g,
                              gamma_c=S.doublet(np.radians(2.0), 3.0, 1.0), t_final=10.0,
                              dt=dt, record_every=int(round(0.01 / dt)))
    assert np.all(np.isfinite(run.K_x_norm)) and run.K_x_norm.max() < 2.0
    assert np.abs(run.gamma[run.t > 9.0]).max() < np.radians(0.5)
    assert np.abs(run.gamma - run.gamma_ref).max() < np.radians(1.5)


def test_eq33_limits_are_applied_to_the_plant_input():
    lim = eq33_limits(5, channels=(1, 2, 3, 4), absolute=np.radians(35.0),
                      relative=np.radians(2.0))
    u = np.radians([10.0, 50.0, 5.0, -1.0, -9.0])
    np.testing.assert_allclose(np.degrees(lim.apply(u)), [10.0, 35.0, 2.0, -1.0, -2.0])


@pytest.mark.slow
def test_nominal_loop_is_stable_with_eq33_limits(setup):
    """Γ_x = 0 (nominal tracking + flutter LQG only), 2° doublet, Eq. (33) limits on the plant,
    at the automatic step (0.5 / ρ(A_lin)): bounded and settling, and the same at half the step
    (the verdict is converged)."""
    from ocmsweep.core.simulate import eq33_limits
    from ocmsweep.suppression import runs as R
    d, ref, plant = setup["design"], setup["ref"], setup["plant"]
    lim = eq33_limits(5, (1, 2, 3, 4), absolute=np.radians(35.0), relative=np.radians(2.0))
    dt = R.case_step("nominal_flutter", d, ref, plant, R.RunSettings())
    for h in (dt, dt / 2):
        run = S.simulate_adaptive(d, ref, plant, nu_x=35.0, gamma_x=np.zeros(64),
                                  gamma_c=S.doublet(np.radians(2.0), 3.0, 1.0), t_final=12.0,
                                  dt=h, record_every=int(round(0.01 / h)), limits=lim)
        applied = np.degrees(np.abs(run.u_applied[:, 1:]).max(0))
        assert applied[0] <= 35.0 + 1e-9 and np.all(applied[1:] <= 2.0 + 1e-9)   # Eq. (33)
        assert np.abs(run.gamma[run.t > 11.0]).max() < np.radians(0.5)
        assert np.all(np.isfinite(run.state_norm)) and run.state_norm[-1] < run.state_norm.max()


# --- the paper-calibrated model (calibration="paper"): Γ_x units, masked/unmasked, K_y ------

@pytest.fixture(scope="module")
def paper_setup():
    ctl = S.ase_plant(0.78, calibration="paper")
    plant = S.ase_plant(0.80, delta_A=0.005, delta_B=-0.005, calibration="paper")
    design = S.design_flutter_suppression(ctl)
    ref = S.reference_model_at(S.design_flutter_suppression(S.ase_plant(0.70,
                                                                        calibration="paper")))
    return {"ctl": ctl, "plant": plant, "design": design, "ref": ref}


def test_paper_gamma_x_is_mapped_to_physical_deflection(paper_setup):
    ctl = paper_setup["ctl"]
    g = S.paper_gamma_x(ctl)
    assert g[0] == S.PAPER_GAMMA_X_INT == 0.00035                 # Section V.B, x_int [rad s]
    # independent: the mode shapes at the accelerometer station (5 ft inboard of the tip)
    ac = gtm_like(0.78, calibration="paper")
    w, _ = ac.modal.modes.at([ac.modal.wing.beam.span - 5 * 0.3048])
    expect = 0.0021 * (w[0] / 0.3048) ** 2                         # Γ = S Γ' S, q = η W / ft
    np.testing.assert_allclose(g[1 + ctl.elastic_positions], expect, rtol=1e-12)
    mask = np.zeros(64, bool)
    mask[0] = True
    mask[1 + ctl.elastic_positions] = True
    assert np.all(g[~mask] == 0)
    raw = S.paper_gamma_x(ctl, normalise=False)
    assert np.all(raw[1 + ctl.elastic_positions] == 0.0021)


def _brute(loop, nus):
    return np.array([spectral_abscissa(loop.matrix(nu)) < 0 for nu in nus])


def test_masked_and_unmasked_stable_sets(paper_setup):
    """Eq. (50) with the mask G_x against the unmasked Γ→∞ limit (G_x = I), both exact and
    re-checked by eigenvalues on a grid."""
    d, ref, plant = paper_setup["design"], paper_setup["ref"], paper_setup["plant"]
    masked = S.closed_loop(d, ref, plant)
    unmasked = S.closed_loop(d, ref, plant, G_x=np.ones(64))
    sm, su = S.stable_nu_x(masked), S.stable_nu_x(unmasked)
    nus = np.geomspace(0.05, 1e4, 40)
    for loop, st in ((masked, sm), (unmasked, su)):
        assert st.s.n_missed == 0
        np.testing.assert_array_equal(_brute(loop, nus), [st.contains(v) for v in nus])
    assert sm.contains(S.PAPER_NU_X)                               # ν_x = 35 is inside
    assert not np.allclose(masked.K_unit, unmasked.K_unit)


def test_k_y_asymptotic_option(paper_setup):
    """closed_loop(nu_y=…): K_ad∞ = s K_unit + K_y_unit/nu_y (Eqs. 16-17); matrix built by hand."""
    d, ref, plant = paper_setup["design"], paper_setup["ref"], paper_setup["plant"]
    base = S.closed_loop(d, ref, plant)
    ky = S.closed_loop(d, ref, plant, nu_y=200.0)
    full = S.closed_loop(d, ref, plant, G_x=np.ones(64))
    np.testing.assert_allclose(ky.K_fixed, full.K_unit / 200.0, rtol=1e-12)
    N = base.F_0.shape[0]
    s = 1 / 35.0
    A = base.matrix(35.0)
    A[:N, :N] -= base.U @ (full.K_unit / 200.0) @ base.Phi
    A[:N, N:] += base.U @ (full.K_unit / 200.0)
    np.testing.assert_allclose(ky.matrix(35.0), A, atol=1e-9 * np.abs(A).max())
    st = S.stable_nu_x(ky)
    nus = np.geomspace(0.05, 1e4, 30)
    np.testing.assert_array_equal(_brute(ky, nus), [st.contains(v) for v in nus])
    assert s > 0
    with pytest.raises(DesignError):
        S.closed_loop(d, ref, plant, nu_y=-1.0)
