"""The public Python API (ocmsweep/__init__.py, ocmsweep/api/): the docs/api.md quick start,
one code path with the CLI (identical arrays and HDF5), models in every form, errors with
YAML key paths, typed results (to_xarray, plot, save)."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import control as ct
import h5py
import numpy as np
import pytest
import yaml

import ocmsweep as ocm
from ocmsweep.config import load_config
from ocmsweep.errors import ConfigError
from ocmsweep.sweeps.region import run_region
from ocmsweep.workflows.flutter import flutter as flutter_workflow
from ocmsweep.workflows.region import region as region_workflow
from ocmsweep.workflows.simulate import simulate_cases

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"

# Eq. (29) and its Fig. 5 / 6(b) perturbation (paper Section III.B).
A, B, C = [[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]]
PERT = dict(delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
# Paper: neutral at nu_x = nu_y = 1.175 (Fig. 5, 6b); exact value 1.17674 (configs/two_state.yaml,
# checked against the eigenvalue map in test_nu_critical_matches_spectral_abscissa_map).
NU_CRIT = 1.17674338

# The quick-start block of docs/api.md (there with measured outputs in the comments); it must
# run from a fresh interpreter.
QUICK_START_BLOCK = '''\
import numpy as np, control as ct, ocmsweep as ocm
m = ct.ss([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]], 0)   # also: ocm.LinearModel, or (A, B, C[, D])
p = ocm.perturb(m, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
r = ocm.region(m, plant=p, nu_x=np.logspace(-3, 3, 201))  # defaults as the YAML schema: Q = R = I, no LTR, nu_y = nu_x
r.nu_critical            # array([1.1767434...])
r.nu_diagonal_stable     # [(0.0, 1.1767434...)]  (lower bound 0.0, upper inf where unbounded)
ds = r.to_xarray()       # xarray.Dataset: stable, spectral_abscissa over (nu_x, nu_y), attrs with the design
fig = r.plot()           # a matplotlib Figure (Fig. 6 style); nothing written
r.save("out.h5")         # the same HDF5 the CLI writes
d = ocm.delay_margin(m, plant=p, nu=[0.5, 1.0])   # d.delay_margin, d.omega (arrays), d.to_xarray(), d.plot()
s = ocm.simulate(m, plant=p, nu=1.5, gamma=1e4, t_final=30.0, x0=[10.0, -1.0])  # s.growth_rate, s.to_xarray(), s.plot()
w = ocm.models.wing(preset="goland")               # or span=, chord=, ea_fraction=, cg_fraction=, EI=, GJ=, mass=, I_alpha=
f = ocm.flutter(w, density=1.225, speed=np.linspace(50, 300, 60))   # f.flutter_speed, f.flutter_omega, f.divergence_speed
cfg = ocm.load_config("configs/two_state.yaml")    # every command also takes a config
r2 = ocm.region(cfg)
'''

CHECKS = '''
import matplotlib.figure, xarray
assert isinstance(fig, matplotlib.figure.Figure) and isinstance(ds, xarray.Dataset)
assert ds["stable"].dims == ("nu_y", "nu_x") and ds["spectral_abscissa"].dims == ("nu_y", "nu_x")
print("NU_CRIT", r.nu_critical.tolist())
print("NU_CRIT_CONFIG", r2.nu_critical.tolist())
print("DIAG", repr(r.nu_diagonal_stable))
print("DELAY", d.delay_margin.tolist(), d.omega.tolist())
print("GROWTH", s.growth_rate)
print("FLUTTER", f.flutter_speed, f.flutter_omega, f.divergence_speed)
'''


@pytest.fixture(scope="module")
def model():
    return ct.ss(A, B, C, 0)


@pytest.fixture(scope="module")
def two_state(model):
    """The Eq. (29) study on a 41-point axis (the exact intervals do not depend on the grid)."""
    return ocm.region(model, plant=ocm.perturb(model, **PERT), nu_x=np.logspace(-3, 3, 41))


@pytest.mark.slow
def test_issue_block_runs_verbatim_in_a_fresh_interpreter(tmp_path):
    (tmp_path / "configs").mkdir()
    shutil.copy(CONFIGS / "two_state.yaml", tmp_path / "configs")
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    env["MPLBACKEND"] = "Agg"           # the test machine has no display
    out = subprocess.run([sys.executable, "-c", QUICK_START_BLOCK + CHECKS], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    lines = dict(line.split(" ", 1) for line in out.stdout.splitlines())
    assert np.allclose(ast.literal_eval(lines["NU_CRIT"]), [NU_CRIT], rtol=1e-7)
    assert lines["NU_CRIT"] == lines["NU_CRIT_CONFIG"]        # kwargs and YAML agree
    assert "(0.0, 1.17674" in lines["DIAG"]
    assert (tmp_path / "out.h5").is_file()
    # plot() wrote nothing
    assert sorted(p.name for p in tmp_path.iterdir()) == ["configs", "out.h5"]
    g = float(lines["GROWTH"])
    assert g > 0          # nu = 1.5 > 1.17674: the adaptive loop grows (Fig. 5)
    U_F = float(lines["FLUTTER"].split()[0])
    assert 135.0 <= U_F <= 141.0    # strip-theory range of the Goland wing (docs/ase_model.md Sec. 5)


def test_nu_critical_and_intervals(two_state):
    assert isinstance(two_state.nu_critical, np.ndarray)
    np.testing.assert_allclose(two_state.nu_critical, [NU_CRIT], rtol=1e-7)
    (lo, hi), = two_state.nu_diagonal_stable
    assert lo == 0.0 and isinstance(lo, float)
    assert hi == pytest.approx(NU_CRIT, rel=1e-7)
    assert two_state.max_stable_nu == pytest.approx(NU_CRIT, rel=1e-7)


def test_nu_critical_matches_spectral_abscissa_map(model):
    """Independent check: eigenvalues of A_cl∞ on the diagonal change sign at nu_critical."""
    nu = np.array([NU_CRIT * 0.999, NU_CRIT * 1.001])
    r = ocm.region(model, plant=ocm.perturb(model, **PERT), nu_x=nu)
    alpha_diag = np.diag(r.spectral_abscissa)
    assert alpha_diag[0] < 0 < alpha_diag[1]


def test_unbounded_interval_is_inf():
    r = ocm.region(([[1.0]], [[-3.0]], [[1.0]]), nu_x=[0.1, 1.0])   # Eqs. (19)-(21): all nu stable
    assert r.nu_diagonal_stable == [(0.0, float("inf"))]
    assert r.nu_critical.size == 0


def test_same_results_as_the_config_path(two_state):
    """One code path: the kwargs build the config a YAML would; the arrays are identical."""
    cfg = load_config(CONFIGS / "two_state.yaml")
    cfg.sweep.nu_x = cfg.sweep.nu_y = np.logspace(-3, 3, 41).tolist()
    ref = run_region(cfg, jobs=1)
    np.testing.assert_array_equal(two_state.spectral_abscissa, ref.spectral_abscissa)
    np.testing.assert_array_equal(two_state.nu_critical, ref.scenarios[0].nu_critical)
    r2 = ocm.region(cfg)
    np.testing.assert_array_equal(r2.spectral_abscissa, ref.spectral_abscissa)


@pytest.mark.parametrize("form", ["statespace", "linear_model", "tuple3", "tuple4"])
def test_model_forms_give_identical_results(form, two_state, model):
    lm = ocm.LinearModel.from_matrices(A, B, C)
    m = {"statespace": model, "linear_model": lm, "tuple3": (A, B, C),
         "tuple4": (np.array(A), np.array(B), np.array(C), np.zeros((1, 1)))}[form]
    r = ocm.region(m, perturbation=PERT, nu_x=np.logspace(-3, 3, 41))
    np.testing.assert_array_equal(r.spectral_abscissa, two_state.spectral_abscissa)


def test_defaults_are_the_schema_defaults(model):
    """Q = R = I, no LTR, nu_y = nu_x, nu axis {log: [1e-3, 1e3], num: 201}."""
    r = ocm.region(model, nu_x=[1.0, 2.0])
    d = r.config.design
    assert (d.lqr.Q, d.lqr.R, d.kalman.Q, d.kalman.R, d.kalman.rho) == \
        ("identity", "identity", "identity", "identity", None)
    assert r.result.nu_y.values.tolist() == [1.0, 2.0]
    default = ocm.region(model)
    assert default.result.nu_x.values.size == 201


def test_design_and_sweep_kwargs_mirror_the_yaml(model):
    r = ocm.region(model, perturbation=PERT, nu_x=[0.5, 1.0, 2.0],
                   sweep={"delta_B": np.linspace(0, -0.2, 3), "rho": [None, 1, 0.1]},
                   lqr={"Q": np.eye(2), "R": 1.0}, kalman={"Q": {"diag": [1, 1]}})
    assert r.result.shape == (3, 3)
    ds = r.to_xarray()
    assert ds["stable"].dims == ("delta_B", "rho", "nu_y", "nu_x")   # nu_x last: plot's x
    assert ds["max_stable_nu"].dims == ("delta_B", "rho")
    assert np.isinf(ds["rho"].values[0])                     # None: no LTR ...
    assert ds["ltr"].values.tolist() == [False, True, True]  # ... flagged by the ltr coordinate
    assert ds["max_stable_nu"].sel(rho=np.inf).dims == ("delta_B",)
    assert len(r.nu_critical) == 9 and len(r.nu_diagonal_stable) == 9
    # the same sweep from YAML text gives the same maps
    cfg = ocm.parse_config({"name": "y", "model": {"A": A, "B": B, "C": C},
                            "plant": {"perturbation": PERT},
                            "design": {"lqr": {"Q": "identity", "R": 1.0}},
                            "sweep": {"nu_x": [0.5, 1.0, 2.0], "delta_B": [0.0, -0.1, -0.2],
                                      "rho": [None, 1, 0.1]}})
    np.testing.assert_array_equal(ocm.region(cfg).spectral_abscissa, r.spectral_abscissa)


@pytest.mark.parametrize("kwargs, key", [
    ({"lqr": {"Q": "bogus"}}, "design.lqr.Q"),
    ({"lqr": {"Q": [[1, 0], [0, 1]], "S": 1}}, "design.lqr.S"),
    ({"kalman": {"rho": -1.0}}, "design.kalman.rho"),
    ({"nu_x": [-1.0, 1.0]}, "sweep.nu_x"),
    ({"sweep": {"delta_Q": [0.1]}}, "sweep.delta_Q"),
    ({"nu_x": [1.0], "sweep": {"nu_x": [2.0]}}, "sweep.nu_x"),
    ({"adapt_mask": [1, 0, 1]}, "design.adapt_mask"),
    ({"perturbation": {"delta_A": float("nan")}}, "plant.perturbation.delta_A"),
    ({"plant": ([[1.0]], [[1.0]], [[1.0]])}, "plant.A"),   # n_p < n_c
])
def test_bad_kwargs_raise_config_error_with_yaml_key(model, kwargs, key):
    with pytest.raises(ConfigError) as exc:
        ocm.region(model, **kwargs)
    assert exc.value.key == key


def test_bad_models_are_refused():
    with pytest.raises(ConfigError, match="continuous-time"):
        ocm.region(ct.ss(A, B, C, 0, dt=0.1))
    with pytest.raises(ConfigError, match="control.ss"):
        ocm.region(ct.tf([1], [1, 1]))
    with pytest.raises(ConfigError) as exc:
        ocm.region(([[1, 2]], B, C))
    assert exc.value.key == "model.A"


def test_config_and_kwargs_together_is_an_error():
    cfg = load_config(CONFIGS / "scalar.yaml")
    with pytest.raises(TypeError, match="lqr"):
        ocm.region(cfg, lqr={"Q": 1.0})


def test_yaml_path_is_accepted():
    r = ocm.region(str(CONFIGS / "scalar.yaml"))
    assert r.config.name == "scalar" and r.nu_diagonal_stable == [(0.0, float("inf"))]


def test_to_xarray_matches_the_saved_file(two_state, tmp_path):
    xr = pytest.importorskip("xarray")
    ds = two_state.to_xarray()
    assert ocm.parse_config(yaml.safe_load(ds.attrs["config_yaml"])).design.lqr.Q == "identity"
    assert ds["nu_x"].attrs["units"] == "1"
    path = two_state.save(tmp_path / "r.h5")
    with xr.open_dataset(path, engine="h5netcdf", phony_dims="sort") as f:
        np.testing.assert_array_equal(f["spectral_abscissa"].values,
                                      ds["spectral_abscissa"].values)
        np.testing.assert_array_equal(f["stable"].values, ds["stable"].values)
        assert f["stable"].dtype == ds["stable"].dtype == bool


def test_save_writes_the_same_hdf5_as_the_cli(tmp_path):
    cfg = load_config(CONFIGS / "two_state.yaml")
    cfg.sweep.nu_x = cfg.sweep.nu_y = np.logspace(-3, 3, 21).tolist()
    api = ocm.region(cfg).save(tmp_path / "api.h5")
    cli = region_workflow(config=cfg, out_dir=tmp_path / "cli", jobs=1, plot=False).h5_path
    _assert_same_h5(api, cli)


def test_plot_returns_a_figure_and_writes_nothing(two_state, tmp_path, monkeypatch):
    import matplotlib.figure
    monkeypatch.chdir(tmp_path)
    assert isinstance(two_state.plot(), matplotlib.figure.Figure)
    with pytest.raises(ValueError, match="kind"):
        two_state.plot(kind="nope")
    assert list(tmp_path.iterdir()) == []


def test_delay_margin(model, tmp_path):
    p = ocm.perturb(model, **PERT)
    d = ocm.delay_margin(model, plant=p, nu=[0.1, 0.5, 1.0])
    # t_d = 0.043655 s at nu = 0.1 (configs/two_state_sim.yaml, verify.tau_at_nu; checked by
    # simulation in test_sim_sweep.py)
    assert d.delay_margin[0] == pytest.approx(0.043655, abs=5e-7)
    assert d.delay_margin.shape == d.omega.shape == (3,)
    assert np.all(np.isfinite(d.omega))
    cfg = load_config(CONFIGS / "two_state.yaml")
    from ocmsweep.sweeps.delay import run_delay
    ref = run_delay(cfg, nu=[0.1, 0.5, 1.0], jobs=1)          # the CLI's --nu path
    np.testing.assert_array_equal(d.delay_margin, ref.stacked("tau"))
    np.testing.assert_array_equal(d.omega, ref.stacked("omega"))
    ds = d.to_xarray()
    assert ds["delay_margin"].dims == ("nu",) and ds["delay_margin"].attrs["units"] == "s"
    assert d.save(tmp_path / "d.h5").is_file()
    assert type(d.plot()).__name__ == "Figure"


def test_simulate_matches_the_cli_case(model, tmp_path):
    """ocm.simulate = the case ocm_nu_1.5 of configs/two_state_sim.yaml (same code path)."""
    s = ocm.simulate(model, plant=ocm.perturb(model, **PERT), nu=1.5, gamma=1e4, t_final=30.0,
                     x0=[10.0, -1.0], record_every=2)
    cfg = load_config(CONFIGS / "two_state_sim.yaml")
    cfg.simulation.cases = [c for c in cfg.simulation.cases if c.name == "ocm_nu_1.5"]
    ref = simulate_cases(config=cfg, write=False).results[0]
    assert s.growth_rate == float(ref.growth_rate[0])
    np.testing.assert_array_equal(s.y, ref.y[0])
    assert s.growth_rate > 0 and not s.diverged      # unstable above nu = 1.17674 (Fig. 5)
    ds = s.to_xarray()
    assert ds["K_x"].dims == ("time", "input_channel", "model_state") and ds.attrs["nu_x"] == 1.5
    assert s.save(tmp_path / "s.h5").is_file()
    with h5py.File(tmp_path / "s.h5") as f:
        assert "run" in f["cases"]


def test_simulate_stable_below_the_boundary(model):
    s = ocm.simulate(model, plant=ocm.perturb(model, **PERT), nu=0.1, gamma=1e4, t_final=10.0,
                     x0=[10.0, -1.0])
    assert s.growth_rate < 0


def test_simulate_errors_use_the_case_key(model):
    with pytest.raises(ConfigError) as exc:
        ocm.simulate(model, nu=0.1, gamma=1.0, x0=[1.0])
    assert exc.value.key == "simulation.cases.0.x0"
    with pytest.raises(ConfigError):
        ocm.simulate(model, gamma=1.0, gamma_x=1.0, x0=[1.0, 0.0])


def test_goland_flutter_matches_the_shipped_config(tmp_path):
    """ocm.flutter(models.wing(goland, n_modes=6)) = ``ocmsweep flutter configs/goland.yaml``."""
    w = ocm.models.wing(preset="goland", speed=100.0, density=1.225, n_modes=6)
    f = ocm.flutter(w, density=1.225, speed=np.linspace(50, 300, 60), name="goland")
    ref = flutter_workflow(config=CONFIGS / "goland.yaml", out_dir=tmp_path / "cli", plot=False)
    plain = ocm.flutter(ocm.models.wing(preset="goland", n_modes=6), density=1.225,
                        speed=np.linspace(50, 300, 60))    # flight condition filled in
    assert plain.flutter_speed == ref.result.flutter_speed
    assert f.flutter_speed == ref.result.flutter_speed
    assert f.flutter_omega == ref.result.flutter_omega
    assert f.divergence_speed == ref.result.divergence_speed
    assert 135.0 <= f.flutter_speed <= 141.0 and 69.0 <= f.flutter_omega <= 71.0   # docs/ase_model.md Sec. 5
    _assert_same_h5(f.save(tmp_path / "f.h5"), ref.h5_path)
    assert f.to_xarray()["growth_rate"].dims == ("speed",)
    with pytest.raises(AttributeError, match="aircraft"):
        f.flutter_mach


@pytest.mark.slow
def test_aircraft_flutter_map():
    """models.gtm_like: flutter Mach inside the bracket where the elastic growth changes sign,
    identical to the sweep run from the equivalent YAML config."""
    f = ocm.flutter(ocm.models.gtm_like(fuel_fraction=0.8, n_modes=4), mach=[0.6, 0.95],
                    altitude_ft=[25000.0])
    assert f.growth_rate[0, 0, 0] < 0 < f.growth_rate[0, 1, 0]
    assert 0.6 < f.flutter_mach[0, 0] < 0.95 and f.flutter_omega[0, 0] > 0
    cfg = ocm.parse_config({"name": "flutter",
                            "model": {"builtin": "gtm_like",
                                      "parameters": {"fuel_fraction": 0.8, "n_modes": 4}},
                            "flutter": {"mach": [0.6, 0.95], "altitude_ft": [25000.0]}})
    from ocmsweep.sweeps.flutter import run_flutter
    np.testing.assert_array_equal(run_flutter(cfg, jobs=1).flutter_mach, f.flutter_mach)
    with pytest.raises(AttributeError, match="wing"):
        f.flutter_speed


def test_wing_parameters_and_errors():
    w = ocm.models.wing(span=6.096, chord=1.8288, ea_fraction=0.33, cg_fraction=0.43, EI=9.77e6,
                        GJ=0.99e6, mass=35.71, I_alpha=8.64)
    assert w.parameters["wing"]["span"] == 6.096 and "preset" not in w.parameters["wing"]
    with pytest.raises(ConfigError, match="needs chord"):
        ocm.models.wing(span=6.0)
    with pytest.raises(ConfigError, match="unknown preset"):
        ocm.models.wing(preset="nope")
    with pytest.raises(ConfigError) as exc:
        ocm.flutter(ocm.models.wing(preset="goland"), density=1.225, speed=[50.0, 60.0, 200.0])
    assert exc.value.key == "flutter.speed"
    with pytest.raises(ConfigError) as exc:
        ocm.flutter(ocm.models.wing(preset="goland"), density=-1.0, speed=np.linspace(50, 60, 3))
    assert exc.value.key == "flutter.density"


def test_import_does_not_touch_matplotlib_or_xarray():
    code = ("import sys, ocmsweep; bad = [m for m in ('matplotlib.pyplot', 'xarray') "
            "if m in sys.modules]; print(bad); assert not bad")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr


def test_public_namespace():
    for name in ocm.__all__:
        assert hasattr(ocm, name), name
    assert callable(ocm.flutter)                 # the function: no sub-package shares its name
    from ocmsweep.suppression import servo           # noqa: F401  importing a sub-package ...
    assert callable(ocm.flutter)                     # ... leaves the public names alone


def test_to_xarray_without_xarray_says_so(two_state, monkeypatch):
    monkeypatch.setitem(sys.modules, "xarray", None)
    with pytest.raises(ImportError, match="pip install xarray"):
        two_state.to_xarray()


def _assert_same_h5(a, b):
    """Same datasets (values, attributes) and root attributes, except the creation time."""
    with h5py.File(a) as fa, h5py.File(b) as fb:
        assert sorted(fa.keys()) == sorted(fb.keys())
        skip = {"created_utc"}
        assert {k for k in fa.attrs if k not in skip} == {k for k in fb.attrs if k not in skip}
        for k in fa.attrs:
            if k not in skip:
                assert np.array_equal(np.asarray(fa.attrs[k]), np.asarray(fb.attrs[k])), k
        for k in fa:
            np.testing.assert_array_equal(fa[k][()], fb[k][()], err_msg=k)


def test_simulate_method_adaptive_matches_fixed():
    """``ocm.simulate(..., method="adaptive")`` runs the RODAS5P engine; the Fig. 5 growth
    rate agrees with the fixed-step engine's (independent integrators) to 1e-5."""
    m = ct.ss([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]], 0)
    p = ocm.perturb(m, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
    kw = dict(plant=p, nu=0.1, gamma=1e4, t_final=10.0, x0=[10.0, -1.0], record_every=10)
    a = ocm.simulate(m, method="adaptive", rtol=1e-6, **kw)
    f = ocm.simulate(m, **kw)
    assert a.result.stats["scheme"] == "rodas5p" and f.result.method == "fixed"
    assert abs(a.growth_rate / f.growth_rate - 1) < 1e-5
    with pytest.raises(ConfigError) as ei:
        ocm.simulate(m, method="rk45", **kw)
    assert "method" in str(ei.value)


def test_dir_lists_the_whole_public_api():
    """``dir(ocm)`` (and so tab completion) shows every public name, lazy ones included,
    before any of them was touched (a fresh interpreter)."""
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-c", "import ocmsweep as o; print(' '.join(dir(o)))"],
                         capture_output=True, text=True, check=True).stdout.split()
    import ocmsweep as ocm
    assert set(ocm.__all__) <= set(out)
    assert "region" in out and "ConfigError" in out and "_LAZY" not in out
