"""The input side of the public API (ocmsweep/api/configure.py): every public function takes
the same model forms through one coercion, scalars where one value is meant, and unknown
keywords get "did you mean"."""

from __future__ import annotations

import inspect
from pathlib import Path
from types import SimpleNamespace

import control as ct
import numpy as np
import pytest
import yaml

import ocmsweep as ocm
from ocmsweep.api import configure
from ocmsweep.config.spec import config_to_yaml, load_config, parse_config
from ocmsweep.models import LinearModel

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
# Eq. (29) and its Fig. 5 / 6(b) perturbation; the neutral point nu = 1.17674 is checked
# against the eigenvalue map in tests/test_api.py.
A, B, C = [[1.0, 2.0], [1.0, 0.5]], [[1.0], [0.0]], [[0.0, 1.0]]
PERT = {"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05}
# The scalar system of Eqs. (19)-(20): x' = x - 3u, y = x.
SCALAR = ([[1.0]], [[-3.0]], [[1.0]])


def _forms(matrices):
    """The model forms of one model: tuple (the reference), StateSpace, LinearModel, 4-tuple."""
    a, b, c = matrices
    d = np.zeros((len(c), len(b[0])))
    return {"tuple": (a, b, c), "StateSpace": ct.ss(a, b, c, d),
            "LinearModel": LinearModel.from_matrices(a, b, c, d),
            "tuple4": (np.array(a), np.array(b), np.array(c), d)}


def _config_forms(data, tmp_path):
    """The config forms of one config mapping: dict, Config, YAML path (str)."""
    path = tmp_path / f"{data['name']}.yaml"
    path.write_text(yaml.safe_dump(data))
    return {"dict": data, "Config": parse_config(data), "path": str(path)}


MODEL_FORMS = ["tuple", "StateSpace", "LinearModel", "tuple4"]
CONFIG_FORMS = ["dict", "Config", "path"]


# ---- one coercion ------------------------------------------------------------------------------

@pytest.mark.parametrize("form", MODEL_FORMS)
def test_every_model_form_gives_the_same_config(form):
    ref = configure.coerce_config(SCALAR, name="s", given={})
    cfg = configure.coerce_config(_forms(SCALAR)[form], name="s", given={})
    assert config_to_yaml(cfg) == config_to_yaml(ref)


def test_a_config_form_with_model_keywords_is_refused(tmp_path):
    data = {"name": "s", "model": dict(zip("ABC", SCALAR))}
    for src in _config_forms(data, tmp_path).values():
        with pytest.raises(TypeError, match=r"do not also pass \['plant'\]"):
            configure.coerce_config(src, name="s", given={"plant": SCALAR})


def test_the_public_functions_share_the_coercion():
    """No public function reads its first argument itself: each goes through coerce_config
    (the source of every function in ocmsweep.api mentions only it)."""
    from ocmsweep.api import commands, studies, tune
    for mod in (studies, commands, tune):
        src = inspect.getsource(mod)
        assert "load_config" not in src and "parse_config" not in src
        assert "coerce_config(" in src


# ---- each public function with each model form: the tuple form's numbers --------------------

@pytest.mark.parametrize("form", MODEL_FORMS + CONFIG_FORMS)
def test_region_forms(form, tmp_path):
    nu = [0.1, 1.0, 1.2, 10.0]
    ref = ocm.region((A, B, C), plant=ocm.perturb((A, B, C), **PERT), nu_x=nu)
    if form in MODEL_FORMS:
        r = ocm.region(_forms((A, B, C))[form], plant=ocm.perturb((A, B, C), **PERT), nu_x=nu)
    else:
        data = {"name": "region", "model": dict(zip("ABC", (A, B, C))),
                "plant": {"perturbation": PERT}, "sweep": {"nu_x": nu}}
        r = ocm.region(_config_forms(data, tmp_path)[form])
    np.testing.assert_array_equal(r.result.scenarios[0].stable, ref.result.scenarios[0].stable)
    np.testing.assert_array_equal(r.nu_critical, ref.nu_critical)
    assert abs(ref.nu_critical[0] - 1.17674338) < 1e-6    # Fig. 5's neutral point


@pytest.mark.parametrize("form", MODEL_FORMS + CONFIG_FORMS)
def test_delay_margin_forms(form, tmp_path):
    ref = ocm.delay_margin((A, B, C), perturbation=PERT, nu=[0.1])
    if form in MODEL_FORMS:
        d = ocm.delay_margin(_forms((A, B, C))[form], perturbation=PERT, nu=[0.1])
    else:
        data = {"name": "delay", "model": dict(zip("ABC", (A, B, C))),
                "plant": {"perturbation": PERT}, "sweep": {"nu_x": [0.1]}}
        d = ocm.delay_margin(_config_forms(data, tmp_path)[form])
    np.testing.assert_array_equal(d.delay_margin, ref.delay_margin)


@pytest.mark.parametrize("form", MODEL_FORMS)
def test_simulate_forms(form):
    kw = dict(perturbation=PERT, nu=0.1, gamma=100.0, t_final=1.0, x0=[1.0, 0.0])
    ref = ocm.simulate((A, B, C), **kw)
    s = ocm.simulate(_forms((A, B, C))[form], **kw)
    assert s.growth_rate == ref.growth_rate


@pytest.mark.parametrize("form", MODEL_FORMS + CONFIG_FORMS)
def test_lyapunov_forms(form, tmp_path):
    """ocm.lyapunov(m) with a StateSpace raised TypeError (a path was expected): now every
    form; the scalar system's corrected bound is nu_y < c4 c5 / c6^2 = 6.8629
    (docs/lyapunov_bounds.md, checked from its c in tests/test_lyapunov.py)."""
    if form in MODEL_FORMS:
        res = ocm.lyapunov(_forms(SCALAR)[form])
    else:
        res = ocm.lyapunov(_config_forms({"name": "s", "model": dict(zip("ABC", SCALAR))},
                                         tmp_path)[form])
    ref = ocm.lyapunov(str(CONFIGS / "scalar.yaml"))
    got, want = res.scenarios[0].lyapunov.corrected, ref.scenarios[0].lyapunov.corrected
    assert got.nu_y_range == want.nu_y_range
    assert round(got.nu_y_range[1], 4) == 6.8629


VERIFY = {"run": {"gamma_x": 1.0e6, "gamma_y": 1.0e6, "x0": [1.0], "t_final": 2.0},
          "tau_at_nu": [1.0], "factors": [0.8, 1.25], "search": {"enabled": False}}


@pytest.mark.parametrize("form", ["tuple", "StateSpace", "dict"])
def test_verify_forms(form, tmp_path):
    """The scalar system's delay margin at nu = 1 (t_d = 0.141325 s, Fig. 2) simulated at
    0.8 and 1.25 t_d agrees with the prediction in every form."""
    if form == "dict":
        run = ocm.verify({"name": "v", "model": dict(zip("ABC", SCALAR)), "verify": VERIFY})
    else:
        run = ocm.verify(_forms(SCALAR)[form], verify=VERIFY)
    assert [(c.parameter, round(c.boundary, 6), c.verdict) for c in run.result.cases] == \
        [("tau", 0.141325, "agrees"), ("tau", 0.141325, "agrees")]


TRANSIENT = {"run": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0], "t_final": 2.0},
             "nu": [0.0, 1.0], "gamma_scale": 1.0, "tau": 0.0}


