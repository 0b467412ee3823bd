"""``ocmsweep flutter-suppression`` (Sections IV.B-V on gtm_like) through the CLI."""

import json

import numpy as np
import pytest
import yaml
from conftest import CONFIGS
from typer.testing import CliRunner

from ocmsweep.cli import app

runner = CliRunner()


@pytest.mark.slow
def test_shipped_config_json(tmp_path):
    res = runner.invoke(app, ["flutter-suppression", str(CONFIGS / "gtm_suppression.yaml"),
                              "--out", str(tmp_path), "--json"])
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout)
    # Tracking LQG alone leaves the plant's flutter pair unstable near 39 rad/s (Fig. 12 pattern;
    # the open-loop pair of gtm_like at Mach 0.80 is 1.636 ± 38.70j, tests/test_servo.py).
    re, im = s["elastic_poles_tracking_only"][0]["re"], s["elastic_poles_tracking_only"][0]["im"]
    assert re > 0 and 35 < im < 43
    assert s["nominal_abscissa"] < 0 and s["reference_abscissa"] < 0   # Fig. 13; Section V.B
    (lo, hi), = s["nu_x_stable"]
    assert hi is None and lo == pytest.approx(2.9606, rel=1e-3)        # tests/test_servo.py (exact)
    # Independent per-point eigenvalues on the nu_x axis agree with the exact interval.
    nu, alpha = np.array(s["nu_x"]), np.array(s["spectral_abscissa"])
    np.testing.assert_array_equal(alpha < 0, nu > lo)
    assert (tmp_path / "gtm_suppression_suppression.h5").exists()


@pytest.mark.parametrize("change, key", [
    ({"suppression": None}, "suppression"),
    ({"suppression": {"weights": {"q_bogus": 1.0}}}, "suppression.weights"),
    ({"suppression": {"reference_mach": 1.2}}, "suppression.reference_mach"),
])
def test_bad_input(tmp_path, change, key):
    data = yaml.safe_load((CONFIGS / "gtm_suppression.yaml").read_text())
    for k, v in change.items():
        if v is None:
            data.pop(k)
        else:
            data[k] = v
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(data))
    res = runner.invoke(app, ["flutter-suppression", str(cfg), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and res.stderr.startswith(f"error: {key}:"), res.stderr
