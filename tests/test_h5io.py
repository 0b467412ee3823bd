"""HDF5 layout: dimension scales, attributes, xarray compatibility, atomic writes."""

import h5py
import numpy as np
import pytest
import xarray as xr
import yaml
from conftest import CONFIGS

from ocmsweep.config.spec import load_config
from ocmsweep.io.hdf5 import atomic_path, write_region
from ocmsweep.sweeps.region import run_region


@pytest.fixture(scope="module")
def ltr_file(tmp_path_factory):
    cfg = load_config(CONFIGS / "two_state_ltr.yaml")
    result = run_region(cfg, jobs=1)
    path = write_region(result, tmp_path_factory.mktemp("h5") / "ltr.h5")
    return path, result


def test_dimension_scales_and_attributes(ltr_file):
    path, result = ltr_file
    with h5py.File(path) as f:
        ds = f["spectral_abscissa"]
        assert ds.shape == (5, 121, 121)
        names = [ds.dims[i][0].name.lstrip("/") for i in range(3)]
        assert names == ["rho", "nu_y", "nu_x"]          # nu_x last: xarray's plot x axis
        for axis in names:
            assert f[axis].attrs["units"] and f[axis].attrs["long_name"]
        cfg = yaml.safe_load(f.attrs["config_yaml"])
        assert cfg["name"] == "two_state_ltr" and cfg["sweep"]["rho"][0] is None
        assert f.attrs["version_numpy"] == np.__version__
        assert np.isinf(f["rho"][0])


def test_opens_in_xarray(ltr_file):
    path, result = ltr_file
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert ds["stable"].dims == ("rho", "nu_y", "nu_x")
        assert ds["stable"].dtype == bool                 # int8 + dtype="bool" in the file
        np.testing.assert_array_equal(ds["stable"].values, result.stable.swapaxes(-1, -2))
        np.testing.assert_allclose(ds["nu_x"].values, result.nu_x.values)
        assert ds["s_stable"].dims == ("rho", "interval", "bound")
        # The exact intervals stored in the file agree with the stored grid mask.
        sel = ds["nu_diagonal_stable"].sel(rho=0.01).values
        assert np.nanmax(sel) == pytest.approx(result.scenarios[3].nu_critical[0])
        assert ds.attrs["name"] == "two_state_ltr"


def test_atomic_path_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "x.h5"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"partial")
            raise RuntimeError("interrupted")
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["x.h5"]


# ---- attribute conventions: xarray labels, numeric flags, integer axes ----------

SMALL_SIM = """
name: t
model: {A: [[1, 2], [1, 0.5]], B: [[1], [0]], C: [[0, 1]]}
plant: {perturbation: {delta_A: 0.05, delta_B: -0.05, delta_C: -0.05}}
sweep:
  nu_x: {log: [1.0e-3, 1.0e3], num: 7}
  nu_y: {log: [1.0e-3, 1.0e3], num: 7}
simulation:
  defaults: {gamma_x: 1.0e4, gamma_y: 1.0e4, x0: [10.0, -1.0], t_final: 0.5, record_every: 5}
  cases:
    - {name: ocm, nu: 0.1}
transient:
  run: {gamma_x: 1.0e4, gamma_y: 1.0e4, x0: [10.0, -1.0], t_final: 0.5}
  nu: [0.0, 0.5]
  gamma_scale: [1.0]
  tau: [0.0]
"""


def _short_labels(ds):
    """Every variable's long_name is a short label (xarray prints "<long_name> [<units>]")."""
    for name, v in list(ds.data_vars.items()) + list(ds.coords.items()):
        ln = v.attrs.get("long_name")
        assert ln, name
        assert len(ln) <= 32 and "(" not in ln and ":" not in ln, (name, ln)


def test_region_file_attributes(ltr_file):
    path, result = ltr_file
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        _short_labels(ds)
        assert list(ds["bound"].values) == ["lower", "upper"]
        fv = ds["stable"].attrs["flag_values"]
        assert np.asarray(fv).dtype.kind == "i" and list(fv) == [0, 1]
        assert ds["stable"].attrs["flag_meanings"] == "unstable stable"
        assert "Eq. 18" in ds["spectral_abscissa"].attrs["description"]
        assert ds["interval"].dtype.kind == "i"
        # the upper bound of the stable diagonal interval, selected by label
        up = ds["nu_diagonal_stable"].sel(rho=0.01, bound="upper").values
        assert np.nanmax(up) == pytest.approx(result.scenarios[3].nu_critical[0])
        # the design is stored: ||L||_2 from the stored L equals the stored norm
        L = ds["L"].values
        np.testing.assert_allclose(np.linalg.norm(L, 2, axis=(-2, -1)),
                                   ds["observer_gain_norm"].values, rtol=1e-12)
        assert ds["L"].dims == ("rho", "model_state", "output_channel")
        assert ds["model_state"].dtype.kind == "i"


