"""The scripts and the notebook in examples/ run and give the paper's / literature's numbers
(files in tmp_path)."""

from __future__ import annotations

import json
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


def _venv_kernel(tmp_path: Path):
    """A kernel manager whose ``python3`` kernel is this interpreter (the venv's python).

    The kernelspec is written to a folder of its own, so neither a user-wide nor a
    system-wide ``python3`` kernel of another Python can be picked up.
    """
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import KernelManager

    spec = tmp_path / "kernels" / "python3"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python 3 (ipykernel)", "language": "python"}))
    ksm = KernelSpecManager(kernel_dirs=[str(spec.parent)])
    return KernelManager(kernel_name="python3", kernel_spec_manager=ksm)


@pytest.mark.slow
def test_paper_studies_notebook_executes_in_a_fresh_kernel(tmp_path):
    """examples/paper_studies.ipynb runs top to bottom in a new kernel of the venv's python:
    any cell error (its physics asserts included) fails the test, and it writes nothing."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(EXAMPLES / "paper_studies.ipynb", as_version=4)
    assert nb.metadata.kernelspec.name == "python3"
    n_code = sum(c.cell_type == "code" for c in nb.cells)
    assert n_code >= 6 and all(c.outputs for c in nb.cells if c.cell_type == "code")  # stored executed
    nb.cells.append(nbformat.v4.new_code_cell("import sys; print(sys.executable)"))
    work = tmp_path / "run"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}    # the kernel's default
    km = _venv_kernel(tmp_path)
    client = NotebookClient(nb, km=km, timeout=600, allow_errors=False,
                            resources={"metadata": {"path": str(work)}})
    client.execute(env=env)                            # raises CellExecutionError on an error
    out = "".join(o.get("text", "") for o in nb.cells[-1].outputs)
    assert out.strip() == sys.executable               # the venv's python ran the notebook
    assert not any(o.output_type == "error" for c in nb.cells if c.cell_type == "code"
                   for o in c.outputs)
    assert list(work.iterdir()) == []                  # the notebook writes no files
    # each figure a cell returns is shown once (not also by a pyplot inline backend)
    for c in nb.cells:
        if c.cell_type == "code" and ".plot(" in c.source.rstrip().splitlines()[-1]:
            pngs = [o for o in c.outputs if "image/png" in o.get("data", {})]
            assert len(pngs) == 1, c.source

