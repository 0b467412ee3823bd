"""Config schema: matrix and axis shorthands, resolved YAML, error keys."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from ocmsweep.config.spec import (config_to_yaml, load_config, parse_config, resolve_axes,
                                  resolve_matrix)
from ocmsweep.errors import ConfigError

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


@pytest.mark.parametrize("spec, expected", [
    ("identity", np.eye(2)),
    (3.0, 3.0 * np.eye(2)),
    ({"diag": [1.0, 2.0]}, np.diag([1.0, 2.0])),
    ([[1, 2], [3, 4]], np.array([[1.0, 2.0], [3.0, 4.0]])),
])
def test_matrix_shorthands(spec, expected):
    np.testing.assert_array_equal(resolve_matrix(spec, (2, 2), "k"), expected)


@pytest.mark.parametrize("spec, match", [
    ("eye3", "unknown matrix shorthand"),
    ({"diag": [1.0]}, "diag needs 2 entries"),
    ({"dg": [1, 2]}, "must be {diag"),
    ([[1, 2]], "must have shape"),
    (float("nan"), "finite"),
])
def test_bad_matrix_shorthands(spec, match):
    with pytest.raises(ConfigError, match=match) as e:
        resolve_matrix(spec, (2, 2), "design.lqr.Q")
    assert e.value.key == "design.lqr.Q"


def _cfg(**sweep):
    return parse_config({"name": "x", "model": {"A": [[1.0]], "B": [[1.0]], "C": [[1.0]]}, "sweep": sweep})


def test_axes():
    extra, nu_x, nu_y = resolve_axes(_cfg(nu_x={"log": [1e-2, 1e2], "num": 5},
                                          delta_B={"linear": [0.0, -0.2], "num": 3},
                                          rho=[None, 0.1]))
    np.testing.assert_allclose(nu_x.values, [1e-2, 1e-1, 1.0, 10.0, 100.0])
    np.testing.assert_allclose(nu_y.values, nu_x.values)         # nu_y defaults to nu_x's axis
    assert [a.name for a in extra] == ["delta_B", "rho"]          # canonical order
    np.testing.assert_allclose(extra[0].values, [0.0, -0.1, -0.2])
    assert np.isinf(extra[1].values[0])                           # null rho = no LTR


def test_diagonal_sweep_has_no_nu_y():
    _, _, nu_y = resolve_axes(_cfg(diagonal=True))
    assert nu_y is None
    with pytest.raises(ConfigError, match="sweep.diagonal"):
        resolve_axes(_cfg(diagonal=True, nu_y=[1.0]))


def test_resolved_yaml_round_trips():
    cfg = _cfg(rho=[None, 1.0])
    again = parse_config(yaml.safe_load(config_to_yaml(cfg)))
    assert config_to_yaml(again) == config_to_yaml(cfg)


def _run_specs(m, path="cfg"):
    """Every RunSpec in a config with the fields set explicitly (what merge_runs merges)."""
    from pydantic import BaseModel

    from ocmsweep.config.simulation import RunSpec
    out = {}
    if isinstance(m, BaseModel):
        if isinstance(m, RunSpec):
            out[path] = m.model_fields_set & set(RunSpec.model_fields)
        for k in type(m).model_fields:
            out.update(_run_specs(getattr(m, k), f"{path}.{k}"))
    elif isinstance(m, (list, tuple)):
        for i, v in enumerate(m):
            out.update(_run_specs(v, f"{path}.{i}"))
    return out


def _resolved(cfg):
    """The simulation cases as resolved: (name, params, kwargs with arrays as lists)."""
    from ocmsweep.sweeps.simulation import resolve_cases
    return [(r.name, r.params, {k: np.asarray(v).tolist() if isinstance(v, np.ndarray) else v
                                for k, v in r.kwargs.items()}) for r in resolve_cases(cfg)]


#: A case's explicit null overrides defaults (rho: no LTR); unset fields (x0, tau) fall back.
_NULL_OVERRIDE = {"name": "nulls", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
                  "simulation": {"defaults": {"rho": 0.01, "x0": [2.0], "tau": 0.01,
                                              "gamma_x": 10.0, "gamma_y": 10.0,
                                              "t_final": 1.0},
                                 "cases": [{"name": "no_ltr", "rho": None, "nu": 1.0},
                                           {"name": "ltr", "nu": 1.0}]}}


@pytest.mark.parametrize("load", [
    pytest.param(lambda: (parse_config(_NULL_OVERRIDE), Path.cwd()), id="null-overrides"),
    *[pytest.param((lambda p: lambda: (load_config(p), p.resolve().parent))(p), id=p.stem)
      for p in sorted(CONFIGS.glob("*.yaml"))],
])
def test_resolved_yaml_gives_back_the_config(load):
    """parse_config(config_to_yaml(cfg)) == cfg for every shipped config: the same values,
    the same explicitly set run fields (an explicit null overrides ``defaults``, an unset
    field falls back to them) and so the same resolved simulation cases.  ``resources`` is
    not part of the dump (documented in config_to_yaml), so it is carried over."""
    cfg, base = load()
    back = parse_config(yaml.safe_load(config_to_yaml(cfg)), base_dir=base)
    assert back.model_copy(update={"resources": cfg.resources}) == cfg
    assert _run_specs(back) == _run_specs(cfg)
    if cfg.simulation is not None:
        assert _resolved(back) == _resolved(cfg)


def test_null_override_survives_the_dump():
    """The case that overrides defaults.rho with null has no LTR after the round trip; the
    other keeps defaults.rho, and both keep defaults.x0 (written before as x0: null, which
    read back as an explicit override)."""
    back = parse_config(yaml.safe_load(config_to_yaml(parse_config(_NULL_OVERRIDE))))
    (n0, p0, k0), (n1, p1, k1) = _resolved(back)
    assert (n0, p0["rho"], n1, p1["rho"]) == ("no_ltr", None, "ltr", 0.01)
    assert k0["x0"] == k1["x0"] == [2.0] and p0["tau"] == p1["tau"] == 0.01


def _random_inline_config(n, seed=0):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) * 10.0 ** rng.integers(-300, 300, (n, n))
    return parse_config({"name": f"rand{n}",
                         "model": {"A": A.tolist(), "B": rng.standard_normal((n, 2)).tolist(),
                                   "C": rng.standard_normal((2, n)).tolist()},
                         "plant": {"perturbation": {"delta_A": 0.02}},
                         "sweep": {"diagonal": True, "nu_x": {"log": [1e-2, 1e3], "num": 201},
                                   "delta_B": {"linear": [0.0, -0.2], "num": 21}}})


@pytest.mark.parametrize("cfg", [
    pytest.param(lambda: _cfg(rho=[None, 1.0], nu_x={"log": [1e-2, 1e2], "num": 5}), id="small"),
    pytest.param(lambda: _random_inline_config(30), id="inline-30-states"),
    *[pytest.param((lambda p: lambda: load_config(p))(p), id=p.stem)
      for p in sorted(CONFIGS.glob("*.yaml"))],
])
def test_resolved_yaml_is_the_pure_python_safe_dump(cfg):
    # config_to_yaml may use libyaml's emitter: the text (hashed for resume, stored in the
    # HDF5 files) must be exactly what yaml.safe_dump (PyYAML's own emitter) writes.
    cfg = cfg()
    reference = yaml.safe_dump(cfg.model_dump(mode="json", exclude_none=False), sort_keys=False)
    assert config_to_yaml(cfg) == reference


@pytest.mark.parametrize("data, key", [
    ({"name": "bad name!", "model": {"A": [[1]], "B": [[1]], "C": [[1]]}}, "name"),
    ({"name": "x", "model": {"A": [[1]], "B": [[1]], "C": [[1]]}, "sweep": {"nu_x": {"log": [1, 2]}}}, "sweep.nu_x.num"),
    ({"name": "x", "model": {"A": [[1]], "B": [[1]], "C": [[1]]}, "design": {"adapt_mask": [2]}}, "design.adapt_mask"),
    ({"name": "x", "model": {"A": [[1]], "B": [[1]], "C": [[1]], "file": "m.npz"}}, "model"),
])
def test_schema_errors_name_the_key(data, key):
    with pytest.raises(ConfigError) as e:
        parse_config(data)
    assert e.value.key == key, str(e.value)
