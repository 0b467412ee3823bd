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


STUDIES = {"verify": _verify, "delay_grid": _delay_grid, "delay_no_ky": _delay_no_ky, "transient": _transient, "region": _region, "region_1d": _region_1d, "delay": _delay, "lyapunov": _lyapunov,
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
            for key in ("units", "long_name", "description", "flag_meanings"):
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
