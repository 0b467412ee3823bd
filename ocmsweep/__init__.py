"""ocmsweep: analysis of Optimal Control Modification (OCM) adaptive control.

Exact stability regions, delay margins, simulations and flutter boundaries, from Python
(this namespace) or the ``ocmsweep`` command line (a thin shell over the same functions).

>>> import numpy as np, control as ct, ocmsweep as ocm
>>> m = ct.ss([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]], 0)
>>> p = ocm.perturb(m, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
>>> ocm.region(m, plant=p, nu_x=np.logspace(-3, 3, 31)).nu_critical.round(4)
array([1.1767])

Layers (each imports only from those below; docs/architecture.md): ``core`` (numerics) →
``models``/``config`` → ``sweeps`` → ``io``/``plots`` → ``workflows``/``api`` → ``cli``.
"""

__version__ = "0.1.0"

from . import flutter as _flutter_package  # noqa: F401  (bind the subpackage before the function)
from . import models
from .api import (DelayStudy, FlutterStudy, RegionStudy, SimulationStudy, delay_margin, flutter,
                  flutter_suppression, lyapunov, model_export, region, simulate, transient, verify)
from .config import Config, load_config, parse_config
from .errors import ConfigError, DesignError, OcmSweepError
from .models import LinearModel, perturb

__all__ = ["region", "delay_margin", "simulate", "flutter", "perturb", "load_config",
           "parse_config", "Config", "LinearModel", "models", "lyapunov", "verify", "transient",
           "flutter_suppression", "model_export", "RegionStudy", "DelayStudy", "SimulationStudy",
           "FlutterStudy", "ConfigError", "DesignError", "OcmSweepError"]
