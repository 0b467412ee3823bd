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

import importlib

# The names below load on first use (PEP 562), so ``import ocmsweep`` and the command line's
# ``--help`` do not pay for numpy/scipy/control.
_LAZY = {
    **{n: ".api" for n in ("DelayStudy", "FlutterStudy", "RegionStudy", "SimulationStudy",
                           "delay_margin", "flutter", "flutter_suppression", "lyapunov",
                           "model_export", "region", "simulate", "transient", "verify",
                           "tune", "TuneStudy", "open", "SimulationCases", "Study",
                           "LyapunovStudy", "TransientStudy", "VerifyStudy",
                           "SuppressionStudy", "ModelExport")},
    **{n: ".config" for n in ("Config", "load_config", "parse_config")},
    **{n: ".models" for n in ("LinearModel", "perturb")},
    "models": ".models",
}
from .errors import ConfigError, DesignError, OcmSweepError  # noqa: E402  (light)


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module 'ocmsweep' has no attribute {name!r}")
    mod = importlib.import_module(_LAZY[name], __name__)
    value = mod if name == "models" else getattr(mod, name)
    globals()[name] = value
    return value


def __dir__():
    """The public API (lazy names included), for ``dir(ocmsweep)`` and tab completion."""
    return sorted(_PUBLIC)


__all__ = ["region", "delay_margin", "simulate", "flutter", "perturb", "load_config",
           "parse_config", "Config", "LinearModel", "models", "lyapunov", "verify", "transient",
           "flutter_suppression", "model_export", "RegionStudy", "DelayStudy", "SimulationStudy",
           "FlutterStudy", "SimulationCases", "LyapunovStudy", "TransientStudy", "VerifyStudy",
           "Study", "tune", "TuneStudy", "SuppressionStudy", "ModelExport", "ConfigError",
           "DesignError", "OcmSweepError"]
# ``ocm.open`` is public but left out of ``__all__``: ``from ocmsweep import *`` must not
# shadow the built-in ``open``.
_PUBLIC = set(__all__) | {"open", "__version__"}
