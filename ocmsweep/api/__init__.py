"""The public Python API (re-exported by :mod:`ocmsweep`).

:mod:`.studies` — ``region``, ``delay_margin``, ``simulate``, ``flutter`` (models in, typed
results out); :mod:`.results` — the result classes with ``to_xarray``/``plot``/``save``
(:mod:`.suppression`: ``SuppressionStudy``);
:mod:`.files` — ``open`` (the study of a result file); :mod:`.commands` — ``lyapunov``, ``verify``, ``transient``, ``flutter_suppression``,
``model_export`` (a ``ModelExport``) taking a config; :mod:`.configure` — keyword arguments → ``Config``.
"""

from .commands import ModelExport, flutter_suppression, lyapunov, model_export, transient, verify
from .configure import build_config
from .files import open  # noqa: A004
from .results import (DelayStudy, FlutterStudy, LyapunovStudy, RegionStudy, SimulationCases,
                      SimulationStudy, Study, TransientStudy, VerifyStudy)
from .studies import delay_margin, flutter, region, simulate
from .suppression import SuppressionStudy
from .tune import TuneStudy, tune

__all__ = ["region", "delay_margin", "simulate", "flutter", "lyapunov", "verify", "transient",
           "flutter_suppression", "model_export", "build_config", "RegionStudy", "DelayStudy",
           "SimulationStudy", "SimulationCases", "FlutterStudy", "LyapunovStudy",
           "TransientStudy", "VerifyStudy", "Study", "tune", "TuneStudy", "SuppressionStudy",
           "ModelExport"]
