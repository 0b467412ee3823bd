"""Delay-margin sweeps on shipped configs: both exact methods agree; limits."""

import numpy as np
import pytest
from conftest import CONFIGS

from ocmsweep.config.spec import load_config
from ocmsweep.core.delay import scalar_delay_margin
from ocmsweep.sweeps.delay import run_delay

TOL_METHODS = 1e-6   # issue: the two exact methods agree to 1e-6


@pytest.mark.parametrize("name", ["scalar", "two_state", "two_state_perturbations"])
def test_pencil_and_frequency_agree_on_shipped_configs(name):
    cfg = load_config(CONFIGS / f"{name}.yaml").model_copy(deep=True)
    nu = list(np.logspace(-2, 2, 15))
    res = {}
    for method in ("pencil", "frequency"):
        cfg.delay.method = method
        res[method] = run_delay(cfg, nu=nu, jobs=1)
    for a, b in zip(res["pencil"].scenarios, res["frequency"].scenarios):
        np.testing.assert_array_equal(a.status, b.status)
        fin = a.status == "finite"
        np.testing.assert_allclose(a.tau[fin], b.tau[fin], rtol=TOL_METHODS)
        np.testing.assert_allclose(a.omega[fin], b.omega[fin], rtol=TOL_METHODS)


def test_scalar_curve_matches_corrected_closed_form():
    """Eqs. (26)-(27) with the sign of Eq. (27) corrected (docs/delay_margins.md)."""
    cfg = load_config(CONFIGS / "scalar.yaml")
    nu = np.array([0.05, 0.3, 1.0, 4.0, 50.0])
    r = run_delay(cfg, nu=list(nu), jobs=1).scenarios[0]
    a, b, c = 1.0, -3.0, 1.0
    q = (a + np.hypot(a, b)) / b**2          # scalar LQR Riccati root, q = r = 1
    k_lqr = -b * q
    l = a + np.hypot(a, c)
    a_ref = a + b * k_lqr
    for i, v in enumerate(nu):
        k_star = k_lqr + (2 / v) * a_ref / b  # Section III.A
        cf = scalar_delay_margin(a, b, c, k_star, l)
        assert r.tau[i] == pytest.approx(cf.tau, rel=1e-9)
    # The verified value at nu = 1 (paper prints 0.160 s from its Eq. (27) sign error).
    assert r.tau[2] == pytest.approx(0.141324566, rel=1e-8)


def test_limits_small_nu_and_baseline():
    """t_d → 0 as nu → 0 (Eq. 28); t_d(nu → ∞) → the baseline LQG loop's margin."""
    cfg = load_config(CONFIGS / "scalar.yaml")
    nu = [1e-4, 1e-3, 1e-2, 1e5, 1e7]
    r = run_delay(cfg, nu=nu, jobs=1).scenarios[0]
    assert np.all(np.diff(r.tau[:3]) > 0) and r.tau[0] < 1e-4
    cfg2 = cfg.model_copy(deep=True)
    cfg2.design.adapt_y = False
    cfg2.sweep.nu_y = None
    base = run_delay(cfg2, nu=[1e12], jobs=1).scenarios[0].tau[0]   # s = 1e-12: baseline
    assert r.tau[-1] == pytest.approx(base, rel=1e-5)


def test_full_grid_shape():
    cfg = load_config(CONFIGS / "two_state.yaml").model_copy(deep=True)
    cfg.delay.grid = "full"
    cfg.sweep.nu_x.num = 7
    cfg.sweep.nu_y = None
    r = run_delay(cfg, jobs=1)
    assert r.scenarios[0].tau.shape == (7, 7)
    assert [a.name for a in r.nu_axes] == ["nu_x", "nu_y"]
    # Symmetric in (nu_x, nu_y): t_d depends only on s = 1/nu_x + 1/nu_y (Eq. 17).
    np.testing.assert_allclose(r.scenarios[0].tau, r.scenarios[0].tau.T, rtol=1e-9)