def test_delay_file_attributes(tmp_path):
    from ocmsweep.io.hdf5 import write_delay
    from ocmsweep.sweeps.delay import STATUS_CODES, run_delay

    cfg = load_config(CONFIGS / "scalar.yaml")
    res = run_delay(cfg, nu=[0.5, 1.0], jobs=1)
    path = write_delay(res, tmp_path / "d.h5")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        _short_labels(ds)
        fv = ds["status"].attrs["flag_values"]
        assert np.asarray(fv).dtype.kind == "i"
        meanings = ds["status"].attrs["flag_meanings"].split()
        assert dict(zip(meanings, [int(x) for x in fv])) == STATUS_CODES
        # t_d at nu = 1: 0.141325 s (docs/delay_margins.md, Eq. 27 with its sign corrected)
        assert float(ds["delay_margin"].values[-1]) == pytest.approx(0.141325, abs=1e-6)


def test_flutter_file_integer_modes(tmp_path):
    from ocmsweep.config.spec import ResolvedAxis
    from ocmsweep.io.hdf5 import write_flutter
    from ocmsweep.sweeps.flutter import AircraftFlutterResult

    M = np.linspace(0.6, 0.9, 4)
    h = np.array([1e4, 2e4])
    growth = np.stack([np.add.outer(M - 0.8, 0 * h), np.add.outer(M - 0.79, 0 * h)])
    res = AircraftFlutterResult(
        name="synthetic", config_yaml="name: synthetic\n",
        mach=ResolvedAxis("mach", M, "1", "flight Mach number"),
        altitude=ResolvedAxis("altitude_ft", h, "ft", "pressure altitude (ISA)"),
        n_modes=ResolvedAxis("n_modes", np.array([10.0, 20.0]), "1", "elastic modes kept"),
        fuel_fraction=0.8, growth=growth, flutter_mach=np.array([[0.8, 0.8], [0.79, 0.79]]),
        omega=np.full((2, 2), 39.7))
    path = write_flutter(res, tmp_path / "f.h5")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        _short_labels(ds)
        assert ds["n_modes"].dtype.kind == "i" and list(ds["n_modes"].values) == [10, 20]
        assert "NaN" in ds["flutter_mach"].attrs["description"]
        assert list(ds["stable"].attrs["flag_values"]) == [0, 1]
        assert float(ds["flutter_mach"].sel(n_modes=20, altitude_ft=1e4)) == 0.79


def test_simulation_and_transient_files(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    from ocmsweep.workflows.simulate import simulate_cases, transient

    cfg = tmp_path / "t.yaml"
    cfg.write_text(SMALL_SIM)
    run = simulate_cases(config=cfg, out_dir=tmp_path, plot=False)
    with xr.open_dataset(run.h5_path, engine="h5netcdf", group="cases/ocm") as ds:
        _short_labels(ds)
        for axis in ("input_channel", "output_channel", "model_state", "plant_state"):
            assert ds[axis].dtype.kind == "i", axis
        assert ds["K_x"].dims == ("time", "input_channel", "model_state")
        assert "Eq. 6" in ds["K_x"].attrs["description"]
    tr = transient(config=cfg, out_dir=tmp_path, jobs=1, plot=False)
    with xr.open_dataset(tr.h5_path, engine="h5netcdf") as ds:
        _short_labels(ds)
        assert ds["peak_abs_u"].attrs["long_name"] == "peak |u|"
        assert ds["diverged"].dtype == bool        # int8 + dtype="bool" in the file
        assert list(ds["diverged"].attrs["flag_values"]) == [0, 1]


def test_write_variable_checks_dims_before_writing(tmp_path):
    """A dims/ndim mismatch leaves no dataset behind (the check comes first)."""
    import h5py
    from ocmsweep.io.hdf5 import write_scale, write_variable
    with h5py.File(tmp_path / "a.h5", "w") as f:
        write_scale(f, "x", [1.0, 2.0], "1", "x")
        with pytest.raises(AssertionError):
            write_variable(f, "y", [[1.0, 2.0]], ["x"], "1", "y")
        assert "y" not in f


def test_write_simulation_refuses_unpaired_runs(tmp_path):
    """Runs and results of different lengths are an error, and no file is written (they
    were once paired with zip, silently dropping the extra entries)."""
    from ocmsweep.io.simulation import write_simulation
    with pytest.raises(ValueError, match="2 runs but 1 results"):
        write_simulation("x", "", [object(), object()], [object()], tmp_path / "a.h5")
    assert not (tmp_path / "a.h5").exists()
