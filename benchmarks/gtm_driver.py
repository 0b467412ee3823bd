"""Time the 20 s ``gtm_like`` flutter-suppression run of ``sim_cases.gtm_suppression_20s``
(fixed engine, dt = 1 ms, Eq. (33) limits) with the ocmsweep found under a source root.

``python gtm_driver.py ROOT OUT.npy REPEAT`` prints ``{"first_s": ..., "best_s": ...}`` (the
first call pays any one-time cost, e.g. loading compiled code) and saves ``gamma``.  Used by
``sim_cases.gtm_suppression_20s_vs_issue_time``.
"""

import json
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
root, out, repeat = sys.argv[1], sys.argv[2], int(sys.argv[3])
sys.path.insert(0, root)

import numpy as np  # noqa: E402

try:
    from ocmsweep.core.simulate import eq33_limits
    from ocmsweep.flutter import servo as S
except ImportError:                                   # the layout before the house redesign
    from ocmsweep.simulate import eq33_limits
    from ocmsweep import servo as S

ctl = S.ase_plant(0.78)
plant = S.ase_plant(0.80, delta_A=0.005, delta_B=-0.005)
d = S.design_flutter_suppression(ctl)
ref = S.reference_model_at(S.design_flutter_suppression(S.ase_plant(0.70)))
lim = eq33_limits(5, (1, 2, 3, 4), absolute=np.radians(35.0), relative=np.radians(2.0))
g = np.zeros(64)
g[0] = 0.00035
g[1 + plant.elastic_positions] = 0.0021
kw = dict(nu_x=3500.0, gamma_x=g, gamma_c=S.doublet(np.radians(2.0), 3.0, 1.0),
          t_final=20.0, dt=1e-3, record_every=10, limits=lim)
times = []
for _ in range(max(1, repeat)):
    t0 = time.perf_counter()
    run = S.simulate_adaptive(d, ref, plant, **kw)
    times.append(time.perf_counter() - t0)
np.save(out, run.gamma)
print(json.dumps({"first_s": times[0], "best_s": min(times)}))
