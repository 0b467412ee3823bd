"""ocmsweep/defaults.py is the one place of the shared defaults: no module repeats them as
literals, and each layer's default is the module's value."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import pytest

import ocmsweep as ocm
from ocmsweep import defaults

PKG = Path(__file__).resolve().parents[1] / "ocmsweep"

# A literal default of a shared setting in a signature, a schema or a defaults table.
REPEATED = [
    (r"\bjobs: int = [0-9]", "jobs"),
    (r"\bout_dir=\"results", "out_dir"),
    (r"(rtol|RTOL)(: float)? = 3e-6|(atol|ATOL)(: float)? = 1e-9\b|\"(rtol|atol)\": [0-9]",
     "rtol/atol"),
    (r"\"t_final\": 10\.0|divergence_threshold: float = 1e8\b|growth_fraction: float = 0\.5",
     "run defaults"),
    (r"log=\(1e-3, 1e3\), num=201", "nu axis"),
    (r"^JOBS = |^OUT = Path\(\"results\"\)", "cli defaults"),
]


# Settings of their own that happen to share a value: the Figs. 12-14 runs' adaptive engine
# (rtol 1e-6 with atol 1e-9, not the run default 3e-6).
OWN = {("rtol/atol", "suppression/servo.py")}


@pytest.mark.parametrize("pattern, what", REPEATED, ids=[w for _, w in REPEATED])
def test_no_module_repeats_a_shared_default(pattern, what):
    bad = []
    for path in sorted(PKG.rglob("*.py")):
        if path.name == "defaults.py" or (what, str(path.relative_to(PKG))) in OWN:
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#")[0]
            if ">>>" not in line and "..." not in line[:8] and re.search(pattern, code, re.M):
                bad.append(f"{path.relative_to(PKG)}:{i}: {line.strip()}")
    assert not bad, f"{what} defaulted outside ocmsweep/defaults.py: {bad}"


def test_the_checker_finds_a_repeated_default():
    assert re.search(REPEATED[0][0], "def f(*, jobs: int = 2):")
    assert re.search(REPEATED[4][0], "    return RangeAxis(log=(1e-3, 1e3), num=201)")


def test_each_layer_defaults_to_the_module_value():
    from ocmsweep.cli._common import JOBS, OUT
    from ocmsweep.config.spec import parse_config
    from ocmsweep.core.simulate import DEFAULT_ATOL, DEFAULT_RTOL, simulate
    from ocmsweep.workflows.region import region
    assert (JOBS, str(OUT)) == (defaults.JOBS, defaults.OUT_DIR)
    assert inspect.signature(region).parameters["jobs"].default == defaults.JOBS
    for f in (ocm.region, ocm.delay_margin, ocm.flutter, ocm.lyapunov, ocm.verify, ocm.tune):
        assert inspect.signature(f).parameters["jobs"].default == defaults.API_JOBS
    assert (DEFAULT_RTOL, DEFAULT_ATOL) == (defaults.RTOL, defaults.ATOL)
    sig = inspect.signature(simulate).parameters
    assert sig["divergence_threshold"].default == defaults.RUN["divergence_threshold"]
    assert sig["growth_fraction"].default == defaults.RUN["growth_fraction"]
    nu = parse_config({"name": "t", "model": {"A": [[-1]], "B": [[1]], "C": [[1]]}}).sweep.nu_x
    assert (nu.log, nu.num) == (defaults.NU_LOG, defaults.NU_NUM)


def test_a_simulation_left_to_the_defaults_runs_them():
    """ocm.simulate without t_final runs defaults.T_FINAL seconds (the last recorded time)."""
    s = ocm.simulate(([[-1.0]], [[1.0]], [[1.0]]), x0=[1.0], gamma=1.0)
    assert defaults.T_FINAL <= s.result.t[-1] < defaults.T_FINAL + s.result.dt
