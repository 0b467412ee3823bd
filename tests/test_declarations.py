"""One result model (io/declarations.py): the HDF5 file, ``to_xarray()``, the JSON summary and
the table columns of every result type come from one declaration and agree; ``ocm.open``
gives back the same study; missing/unbounded values are flags, not NaN/inf alone."""

from __future__ import annotations

import json

import control as ct
import h5py
import numpy as np
import pytest
import scipy.io
from conftest import CONFIGS
from typer.testing import CliRunner

import ocmsweep as ocm
from ocmsweep.cli import app
from ocmsweep.config.spec import ResolvedAxis
from ocmsweep.errors import ConfigError
from ocmsweep.io.declarations import LABELS, REGION_COLUMNS
from ocmsweep.io.results_file import read_result
from ocmsweep.sweeps.flutter import AircraftFlutterResult

xr = pytest.importorskip("xarray")

# Eq. (29) with the Fig. 5 / 6(b) perturbation: the exact diagonal boundary is nu = 1.17674
# (the paper prints 1.175; checked against the eigenvalue map in test_api.py).
A, B, C = [[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]]
PERT = dict(delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
NU_CRIT = 1.17674338
TUNE_BOX = {"delta_A": [0.0, 0.05], "delta_B": [-0.05, 0.0], "delta_C": -0.05}


@pytest.fixture(scope="module")
def model():
    return ct.ss(A, B, C, 0)


def _region(model):
    """Two extra axes (delta_B, and rho with its "no LTR" entry) and the Lyapunov bounds."""
    return ocm.region(model, perturbation=PERT, nu_x=np.logspace(-3, 3, 13),
                      sweep={"delta_B": [-0.05, 0.0], "rho": [None, 1e-2]})


def _region_1d(model):
    """Without K_y adaptation: s = 1/nu_x (Eq. 50), no nu_y axis."""
    return ocm.region(model, perturbation=PERT, nu_x=np.logspace(-3, 3, 13), adapt_y=False)


def _delay(model):
    return ocm.delay_margin(model, plant=ocm.perturb(model, **PERT), nu=[0.1, 0.5, 2.0])


def _delay_grid(model):
    """The full (nu_x, nu_y) grid (delay.grid: full) over a delta_B axis."""
    cfg = ocm.parse_config({"name": "dg", "model": {"A": A, "B": B, "C": C},
                            "plant": {"perturbation": PERT}, "delay": {"grid": "full"},
                            "sweep": {"nu_x": [0.1, 0.5, 2.0], "nu_y": [0.2, 1.0],
                                      "delta_B": [-0.05, 0.0]}})
    return ocm.delay_margin(cfg)


def _delay_no_ky(model):
    """Explicit points without K_y adaptation (nu_y not adapted: JSON null)."""
    return ocm.delay_margin(model, plant=ocm.perturb(model, **PERT), nu=[0.1, 0.5],
                            adapt_y=False)


def _simulation(model):
    return ocm.simulate(model, plant=ocm.perturb(model, **PERT), nu=0.1, gamma=1e4, t_final=1.0,
                        x0=[10.0, -1.0], record_every=5)


def _wing(model):
    return ocm.flutter(ocm.models.wing(preset="goland"), density=1.225,
                       speed=np.linspace(50, 300, 26))


def _aircraft(model):
    """A hand-made map (flutter at Mach 0.6 at the low altitude, none at the high one)."""
    mach = np.array([0.5, 0.6, 0.7])
    alt = np.array([5000.0, 35000.0])
    growth = np.array([[[-1.0, -2.0], [0.5, -1.5], [1.0, -1.0]]])       # (n_modes, mach, alt)
    r = AircraftFlutterResult("map", "name: map", ResolvedAxis("mach", mach, "1", "Mach number"),
                              ResolvedAxis("altitude_ft", alt, "ft", "pressure altitude"),
                              ResolvedAxis("n_modes", np.array([4.0]), "1", "elastic modes"),
                              0.8, growth, np.array([[0.55, np.nan]]), np.array([[40.0, np.nan]]))
    return ocm.FlutterStudy(config=None, result=r)


def _lyapunov(model):
    """Eqs. (8)-(14) over the LTR axis of configs/two_state_ltr.yaml."""
    return ocm.lyapunov(CONFIGS / "two_state_ltr.yaml")


def _transient(model):
    """A (tau, Gamma scale, nu) grid of Eq. (29) runs; MRAC and nu = 1.5 > 1.17674 grow."""
    cfg = ocm.parse_config({"name": "tr", "model": {"A": A, "B": B, "C": C},
                            "plant": {"perturbation": PERT},
                            "transient": {"run": {"gamma_x": 1e4, "gamma_y": 1e4,
                                                  "x0": [10.0, -1.0], "t_final": 1.0},
                                          "nu": [0.0, 0.1, 1.5], "gamma_scale": [1.0],
                                          "tau": [0.0]}})
    return ocm.transient(cfg)


def _suppression_result(k=7):
    """A synthetic flutter-suppression result (the structure of ``flutter-suppression
    --simulate`` with a reading, a map and every flag set somewhere): the declaration is
    checked here, the physics of the real runs in test_suppression_runs.py."""
    from ocmsweep.core.convergence import Convergence
    from ocmsweep.suppression.result import (SuppressionAnalysis, SuppressionResult,
                                             SuppressionRuns)
    from ocmsweep.suppression.runs import CaseResult, TransientMap
    from ocmsweep.suppression.servo import AdaptiveRun

    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 0.06, k)

    def run(scale):
        u = scale * rng.standard_normal((k, 5))
        return AdaptiveRun(t=t.copy(), gamma=rng.standard_normal(k), gamma_c=np.zeros(k),
                           gamma_ref=rng.standard_normal(k), accel=rng.standard_normal((k, 2)),
                           u_cmd=u, u_applied=np.clip(u, -0.03, 0.03),
                           K_x_norm=np.abs(rng.standard_normal(k)),
                           K_x=rng.standard_normal((4, 6)), state_norm=np.ones(k),
                           z=np.zeros((k, 0)), dt=1e-3, stats={"method": "fixed", "n_steps": 60},
                           u_cmd_abs_max=np.abs(u).max(0))

    def conv(dt, mrc, ok):
        names = ("diverged", "accel_rms", "max_flap_command_deg", "saturated_fraction",
                 "elastic_pole_re", "gain_drift")
        return Convergence(dt, 2 * dt, mrc, {n: mrc / (i + 1) for i, n in enumerate(names)}, ok)

    a = CaseResult("tracking_only", run(0.0), True, 4.5, 0.0, 0.0, complex(0.185, 39.9), None,
                   0.18, dt=2.3e-4, convergence=conv(2.3e-4, 2e-7, True))
    b = CaseResult("nominal_flutter", run(0.01), False, 0.0057, 3.95, 0.013,
                   complex(-2.2, 160.5), None, -0.1, dt=2.2e-4,
                   convergence=conv(2.2e-4, 0.02, False))
    c = CaseResult("adaptive", run(0.1), False, 0.0041, 11.7, 0.175, complex(-2.28, 160.7),
                   0.0016, -0.05, dt=6e-5, convergence=None)
    lost = CaseResult("adaptive", None, True, np.inf, np.inf, np.nan, complex(np.nan, np.nan),
                      None, np.inf, dt=5e-5)
    tmap = TransientMap(gamma_scale=np.array([0.1, 1.0]), nu_x=np.array([35.0, 350.0]),
                        accel_rms=np.array([[0.005, np.nan], [np.inf, 0.0041]]),
                        diverged=np.array([[False, False], [True, False]]),
                        reference_rms=0.0057,
                        converged=np.array([[True, False], [False, True]]))
    runs = SuppressionRuns(flutter_mach=0.7901, unstable_pair=complex(0.184, 39.7),
                           cases=(a, b, c), window=15.0,
                           readings=(("gamma_deg", lost, None),
                                     ("modal_si", None, "needs 86,000,000 steps")),
                           transient_map=tmap)
    analysis = SuppressionAnalysis(
        nu_x=np.array([1.0, 10.0, 100.0]), spectral_abscissa=np.array([22.5, -0.28, -0.26]),
        elastic_poles_tracking_only=np.array([0.185 + 39.9j, -0.5 + 80.0j]),
        elastic_poles_nominal_flutter_control=np.array([-2.2 + 160.5j, -3.7 + 43.6j,
                                                        -4.0 + 90.0j]),
        nominal_abscissa=-0.26, reference_abscissa=-0.32,
        nu_x_stable=np.array([[5.73, np.inf]]), nu_x_boundaries=np.array([5.73]))
    return SuppressionResult("gtm_synthetic", "name: gtm_synthetic", analysis, runs)