@pytest.mark.parametrize("form", ["tuple", "StateSpace", "dict"])
def test_transient_forms(form):
    """Also a scalar where a one-point axis is meant (gamma_scale: 1.0, tau: 0.0)."""
    ref = ocm.transient({"name": "t", "model": dict(zip("ABC", SCALAR)),
                         "transient": {**TRANSIENT, "gamma_scale": [1.0], "tau": [0.0]}})
    if form == "dict":
        run = ocm.transient({"name": "t", "model": dict(zip("ABC", SCALAR)),
                             "transient": TRANSIENT})
    else:
        run = ocm.transient(_forms(SCALAR)[form], transient=TRANSIENT, name="t")
    assert run.summary() == ref.summary()


def test_flutter_suppression_model_forms_build_the_yaml_config(monkeypatch):
    """gtm_like models with keywords give the config configs/gtm_suppression.yaml gives (the
    run itself takes 10-30 s and is tested from the YAML in tests/test_workflows_suppression)."""
    from ocmsweep.workflows import suppression
    seen = []
    monkeypatch.setattr(suppression, "flutter_suppression",
                        lambda *, config, **kw: seen.append(config)
                        or SimpleNamespace(result=None))
    ref = load_config(CONFIGS / "gtm_suppression.yaml")
    params = ref.model.parameters
    ocm.flutter_suppression(ocm.models.gtm_like(**{k: params[k] for k in
                                                   ("mach", "altitude_ft", "fuel_fraction",
                                                    "n_modes")}),
                            plant=ocm.models.gtm_like(**{**{k: ref.plant.parameters[k] for k in
                                                            ("mach", "altitude_ft",
                                                             "fuel_fraction", "n_modes")}}),
                            perturbation={"delta_A": 0.005, "delta_B": -0.005},
                            suppression=ref.suppression.model_dump(), name=ref.name)
    got = seen[0]
    assert got.suppression == ref.suppression and got.plant.perturbation == ref.plant.perturbation
    assert got.model.builtin == got.plant.builtin == "gtm_like"
    assert got.model.parameters["mach"] == 0.78 and got.plant.parameters["mach"] == 0.80


@pytest.mark.parametrize("form", MODEL_FORMS)
def test_model_export_forms(form, tmp_path):
    ref = np.load(ocm.model_export(SCALAR, fmt="npz", out_dir=tmp_path / "ref"))
    got = np.load(ocm.model_export(_forms(SCALAR)[form], fmt="npz", out_dir=tmp_path / form))
    assert sorted(got.files) == sorted(ref.files)
    for k in ref.files:
        np.testing.assert_array_equal(got[k], ref[k])
    # the paper's printed LQR gain of the scalar system: k_lqr = 1.3874 (Eq. 21)
    assert abs(abs(float(got["design_K_lqr"].ravel()[0])) - 1.3874) < 5e-5


