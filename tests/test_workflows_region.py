"""Region workflow studies: Fig. 7 perturbation sweep, Fig. 9 LTR trend, norms, plots."""

import control
import numpy as np
import pytest
from conftest import CONFIGS

from ocmsweep.config.spec import load_config, parse_config
from ocmsweep.sweeps.region import run_region
from ocmsweep.workflows.region import region, region_summary


@pytest.fixture(scope="module")
def fig7():
    return run_region(load_config(CONFIGS / "two_state_fig7.yaml"), jobs=2)


def test_fig7_max_stable_nu_decreases_along_delta_b(fig7):
    """Fig. 7: max stable nu falls as delta_B goes from 0 to -0.2 (and the norm grows)."""
    nu_max = np.array([sc.max_stable_nu for sc in fig7.scenarios])
    norm = np.array([sc.model_difference_norm for sc in fig7.scenarios])
    assert np.all(np.diff(norm) > 0)
    finite = nu_max[np.isfinite(nu_max)]
    assert finite.size >= 10 and np.all(np.diff(finite) < 0)
    # Once bounded, it stays bounded: infinite values come first (small |delta_B|).
    assert np.all(np.isinf(nu_max[: nu_max.size - finite.size]))
    # Cross-check against the grid: on the diagonal nu_x = nu_y of the map, points below the
    # exact max stable nu are stable and points above it unstable.
    nu = fig7.nu_x.values
    for sc in fig7.scenarios:
        diag = np.diag(sc.spectral_abscissa) < 0
        np.testing.assert_array_equal(diag, nu < sc.max_stable_nu)


def test_norm_equals_delta_b_times_model_norm(fig7):
    """With only B perturbed, G_p - G_c = delta_B G_c; ||G_c||_σ-2 from python-control."""
    A = np.array([[1, 2], [1, 0.5]])
    shifted = control.ss(A - fig7.sigma * np.eye(2), [[1], [0]], [[0, 1]], 0)
    ref = control.norm(shifted, p=2)
    for sc in fig7.scenarios:
        assert sc.model_difference_norm == pytest.approx(abs(sc.params["delta_B"]) * ref, rel=1e-9)


def test_shipped_ltr_config_shows_the_fig9_trend():
    """Fig. 9: the stable region grows as rho decreases (with the signs used in the config)."""
    r = run_region(load_config(CONFIGS / "two_state_ltr.yaml"), jobs=1)
    rho = r.extra_axes[0].values
    order = np.argsort(-rho)                     # inf (no LTR) first, then decreasing rho
    frac = np.array([(sc.spectral_abscissa < 0).mean() for sc in r.scenarios])[order]
    gain = np.array([sc.observer_gain_norm for sc in r.scenarios])[order]
    assert np.all(np.diff(frac) >= 0) and frac[-1] > frac[0]
    assert np.all(np.diff(gain) > 0)             # ||L|| → ∞ as rho → 0 (Section III.B.3)
    nu_max = np.array([sc.max_stable_nu for sc in r.scenarios])[order]
    reached = nu_max[~np.isnan(nu_max)]
    assert np.all(np.diff(reached) > 0)


def test_printed_fig9_perturbation_is_stable_everywhere():
    """Why the config swaps the printed signs: with delta_A = -0.15, delta_B = 0.15 the whole
    (nu_x, nu_y) plane is stable for every rho, so Fig. 9's trend cannot appear."""
    cfg = load_config(CONFIGS / "two_state_ltr.yaml").model_copy(deep=True)
    cfg.plant.perturbation.delta_A, cfg.plant.perturbation.delta_B = -0.15, 0.15
    r = run_region(cfg, jobs=1)
    for sc in r.scenarios:
        assert sc.baseline_stable and np.all(sc.spectral_abscissa < 0)
        np.testing.assert_array_equal(sc.s_stable, [[0.0, np.inf]])


@pytest.mark.parametrize("name", ["scalar", "two_state", "two_state_perturbations", "two_state_fig7"])
def test_lyapunov_never_less_conservative_than_asymptotic(name):
    r = run_region(load_config(CONFIGS / f"{name}.yaml"), jobs=1)
    for sc in r.scenarios:
        cor = sc.lyapunov.corrected
        if not cor.feasible:
            # Infeasible is trivially "more conservative"; it must say which inequality fails.
            assert cor.nu_x_range is None or cor.nu_y_range is None
            assert "fails" in cor.reason
            continue
        lo = max(cor.nu_x_range[0], cor.nu_y_range[0])
        hi = min(cor.nu_x_range[1], cor.nu_y_range[1])
        if hi <= lo:
            continue
        probe = np.geomspace(max(lo, 1e-6), min(hi, 1e6), 200)[1:-1]
        inside = np.zeros(probe.size, dtype=bool)
        for a, b in sc.nu_diagonal_stable:
            inside |= (probe > a) & (probe < b)
        assert inside.all(), f"{name} {sc.params}: Lyapunov range beyond asymptotic interval"


def test_json_summary_has_norm_and_sigma(tmp_path):
    run = region(config=CONFIGS / "two_state_fig7.yaml", out_dir=tmp_path, jobs=1)
    summary = region_summary(run.result)
    sc = summary["scenarios"][3]
    assert summary["sigma"] == pytest.approx(run.result.sigma)      # common to the sweep
    assert sc["model_difference_norm"] == pytest.approx(run.result.scenarios[3].model_difference_norm)
    names = sorted(p.name for p in run.png_paths)
    # 21 scenarios: 12 panels a page, so the region figure has two pages (none dropped)
    assert names == ["two_state_fig7_max_nu_vs_norm.png", "two_state_fig7_region.png",
                     "two_state_fig7_region_page2.png"]


def test_ltr_trend_plot_written(tmp_path):
    run = region(config=CONFIGS / "two_state_ltr.yaml", out_dir=tmp_path, jobs=1)
    assert (tmp_path / "two_state_ltr_ltr_trend.png").exists()
    assert len(run.png_paths) == 2


def test_d_mismatch_gives_infinite_norm():
    cfg = parse_config({"name": "d", "model": {"A": [[-1]], "B": [[1]], "C": [[1]], "D": [[0.1]]},
                        "plant": {"perturbation": {"delta_D": 0.5}},
                        "sweep": {"nu_x": [1.0], "nu_y": [1.0]}})
    r = run_region(cfg, jobs=1)
    assert np.isinf(r.scenarios[0].model_difference_norm)
    assert region_summary(r)["scenarios"][0]["model_difference_norm"] is None