def _suppression(model):
    return ocm.SuppressionStudy(config=None, result=_suppression_result())


def _suppression_analysis(model):
    """Without the runs (``flutter-suppression`` without ``--simulate``)."""
    from dataclasses import replace
    return ocm.SuppressionStudy(config=None, result=replace(_suppression_result(), runs=None))


def _tune(model):
    """The Fig. 5 corner box (robust end: the exact boundary 1.17674), a requirement and a
    check in time at the recommendation."""
    return ocm.tune(model, perturbations=TUNE_BOX, nu=[0.05, 0.2, 0.9, 1.5],
                    require={"delay_margin": 0.05}, search={"audit": 4},
                    check={"gamma_x": 1e4, "gamma_y": 1e4, "x0": [10.0, -1.0], "t_final": 1.0})


def _tune_empty(model):
    """A fixed nu_y and a box no candidate survives: no recommendation, no check."""
    return ocm.tune(model, perturbations={"delta_A": [0.0, 0.3], "delta_C": -0.05},
                    nu=[0.3, 1.0], nu_y=2.0, search={"audit": 4})


def _verify(model):
    """Every section of a verify result: nu comparisons (critical nu 1.17674) and a delay
    margin at nu = 0.1, both with the step check; the boundary search; a skipped point
    (nu = 1.5 is unstable without delay).  2 s runs: short of asymptotic, so some
    comparisons fail (the verdict flags must carry that too)."""
    cfg = ocm.parse_config({"name": "vf", "model": {"A": A, "B": B, "C": C},
                            "plant": {"perturbation": PERT},
                            "verify": {"run": {"gamma_x": 1e4, "gamma_y": 1e4,
                                               "x0": [10.0, -1.0], "t_final": 2.0,
                                               "record_every": 5},
                                       "tau_at_nu": [0.1, 1.5],
                                       "search": {"max_factor": 1.5, "points": 2,
                                                  "rounds": 1}}})
    return ocm.verify(cfg)


STUDIES = {"verify": _verify, "tune": _tune, "tune_empty": _tune_empty, "suppression": _suppression,
           "suppression_analysis": _suppression_analysis,
           "delay_grid": _delay_grid, "delay_no_ky": _delay_no_ky, "transient": _transient, "region": _region, "region_1d": _region_1d, "delay": _delay, "lyapunov": _lyapunov,
           "simulation": _simulation, "wing": _wing, "aircraft": _aircraft}


@pytest.fixture(scope="module", params=sorted(STUDIES))
def saved(request, model, tmp_path_factory):
    study = STUDIES[request.param](model)
    path = study.save(tmp_path_factory.mktemp(request.param) / f"{request.param}.h5")
    return request.param, study, path


