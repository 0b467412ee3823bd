"""Run the 1,000-point transient grid of ``sim_cases.transient_1000`` with the ocmsweep found
under a source root (this checkout, or an archive of an older commit) and report the time.

``python transient_driver.py ROOT OUT.npz JOBS`` prints ``{"seconds": ...}`` and saves the
per-point ``diverged`` verdicts and ``peak_abs_u`` to ``OUT.npz``.  Used by
``sim_cases.transient_1000_vs_issue_time``: both sides run as fresh processes, so both pay
their imports and worker start-up.
"""

import json
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
root, out, jobs = sys.argv[1], sys.argv[2], int(sys.argv[3])
sys.path.insert(0, root)
sys.path.insert(0, os.path.join(root, "benchmarks"))

import numpy as np  # noqa: E402

import sim_cases  # noqa: E402

try:
    from ocmsweep.sweeps.simulation import run_transient
except ImportError:                                   # the baseline commit's module layout
    from ocmsweep.sim_sweep import run_transient

cfg = sim_cases._cfg({"transient": {
    "run": {"gamma_x": 1e4, "gamma_y": 1e4, "x0": [10.0, -1.0], "t_final": 10.0},
    "nu": {"log": [0.01, 1.5], "num": 10}, "gamma_scale": {"log": [0.1, 3.0], "num": 10},
    "tau": {"linear": [0.0, 0.009], "num": 10}}})
import inspect  # noqa: E402

# the same work on both sides: the baseline code has no half-step check, so it is off here too
kw = {"check": False} if "check" in inspect.signature(run_transient).parameters else {}
t0 = time.perf_counter()
res = run_transient(cfg, jobs=jobs, **kw)
sec = time.perf_counter() - t0
np.savez(out, diverged=np.asarray(res.metrics["diverged"]),
         peak_abs_u=np.asarray(res.metrics["peak_abs_u"]))
print(json.dumps({"seconds": sec}))
