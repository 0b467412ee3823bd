"""Every command's ``--json`` output validates against its schema in docs/json/.

The schemas are the documentation of the encoding (docs/cli.md); these tests fail when an
output gains, loses or re-types a field without the schema saying so.
"""

import json
import math
import textwrap
from pathlib import Path

import jsonschema
import pytest
import yaml
from conftest import CONFIGS
from typer.testing import CliRunner

from ocmsweep.cli import app
from ocmsweep.io import jsonenc

runner = CliRunner()
SCHEMAS = Path(__file__).resolve().parent.parent / "docs" / "json"

SMALL_SIM = """
name: t
model: {A: [[1, 2], [1, 0.5]], B: [[1], [0]], C: [[0, 1]]}
plant: {perturbation: {delta_A: 0.05, delta_B: -0.05, delta_C: -0.05}}
simulation:
  defaults: {gamma_x: 1.0e4, gamma_y: 1.0e4, x0: [10.0, -1.0], t_final: 1.7, record_every: 5}
  cases:
    - {name: mrac, nu: 0.0}
    - {name: ocm, nu: 0.1}
transient:
  run: {gamma_x: 1.0e4, gamma_y: 1.0e4, x0: [10.0, -1.0], t_final: 1.0}
  nu: [0.0, 0.5]
  gamma_scale: [1.0]
  tau: [0.0]
"""