def _group(study):
    return f"cases/{study.run.name}" if isinstance(study, ocm.SimulationStudy) else None


def _kind(dtype):
    return "U" if dtype.kind in "USO" else dtype.kind


def test_file_and_to_xarray_agree_on_every_variable(saved):
    """Names, dims, units, long_names, descriptions, flags, dtypes and values."""
    _, study, path = saved
    mem = study.to_xarray()
    with xr.open_dataset(path, engine="h5netcdf", group=_group(study)) as disk:
        assert set(disk.variables) == set(mem.variables)
        assert set(disk.coords) == set(mem.coords)
        for name in mem.variables:
            a, b = mem[name], disk[name]
            assert a.dims == b.dims, name
            assert _kind(a.dtype) == _kind(b.dtype) and (a.dtype == b.dtype or
                                                          _kind(a.dtype) == "U"), name
            for key in ("units", "long_name", "description", "flag_meanings", "count_variable"):
                assert a.attrs.get(key) == b.attrs.get(key), (name, key)
            if "flag_values" in a.attrs:
                assert np.array_equal(a.attrs["flag_values"], b.attrs["flag_values"]), name
            if _kind(a.dtype) == "U":
                assert a.values.tolist() == b.values.tolist(), name
            else:
                np.testing.assert_array_equal(a.values, b.values, err_msg=name)
        keys = ("name", "kind") + ("config_yaml",) * (_group(study) is None)
        for key in keys:
            assert mem.attrs[key] == disk.attrs[key]
        assert set(mem.attrs) <= set(disk.attrs)


def test_summary_is_the_stored_summary(saved):
    _, study, path = saved
    with h5py.File(path) as f:
        assert json.loads(f.attrs["summary_json"]) == json.loads(json.dumps(study.summary()))


def test_open_gives_back_the_same_study(saved):
    _, study, path = saved
    back = ocm.open(path)
    assert type(back) is type(study)
    assert repr(back) == repr(study)
    assert back.summary() == study.summary()
    assert back.to_xarray().identical(study.to_xarray())
    if study.config is not None:
        assert back.config.model_dump() == study.config.model_dump()


def test_repr_is_short_and_html_is_a_table(saved):
    _, study, _ = saved
    text = repr(study)
    assert len(text.splitlines()) <= 15 and len(text) < 2500
    assert type(study).__name__ in text.splitlines()[0]
    assert "<table>" in study._repr_html_()


def test_to_mat_holds_the_declared_variables(saved, tmp_path):
    _, study, _ = saved
    mat = scipy.io.loadmat(study.to_mat(tmp_path / "s.mat"))
    ds = study.to_xarray()
    name = next(v for v in ds.data_vars if ds[v].dtype.kind == "f")
    prefix = "" if _group(study) is None else _group(study).replace("/", "_") + "_"
    np.testing.assert_array_equal(np.squeeze(mat[prefix + name]), np.squeeze(ds[name].values))


def test_region_table_columns_are_declared_variables_with_the_files_values(model, tmp_path):
    """Every CLI/CSV column of region is a declared variable: same name, the declared label,
    and per scenario the value the file holds (``model_difference_norm``: Fig. 7's x axis)."""
    from ocmsweep.workflows.region import region_tables
    study = _region(model)
    (table,) = region_tables(study.summary())
    declared = table.columns[-len(REGION_COLUMNS):]          # after the scenario axes
    assert [c.csv for c in declared] == list(REGION_COLUMNS)
    assert all(c.header == LABELS[c.csv] for c in declared)
    ds = study.to_xarray()
    flat = {n: ds[n].values.reshape(-1) for n in ("model_difference_norm", "observer_gain_norm",
                                                 "max_stable_nu", "baseline_stable")}
    for i, row in enumerate(table.rows):
        cells = dict(zip([c.csv for c in table.columns], row))
        for n in flat:
            assert cells[n] == pytest.approx(flat[n][i], rel=0, abs=0)
    assert ds["model_difference_norm"].attrs["long_name"] == "||G_p - G_c||_sigma-2"


def test_region_csv_has_model_difference_norm(tmp_path):
    res = CliRunner().invoke(app, ["region", str(CONFIGS / "two_state.yaml"), "--out",
                                   str(tmp_path), "--no-plot", "--format", "csv", "--jobs", "1"])
    assert res.exit_code == 0, res.output
    header, row = res.stdout.strip().splitlines()
    cells = dict(zip(header.split(","), next(iter(__import__("csv").reader([row])))))
    with h5py.File(tmp_path / "two_state.h5") as f:
        assert float(cells["model_difference_norm"]) == float(f["model_difference_norm"][()])
        assert cells["max_stable_nu_status"] == "bounded"
        assert float(cells["max_stable_nu"]) == pytest.approx(NU_CRIT, abs=1e-7)


def test_max_stable_nu_flags_instead_of_nan_and_inf(model):
    """Fig. 9's trend: every point is finite and plottable; the status says which are bounds.

    Independent check: where the status is ``unbounded`` the grid map (eigenvalues of A_cl∞ at
    each point, not the exact intervals) is stable at the largest diagonal nu; where it is
    ``bounded`` the value is the exact boundary 1.17674 of this system.
    """
    ds = _region(model).to_xarray()
    v, st = ds["max_stable_nu"], ds["max_stable_nu_status"]
    assert np.all(np.isfinite(v.values))
    meanings = str(st.attrs["flag_meanings"]).split()
    assert meanings == ["bounded", "unbounded", "none"]
    top = ds["spectral_abscissa"].isel(nu_x=-1, nu_y=-1)
    unbounded = st.values == meanings.index("unbounded")
    assert np.all(top.values[unbounded] < 0)
    assert np.all(v.values[unbounded] == ds["nu_x"].values.max())
    # no LTR at the Fig. 5 perturbation: bounded at the exact critical nu
    assert st.sel(delta_B=-0.05, rho=np.inf).item() == meanings.index("bounded")
    assert v.sel(delta_B=-0.05, rho=np.inf).item() == pytest.approx(NU_CRIT, abs=1e-7)


