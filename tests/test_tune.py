"""``ocmsweep tune`` end to end: sweep, workflow, HDF5, figure, CLI, API (docs/tune.md).

Reference values are independent computations in the tests: brute-force grids over the box
with core.stability / core.delay at every point, and the exact Fig. 5 boundary
(nu = 1.1767434, docs/verified.md).
"""

import json
import subprocess
import sys

import h5py
import numpy as np
import pytest
import yaml
from conftest import CONFIGS
from typer.testing import CliRunner

from ocmsweep.cli import app
from ocmsweep.config.spec import load_config, parse_config
from ocmsweep.core.delay import delay_margin_ocm
from ocmsweep.core.robust import tracking_h2
from ocmsweep.core.stability import in_intervals, stable_s_intervals
from ocmsweep.core.ocm import asymptotic_closed_loop
from ocmsweep.errors import ConfigError
from ocmsweep.models.linear_model import perturb
from ocmsweep.sweeps.tune import build_tune_task, run_tune
from ocmsweep.workflows.tune import tune, tune_summary

runner = CliRunner()
MODEL = {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]}          # Eq. (29)
BOX = {"delta_A": [0.0, 0.05], "delta_B": [-0.05, 0.0], "delta_C": -0.05}


def _cfg(**tune_kw):
    t = {"perturbations": BOX, "nu": [0.05, 0.2, 0.5, 0.9, 1.1, 1.5],
         "search": {"audit": 8}}
    t.update(tune_kw)
    return parse_config({"name": "t", "model": MODEL, "tune": t})


@pytest.fixture(scope="module")
def result():
    return run_tune(_cfg(), jobs=1)


def test_robust_set_and_candidates_against_brute_force(result):
    """Brute force: a 9 x 9 grid over (delta_A, delta_B) with the exact stable set, the
    delay margin and the tracking measure at every point and candidate."""
    problem, nu, _ = build_tune_task(_cfg())
    grid = problem.box.grid(9)
    sets = [problem.intervals(u) for u in grid]
    for c in result.candidates:
        stable_everywhere = all(bool(in_intervals(c.s, iv)) for iv in sets)
        assert c.robust_stable == stable_everywhere
        if not c.robust_stable:
            assert c.delay_margin == 0.0 and c.tracking == np.inf
            continue
        tds = [problem.delay_margin(u, c.s) for u in grid]
        trs = [problem.tracking(u, c.s) for u in grid]
        # the search's worst is attained and at least as bad as every brute-force point
        assert c.delay_margin <= min(tds) * (1 + 1e-9)
        assert c.tracking >= max(trs) * (1 - 1e-9)
        assert c.delay_margin == pytest.approx(min(tds), rel=1e-6)   # worst at a corner here
    # the robust end is the Fig. 5 corner's exact boundary
    (b,) = result.boundaries
    assert b.nu == pytest.approx(1.1767434, abs=1e-7) and b.side == "upper"
    assert b.worst_delta == {"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05,
                             "delta_D": 0.0}


def test_worst_delay_margin_uses_the_reported_delta(result):
    """The worst-case t_d is the exact margin (core.delay) of the plant at its worst delta."""
    cfg = _cfg()
    problem, _, _ = build_tune_task(cfg)
    for c in result.candidates:
        if c.robust_stable:
            dm = delay_margin_ocm(problem.design, perturb(problem.plant_base, **c.delay_delta),
                                  c.nu, c.nu)
            assert dm.tau == pytest.approx(c.delay_margin, rel=1e-12)
            assert tracking_h2(problem.design, perturb(problem.plant_base, **c.tracking_delta),
                               c.s) == pytest.approx(c.tracking, rel=1e-12)


