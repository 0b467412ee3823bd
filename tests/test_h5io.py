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
        assert names == ["rho", "nu_x", "nu_y"]
        for axis in names:
            assert f[axis].attrs["units"] and f[axis].attrs["long_name"]
        cfg = yaml.safe_load(f.attrs["config_yaml"])
        assert cfg["name"] == "two_state_ltr" and cfg["sweep"]["rho"][0] is None
        assert f.attrs["version_numpy"] == np.__version__
        assert np.isinf(f["rho"][0])


def test_opens_in_xarray(ltr_file):
    path, result = ltr_file
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert ds["stable"].dims == ("rho", "nu_x", "nu_y")
        np.testing.assert_array_equal(ds["stable"].values, result.stable.astype(np.int8))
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
