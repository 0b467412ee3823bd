"""The flutter-suppression loop as one core LoopSystem (ocmsweep.suppression.servo.flutter_loop_system).

Reference: the observer of Eqs. (2), (42)-(43), written out independently here,
``x̂' = A_c x̂ + B_c u_o + L (y - C_c x̂ - D_c u_o)`` with the *reported* measurement
``y = C_p x + D_p u_a`` (Eq. 32: the sensors see what reaches the plant, the limited input).
Whenever the Eq. (33) limits bind, the observer rows of the loop must equal this formula,
in both engines; the formula with the commanded input in place of ``u_a`` (sensors that would see the
command, not the applied input) must differ.  The compiled fixed steps are held to the numpy steps (the oracle).
"""

import numpy as np
import pytest

from ocmsweep.core import kernels as KR
from ocmsweep.suppression import runs as R
from ocmsweep.suppression import servo as S

RTOL_OBS = 1e-9       # observer rows vs the written-out formula (rounding of 191-term sums)
RTOL_KERNEL = 1e-10   # compiled vs numpy steps, 191 + 64 states, 2,000 steps


@pytest.fixture(scope="module")
def loop():
    cal = "paper"
    ctl = S.ase_plant(0.78, calibration=cal)
    plant = S.ase_plant(0.80, delta_A=0.005, delta_B=-0.005, calibration=cal)
    w = S.FlutterWeights(rho=0.5)
    d = S.design_flutter_suppression(ctl, w)
    ref = S.reference_model_at(S.design_flutter_suppression(S.ase_plant(0.70, calibration=cal), w))
    g = R.case_gamma_x(ctl, R.RunSettings())
    lim = R.case_limits(5, R.RunSettings())
    # a 10° doublet from t = 0.05 s saturates the flaps within the first 0.4 s
    gamma_c = S.doublet(np.radians(10.0), 0.2, 0.05)
    return dict(d=d, ref=ref, plant=plant, g=g, lim=lim, gamma_c=gamma_c)


def _observer_residuals(L, run, system):
    d, plant = L["d"], L["plant"]
    ctl, p = d.plant.model, plant.model
    n_p, n_c = p.n_states, ctl.n_states
    ix = slice(n_p + 1, n_p + 1 + n_c)
    z, u, ua = run.z, run.u_cmd, run.u_applied
    K = np.zeros((1, z.shape[0], 1, 5, n_c + 1))     # rates need u only, passed explicitly
    rates = system.rates(z[:, None, :, None], u[:, None, :, None], ua[:, None, :, None],
                         run.gamma_c[:, None])[:, 0, :, 0]
    y = np.column_stack([run.gamma, run.accel])        # the reported outputs
    xh = z[:, ix]
    formula = xh @ ctl.A.T + u @ ctl.B.T + (y - xh @ ctl.C.T - u @ ctl.D.T) @ d.L.T
    y_cmd = z[:, :n_p] @ p.C.T + u @ p.D.T             # the defect: sensors on u_cmd
    wrong = xh @ ctl.A.T + u @ ctl.B.T + (y_cmd - xh @ ctl.C.T - u @ ctl.D.T) @ d.L.T
    scale = np.abs(formula).max()
    return (np.abs(rates[:, ix] - formula).max() / scale,
            np.abs(rates[:, ix] - wrong).max() / scale)


@pytest.mark.parametrize("method", ["fixed", "adaptive"])
def test_observer_receives_the_reported_measurement(loop, method):
    L = loop
    kw = dict(nu_x=35.0, gamma_x=L["g"], gamma_c=L["gamma_c"], limits=L["lim"],
              t_final=0.4, dt=5e-5, record_every=20)
    if method == "adaptive":
        kw.update(rtol=1e-5, atol=1e-8, dt=1e-3, record_every=1)
    run = S.simulate_adaptive(L["d"], L["ref"], L["plant"], method=method, **kw)
    bound = np.any(np.abs(run.u_cmd - run.u_applied) > 1e-9, axis=1)
    assert bound.sum() >= 3, "the limits must bind for this test to mean anything"
    system = S.flutter_loop_system(L["d"], L["ref"], L["plant"], nu_x=35.0, gamma_x=L["g"],
                                   limits=L["lim"])
    err, err_wrong = _observer_residuals(L, run, system)
    assert err < RTOL_OBS
    assert err_wrong > 1e3 * RTOL_OBS                   # the test can tell the defect


def test_observer_input_applied_feeds_the_limited_input(loop):
    L = loop
    system = S.flutter_loop_system(L["d"], L["ref"], L["plant"], nu_x=35.0, gamma_x=L["g"],
                                   limits=L["lim"], observer_input="applied")
    z = np.zeros((1, system.A0.shape[1], 1))
    z[0, :3, 0] = [0.05, 0.1, 0.0]
    K = np.zeros((1, 1, 5, 64))
    u, uo, ua, _ = system.inputs(z, K, None, np.array([0.5]))
    np.testing.assert_array_equal(uo, ua)
    assert np.any(u != ua)


def test_compiled_steps_equal_the_numpy_steps(loop, monkeypatch):
    L = loop
    kw = dict(nu_x=35.0, gamma_x=L["g"], gamma_c=L["gamma_c"], limits=L["lim"],
              t_final=0.2, dt=1e-4, record_every=10)
    a = S.simulate_adaptive(L["d"], L["ref"], L["plant"], **kw)
    assert a.stats["compiled"]
    monkeypatch.setattr(KR, "kernel_supports", lambda **k: False)
    b = S.simulate_adaptive(L["d"], L["ref"], L["plant"], **kw)
    assert not b.stats["compiled"]
    assert np.abs(a.z - b.z).max() <= RTOL_KERNEL * np.abs(b.z).max()
    assert np.abs(a.K_x - b.K_x).max() <= RTOL_KERNEL * np.abs(b.K_x).max()


def test_sparse_plus_low_rank_split_of_the_loop_matrix(loop):
    """``A0 = A_s + U V`` (the observer's output injection kept apart for the compiled
    steps) reproduces the assembled loop matrix; a split that does not is refused."""
    import dataclasses
    L = loop
    system = S.flutter_loop_system(L["d"], L["ref"], L["plant"], nu_x=35.0, gamma_x=L["g"],
                                   limits=L["lim"])
    A_s, U, V = system.A0_split
    n_y = L["plant"].model.C.shape[0]
    assert U.shape[1] == n_y and np.count_nonzero(A_s) < 0.5 * np.count_nonzero(system.A0)
    np.testing.assert_allclose(A_s + U @ V, system.A0[0], rtol=0, atol=1e-12 * np.abs(system.A0).max())
    with pytest.raises(ValueError, match="A0_split"):
        dataclasses.replace(system, A0_split=(A_s, U, 2 * V))