def test_no_ltr_rho_is_selectable(model):
    ds = _region(model).to_xarray()
    assert ds["ltr"].dtype == bool and ds["ltr"].dims == ("rho",)
    no_ltr = ds.where(~ds["ltr"], drop=True)
    assert no_ltr.sizes["rho"] == 1 and np.isinf(no_ltr["rho"].item())
    assert ds["max_stable_nu"].sel(rho=np.inf).dims == ("delta_B",)


def test_delay_grid_puts_nu_x_last_and_keeps_the_values(model):
    d = _delay_grid(model)
    ds = d.to_xarray()
    assert ds["delay_margin"].dims == ("delta_B", "nu_y", "nu_x")
    np.testing.assert_array_equal(ds["delay_margin"].values,
                                  np.swapaxes(d.delay_margin, -1, -2))


def test_maps_put_nu_x_on_the_plot_x_axis(model):
    """xarray's 2-D plot uses the last dim as x: nu_x is last."""
    ds = _region(model).to_xarray()
    assert ds["stable"].dims[-2:] == ("nu_y", "nu_x")
    r = _region(model).result
    # the stored map is the transpose of the sweep's (…, nu_x, nu_y) array
    np.testing.assert_array_equal(ds["stable"].values, np.swapaxes(r.stable, -1, -2))


def test_every_simulation_file_opens_at_the_root(model, tmp_path):
    s = _simulation(model)
    with xr.open_dataset(s.save(tmp_path / "s.h5"), engine="h5netcdf") as root:
        assert root["case"].values.tolist() == [s.run.name]
        assert root["growth_rate"].item() == s.growth_rate
        assert root["diverged"].dtype == bool and root["diverged"].item() == s.diverged


