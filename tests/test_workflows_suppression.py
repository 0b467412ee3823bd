"""``ocmsweep flutter-suppression`` (Sections IV.B-V on gtm_like) through the CLI."""

import json

import numpy as np
import pytest
import yaml
from conftest import CONFIGS
from typer.testing import CliRunner

import ocmsweep as ocm
from ocmsweep.cli import app

runner = CliRunner()


@pytest.mark.slow
def test_shipped_config_json(tmp_path):
    res = runner.invoke(app, ["flutter-suppression", str(CONFIGS / "gtm_suppression.yaml"),
                              "--out", str(tmp_path), "--json"])
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout)
    # Tracking LQG alone leaves the plant's flutter pair unstable near 39.7 rad/s (Fig. 12; the
    # shipped config uses calibration: paper, whose open-loop pair at Mach 0.80 is 0.184 ±
    # 39.70j, tests/test_gtm_calibration.py; the paper's: 0.1848 ± 39.69j).
    re, im = s["elastic_poles_tracking_only"][0]["re"], s["elastic_poles_tracking_only"][0]["im"]
    assert 0.15 < re < 0.22 and 38 < im < 41
    assert s["nominal_abscissa"] < 0 and s["reference_abscissa"] < 0   # Fig. 13; Section V.B
    (lo, hi), = s["nu_x_stable"]
    # the library's exact set on the same design (tests/test_servo.py re-checks it by eigenvalues)
    from ocmsweep.suppression import servo as S
    ctl = S.ase_plant(0.78, calibration="paper")
    plant = S.ase_plant(0.80, delta_A=0.005, delta_B=-0.005, calibration="paper")
    ref = S.reference_model_at(S.design_flutter_suppression(S.ase_plant(0.70, calibration="paper")))
    exact = S.stable_nu_x(S.closed_loop(S.design_flutter_suppression(ctl), ref, plant))
    assert hi is None and lo == pytest.approx(exact.nu_intervals[0, 0], rel=1e-9)
    assert lo < 35.0                                                   # the paper's nu_x is inside
    # Independent per-point eigenvalues on the nu_x axis agree with the exact interval.
    nu, alpha = np.array(s["nu_x"]), np.array(s["spectral_abscissa"])
    np.testing.assert_array_equal(alpha < 0, nu > lo)
    # the written file is the study: ocm.open gives back the printed JSON
    study = ocm.open(tmp_path / "gtm_suppression_suppression.h5")
    assert study.summary() == {k: v for k, v in s.items() if k != "files"}
    assert not study.simulated and study.nu_x_stable == [(lo, np.inf)]


@pytest.mark.parametrize("change, key", [
    ({"suppression": None}, "suppression"),
    ({"suppression": {"weights": {"q_bogus": 1.0}}}, "suppression.weights"),
    ({"suppression": {"reference_mach": 1.2}}, "suppression.reference_mach"),
    ({"plant": {"builtin": "gtm_like", "parameters": {"mach": 0.8, "calibration": "nope"}}},
     "plant.parameters.calibration"),
    ({"suppression": {"runs": {"t_final": -1}}}, "suppression.runs.t_final"),
    ({"suppression": {"runs": {"map": {"gamma_scale": [0.0], "nu_x": [35]}}}},
     "suppression.runs.map.gamma_scale"),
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
