"""Orchestration of the time-domain commands (ocmsweep.sweeps.simulation).

Reference values and their sources:

* Fig. 5 (Section III.B): Eq. (29) with δA = 0.05, δB = δC = −0.05, Γ_x = 1e4 I, Γ_y = 1e4,
  x(0) = [10, −1]: ν = 0.01 decays, ν = 1.5 grows, ν = 1.175 is "neutrally stable" in the
  paper.  The quantitative prediction is the spectral abscissa of A_cl∞ (Eq. 18), computed
  in the tests with ``asymptotic_closed_loop`` (exact boundary ν = 1.1767434, README).
* Fig. 2 (Section III.A.2), scalar Eqs. (19)-(20), Γ = 1e6: the asymptotic delay margin at
  ν = 1 is t_d = 0.141325 s (docs/delay_margins.md; the paper prints 0.160 s).
* The frozen-gain delay margin of the scalar loop is checked against the closed form of
  x' = a x + b k x(t − τ): ω = sqrt((bk)² − a²), τ = arccos(−a/(bk))/ω (derived in the test).
"""

import numpy as np
import pytest
import yaml

from ocmsweep.config.spec import parse_config
from ocmsweep.errors import ConfigError, DesignError
from ocmsweep.core.ocm import asymptotic_closed_loop
from ocmsweep.config.simulation import SearchSpec
from ocmsweep.sweeps.simulation import (_point_changes, _search, frozen_delay_margin,
                                        resolve_cases, run_cases,
                                run_transient, run_verify)
from ocmsweep.core.stability import spectral_abscissa