def _validate(command, stdout):
    schema = json.loads((SCHEMAS / f"{command}.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    doc = json.loads(stdout)
    jsonschema.validate(doc, schema, cls=jsonschema.Draft202012Validator)
    return doc


def _run(args):
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "NaN" not in res.stdout and "Infinity" not in res.stdout
    return res.stdout


def test_every_command_has_a_schema():
    names = {p.name.removesuffix(".schema.json") for p in SCHEMAS.glob("*.schema.json")}
    assert names == {"region", "delay-margin", "lyapunov", "flutter", "flutter-suppression",
                     "simulate", "verify", "transient", "tune"}


@pytest.mark.parametrize("config", ["two_state.yaml", "two_state_ltr.yaml", "scalar.yaml"])
def test_region(tmp_path, config):
    doc = _validate("region", _run(["region", str(CONFIGS / config), "--out", str(tmp_path),
                                    "--json", "--no-plot"]))
    assert isinstance(doc["sigma"], float)                       # common value, top level
    assert all("sigma" not in sc for sc in doc["scenarios"])
    assert doc["files"] == [str(tmp_path / f"{config[:-5]}.h5")]


def test_region_lower_bound_zero_is_a_number(tmp_path):
    doc = json.loads(_run(["region", str(CONFIGS / "scalar.yaml"), "--out", str(tmp_path),
                           "--json", "--no-plot"]))
    # Section III.A: the scalar system is stable for every nu, i.e. the interval (0, inf).
    assert doc["scenarios"][0]["nu_diagonal_stable"] == [[0, None]]


def test_ltr_none_axis_value_is_null(tmp_path):
    doc = json.loads(_run(["region", str(CONFIGS / "two_state_ltr.yaml"), "--out", str(tmp_path),
                           "--json", "--no-plot"]))
    rho = [sc["params"]["rho"] for sc in doc["scenarios"]]
    assert rho[0] is None and all(isinstance(r, float) for r in rho[1:])   # configs: [null, 1, ...]


def test_delay_margin_points(tmp_path):
    doc = _validate("delay-margin", _run(["delay-margin", str(CONFIGS / "two_state.yaml"),
                                          "--nu", "1", "--nu", "2", "--out", str(tmp_path),
                                          "--json"]))
    ok, bad = doc["points"]
    assert ok["status"] == "finite" and ok["delay_margin"] > 0
    # nu = 2 lies beyond nu_crit = 1.17674 (tests/test_stability.py): unstable without delay,
    # so t_d is the number 0 and there is no crossing frequency.
    assert bad["status"] == "unstable_at_zero" and bad["delay_margin"] == 0 and bad["omega"] is None
    assert doc["files"] == [str(tmp_path / "two_state_delay_nu.h5")]


def test_lyapunov(tmp_path):
    _validate("lyapunov", _run(["lyapunov", str(CONFIGS / "scalar.yaml"), "--out", str(tmp_path),
                                "--json"]))
    _validate("lyapunov", _run(["lyapunov", str(CONFIGS / "two_state_ltr.yaml"), "--out",
                                str(tmp_path), "--json"]))


def test_flutter_wing(tmp_path):
    doc = _validate("flutter", _run(["flutter", str(CONFIGS / "goland.yaml"), "--out", str(tmp_path),
                                     "--json", "--no-plot"]))
    assert doc["kind"] == "wing"


def test_simulate_and_transient(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(textwrap.dedent(SMALL_SIM))
    doc = _validate("simulate", _run(["simulate", str(cfg), "--out", str(tmp_path / "o"),
                                      "--json", "--no-plot"]))
    assert [c["t_final"] for c in doc["cases"]] == [1.7, 1.7]      # as asked in the config
    _validate("transient", _run(["transient", str(cfg), "--out", str(tmp_path / "o"),
                                 "--json", "--no-plot"]))


@pytest.mark.slow
def test_flutter_aircraft(tmp_path):
    _validate("flutter", _run(["flutter", str(CONFIGS / "gtm_flutter.yaml"), "--out", str(tmp_path),
                               "--json", "--no-plot"]))


@pytest.mark.slow
def test_flutter_suppression(tmp_path):
    doc = _validate("flutter-suppression", _run(["flutter-suppression",
                                                 str(CONFIGS / "gtm_suppression.yaml"),
                                                 "--out", str(tmp_path), "--json"]))
    assert set(doc["elastic_poles_tracking_only"][0]) == {"re", "im"}


@pytest.mark.slow
def test_verify(tmp_path):
    data = yaml.safe_load((CONFIGS / "scalar_sim.yaml").read_text())
    data["verify"].update(tau_at_nu=[1.0], amplitudes=[1.0], factors=[0.8, 1.25],
                          search={"enabled": False})
    cfg = tmp_path / "v.yaml"
    cfg.write_text(yaml.safe_dump(data))
    res = runner.invoke(app, ["verify", str(cfg), "--out", str(tmp_path), "--json"])
    assert res.exit_code in (0, 1), res.output
    doc = _validate("verify", res.stdout)
    assert {c["t_final"] for c in doc["cases"]} == {10.0}          # configs/scalar_sim.yaml


# ---- the encoding itself -----------------------------------------------------------------

def test_encoding_rules():
    assert jsonenc.interval(0.0, math.inf) == [0.0, None]
    assert jsonenc.upper(2.0) == 2.0 and jsonenc.optional(float("nan")) is None
    assert jsonenc.complex_number(1 - 2j) == {"re": 1.0, "im": -2.0}
    with pytest.raises(ValueError):
        jsonenc.number(float("nan"))
    with pytest.raises(ValueError):
        jsonenc.upper(-math.inf)                 # only +inf has a null spelling
    with pytest.raises(ValueError):
        jsonenc.dumps({"x": float("inf")})       # never silently null, never Infinity
    import numpy as np
    assert json.loads(jsonenc.dumps({"a": np.arange(3), "b": np.float64(0.5), "c": np.bool_(True),
                                     "z": np.complex128(1j)})) == \
        {"a": [0, 1, 2], "b": 0.5, "c": True, "z": {"re": 0.0, "im": 1.0}}


def test_tune(tmp_path):
    cfg = {"name": "tiny", "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
           "tune": {"perturbations": {"delta_A": [0.0, 0.05], "delta_B": [-0.05, 0.0],
                                      "delta_C": -0.05},
                    "nu": [0.2, 0.9, 2.0], "search": {"audit": 4},
                    "require": {"delay_margin": 0.05},
                    "check": {"gamma_x": 1.0e4, "gamma_y": 1.0e4, "x0": [10.0, -1.0],
                              "t_final": 10.0}}}
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(cfg))
    doc = _validate("tune", _run(["tune", str(path), "--out", str(tmp_path), "--json",
                                  "--no-plot", "--jobs", "1"]))
    assert doc["robust_nu_stable"][0][1] == pytest.approx(1.1767434, abs=1e-7)
    assert doc["verification"]["verdict"] == "agrees"