def test_best_is_robust_on_the_front_and_keeps_its_distance(result):
    b = result.best
    assert b is not None and b.refined
    # tune.boundary_factor 1.25: nu and 1.25 nu are robustly stable
    assert b.nu * 1.25 <= result.boundaries[0].nu * (1 + 1e-9)
    assert b.delay_margin >= max(c.delay_margin for c in result.candidates
                                 if c.robust_stable and c.nu * 1.25 <= 1.1767434)
    assert b.worst_abscissa < 0
    s = tune_summary(result)
    rec = [p for p in s["pareto"] if p["recommended"]]
    assert len(rec) == 1 and rec[0]["nu"] == b.nu
    # on the front: no robust candidate has both a larger t_d and a smaller tracking
    for c in result.candidates:
        if c.robust_stable:
            assert not (c.delay_margin > b.delay_margin and c.tracking < b.tracking)


def test_requirement_met_and_not_met():
    ok = run_tune(_cfg(require={"delay_margin": 0.05}), jobs=1)
    assert ok.requirement.satisfied and ok.best.delay_margin >= 0.05
    bad = run_tune(_cfg(require={"delay_margin": 5.0}), jobs=1)
    q = bad.requirement
    assert not q.satisfied and q.n_satisfying == 0
    assert "no candidate nu meets worst-case t_d >= 5 s" in q.message
    assert "largest worst-case t_d over the robust set" in q.message
    assert bad.best is not None                        # the best for the objective, reported


def test_empty_robust_set_is_reported():
    r = run_tune(_cfg(perturbations={"delta_A": [0.0, 0.3], "delta_C": -0.05}), jobs=1)
    assert r.robust_nu.shape == (0, 2) and r.best is None and r.pareto == []
    s = tune_summary(r)
    assert s["best"] is None and s["verification"] is None
    assert "no candidate nu is stable for every plant" in s["requirement"]["message"]


def test_fixed_nu_y_line():
    """nu_x candidates with nu_y = 2: the boundary is 1/nu_x + 1/2 = s_b of the Fig. 5 corner."""
    r = run_tune(_cfg(nu_y=2.0, nu=[0.3, 1.0, 3.0]), jobs=1)
    cl = asymptotic_closed_loop(build_tune_task(_cfg())[0].design,
                                perturb(build_tune_task(_cfg())[0].plant_base,
                                        delta_A=0.05, delta_B=-0.05, delta_C=-0.05))
    s_b = stable_s_intervals(cl.F_0, cl.U, cl.Vt).boundaries[0]
    assert r.mode == "fixed_nu_y"
    assert r.boundaries[0].nu == pytest.approx(1.0 / (s_b - 0.5), rel=1e-12)


@pytest.mark.slow
def test_verification_simulates_the_recommendation(tmp_path):
    run = tune(config=_cfg(check={"gamma_x": 1.0e4, "gamma_y": 1.0e4, "x0": [10.0, -1.0],
                                  "t_final": 5.0}),
               out_dir=tmp_path, jobs=1, plot=True)
    v = run.result.verification
    assert v.nu == run.result.best.nu and v.worst_delta == run.result.best.worst_delta
    assert v.predicted_stable and v.measured_stable and v.verdict == "agrees"
    # finite Gamma approaches the Gamma -> inf prediction: growth near max Re lambda
    assert v.growth_rate < 0 and v.predicted_abscissa < 0
    with h5py.File(run.h5_path) as f:
        assert f["verification_agrees"][()] == 1 and f["has_verification"][()] == 1
        assert f["worst_delay_margin"].attrs["units"] == "s"
        assert f["nu"].attrs["long_name"] == "nu"
        assert json.loads(f.attrs["summary_json"])["best"]["nu"] == run.summary["best"]["nu"]
        assert "tune:" in f.attrs["config_yaml"]
    assert run.png_paths[0].is_file()


def test_hdf5_opens_in_xarray(tmp_path, result):
    xr = pytest.importorskip("xarray")
    from ocmsweep.io.tune import write_tune
    path = write_tune(result, tmp_path / "t.h5", summary=tune_summary(result))
    ds = xr.open_dataset(path, engine="h5netcdf")
    assert ds["worst_delay_margin"].dims == ("nu",)
    assert ds["delay_worst_delta"].dims == ("nu", "perturbation")
    np.testing.assert_array_equal(ds["nu"].values, result.nu)
    ds.close()