TWO = {"name": "t2", "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
       "plant": {"perturbation": {"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05}}}
SCALAR = {"name": "s1", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]}}
FIG5 = {"gamma_x": 1e4, "gamma_y": 1e4, "x0": [10.0, -1.0], "t_final": 30.0, "record_every": 5}


def _cfg(base, **sections):
    d = yaml.safe_load(yaml.safe_dump(base))
    d.update(sections)
    return parse_config(d)


def test_fig5_growth_rates_match_asymptotic_prediction():
    """Fig. 5 claims as growth rates; ν = 1.175 reported beside the asymptotic prediction."""
    cfg = _cfg(TWO, simulation={"defaults": FIG5, "cases": [
        {"name": "a", "nu": 0.01}, {"name": "b", "nu": 1.175}, {"name": "c", "nu": 1.5}]})
    runs = resolve_cases(cfg)
    res = run_cases(runs)
    g = [r.growth_rate[0] for r in res]
    cl = asymptotic_closed_loop(runs[0].design, runs[0].plant)
    pred = [float(spectral_abscissa(cl.reduced(2.0 / nu))) for nu in (0.01, 1.175, 1.5)]
    assert g[0] < -0.3 and g[2] > 0.03                 # Fig. 5: decays / grows
    # 1.175 (the paper's "neutral" value): measured −2.3e-4 1/s, prediction −2.30e-4 1/s
    assert abs(g[1]) < 1e-3 and g[1] == pytest.approx(pred[1], abs=5e-5)
    assert g == pytest.approx(pred, abs=5e-4)          # Γ = 1e4 is already "asymptotic"
    assert not any(r.diverged[0] for r in res)


def test_step_halving_converges_through_config():
    """Halving the step (dt) changes the scalar OCM run with delay by < 1e-4 (second order)."""
    case = {"name": "a", "nu": 1.0, "tau": 0.001, "gamma_x": 1e6, "gamma_y": 1e6,
            "x0": [1.0], "t_final": 1.0}
    a = run_cases(resolve_cases(_cfg(SCALAR, simulation={"cases": [dict(case, dt=1e-3 / 3)]})))[0]
    b = run_cases(resolve_cases(_cfg(SCALAR, simulation={"cases": [
        dict(case, dt=1e-3 / 6, record_every=2)]})))[0]
    k = min(len(a.t), len(b.t)) - 1
    assert np.allclose(a.t[:k], b.t[:k])
    err = np.abs(a.x[0, :k] - b.x[0, :k]).max() / np.abs(a.x[0]).max()
    assert err < 1e-4


def test_large_gamma_approaches_asymptotic_rate():
    """Growth rate error against A_cl∞ (Eq. 18) shrinks as Γ grows (ν = 0.5, Fig. 5 plant)."""
    cases = [{"name": f"g{i}", "nu": 0.5, "gamma_scale": s} for i, s in enumerate((1e-3, 1e-2, 1.0))]
    cfg = _cfg(TWO, simulation={"defaults": FIG5, "cases": cases})
    runs = resolve_cases(cfg)
    res = run_cases(runs)
    pred = float(spectral_abscissa(asymptotic_closed_loop(runs[0].design, runs[0].plant).reduced(4.0)))
    err = [abs(r.growth_rate[0] - pred) for r in res]
    assert err[2] < err[0] and err[2] < 1e-3


def test_limits_respected_exactly_and_overrides():
    lim = {"bound": 5.0}
    cfg = _cfg(TWO, simulation={"defaults": FIG5, "cases": [
        {"name": "a", "nu": 0.1, "limits": lim, "t_final": 5.0}]})
    runs = resolve_cases(cfg, nu=0.2, gamma_scale=0.5)
    assert runs[0].kwargs["nu_x"] == 0.2 and runs[0].kwargs["gamma_scale"] == 0.5
    res = run_cases(runs)[0]
    assert np.abs(res.u).max() > 5.0                        # the command exceeds the limit
    assert np.abs(res.u_applied).max() <= 5.0
    np.testing.assert_array_equal(res.u_applied, np.clip(res.u, -5.0, 5.0))
    runs = resolve_cases(cfg, tau=0.01)
    assert runs[0].kwargs["delay"] == 0.01


def test_command_file_tracking(tmp_path):
    """Samples command: the reference model follows r (x_ref' = A_ref x_ref + B_c r)."""
    f = tmp_path / "r.csv"
    f.write_text("t,r\n0,0\n0.5,1\n10,1\n")
    cfg = _cfg(SCALAR, simulation={"cases": [{"name": "a", "nu": 1.0, "gamma_x": 100.0,
                                             "t_final": 10.0,
                                             "command": {"kind": "samples", "file": "r.csv"}}]})
    run = resolve_cases(cfg, base_dir=tmp_path)[0]
    res = run_cases([run])[0]
    a_ref, b = run.design.A_ref[0, 0], -3.0
    assert res.x_ref[0, -1, 0] == pytest.approx(-b / a_ref, rel=1e-3)   # steady state −B r/A_ref


@pytest.mark.parametrize("text, msg", [("t,r\n0,0\n1,nan\n", "line 3: non-finite"),
                                       ("0,0,1\n1,1,1\n", "2 channel column(s)")])
def test_command_file_bad(tmp_path, text, msg):
    (tmp_path / "r.csv").write_text(text)
    cfg = _cfg(SCALAR, simulation={"cases": [{"name": "a", "x0": [1.0],
                                             "command": {"kind": "samples", "file": "r.csv"}}]})
    with pytest.raises(ConfigError) as e:
        resolve_cases(cfg, base_dir=tmp_path)
    assert e.value.key == "simulation.cases.0.command.file" and msg in e.value.message


@pytest.mark.parametrize("gamma, msg", [(-1.0, "semi-definite"), ([[1, 2], [0, 1]], "symmetric"),
                                        ([[1, 2], [2, 1]], "semi-definite")])
def test_bad_gamma(gamma, msg):
    cfg = _cfg(TWO, simulation={"defaults": FIG5, "cases": [{"name": "a", "gamma_x": gamma}]})
    with pytest.raises(DesignError) as e:
        resolve_cases(cfg)
    assert e.value.key == "simulation.cases.0.gamma_x" and msg in e.value.message


def test_frozen_delay_margin_scalar_closed_form():
    """Frozen K_x, K_y = 0 on the unperturbed scalar plant: margin of x' = a x + b k x(t − τ)."""
    cfg = _cfg(SCALAR, simulation={"cases": [{"name": "a", "x0": [1.0]}]})
    run = resolve_cases(cfg)[0]
    d = run.design
    kx = 1.0540925533894598                              # any positive gain will do
    td = frozen_delay_margin(d, run.plant, [[kx]], [[0.0]])
    a, bk = 1.0, -3.0 * (d.K_lqr[0, 0] + kx)
    w = np.sqrt(bk ** 2 - a ** 2)
    assert td == pytest.approx(np.arccos(-a / bk) / w, rel=1e-9)


def test_search_brackets_a_synthetic_boundary():
    """Unstable for factor > 1.3 at amplitude 0, > 1.7 at amplitude 1, never at amplitude 2."""
    lim = [1.3, 1.7, 99.0]

    def ev(f):
        return [[x <= lim[a] for a in range(3)] for x in f]

    out = _search(ev, 2.0, SearchSpec(points=4, rounds=4), 3)
    assert out[0][0] <= 1.3 < out[0][1] and out[0][1] / out[0][0] < 1.01
    assert out[1][0] <= 1.7 < out[1][1]
    assert out[2] == (2.0, None)


def test_verify_scalar_delay_is_conservative():
    """Fig. 2: OCM ν = 1 stays stable at 1.25 t_d (t_d = 0.141325 s): 'conservative'."""
    cfg = _cfg(SCALAR, verify={"run": {"gamma_x": 1e6, "gamma_y": 1e6, "x0": [1.0], "t_final": 10.0},
                               "tau_at_nu": [1.0], "search": {"enabled": False}})
    v = run_verify(cfg, jobs=1)
    assert [c.verdict for c in v.cases] == ["agrees", "conservative"]
    assert v.cases[0].boundary == pytest.approx(0.1413245661, rel=1e-8)   # docs/delay_margins.md (two exact methods)
    assert v.cases[1].frozen_stable is True and v.n_failed == 0


def test_verify_two_state_nu_agrees():
    cfg = _cfg(TWO, verify={"run": dict(FIG5, t_final=20.0), "amplitudes": [0.1, 1.0],
                            "search": {"max_factor": 1.5, "points": 3, "rounds": 2}})
    v = run_verify(cfg, jobs=1)
    assert {c.verdict for c in v.cases} == {"agrees"} and len(v.cases) == 4
    assert v.cases[0].boundary == pytest.approx(1.1767434, rel=1e-6)   # README, exact
    for b in v.boundaries:              # Γ = 1e4: the simulated boundary brackets ~1.0–1.007×
        assert b.simulated_last_stable / b.predicted < 1.01
        assert b.simulated_first_unstable > b.predicted
        # the bracket's simulated end (first unstable) is unstable at half the step too
        assert b.convergence.changes["stable"] == 0.0 and b.converged
        assert b.convergence.dt_check == pytest.approx(2 * b.convergence.dt, rel=1e-12)


def test_verify_comparisons_carry_a_converged_step_check():
    """Fig. 5 plant, Γ = 1e4, 15 s: both ν comparisons (0.8 and 1.25 × the critical ν
    1.1767434) grow at the spectral abscissa of A_cl∞ (Eq. 18, computed here independently
    from ``asymptotic_closed_loop``) to 5e-5 1/s, i.e. the integration resolves the loop, and
    the half-step check agrees: each case reports the run at dt with dt_check = 2 dt and a
    largest relative change below 1 %."""
    cfg = _cfg(TWO, verify={"run": dict(FIG5, t_final=15.0), "search": {"enabled": False}})
    v = run_verify(cfg, jobs=1)
    assert len(v.cases) == 2 and v.n_not_converged == 0
    for c in v.cases:
        run = resolve_cases(_cfg(TWO, simulation={"cases": [dict(FIG5, name="a", nu=c.value)]}))[0]
        cl = asymptotic_closed_loop(run.design, run.plant)
        pred = float(spectral_abscissa(cl.reduced(2.0 / c.value)))
        assert c.growth_rate == pytest.approx(pred, abs=5e-5)
        cv = c.convergence
        assert cv.dt == c.dt and cv.dt_check == pytest.approx(2 * c.dt, rel=1e-12)
        assert cv.max_relative_change < 0.01 and cv.converged and c.converged
        assert set(cv.changes) == {"growth_rate", "frozen_abscissa", "final_gain_norm",
                                   "diverged", "stable"}
        assert c.to_dict()["convergence"]["max_relative_change"] == cv.max_relative_change


def test_verify_too_coarse_step_is_labelled_not_converged():
    """Scalar Eqs. (19)-(20), ν = 1, Γ = 1e4, 2 s, τ = 1.25 t_d: with dt = 0.02 s (reported
    at half of it) the final gain norm moves by more than 1 % against the run at twice the
    step, and the label is right: a reference run at dt = 2.5e-4 s (the check itself agrees
    there: it changes the norm by < 0.3 % against 5e-4 s) is more than 1 % away."""
    run = {"gamma_x": 1e4, "gamma_y": 1e4, "x0": [1.0], "t_final": 2.0}
    verify = {"tau_at_nu": [1.0], "search": {"enabled": False}}
    coarse = run_verify(_cfg(SCALAR, verify=dict(verify, run=dict(run, dt=0.02))), jobs=1)
    ref = run_verify(_cfg(SCALAR, verify=dict(verify, run=dict(run, dt=2.5e-4))), jobs=1)
    c, r = coarse.cases[1], ref.cases[1]
    assert c.factor == 1.25 and not c.converged and c.convergence.max_relative_change > 0.01
    assert abs(c.final_gain_norm - r.final_gain_norm) / r.final_gain_norm > 0.01
    assert r.convergence.changes["final_gain_norm"] < 0.003 and r.converged
    assert coarse.n_not_converged >= 1 and c.verdict == r.verdict == "agrees"


def test_verify_without_check_has_no_convergence():
    cfg = _cfg(SCALAR, verify={"run": {"gamma_x": 1e4, "gamma_y": 1e4, "x0": [1.0],
                                       "t_final": 1.0},
                               "tau_at_nu": [1.0], "search": {"enabled": False}})
    v = run_verify(cfg, jobs=1, check=False)
    checked = run_verify(cfg, jobs=1)
    assert all(c.convergence is None and c.converged is None for c in v.cases)
    assert v.n_not_converged == 0 and [c.to_dict()["convergence"] for c in v.cases] == [None] * 2
    # the checked run reports the half step: its dt is half the unchecked one
    assert [c.dt for c in checked.cases] == pytest.approx([c.dt / 2 for c in v.cases], rel=1e-12)


def test_point_changes_flags_verdict_flips():
    """A flip of any verdict is an infinite change; points diverged in both runs compare
    their verdicts only; metrics relative to their floor."""
    a = {"diverged": np.array([False, True, False, False]),
         "stable": np.array([True, False, True, False]),
         "growth_rate": np.array([-1.0, 5.0, -1.0, 0.001])}
    b = {"diverged": np.array([False, True, True, False]),
         "stable": np.array([True, False, False, False]),
         "growth_rate": np.array([-1.004, 9.0, 3.0, 0.002])}
    changes = {}
    out = _point_changes(a, b, (("growth_rate", 0.01),), ("diverged", "stable"), changes)
    assert out[0] == pytest.approx(0.004 / 1.004) and out[1] == 0.0 and np.isinf(out[2])
    assert out[3] == pytest.approx(0.1)                 # 0.001 / max(0.002, floor 0.01)
    assert np.isinf(changes["stable"][2]) and changes["stable"][0] == 0.0


def test_transient_grid_parallel_equals_serial():
    tr = {"run": dict(FIG5, t_final=4.0), "nu": [0.0, 0.1, 1.5], "gamma_scale": [0.5, 1.0],
          "tau": [0.0, 0.01], "max_batch": 4}
    cfg = _cfg(TWO, transient=tr)
    a = run_transient(cfg, jobs=1)
    b = run_transient(cfg, jobs=2)
    assert a.metrics["peak_abs_y"].shape == (2, 2, 3) and a.n_batches == 4
    for k in a.metrics:
        np.testing.assert_array_equal(a.metrics[k], b.metrics[k])
    m = a.metrics
    assert np.all(m["peak_abs_y"] >= 0.95 - 1e-12)        # |y(0)| = |(1 + δC) x2(0)| = 0.95
    assert np.all(m["settling_time"][:, :, 2] == np.inf)   # ν = 1.5 grows (Fig. 5)
    assert np.all(m["control_activity"][0, :, 0] > m["control_activity"][0, :, 1])  # MRAC chatter