def test_open_refuses_foreign_and_damaged_files(model, tmp_path):
    text = tmp_path / "a.h5"
    text.write_text("hello")
    with pytest.raises(ConfigError, match="not an HDF5 file") as exc:
        ocm.open(text)
    assert exc.value.key == "path"
    with h5py.File(tmp_path / "foreign.h5", "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(ConfigError, match="no 'kind' attribute"):
        ocm.open(tmp_path / "foreign.h5")
    good = _delay(model).save(tmp_path / "d.h5")
    with pytest.raises(ConfigError, match="more than 2"):
        read_result(good, max_elements=2)           # sizes bounded before reading
    with h5py.File(good, "a") as f:
        del f["omega"]
    with pytest.raises(ConfigError, match="damaged"):
        ocm.open(good)
    with pytest.raises(ConfigError, match="no such file"):
        ocm.open(tmp_path / "missing.h5")


def test_open_reads_a_cli_file_with_several_cases(tmp_path):
    from ocmsweep.workflows.simulate import simulate_cases
    run = simulate_cases(config=CONFIGS / "scalar_sim.yaml", out_dir=tmp_path, plot=False)
    study = ocm.open(run.h5_path)
    assert isinstance(study, ocm.SimulationCases)
    assert study.summary() == json.loads(json.dumps(run.summary))
    first = study[study.names[0]]
    np.testing.assert_array_equal(first.y, run.results[0].y[0])


def test_verify_study_is_the_cli_summary(tmp_path):
    """ocm.verify gives the summary ocmsweep verify prints and writes (same JSON file), and
    the HDF5 file the CLI writes opens as the same study."""
    cfg = CONFIGS / "scalar_sim.yaml"
    v = ocm.verify(cfg)
    res = CliRunner().invoke(app, ["verify", str(cfg), "--out", str(tmp_path), "--json",
                                   "--no-progress", "--jobs", "1"])
    cli = json.loads(res.stdout)
    files = cli.pop("files")
    assert [p.rsplit("/", 1)[-1] for p in files] == ["scalar_sim_verify.json",
                                                    "scalar_sim_verify.h5"]
    assert v.summary() == cli
    assert json.loads(v.to_json(tmp_path / "api").read_text()) == cli
    assert len(repr(v).splitlines()) <= 15 and "VerifyStudy" in repr(v)
    assert v.n_failed == cli["n_failed"] == 0
    back = ocm.open(tmp_path / "scalar_sim_verify.h5")
    assert back.summary() == cli and back.to_xarray().identical(v.to_xarray())


def test_verify_variables_are_the_summary_and_the_table(model):
    """Per comparison, the declared variables hold what the summary says (flags decoded by
    their meanings), and the table's columns are declared variables with their labels."""
    from ocmsweep.workflows.simulate import verify_tables
    study = _verify(model)
    ds, s = study.to_xarray(), study.summary()

    def meaning(var, i):
        return str(ds[var].attrs["flag_meanings"]).split()[
            list(ds[var].attrs["flag_values"]).index(ds[var].values[i])]

    for i, c in enumerate(s["cases"]):
        assert meaning("parameter", i) == c["parameter"] and meaning("verdict", i) == c["verdict"]
        for k in ("value", "boundary", "growth_rate", "dt", "final_gain_norm"):
            if c[k] is None:                      # JSON null: not finite in the variable
                assert not np.isfinite(ds[k].values[i]), k
            else:
                assert ds[k].values[i] == c[k], k
        assert bool(ds["measured_stable"].values[i]) == c["measured_stable"]
        cv = c["convergence"]
        assert ds["dt_check"].values[i] == cv["dt_check"]
        assert meaning("convergence_status", i) == ("converged" if cv["converged"] else
                                                    "not_converged")
        mrc = np.inf if cv["max_relative_change"] is None else cv["max_relative_change"]
        assert ds["max_relative_change"].values[i] == ds["step_changes"].values[i].max() == mrc
    for j, b in enumerate(s["boundaries"]):
        assert ds["predicted"].values[j] == b["predicted"]
        assert bool(ds["first_unstable_found"].values[j]) == (b["ratio_upper"] is not None)
        cv = b["convergence"]
        assert ds["boundary_dt_check"].values[j] == cv["dt_check"]
        assert meaning("boundary_convergence_status", j) == ("converged" if cv["converged"]
                                                             else "not_converged")
    assert [meaning("skipped_status", k) for k in range(ds.sizes["skipped"])] == \
        [k["status"] for k in s["skipped"]] == ["unstable_at_zero"]
    tables, _ = verify_tables(s)
    for table in tables:
        for col in table.columns:
            if col.csv != "convergence":
                assert col.csv in ds and col.header == LABELS[col.csv]


def test_signal_names_from_python_control_reach_the_file_and_xarray(tmp_path):
    """Names given in ``ct.ss(..., inputs=, outputs=, states=)`` label the channels of a
    simulation (auxiliary coordinates), in ``to_xarray()``, in the saved file as xarray opens
    it, and after ``ocm.open``; unnamed models get python-control's ``x[i]``/``u[i]``/``y[i]``."""
    g = ct.ss(A, B, C, 0, inputs=["aileron"], outputs=["roll"], states=["p", "phi"])
    r = ocm.simulate(g, nu=0.5, t_final=1.0, x0=[1.0, 0.0])
    ds = r.to_xarray()
    assert ds.input_name.values.tolist() == ["aileron"]
    assert ds.output_name.values.tolist() == ["roll"]
    assert ds.model_state_name.values.tolist() == ["p", "phi"]
    assert ds.plant_state_name.values.tolist() == ["p", "phi"]
    path = r.save(tmp_path / "named.h5")
    with h5py.File(path) as f:
        group = "cases/" + next(iter(f["cases"]))
    with xr.open_dataset(path, group=group) as back:
        u = back.u.swap_dims(input_channel="input_name").sel(input_name="aileron")
        np.testing.assert_array_equal(u.values, ds.u.isel(input_channel=0).values)
    assert ocm.open(path).to_xarray().identical(ds)
    plain = ocm.simulate(ct.ss(A, B, C, 0), nu=0.5, t_final=1.0, x0=[1.0, 0.0]).to_xarray()
    assert plain.input_name.values.tolist() == ["u[0]"]
    assert plain.model_state_name.values.tolist() == ["x[0]", "x[1]"]


# ---- the summary, the tables and the file hold the same values ------------------------------

def _summary_rows(name, study, ds):
    """(rows, row dims, selection) of a study's JSON summary (see io/declarations.py)."""
    from ocmsweep.io import declarations as dc
    s = study.summary()
    if name.startswith("region"):
        return s["scenarios"], s["axes"], dc.REGION_SUMMARY
    if name.startswith("delay"):
        nu = ["nu_x", "nu_y"] if {"nu_x", "nu_y"} <= set(ds.dims) else ["nu"]
        return s["points"], s["axes"] + nu, dc.DELAY_SUMMARY
    if name == "aircraft":
        return s["boundary"], ["n_modes", "altitude_ft"], dc.AIRCRAFT_SUMMARY
    if name == "wing":
        return [s], [], dc.WING_SUMMARY
    if name == "simulation":
        rows = [{**c, **(c["convergence"] or {"dt_check": None, "max_relative_change": None,
                                               "converged": None})} for c in s["cases"]]
        return rows, ["case"], dc.SIMULATION_SUMMARY
    return s["points"], ["tau", "gamma_scale", "nu"], dc.TRANSIENT_SUMMARY


def _same(da, value):
    """A JSON value against the xarray values it summarises (decoded independently: flags
    by flag_meanings, null where the value is not finite, ragged lists cut at the count)."""
    if "flag_meanings" in da.attrs and da.dtype.kind == "i":
        meanings = dict(zip(np.asarray(da.attrs["flag_values"]).tolist(),
                            str(da.attrs["flag_meanings"]).split()))
        m = meanings[int(da.item())]
        return value == ({"not_checked": None, "not_converged": False,
                          "converged": True}[m] if m in ("not_checked", "not_converged",
                                                          "converged") else m)
    if da.dtype == bool:
        return value is bool(da.item())
    if da.dtype.kind == "U":
        return value == str(da.item())
    if da.dtype.kind == "i":
        return value == int(da.item()) and type(value) is int
    x = np.asarray(da.values, dtype=float)
    got = np.array(value, dtype=float)                 # None -> NaN
    if got.shape != x.shape:
        return False
    none = np.isnan(got)
    return bool(np.all(~np.isfinite(x[none])) and np.array_equal(got[~none], x[~none]))


def test_summary_rows_are_the_declared_values(saved):
    """Every value of the JSON summary is the value of the declared variable of that name in
    the file, read with xarray (row i: C order over the row dims), ragged lists exactly the
    valid entries (interval_valid/boundary_valid)."""
    name, study, path = saved
    if name == "lyapunov":
        pytest.skip("the lyapunov summary has its own form (docs/json/lyapunov.schema.json)")
    if name.startswith("suppression"):
        pytest.skip("read off io/suppression.py's declaration: "
                    "test_suppression_flags_and_values_of_the_declaration")
    if name.startswith("tune"):
        pytest.skip("read off io/declarations_tune.py: "
                    "test_tune_table_columns_are_declared_variables_with_the_files_values")
    if name == "verify":
        pytest.skip("test_verify_variables_are_the_summary_and_the_table")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        ds = ds.load()
    rows, dims, keys = _summary_rows(name, study, ds)
    sizes = [ds.sizes[d] for d in dims]
    assert len(rows) == int(np.prod(sizes))
    checked = 0
    for i, row in enumerate(rows):
        at = dict(zip(dims, np.unravel_index(i, sizes))) if dims else {}
        for key in keys:
            if key == "params":
                for ax, v in row["params"].items():
                    assert _same(ds[ax].isel({ax: at[ax]}), v), (name, i, ax)
                continue
            k, var = (key, key) if isinstance(key, str) else key
            da = ds[var].isel({d: j for d, j in at.items() if d in ds[var].dims})
            count = da.attrs.get("count_variable")
            if count is not None:
                mask = ("interval_valid" if "interval" in da.dims else "boundary_valid")
                valid = ds[mask].isel({d: j for d, j in at.items() if d in ds[mask].dims})
                n = int(ds[count].isel({d: j for d, j in at.items()}).item())
                assert int(valid.sum()) == n
                da = da.where(valid, drop=True) if n else da.isel({da.dims[0]: slice(0, 0)})
            assert _same(da, row[k]), (name, i, k, row[k], da.values)
            checked += 1
    assert checked >= len(rows) * (len(keys) - 1)


def _tables(name, study):
    from ocmsweep.workflows.delay_margin import delay_tables
    from ocmsweep.workflows.flutter import flutter_tables
    from ocmsweep.workflows.region import region_tables
    from ocmsweep.workflows.simulate import simulate_tables, transient_tables
    s = study.summary()
    if name.startswith("region"):
        return region_tables(s)[0], s["axes"]
    if name.startswith("delay"):
        return delay_tables(s)[0][0], s["axes"]
    if name in ("wing", "aircraft"):
        return flutter_tables(s)[0], []
    if name == "simulation":
        return simulate_tables(s)[0], []
    return transient_tables(s)[0][0], []


def test_every_table_column_is_a_declared_variable(saved):
    """CLI table and CSV columns: a declared variable (or a scenario axis) of the file by its
    name, headed by its declared label, with its units in brackets when it has any."""
    name, study, path = saved
    if name == "lyapunov":
        pytest.skip("the lyapunov table has its own form")
    if name.startswith("suppression"):
        pytest.skip("test_suppression_tables_are_the_declared_variables")
    if name.startswith("tune"):
        pytest.skip("test_tune_table_columns_are_declared_variables_with_the_files_values")
    if name == "verify":
        pytest.skip("test_verify_variables_are_the_summary_and_the_table")
    table, axes = _tables(name, study)
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        for c in table.columns:
            assert c.csv in ds.variables, (name, c.csv)
            if c.csv in axes:
                continue
            assert c.header == LABELS[c.csv], (name, c.csv)
            units = ds[c.csv].attrs["units"]
            if units != "1":
                assert "[" in c.header, (name, c.csv, units)


def test_ragged_variables_declare_their_count_and_mask(model, tmp_path):
    """nu_critical has 1 boundary at delta_B = -0.05 without LTR (nu = 1.17674, Eq. 29) and
    none with LTR rho = 1e-2 (stable for every nu; see test_max_stable_nu_...): a ragged
    list.  The file says which entries are valid without a NaN convention."""
    path = _region(model).save(tmp_path / "r.h5")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        n = ds["n_boundaries"]
        assert len(np.unique(n.values)) > 1                      # ragged here
        for v in ("nu_critical", "s_boundaries", "boundary_nu_y"):
            assert ds[v].attrs["count_variable"] == "n_boundaries"
            assert "boundary_valid" in ds[v].coords
        for v in ("nu_diagonal_stable", "s_stable"):
            assert ds[v].attrs["count_variable"] == "n_intervals"
            assert "interval_valid" in ds[v].coords
        valid = ds["nu_critical"].where(ds["boundary_valid"])
        assert int(ds["boundary_valid"].sum()) == int(n.sum())
        assert np.all(np.isfinite(ds["nu_critical"].values[ds["boundary_valid"].values]))
        assert np.all(np.isnan(ds["nu_critical"].values[~ds["boundary_valid"].values]))
        nc = valid.sel(delta_B=-0.05, rho=np.inf).dropna("boundary")
        assert nc.values.tolist() == pytest.approx([NU_CRIT], abs=1e-7)


def test_region_signal_names_from_python_control_round_trip(tmp_path):
    """Names given in ``ct.ss`` label the gains of a region file (model_state_name,
    output_name, input_name over L and K_lqr), in ``to_xarray()``, as xarray opens the file
    and after ``ocm.open``; unnamed models get python-control's defaults."""
    g = ct.ss(A, B, C, 0, inputs=["aileron"], outputs=["roll"], states=["p", "phi"])
    r = ocm.region(g, nu_x=[0.1, 1.0])
    ds = r.to_xarray()
    assert ds.input_name.values.tolist() == ["aileron"]
    assert ds.output_name.values.tolist() == ["roll"]
    assert ds.model_state_name.values.tolist() == ["p", "phi"]
    path = r.save(tmp_path / "named.h5")
    with xr.open_dataset(path, engine="h5netcdf") as back:
        k = back.K_lqr.swap_dims(model_state="model_state_name").sel(model_state_name="phi")
        np.testing.assert_array_equal(k.values, ds.K_lqr.isel(model_state=1).values)
        assert "output_name" in back.L.coords
    opened = ocm.open(path)
    assert opened.to_xarray().identical(ds)
    assert opened.result.signal_names == r.result.signal_names
    plain = ocm.region(ct.ss(A, B, C, 0), nu_x=[0.1, 1.0]).to_xarray()
    assert plain.input_name.values.tolist() == ["u[0]"]

def test_suppression_flags_and_values_of_the_declaration():
    """What each flag says matches the result it was declared from (synthetic result with
    every case: a run without history, a reading not run, an unchecked run, map cells
    diverged and not run)."""
    study = _suppression(None)
    ds = study.to_xarray()
    assert ds.run.values.tolist() == ["tracking_only", "nominal_flutter", "adaptive",
                                      "adaptive:gamma_deg", "adaptive:modal_si"]
    assert ds.case.values.tolist()[-2:] == ["adaptive", "adaptive"]
    assert ds.run_done.values.tolist() == [True, True, True, True, False]
    assert ds.has_history.values.tolist() == [True, True, True, False, False]
    assert ds.checked.values.tolist() == [True, True, False, False, False]
    assert ds.converged.values.tolist() == [True, False, False, False, False]
    assert ds.skip_reason.sel(run="adaptive:modal_si").item() == "needs 86,000,000 steps"
    assert np.isnan(ds.accel.sel(run="adaptive:gamma_deg")).all()
    c = study.cases["adaptive"]
    np.testing.assert_array_equal(ds.u_applied.sel(run="adaptive").values, c.run.u_applied)
    assert ds.gain_drift.sel(run="adaptive").item() == c.gain_drift
    assert np.isnan(ds.gain_drift.sel(run="tracking_only").item())
    assert ds.map_status.values.tolist() == [[0, 2], [1, 0]]
    assert str(ds.map_status.attrs["flag_meanings"]) == "bounded diverged not_run"
    assert ds.nu_x_stable.values.tolist() == [[5.73, np.inf]]
    assert ds.n_elastic_poles.values.tolist() == [2, 3]
    assert ds.stable.values.tolist() == [False, True, True]
    # the summary (the CLI's JSON) reads the same numbers
    s = study.summary()
    assert [x["name"] for x in s["runs"]["cases"]] == ["tracking_only", "nominal_flutter",
                                                       "adaptive"]
    assert s["runs"]["cases"][2]["convergence"] is None
    assert s["runs"]["cases"][1]["convergence"]["converged"] is False
    assert s["runs"]["readings"][0]["accel_rms_last_15s"] is None          # inf -> null
    assert s["runs"]["readings"][1] == {"reading": "modal_si", "name": "adaptive",
                                        "skipped": "needs 86,000,000 steps"}
    tm = s["runs"]["transient_map"]
    assert tm["not_run"] == [[False, True], [False, False]]
    assert tm["accel_rms"] == [[0.005, None], [None, 0.0041]]
    # best converged cell: 0.0041 at (1.0, 350.0), ratio to (b)'s 0.0057
    assert tm["best"] == {"gamma_scale": 1.0, "nu_x": 350.0,
                          "rms_ratio_to_nominal": pytest.approx(0.0041 / 0.0057, rel=1e-15)}
    assert s["nu_x_stable"] == [[5.73, None]]
    assert len(s["elastic_poles_tracking_only"]) == 2


def test_suppression_tables_are_the_declared_variables():
    """The runs table (CLI, repr) has the declared labels and, per run, the file's numbers."""
    from ocmsweep.io.suppression import RUN_COLUMNS, SUPPRESSION_LABELS
    from ocmsweep.workflows.suppression import suppression_run_tables
    study = _suppression(None)
    table = suppression_run_tables(study.summary()["runs"])[0]
    assert [c.header for c in table.columns] == [SUPPRESSION_LABELS[k] for k in RUN_COLUMNS]
    ds = study.to_xarray()
    for row in table.rows[:3]:
        name = row[0]
        assert float(row[2]) == pytest.approx(ds.accel_rms.sel(run=name).item(), rel=1e-3)
    lines = repr(study).splitlines()
    assert lines[0].startswith("SuppressionStudy 'gtm_synthetic'") and "(5.73, ∞)" in lines[0]
    assert [r.split()[0] for r in lines[2:5]] == ds.run.values.tolist()[:3]
    assert "gamma_deg" in lines[5] and "not run: needs 86,000,000 steps" in lines[6]


def test_suppression_plots_are_the_figures_of_figs_12_to_14():
    from matplotlib.figure import Figure
    from ocmsweep.plots.suppression import figure_kinds
    study = _suppression(None)
    assert figure_kinds(study.result) == ["fig12_tracking_only", "fig13_nominal_flutter",
                                          "fig14_adaptive", "accel_last_window",
                                          "transient_map", "spectral_abscissa"]
    assert isinstance(study.plot(), Figure)
    assert len(study.plot("fig14").axes) == 5 and len(study.plot("fig12").axes) == 4
    assert isinstance(_suppression_analysis(None).plot(), Figure)
    with pytest.raises(ValueError, match="simulate=True"):
        _suppression_analysis(None).plot("fig14")


def test_suppression_runs_on_their_own_sample_times(tmp_path):
    """Runs whose sample times differ (a t_final that is not a whole number of sample
    intervals ends each run at its own last step) keep their own times: ``time`` over
    (run, sample), NaN past ``n_samples``; the round trip gives each run its times back."""
    from dataclasses import replace
    res = _suppression_result()
    c = res.runs.cases[2]
    t = np.append(c.run.t, c.run.t[-1] + 0.004)               # one more sample, other end
    longer = replace(c.run, t=t, **{k: np.concatenate([getattr(c.run, k),
                                                         getattr(c.run, k)[-1:]])
                                    for k in ("gamma", "gamma_c", "gamma_ref", "accel", "u_cmd",
                                              "u_applied", "K_x_norm", "state_norm")})
    res = replace(res, runs=replace(res.runs, cases=res.runs.cases[:2]
                                    + (replace(c, run=longer),)))
    study = ocm.SuppressionStudy(config=None, result=res)
    ds = study.to_xarray()
    assert ds.time.dims == ("run", "sample") and ds.accel.dims == ("run", "sample", "sensor")
    assert ds.n_samples.values.tolist() == [7, 7, 8, 0, 0]
    assert np.isnan(ds.time.sel(run="tracking_only").values[7])
    back = ocm.open(study.save(tmp_path / "s.h5"))
    assert back.to_xarray().identical(ds) and repr(back) == repr(study)
    np.testing.assert_array_equal(back.cases["adaptive"].run.t, t)
    np.testing.assert_array_equal(back.cases["tracking_only"].run.t, c.run.t)

def test_tune_table_columns_are_declared_variables_with_the_files_values(model, tmp_path):
    """The candidate table (CLI, CSV, repr) has the declared columns, labels and the file's
    values; the recommendation table and the summary's best are the file's scalars."""
    from ocmsweep.io.declarations_tune import TUNE_COLUMNS, TUNE_LABELS
    from ocmsweep.workflows.tune import tune_tables
    study = _tune(model)
    tables, _ = tune_tables(study.result)
    cand = tables[1]
    assert [c.csv for c in cand.columns] == list(TUNE_COLUMNS)
    assert [c.header for c in cand.columns] == [TUNE_LABELS[n] for n in TUNE_COLUMNS]
    with xr.open_dataset(study.save(tmp_path / "t.h5"), engine="h5netcdf") as disk:
        for j, name in enumerate(TUNE_COLUMNS):
            np.testing.assert_array_equal([row[j] for row in cand.rows], disk[name].values,
                                          err_msg=name)
        best = study.summary()["best"]
        assert best["nu"] == disk["best_nu"].item() == study.best.nu
        assert best["delay_margin"] == disk["best_delay_margin"].item()
        assert disk["has_best"].item() and disk["has_verification"].item()


def test_tune_flags_instead_of_sentinels(model):
    """``worst_delay_margin_status`` says which candidates have no robust t_d; independent
    check: each of those is unstable (max Re λ(A_cl∞) ≥ 0, Eq. 18) at the Fig. 5 corner of
    the box, the plant that sets the robust end 1.17674, and each finite one is stable there."""
    from ocmsweep.core.ocm import asymptotic_closed_loop
    from ocmsweep.sweeps.tune import build_tune_task
    study = _tune(model)
    ds = study.to_xarray()
    meanings = str(ds["worst_delay_margin_status"].attrs["flag_meanings"]).split()
    assert meanings == ["finite", "not_robustly_stable", "delay_independent"]
    status = ds["worst_delay_margin_status"].values
    assert np.array_equal(status == 1, ~ds["robust_stable"].values)
    assert np.all(np.isfinite(ds["worst_delay_margin"].values[status == 0]))
    # worst_tracking is masked by robust_stable: finite exactly where robustly stable
    assert np.array_equal(np.isfinite(ds["worst_tracking"].values), ds["robust_stable"].values)
    problem, _, _ = build_tune_task(study.config)
    cl = asymptotic_closed_loop(problem.design,
                                ocm.perturb(problem.plant_base, **PERT))
    for nu, st in zip(ds["nu"].values, status):
        s = 2.0 / nu                                    # s = 1/nu_x + 1/nu_y on the diagonal
        alpha = np.linalg.eigvals(cl.F_0 - s * cl.U @ cl.Vt).real.max()   # A_ref is Hurwitz
        assert (alpha >= 0) == (st == 1) == (nu > NU_CRIT), nu
    assert ds["boundary_nu"].item() == pytest.approx(NU_CRIT, abs=1e-7)
    assert ds["boundary_stage_found"].values.all()
    empty = _tune_empty(model).to_xarray()
    assert not empty["has_best"].item() and not empty["robust_stable"].values.any()
    assert empty.sizes["boundary"] == 0 and empty["n_robust_nu"].item() == 0
    assert empty.attrs["nu_y"] == 2.0 and "requirement_delay_margin" not in empty.attrs


def test_open_reads_the_cli_tune_file(tmp_path):
    """``ocmsweep tune`` writes NAME_tune.h5; ``ocm.open`` gives the study whose summary is
    the CLI's JSON."""
    import yaml
    cfg = {"name": "tiny", "model": {"A": A, "B": B, "C": C},
           "tune": {"perturbations": TUNE_BOX, "nu": [0.2, 0.9], "search": {"audit": 4}}}
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(cfg))
    res = CliRunner().invoke(app, ["tune", str(path), "--out", str(tmp_path), "--json",
                                   "--jobs", "1", "--no-plot", "--no-progress"])
    assert res.exit_code == 0, res.output
    cli = json.loads(res.stdout)
    cli.pop("files")
    study = ocm.open(tmp_path / "tiny_tune.h5")
    assert isinstance(study, ocm.TuneStudy) and study.summary() == cli
    assert study.config.tune.nu == [0.2, 0.9]
    # a damaged or edited tune file is one line, not a traceback
    for edit in (lambda f: f.__delitem__("worst_tracking"),
                 lambda f: f.attrs.__setitem__("mode", "bogus"),
                 lambda f: f["delay_source"].__setitem__(0, 99)):
        bad = tmp_path / "bad.h5"
        bad.write_bytes((tmp_path / "tiny_tune.h5").read_bytes())
        with h5py.File(bad, "a") as f:
            edit(f)
        with pytest.raises(ConfigError, match="damaged or not a complete tune result"):
            ocm.open(bad)
    # the opened study draws the figure of the computed one (same lines, same data)
    fresh = ocm.tune(study.config)
    assert sum(len(a.lines) for a in study.plot().axes) >= 3
    for a, b in zip(study.plot().axes, fresh.plot().axes):
        assert [np.asarray(ln.get_ydata()).tolist() for ln in a.lines] == \
            [np.asarray(ln.get_ydata()).tolist() for ln in b.lines]
