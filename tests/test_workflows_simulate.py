"""``ocmsweep simulate | verify | transient`` end to end (CliRunner) and their bad input.

Reference values: the verdicts on the shipped configs must contain no ``failed`` (no instability where stability is predicted);
the Fig. 2 claims (MRAC with τ = 1 ms diverges, OCM ν = 1 does not) are from Section III.A.2;
t_d = 0.141325 s at ν = 1 from docs/delay_margins.md.
"""

import json
import textwrap

import h5py
import numpy as np
import pytest
import yaml
from conftest import CONFIGS
from typer.testing import CliRunner

from ocmsweep.cli import app
from ocmsweep.config.spec import load_config
from ocmsweep.sweeps.simulation import run_verify

runner = CliRunner()

SMALL = """
name: t
model: {A: [[1, 2], [1, 0.5]], B: [[1], [0]], C: [[0, 1]]}
plant: {perturbation: {delta_A: 0.05, delta_B: -0.05, delta_C: -0.05}}
simulation:
  defaults: {gamma_x: 1.0e4, gamma_y: 1.0e4, x0: [10.0, -1.0], t_final: 3.0, record_every: 5}
  cases:
    - {name: mrac, nu: 0.0}
    - {name: ocm, nu: 0.1}
transient:
  run: {gamma_x: 1.0e4, gamma_y: 1.0e4, x0: [10.0, -1.0], t_final: 2.0}
  nu: [0.0, 0.5]
  gamma_scale: [1.0]
  tau: [0.0]
"""


