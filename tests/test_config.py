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