def test_config_errors_are_one_line():
    for tune_kw, key in [({"perturbations": {"delta_Q": [0, 1]}}, "tune.perturbations"),
                         ({"perturbations": {"delta_A": [0.1, 0.0]}}, "tune.perturbations"),
                         ({"nu": [0.0, 1.0]}, "tune.nu"),
                         ({"check": {"nu": 1.0}}, "tune.check"),
                         ({"require": {"delay_margin": -1}}, "tune.require.delay_margin")]:
        with pytest.raises(ConfigError) as exc:
            _cfg(**tune_kw)
        assert exc.value.key == key, (tune_kw, exc.value)
    with pytest.raises(ConfigError, match="tune.search.grid: .* exceeds resources.max_model_eval"):
        tune(config=_cfg(search={"grid": 1001}), write=False)
    with pytest.raises(ConfigError, match="no 'tune' section"):
        tune(config=parse_config({"name": "t", "model": MODEL}), write=False)


def test_cli_json_shape_and_exit_codes(tmp_path):
    cfg = {"name": "tiny", "model": MODEL,
           "tune": {"perturbations": BOX, "nu": [0.2, 0.9], "search": {"audit": 4},
                    "require": {"delay_margin": 0.05}}}
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(cfg))
    res = runner.invoke(app, ["tune", str(path), "--out", str(tmp_path), "--json", "--jobs",
                              "1", "--no-plot", "--no-progress"])
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout)
    for key in ("name", "robust_nu_stable", "boundaries", "best", "pareto", "verification"):
        assert key in s
    assert s["robust_nu_stable"][0][0] == 0.0
    assert set(s["best"]) >= {"nu", "delay_margin", "worst_delta", "tracking"}
    assert s["files"] == [str(tmp_path / "tiny_tune.h5")]
    # an unmet requirement: output written, one error line, exit 1
    cfg["tune"]["require"] = {"delay_margin": 5.0}
    path.write_text(yaml.safe_dump(cfg))
    res = runner.invoke(app, ["tune", str(path), "--out", str(tmp_path), "--jobs", "1",
                              "--no-plot", "--no-progress"])
    assert res.exit_code == 1
    assert res.stderr.startswith("error: tune.require: no candidate nu meets")
    assert "recommendation" in res.stdout
    # bad input: exit 2, one line, nothing written
    cfg["tune"]["perturbations"] = {"delta_A": [0.1, 0.0]}
    path.write_text(yaml.safe_dump(cfg))
    out2 = tmp_path / "none"
    res = runner.invoke(app, ["tune", str(path), "--out", str(out2)])
    assert res.exit_code == 2 and res.stderr.count("\n") == 1
    assert res.stderr.startswith("error: tune.perturbations:")
    assert not out2.exists()


def test_api_matches_the_cli_workflow():
    import ocmsweep as ocm
    t = ocm.tune((MODEL["A"], MODEL["B"], MODEL["C"]), perturbations=BOX,
                 nu=[0.05, 0.2, 0.5, 0.9, 1.1, 1.5], search={"audit": 8}, name="t")
    w = tune(config=_cfg(), jobs=1, write=False, plot=False)
    assert t.summary() == w.summary
    with pytest.raises(TypeError):
        ocm.tune(_cfg(), perturbations=BOX)


@pytest.mark.slow
def test_shipped_config_as_a_subprocess(tmp_path):
    res = subprocess.run([sys.executable, "-m", "ocmsweep", "tune",
                          str(CONFIGS / "two_state_tune.yaml"), "--out", str(tmp_path),
                          "--json", "--no-progress"], capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr
    s = json.loads(res.stdout)
    assert s["boundaries"][0]["nu"] == pytest.approx(1.1767434, abs=1e-7)
    assert s["requirement"]["satisfied"] and s["best"]["delay_margin"] >= 0.05
    assert s["verification"]["verdict"] == "agrees"
    assert (tmp_path / "two_state_tune_tune.png").is_file()
    cfg = load_config(CONFIGS / "two_state_tune.yaml")
    assert cfg.tune.require.delay_margin == 0.05
