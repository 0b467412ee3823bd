"""``ocmsweep region`` through typer's CliRunner (and once as a real subprocess)."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import yaml
from conftest import CONFIGS
from typer.testing import CliRunner

from ocmsweep.cli import app

runner = CliRunner()

TWO_STATE = """
name: t
model:
  A: [[1, 2], [1, 0.5]]
  B: [[1], [0]]
  C: [[0, 1]]
plant:
  perturbation: {delta_A: 0.05, delta_B: -0.05, delta_C: -0.05}
sweep:
  nu_x: {log: [1.0e-2, 1.0e2], num: 21}
  nu_y: {log: [1.0e-2, 1.0e2], num: 21}
"""


def _write(tmp_path, text, name="c.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def _edit(tmp_path, **changes):
    data = yaml.safe_load(TWO_STATE)
    for dotted, value in changes.items():
        node = data
        *head, last = dotted.split(".")
        for k in head:
            node = node.setdefault(k, {})
        if value is _DELETE:
            node.pop(last)
        else:
            node[last] = value
    return _write(tmp_path, yaml.safe_dump(data))


_DELETE = object()


def test_region_json(tmp_path):
    cfg = _write(tmp_path, TWO_STATE)
    res = runner.invoke(app, ["region", str(cfg), "--out", str(tmp_path / "o"), "--json", "--no-plot"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    sc = out["scenarios"][0]
    assert out["name"] == "t"
    assert sc["nu_diagonal_stable"][0][0] == 0                  # a lower bound of 0 is 0
    assert sc["s_stable"][0][1] is None                         # +inf → null
    assert sc["nu_critical"][0] == pytest.approx(1.17674, abs=1e-5)   # exact, see test_stability
    assert sc["observer_gain_norm"] == pytest.approx(np.hypot(8.28228, 4.72073), rel=1e-5)
    assert (tmp_path / "o" / "t.h5").exists()
    assert not list((tmp_path / "o").glob("*.png"))


def test_region_table_and_plot(tmp_path):
    res = runner.invoke(app, ["region", str(CONFIGS / "two_state_ltr.yaml"), "--out", str(tmp_path),
                              "--jobs", "2", "--no-progress"])
    assert res.exit_code == 0, res.output
    rows = [line.split("│")[1:-1] for line in res.stdout.splitlines() if line.startswith("│")]
    assert [r[0].strip() for r in rows] == ["none", "1", "0.1", "0.01", "0.001"]   # the rho axis
    assert not any("1.17674" in c for r in rows for c in r)   # LTR changes nu_crit (Fig. 9)
    assert (tmp_path / "two_state_ltr_region.png").stat().st_size > 10_000


def test_jobs_do_not_change_results(tmp_path):
    from ocmsweep.config.spec import load_config
    from ocmsweep.sweeps.region import run_region
    cfg = load_config(CONFIGS / "two_state_perturbations.yaml")
    a, b = run_region(cfg, jobs=1), run_region(cfg, jobs=2)
    np.testing.assert_array_equal(a.spectral_abscissa, b.spectral_abscissa)
    np.testing.assert_array_equal(a.stacked("s_stable"), b.stacked("s_stable"))


BAD = {
    "malformed_yaml": ("name: t\nmodel: {A: [[1, 2]\n", None),
    "unknown_key": (None, {"design.lqr.S": 1}),
    "wrong_shape": (None, {"model.B": [[1, 0]]}),
    "dim_mismatch_C": (None, {"model.C": [[0, 1, 0]]}),
    "dim_mismatch_D": (None, {"model.D": [[0, 0]]}),
    "non_finite": (None, {"model.A": [[1, ".nan"], [1, 0.5]]}),
    "nu_nonpositive": (None, {"sweep.nu_x": [0.0, 1.0]}),
    "rho_nonpositive": (None, {"design.kalman.rho": 0.0}),
    "rho_axis_nonpositive": (None, {"sweep.rho": [None, -1.0]}),
    "not_stabilizable": (None, {"model.A": [[1, 0], [0, 2]], "model.C": [[1, 1]]}),
    "not_detectable": (None, {"model.A": [[1, 0], [0, 2]], "model.B": [[1], [1]], "model.C": [[1, 0]]}),
    "a_ref_not_hurwitz": (None, {"design.reference_A": [[-1, 0], [0, 0.5]]}),
    "singular_gain_matrix": (None, {"model.A": [[-1, 0], [0, -2]], "model.B": [[1, 0], [0, 0]],
                                    "model.C": [[1, 1]]}),
}
EXPECT_KEY = {
    "malformed_yaml": "malformed YAML", "unknown_key": "design.lqr.S: unknown key",
    "wrong_shape": "model.B", "dim_mismatch_C": "model.C", "dim_mismatch_D": "model.D",
    "non_finite": "model.A", "nu_nonpositive": "sweep.nu_x", "rho_nonpositive": "design.kalman.rho",
    "rho_axis_nonpositive": "sweep.rho", "not_stabilizable": "design.lqr",
    "not_detectable": "design.kalman", "a_ref_not_hurwitz": "design.reference_A",
    "singular_gain_matrix": "model.B",
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_exits_2_with_one_line(tmp_path, case):
    text, changes = BAD[case]
    cfg = _write(tmp_path, text) if text else _edit(tmp_path, **changes)
    out = tmp_path / "out"
    out.mkdir()
    (out / "t.h5").write_bytes(b"previous run")
    res = runner.invoke(app, ["region", str(cfg), "--out", str(out)])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert EXPECT_KEY[case] in lines[0]
    assert "Traceback" not in res.output
    assert (out / "t.h5").read_bytes() == b"previous run"     # untouched
    assert sorted(p.name for p in out.iterdir()) == ["t.h5"]   # nothing half-written


def test_output_directory_that_cannot_be_created(tmp_path):
    cfg = _write(tmp_path, TWO_STATE)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    res = runner.invoke(app, ["region", str(cfg), "--out", str(blocker / "sub")])
    assert res.exit_code == 2
    assert res.stderr.strip().startswith("error: --out: cannot create output directory")


def test_missing_config_file(tmp_path):
    res = runner.invoke(app, ["region", str(tmp_path / "nope.yaml")])
    assert res.exit_code == 2 and "cannot read config file" in res.stderr


@pytest.mark.slow
def test_real_subprocess(tmp_path):
    """The installed console entry point, end to end, on a shipped config."""
    proc = subprocess.run([sys.executable, "-m", "ocmsweep", "region", str(CONFIGS / "scalar.yaml"),
                           "--out", str(tmp_path), "--json"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["scenarios"][0]["nu_diagonal_stable"] == [[0, None]]   # Section III.A: all nu
    bad = _write(tmp_path, "name: x\nfoo: 1\nmodel: {A: [[1]], B: [[1]], C: [[1]]}\n", "bad.yaml")
    proc = subprocess.run([sys.executable, "-m", "ocmsweep", "region", str(bad), "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip() == "error: foo: unknown key"


BAD_STUDY = {
    "sigma_not_above_eigenvalues": ({"norm.sigma": 0.5}, "norm.sigma"),
    "curve_on_one_value_axis": ({"sweep.delta_B": [-0.1], "plot.max_nu_vs_norm": True}, "plot.max_nu_vs_norm"),
    "curve_without_axis": ({"plot.ltr_trend": True}, "plot.ltr_trend"),
    "non_square_lyapunov_R": ({"lyapunov.R": [[1, 0]]}, "lyapunov.R"),
}


@pytest.mark.parametrize("case", sorted(BAD_STUDY))
def test_bad_study_input_exits_2(tmp_path, case):
    changes, key = BAD_STUDY[case]
    cfg = _edit(tmp_path, **changes)
    res = runner.invoke(app, ["region", str(cfg), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    assert res.stderr.strip().startswith(f"error: {key}:"), res.stderr
    assert not (tmp_path / "o" / "t.h5").exists()


def test_lyapunov_command_json(tmp_path):
    res = runner.invoke(app, ["lyapunov", str(CONFIGS / "scalar.yaml"), "--json"])
    assert res.exit_code == 0, res.output
    sc = json.loads(res.stdout)["scenarios"][0]
    assert sc["feasible"] is True and sc["nu_x_range"][1] is None
    assert set(sc["c"]) >= {f"c{i}" for i in range(1, 11)}
    assert sc["literal"]["feasible"] is False     # Eq. (14b) as printed can never hold
    res = runner.invoke(app, ["lyapunov", str(CONFIGS / "two_state.yaml")])
    assert res.exit_code == 0 and "infeasible" in res.stdout