@pytest.mark.parametrize("form", MODEL_FORMS)
def test_tune_forms(form):
    kw = dict(perturbations={"delta_A": [0.0, 0.1], "delta_C": -0.05}, nu=[0.1, 1.0],
              search={"audit": 4})
    ref = ocm.tune((A, B, C), **kw)
    t = ocm.tune(_forms((A, B, C))[form], **kw)
    assert t.robust_nu_stable == ref.robust_nu_stable
    assert round(ref.robust_nu_stable[0][1], 6) == 1.334   # tests/test_tune.py's boundary


def test_flutter_config_forms(tmp_path):
    wing = ocm.models.wing(preset="goland")
    ref = ocm.flutter(wing, density=1.225, speed=np.linspace(50, 300, 60))
    data = yaml.safe_load(config_to_yaml(ref.config))
    for src in _config_forms(data, tmp_path).values():
        assert ocm.flutter(src).flutter_speed == ref.flutter_speed


# ---- scalars where one value is meant ---------------------------------------------------------

def test_a_scalar_axis_is_the_one_point_axis():
    """nu_x=1.2 was "Input should be a valid dictionary or instance of RangeAxis"; it is the
    axis [1.2], on which the loop is unstable (above the neutral 1.17674 of Fig. 5)."""
    p = ocm.perturb((A, B, C), **PERT)
    one = ocm.region((A, B, C), plant=p, nu_x=1.2, nu_y=np.float64(1.2))
    lst = ocm.region((A, B, C), plant=p, nu_x=[1.2], nu_y=np.array([1.2]))
    grid = ocm.region((A, B, C), plant=p, nu_x=[0.5, 1.2], nu_y=[0.5, 1.2])
    assert one.result.scenarios[0].stable.shape == (1, 1)
    np.testing.assert_array_equal(one.result.scenarios[0].stable, lst.result.scenarios[0].stable)
    assert one.result.scenarios[0].stable[0, 0] == grid.result.scenarios[0].stable[1, 1]
    assert not one.result.scenarios[0].stable[0, 0]
    d = ocm.delay_margin((A, B, C), plant=p, nu=0.1)
    assert d.delay_margin.round(6).tolist() == [0.043655]   # the delay_margin doctest's value


def test_a_scalar_axis_in_yaml():
    cfg = parse_config({"name": "s", "model": dict(zip("ABC", SCALAR)),
                        "sweep": {"nu_x": 2.0, "delta_A": 0.05}})
    assert cfg.sweep.nu_x == [2.0] and cfg.sweep.delta_A == [0.05]


# ---- unknown keywords: did you mean --------------------------------------------------------

PUBLIC = ["region", "delay_margin", "simulate", "flutter", "lyapunov", "verify", "transient",
          "flutter_suppression", "model_export", "tune"]


@pytest.mark.parametrize("fname", PUBLIC)
def test_unknown_keyword_did_you_mean(fname):
    func = getattr(ocm, fname)
    with pytest.raises(TypeError) as e:
        func(SCALAR, nmae="x")
    assert str(e.value) == (f"{fname}() got an unexpected keyword argument 'nmae' "
                            "(did you mean 'name'?)")


def test_nu_X_suggests_nu_x():
    with pytest.raises(TypeError, match=r"'nu_X' \(did you mean 'nu_x'\?\)"):
        ocm.region(SCALAR, nu_X=1.0)
    with pytest.raises(TypeError, match=r"'zzzz'$"):
        ocm.region(SCALAR, zzzz=1.0)


def test_decorated_functions_keep_signature_and_docs():
    for fname in PUBLIC:
        func = getattr(ocm, fname)
        assert "name" in inspect.signature(func).parameters
        assert func.__doc__ and func.__module__.startswith("ocmsweep.api.")


def test_a_scalar_where_a_one_entry_list_is_meant():
    """x0 of the scalar system, verify's tau_at_nu and factors: a number is the one-entry list
    (the same run, the same growth rate)."""
    kw = dict(nu=1.0, gamma=10.0, t_final=1.0)
    one, lst = ocm.simulate(SCALAR, x0=1.0, **kw), ocm.simulate(SCALAR, x0=[1.0], **kw)
    assert one.growth_rate == lst.growth_rate
    cfg = parse_config({"name": "v", "model": dict(zip("ABC", SCALAR)),
                        "verify": {"tau_at_nu": 1.0, "factors": 0.8, "amplitudes": 2.0},
                        "flutter": {"n_modes": 4}})
    assert (cfg.verify.tau_at_nu, cfg.verify.factors, cfg.verify.amplitudes,
            cfg.flutter.n_modes) == ([1.0], [0.8], [2.0], [4])
