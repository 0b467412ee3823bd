"""``ocmsweep flutter`` and ``ocmsweep model export``; model sources in configs."""

import json

import h5py
import numpy as np
import pytest
import scipy.io
import yaml
from conftest import CONFIGS
from typer.testing import CliRunner

from ocmsweep.cli import app
from ocmsweep.config.spec import parse_config
from ocmsweep.sweeps.flutter import run_flutter
from ocmsweep.models.ase.aircraft import flutter_mach

runner = CliRunner()


def test_goland_flutter_json(tmp_path):
    res = runner.invoke(app, ["flutter", str(CONFIGS / "goland.yaml"), "--out", str(tmp_path), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    # Strip-theory literature: 135-141 m/s, 69-71 rad/s at sea level (docs/ase_model.md
    # Sec. 5); Goland & Luke (1948): 137.2 m/s, 70.7 rad/s; a 3 % band about the latter.
    assert out["flutter_speed"] == pytest.approx(137.2, rel=0.03)
    assert out["flutter_omega"] == pytest.approx(70.7, rel=0.03)
    # Divergence: closed form pi^2 GJ / (4 L^2 c e a0) = 252.7 m/s (docs/ase_model.md).
    assert out["divergence_speed"] == pytest.approx(252.7, rel=0.01)
    assert (tmp_path / "goland_flutter.png").exists()


@pytest.fixture(scope="module")
def small_map():
    cfg = parse_config({"name": "m", "model": {"builtin": "gtm_like", "parameters": {"mach": 0.78}},
                        "flutter": {"altitude_ft": [15000, 25000, 30000], "mach": {"linear": [0.6, 0.92], "num": 9},
                                    "n_modes": [10, 20]}})
    return run_flutter(cfg, jobs=2)


def test_map_boundary_is_exact_and_consistent(small_map):
    r = small_map
    j = list(r.altitude.values).index(25000)
    fm = r.flutter_mach[0, j]
    assert 0.78 <= fm <= 0.80                       # the gtm_like design point (docs/ase_model.md)
    # Independent: the aircraft module's own root-finder on a finer Mach grid.
    ref = flutter_mach(25000, 0.8, mach_range=(0.6, 0.92), n_mach=33, n_modes=10)
    assert fm == pytest.approx(ref.mach, abs=1e-7)
    # The grid map agrees: stable below the boundary, flutter above (every altitude, 10 modes).
    for k in range(r.altitude.values.size):
        below = r.mach.values < r.flutter_mach[0, k]
        np.testing.assert_array_equal(r.growth[0, :, k] < 0, below)
    # The 10-mode model keeps the 20-mode boundary (Fig. 11's point) to 0.5 %.
    np.testing.assert_allclose(r.flutter_mach[0], r.flutter_mach[1], rtol=5e-3)


def test_flutter_cli_writes_hdf5(tmp_path):
    cfg = tmp_path / "f.yaml"
    cfg.write_text(yaml.safe_dump({"name": "f", "model": {"builtin": "gtm_like", "parameters": {"mach": 0.78}},
                                   "flutter": {"altitude_ft": [20000, 25000], "mach": {"linear": [0.7, 0.85], "num": 6}}}))
    res = runner.invoke(app, ["flutter", str(cfg), "--out", str(tmp_path), "--json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)["boundary"]
    assert [r["altitude_ft"] for r in rows] == [20000.0, 25000.0] and rows[1]["n_modes"] == 10
    with h5py.File(tmp_path / "f_flutter.h5") as f:
        assert f["growth_rate"].shape == (1, 6, 2)
        assert [f["growth_rate"].dims[i][0].name for i in range(3)] == ["/n_modes", "/mach", "/altitude_ft"]
    import xarray as xr
    with xr.open_dataset(tmp_path / "f_flutter.h5", engine="h5netcdf") as ds:
        assert ds["flutter_mach"].dims == ("n_modes", "altitude_ft")
        assert float(ds["flutter_mach"].sel(altitude_ft=25000).item()) == pytest.approx(rows[1]["flutter_mach"])


def _npz_model(tmp_path):
    A = np.array([[1.0, 2.0], [1.0, 0.5]])
    np.savez(tmp_path / "eq29.npz", Ac=A, Bc=[[1.0], [0.0]], Cc=[[0.0, 1.0]], states=np.array(["x1", "x2"]))


def test_region_from_a_model_file_relative_to_the_config(tmp_path):
    """Eq. (29) from an .npz next to the config gives the inline config's exact boundary."""
    _npz_model(tmp_path)
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({
        "name": "fromfile",
        "model": {"file": "eq29.npz", "variables": {"A": "Ac", "B": "Bc", "C": "Cc"},
                  "names": {"state_names": "states"}, "groups": {"states": {"first": ["x1"]}}},
        "plant": {"perturbation": {"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05}},
        "sweep": {"nu_x": [1.0], "nu_y": [1.0]}}))
    res = runner.invoke(app, ["region", str(cfg), "--out", str(tmp_path / "o"), "--json", "--no-plot"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["scenarios"][0]["nu_critical"][0] == pytest.approx(1.1767434, rel=1e-6)


BAD_MODELS = {
    "missing_file": ({"file": "nope.npz"}, "model.file: file not found"),
    "missing_variable": ({"file": "eq29.npz", "variables": {"A": "Q"}}, "model.file: variable 'Q'"),
    "inconsistent_sizes": ({"file": "bad.npz"}, "model.file"),
    "unknown_state_in_partition": ({"file": "eq29.npz", "variables": {"A": "Ac", "B": "Bc", "C": "Cc"},
                                    "names": {"state_names": "states"},
                                    "groups": {"states": {"rigid": ["alpha"]}}}, "model.groups.states.rigid"),
    "trim_outside_family": ({"file": "fam.npz", "trim_variables": ["mach"], "trim": {"mach": 0.9}},
                            "model.trim"),
    "interpolate_without_basis": ({"file": "fam.npz", "trim_variables": ["mach"], "trim": {"mach": 0.75},
                                   "interpolate": True}, "model.interpolate"),
    "negative_stiffness": ({"builtin": "wing", "parameters": {"speed": 100, "density": 1.2, "wing": {
        "span": 6, "chord": 1.8, "ea_fraction": 0.33, "cg_fraction": 0.43, "EI": -1.0, "GJ": 1e6,
        "mass": 35, "I_alpha": 8}}}, "model.parameters.wing.EI"),
    "supersonic": ({"builtin": "gtm_like", "parameters": {"mach": 1.1}}, "model.parameters.mach"),
}


@pytest.mark.parametrize("case", sorted(BAD_MODELS))
def test_bad_model_input_exits_2(tmp_path, case):
    _npz_model(tmp_path)
    np.savez(tmp_path / "bad.npz", A=np.eye(2), B=np.ones((3, 1)), C=np.ones((1, 2)))
    np.savez(tmp_path / "fam.npz", A=np.stack([-np.eye(2)] * 2), B=np.ones((2, 2, 1)), C=np.ones((2, 1, 2)),
             mach=[0.7, 0.8])
    spec, expect = BAD_MODELS[case]
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({"name": "bad", "model": spec}))
    res = runner.invoke(app, ["region", str(cfg), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    assert res.stderr.startswith(f"error: {expect}"), res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o" / "bad.h5").exists()


def test_model_export_mat(tmp_path):
    res = runner.invoke(app, ["model", "export", str(CONFIGS / "two_state.yaml"), "--format", "mat",
                              "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    mat = scipy.io.loadmat(tmp_path / "two_state_models.mat")
    A = np.array([[1, 2], [1, 0.5]])
    np.testing.assert_allclose(mat["model_A"], A)
    np.testing.assert_allclose(mat["plant_A"], 1.05 * A)          # delta_A = 0.05 (Fig. 5)
    np.testing.assert_allclose(mat["plant_B"], 0.95 * np.array([[1], [0]]))
    res = runner.invoke(app, ["model", "export", str(CONFIGS / "two_state.yaml"), "--format", "xls"])
    assert res.exit_code == 2 and res.stderr.startswith("error: --format:")


def test_flutter_map_chunking_does_not_change_results(tmp_path):
    cfg = tmp_path / "f.yaml"
    cfg.write_text(yaml.safe_dump({"name": "f", "model": {"builtin": "gtm_like", "parameters": {"mach": 0.78}},
                                   "flutter": {"altitude_ft": [10000, 20000, 30000],
                                               "mach": {"linear": [0.6, 0.9], "num": 5}}}))
    a = runner.invoke(app, ["flutter", str(cfg), "--out", str(tmp_path / "a"), "--json", "--jobs", "1"])
    b = runner.invoke(app, ["flutter", str(cfg), "--out", str(tmp_path / "b"), "--json", "--chunk-size", "1"])
    assert a.exit_code == b.exit_code == 0
    ja, jb = json.loads(a.stdout), json.loads(b.stdout)
    assert [p.replace("/a/", "/b/") for p in ja.pop("files")] == jb.pop("files")
    assert ja == jb
    with h5py.File(tmp_path / "a" / "f_flutter.h5") as fa, h5py.File(tmp_path / "b" / "f_flutter.h5") as fb:
        np.testing.assert_array_equal(fa["growth_rate"][()], fb["growth_rate"][()])


def test_family_as_a_list_of_files_controller_and_plant_at_different_trims(tmp_path):
    """Controller at one trim point, plant at another (Section V.A's pattern), from files."""
    A = np.array([[1.0, 2.0], [1.0, 0.5]])
    for tag, f in (("078", 1.00), ("080", 1.05)):
        np.savez(tmp_path / f"m{tag}.npz", A=f * A, B=[[1.0], [0.0]], C=[[0.0, 1.0]])
    fam = [{"file": "m078.npz", "trim": {"mach": 0.78}}, {"file": "m080.npz", "trim": {"mach": 0.80}}]
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({
        "name": "fam", "model": {"family": fam, "trim": {"mach": 0.78}},
        "plant": {"family": fam, "trim": {"mach": 0.80}, "perturbation": {"delta_B": -0.05, "delta_C": -0.05}},
        "sweep": {"nu_x": [1.0], "nu_y": [1.0]}}))
    res = runner.invoke(app, ["region", str(cfg), "--out", str(tmp_path / "o"), "--json", "--no-plot"])
    assert res.exit_code == 0, res.output
    # Plant A = 1.05 A_c with delta_B = delta_C = -0.05 is exactly the Fig. 6(b) case.
    assert json.loads(res.stdout)["scenarios"][0]["nu_critical"][0] == pytest.approx(1.1767434, rel=1e-6)


def test_tapered_stations_equal_uniform_when_constant(tmp_path):
    """A 'tapered' wing given by stations with constant properties is the Goland wing."""
    goland = {"span": 6.096, "chord": 1.8288, "ea_fraction": 0.33, "cg_fraction": 0.43,
              "EI": 9.77e6, "GJ": 0.99e6, "mass": 35.71, "I_alpha": 8.64}
    stations = {"stations": {"y": [0.0, 3.048, 6.096], "EI": 9.77e6, "GJ": 0.99e6, "mass": 35.71,
                             "I_alpha": 8.64, "x_cg": (0.43 - 0.33) * 1.8288},
                "chord": 1.8288, "ea_fraction": 0.33}
    out = []
    for wing in (goland, stations):
        cfg = parse_config({"name": "w", "model": {"builtin": "wing", "parameters": {
            "wing": wing, "speed": 100, "density": 1.225, "n_modes": 6}},
            "flutter": {"density": 1.225, "speed": {"linear": [100, 160], "num": 13}}})
        out.append(run_flutter(cfg).flutter_speed)
    assert out[0] == pytest.approx(out[1], rel=1e-9)
    assert out[0] == pytest.approx(137.2, rel=0.03)      # Goland & Luke (1948)
