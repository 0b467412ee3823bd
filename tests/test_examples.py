"""The scripts in examples/ run and give the paper's / literature's numbers (files in tmp_path)."""

from __future__ import annotations

import os
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _main(name):
    return runpy.run_path(str(EXAMPLES / f"{name}.py"), run_name="example")["main"]


def test_two_state_study(tmp_path):
    out = _main("two_state_study")(tmp_path)
    # exact critical nu of Eq. (29) with the Fig. 6(b) perturbation (paper prints 1.175)
    np.testing.assert_allclose(out["nu_critical"], [1.17674338], rtol=1e-7)
    # Fig. 9: the stable nu range grows as the LTR rho decreases (rho axis: none, 1, 0.1, 0.01)
    nu_max = out["max_stable_nu_ltr"]
    assert nu_max[0] == pytest.approx(1.17674338, rel=1e-6)
    assert np.all(np.diff(nu_max) > 0)
    assert {p.name for p in tmp_path.iterdir()} == {"two_state.h5", "two_state_region.png"}


def test_delay_margin_curve(tmp_path):
    out = _main("delay_margin_curve")(tmp_path)
    tau = out["delay_margin"]
    assert np.all(np.isfinite(tau)) and np.all(tau > 0)
    # t_d = 0.043655 s at nu = 0.1 (configs/two_state_sim.yaml, checked by simulation in
    # test_sim_sweep.py); the curve is interpolated at 0.1 on its log axis
    at_01 = np.interp(np.log(0.1), np.log(out["nu"]), tau)
    assert at_01 == pytest.approx(0.043655, rel=2e-2)
    assert {p.name for p in tmp_path.iterdir()} == {"two_state_delay.h5", "two_state_delay.png"}


@pytest.mark.slow
def test_goland_flutter(tmp_path):
    out = _main("goland_flutter")(tmp_path)
    # Goland wing: strip-theory codes give 135-141 m/s at 69-71 rad/s (docs/ase_model.md Sec. 5)
    assert 135.0 <= out["flutter_speed"] <= 141.0
    assert 69.0 <= out["flutter_omega"] <= 71.0
    assert out["stiff_flutter_speed"] > out["flutter_speed"]      # more GJ, later flutter
    assert {p.name for p in tmp_path.iterdir()} == {"goland_flutter.h5", "goland_flutter.png"}


def test_example_runs_as_a_script(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}   # the script picks Agg
    res = subprocess.run([sys.executable, str(EXAMPLES / "delay_margin_curve.py"), str(tmp_path)],
                         capture_output=True, text=True, timeout=600, env=env)
    assert res.returncode == 0, res.stderr
    assert "t_d =" in res.stdout and (tmp_path / "two_state_delay.png").is_file()
