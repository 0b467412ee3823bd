"""The defaults of every setting that has one outside the config schema's own sections.

One place for the values that several layers default to (the command line, the workflows and
sweeps it calls, the Python API, the numerical core): worker counts, the output folder, the
ν axis of a config that gives none, and the settings of a simulation run.  This module
imports nothing of ocmsweep, so every layer may use it (tests/test_architecture.py); a
default changed here changes everywhere.

Examples
--------
>>> from ocmsweep import defaults
>>> defaults.JOBS, defaults.API_JOBS, defaults.OUT_DIR
(2, 1, 'results')
>>> defaults.RUN["t_final"], defaults.RUN["rtol"], defaults.RUN["atol"]
(10.0, 3e-06, 1e-09)
"""

from __future__ import annotations

from types import MappingProxyType

__all__ = ["JOBS", "API_JOBS", "OUT_DIR", "NU_LOG", "NU_NUM", "RTOL", "ATOL", "T_FINAL",
           "DIVERGENCE_THRESHOLD", "GROWTH_FRACTION", "RUN"]

#: Worker processes of a command-line run and of the workflows and sweeps it calls.
JOBS = 2
#: Worker processes of a Python API call (and of the simulation cases of ``ocmsweep simulate``,
#: run one after another): 1 runs in this process (results are bit-identical).
API_JOBS = 1
#: Output folder of the command line and the workflows.
OUT_DIR = "results"

#: The ν axis of a config that gives none (``sweep.nu_x``, ``tune.nu``):
#: ``{log: [1e-3, 1e3], num: 201}``, six decades at 33.3 points per decade.
NU_LOG = (1e-3, 1e3)
NU_NUM = 201

#: Local error tolerances of the adaptive engine (``method: adaptive``); on the Fig. 5 run they
#: give a final state within 3e-7 relative (``docs/simulation.md``).
RTOL = 3e-6
ATOL = 1e-9

#: Run length of a simulation [s].
T_FINAL = 10.0
#: A run stops as diverged when ``‖[x; x̂; x_ref]‖`` exceeds this.
DIVERGENCE_THRESHOLD = 1e8
#: Last part of a run over which the envelope growth rate is fitted.
GROWTH_FRACTION = 0.5

#: Every setting of one simulation run a YAML run (``simulation.defaults``, a case,
#: ``verify.run``, ``transient.run``) or ``ocm.simulate`` leaves out.
RUN = MappingProxyType({
    "gamma_scale": 1.0, "tau": 0.0, "t_final": T_FINAL, "observer_input": "commanded",
    "step_safety": 1.0, "record_every": 1, "divergence_threshold": DIVERGENCE_THRESHOLD,
    "growth_fraction": GROWTH_FRACTION, "allow_divergence": False, "method": "fixed",
    "rtol": RTOL, "atol": ATOL})
