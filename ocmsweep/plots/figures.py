"""Deprecated location: the figures now live in one module per family.

:mod:`ocmsweep.plots.region` (Figs. 6, 7, 9), :mod:`ocmsweep.plots.delay` (Fig. 1),
:mod:`ocmsweep.plots.flutter` (Fig. 11), :mod:`ocmsweep.plots.simulation` (Figs. 2-5, 8)
and :mod:`ocmsweep.plots.common` (``save_figure``, colours).  Kept only so that code written
against the old module keeps importing; nothing in ocmsweep uses it.
"""

from __future__ import annotations

from .common import save_figure
from .delay import delay_figure
from .flutter import flutter_figure
from .region import ltr_trend_figure, max_nu_vs_norm_figure, region_figure, region_figures

__all__ = ["region_figure", "region_figures", "max_nu_vs_norm_figure", "ltr_trend_figure",
           "delay_figure", "flutter_figure", "save_figure"]