def _write(tmp_path, data, name="c.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data) if isinstance(data, dict) else textwrap.dedent(data))
    return p


def _edit(**case_changes):
    d = yaml.safe_load(SMALL)
    d["simulation"]["cases"][0].update(case_changes)
    return d


def test_simulate_json_and_files(tmp_path):
    cfg = _write(tmp_path, SMALL)
    out = tmp_path / "o"
    res = runner.invoke(app, ["simulate", str(cfg), "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert [c["name"] for c in d["cases"]] == ["mrac", "ocm"]
    for c in d["cases"]:
        assert list(c)[:5] == ["name", "growth_rate", "max_abs_output", "final_gain_norm", "diverged"]
        assert c["diverged"] is False
    assert {p.name for p in out.iterdir()} == {"t_sim.h5", "t_sim.png", "t_mrac.png", "t_ocm.png"}
    with h5py.File(out / "t_sim.h5") as f:
        g = f["cases/ocm"]
        assert g["y"].dims[0][0].name.endswith("time")
        assert g["time"].attrs["units"] == "s"
        assert g["K_x"].shape[1:] == (1, 2) and g.attrs["nu_x"] == 0.1
        assert json.loads(f.attrs["summary_json"])["cases"][1]["name"] == "ocm"


def test_simulate_overrides_apply_to_every_case(tmp_path):
    cfg = _write(tmp_path, SMALL)
    res = runner.invoke(app, ["simulate", str(cfg), "--out", str(tmp_path), "--json", "--no-plot",
                              "--nu", "0.2", "--tau", "0.005", "--gamma-scale", "0.5"])
    assert res.exit_code == 0, res.output
    for c in json.loads(res.stdout)["cases"]:
        assert (c["nu_x"], c["nu_y"], c["tau"], c["gamma_scale"]) == (0.2, 0.2, 0.005, 0.5)


def test_simulate_blow_up_keeps_results_and_exits_nonzero(tmp_path):
    """MRAC with τ = 1 ms on the scalar system diverges (Fig. 2) — not allowed here."""
    d = yaml.safe_load(open(CONFIGS / "scalar_sim.yaml"))
    d["simulation"]["cases"] = [{"name": "boom", "nu": 0.0, "tau": 0.001, "t_final": 1.0}]
    cfg = _write(tmp_path, d)
    out = tmp_path / "o"
    res = runner.invoke(app, ["simulate", str(cfg), "--out", str(out), "--no-plot"])
    assert res.exit_code == 3
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: simulation.cases.0: case 'boom' blew up at t = ")
    assert "state norm" in err[0]
    with h5py.File(out / "scalar_sim_sim.h5") as f:
        g = f["cases/boom"]
        assert g.attrs["diverged"] == 1 and 0 < g.attrs["diverged_time"] < 0.5
        assert np.isfinite(g["x"][:5]).all()                   # the computed part is kept


BAD = {
    "gamma_negative": ({"gamma_x": -1.0}, "simulation.cases.0.gamma_x: must be positive semi-definite"),
    "gamma_not_symmetric": ({"gamma_x": [[1.0, 2.0], [0.0, 1.0]]}, "simulation.cases.0.gamma_x: must be symmetric"),
    "gamma_indefinite": ({"gamma_x": [[1.0, 2.0], [2.0, 1.0]]}, "simulation.cases.0.gamma_x: must be positive semi-definite"),
    "gamma_y_negative": ({"gamma_y": -5.0}, "simulation.cases.0.gamma_y"),
    "tau_negative": ({"tau": -0.1}, "simulation.cases.0.tau: Input should be greater than or equal to 0"),
    "x0_wrong_length": ({"x0": [1.0]}, "simulation.cases.0.x0: must have 2 entries"),
    "unknown_key": ({"gama_x": 1.0}, "simulation.cases.0.gama_x: unknown key"),
    "cmd_nan": ({"command": {"kind": "samples", "file": "nan.csv"}}, "simulation.cases.0.command.file: line 3: non-finite"),
    "cmd_channels": ({"command": {"kind": "samples", "file": "wide.csv"}}, "simulation.cases.0.command.file: has 2 channel column(s)"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_simulate_bad_input_exits_2_one_line_nothing_written(tmp_path, case):
    change, expect = BAD[case]
    (tmp_path / "nan.csv").write_text("t r\n0 0\n1 nan\n")
    (tmp_path / "wide.csv").write_text("0 0 0\n1 1 1\n")
    cfg = _write(tmp_path, _edit(**change))
    out = tmp_path / "out"
    out.mkdir()
    res = runner.invoke(app, ["simulate", str(cfg), "--out", str(out)])
    assert res.exit_code == 2, res.output
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {expect}"), err
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("opt, val", [("--tau", "-1"), ("--nu", "-0.5"), ("--gamma-scale", "-2")])
def test_simulate_bad_override(tmp_path, opt, val):
    cfg = _write(tmp_path, SMALL)
    res = runner.invoke(app, ["simulate", str(cfg), "--out", str(tmp_path / "o"), opt, val])
    assert res.exit_code == 2
    assert res.stderr.strip() == f"error: {opt}: must be a finite number >= 0, got {float(val)}"
    assert not (tmp_path / "o").exists()


def test_transient_cli(tmp_path):
    cfg = _write(tmp_path, SMALL)
    res = runner.invoke(app, ["transient", str(cfg), "--out", str(tmp_path), "--jobs", "1", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert len(d["points"]) == 2 and d["axes"]["nu"] == [0.0, 0.5]
    with h5py.File(tmp_path / "t_transient.h5") as f:
        assert f["peak_abs_u"].shape == (1, 1, 2)
        assert [f["peak_abs_u"].dims[i][0].name for i in range(3)] == ["/tau", "/gamma_scale", "/nu"]
        assert f["nu"].attrs["units"] == "1" and f["tau"].attrs["units"] == "s"
    assert (tmp_path / "t_transient.png").stat().st_size > 10_000


def test_missing_sections_are_errors(tmp_path):
    d = yaml.safe_load(SMALL)
    d.pop("simulation")
    cfg = _write(tmp_path, d)
    res = runner.invoke(app, ["simulate", str(cfg), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and res.stderr.startswith("error: simulation: the config has no")
    res = runner.invoke(app, ["verify", str(cfg)])
    assert res.exit_code == 2 and res.stderr.startswith("error: verify: the config has no")


@pytest.mark.slow
def test_shipped_configs_simulate(tmp_path):
    """Fig. 2 and Figs. 3/4/5/8 claims on the shipped configs (Section III)."""
    for name in ("scalar_sim", "two_state_sim"):
        res = runner.invoke(app, ["simulate", str(CONFIGS / f"{name}.yaml"), "--json", "--no-plot",
                                  "--out", str(tmp_path)])
        assert res.exit_code == 0, res.output
        c = {x["name"]: x for x in json.loads(res.stdout)["cases"]}
        if name == "scalar_sim":
            assert not c["mrac_no_delay"]["diverged"] and c["mrac_tau_1ms"]["diverged"]
            assert c["ocm_nu1_tau_1ms"]["growth_rate"] < -1.0
            assert c["ocm_nu1_tau_0.25"]["growth_rate"] > 0.1       # beyond the finite-Γ boundary
        else:
            assert c["baseline_unperturbed"]["growth_rate"] < 0 < c["baseline_perturbed"]["growth_rate"]
            assert c["baseline_perturbed_ltr"]["growth_rate"] < 0   # Fig. 8
            assert c["mrac"]["growth_rate"] < 0 and c["ocm_nu_0.01"]["growth_rate"] < 0
            assert c["ocm_nu_1.5"]["growth_rate"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["scalar_sim", "two_state_sim"])
def test_shipped_configs_verify_no_failed(name):
    """No 'failed' verdict on the shipped configs; the search is skipped for speed."""
    cfg = load_config(CONFIGS / f"{name}.yaml")
    cfg.verify.search.enabled = False
    v = run_verify(cfg, jobs=2)
    assert v.cases and v.n_failed == 0
    if name == "scalar_sim":                        # 1.25 t_d: stable in simulation
        assert {c.verdict for c in v.cases if c.factor > 1} == {"conservative"}


def test_verify_cli_json(tmp_path):
    d = yaml.safe_load(open(CONFIGS / "scalar_sim.yaml"))
    d["verify"]["search"] = {"enabled": False}
    d["verify"]["amplitudes"] = [1.0]
    cfg = _write(tmp_path, d)
    res = runner.invoke(app, ["verify", str(cfg), "--json", "--jobs", "1"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    for c in out["cases"]:
        assert {"parameter", "value", "predicted_stable", "growth_rate", "verdict"} <= set(c)
        assert c["parameter"] == "tau" and c["verdict"] in ("agrees", "conservative")
        assert c["boundary"] == pytest.approx(0.1413245661, rel=1e-8)   # docs/delay_margins.md


COARSE_VERIFY = {"name": "coarse", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
                 "verify": {"run": {"gamma_x": 1.0e4, "gamma_y": 1.0e4, "x0": [1.0],
                                    "t_final": 2.0, "dt": 0.02},
                            "tau_at_nu": [1.0], "search": {"enabled": False}}}


def test_verify_cli_labels_a_too_coarse_step_not_converged(tmp_path):
    """dt = 0.02 s on the scalar loop at 1.25 t_d: the final gain norm moves > 1 % against
    twice the step (tests/test_sim_sweep.py checks against a fine reference that the label
    is right).  The table, the JSON and the HDF5 file all say so."""
    cfg = _write(tmp_path, COARSE_VERIFY)
    res = runner.invoke(app, ["verify", str(cfg), "--out", str(tmp_path), "--jobs", "1",
                              "--no-progress"], terminal_width=250)
    assert res.exit_code == 0, res.output
    assert "NOT CONVERGED" in res.stdout and "1 comparison(s) NOT CONVERGED" in res.stdout
    out = json.loads(runner.invoke(app, ["verify", str(cfg), "--out", str(tmp_path / "j"),
                                         "--jobs", "1", "--json"]).stdout)
    cv = [c["convergence"] for c in out["cases"]]
    assert cv[1]["converged"] is False and cv[1]["max_relative_change"] > 0.01
    assert all(c["dt_check"] == pytest.approx(2 * c["dt"]) for c in cv)
    assert out["convergence"]["n_not_converged"] >= 1 and out["convergence"]["converged"] is False
    with h5py.File(tmp_path / "coarse_verify.h5") as f:
        meanings = str(f["convergence_status"].attrs["flag_meanings"]).split()
        assert meanings[int(f["convergence_status"][1])] == "not_converged"


def test_verify_cli_no_check(tmp_path):
    cfg = _write(tmp_path, COARSE_VERIFY)
    res = runner.invoke(app, ["verify", str(cfg), "--out", str(tmp_path), "--jobs", "1",
                              "--json", "--no-check"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["convergence"] is None and [c["convergence"] for c in out["cases"]] == [None] * 2
    with h5py.File(tmp_path / "coarse_verify.h5") as f:
        meanings = str(f["convergence_status"].attrs["flag_meanings"]).split()
        assert {meanings[int(v)] for v in f["convergence_status"][()]} == {"not_checked"}
        assert np.all(np.isnan(f["dt_check"][()]))
    table = runner.invoke(app, ["verify", str(cfg), "--out", str(tmp_path / "t"), "--jobs", "1",
                                "--no-check", "--no-progress"], terminal_width=250)
    assert "not checked" in table.stdout and "NOT CONVERGED" not in table.stdout


def test_transient_resume_and_chunking(tmp_path):
    """transient is chunked, resumable, and the same numbers whatever the chunking."""
    import json as _json
    import yaml as _yaml
    from typer.testing import CliRunner as _Runner
    from ocmsweep.cli import app as _app
    data = _yaml.safe_load((CONFIGS / "two_state_transient.yaml").read_text())
    data["transient"]["nu"] = [0.01, 0.1]
    data["transient"]["gamma_scale"] = [1.0]
    data["transient"]["tau"] = [0.0, 0.01]
    data["transient"]["run"]["t_final"] = 3.0
    cfg = tmp_path / "t.yaml"
    cfg.write_text(_yaml.safe_dump(data))
    r = _Runner()
    a = r.invoke(_app, ["transient", str(cfg), "--out", str(tmp_path / "a"), "--json", "--no-plot", "--jobs", "1"])
    b = r.invoke(_app, ["transient", str(cfg), "--out", str(tmp_path / "b"), "--json", "--no-plot",
                        "--chunk-size", "2"])
    assert a.exit_code == 0 and b.exit_code == 0, a.output + b.output
    assert _json.loads(a.stdout)["points"] == _json.loads(b.stdout)["points"]
    again = r.invoke(_app, ["transient", str(cfg), "--out", str(tmp_path / "a"), "--json", "--resume"])
    assert again.exit_code == 0 and _json.loads(again.stdout) == _json.loads(a.stdout)
