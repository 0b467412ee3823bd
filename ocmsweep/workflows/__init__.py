"""Keyword-only entry points, one per command, callable from notebooks.

The CLI only parses arguments and calls these functions.
"""

from .delay_margin import DelayRun, delay_margin, delay_summary
from .flutter import FlutterRun, flutter, flutter_summary
from .lyapunov import lyapunov, lyapunov_summary
from .model_export import config_design, export_mat, model_export
from .region import RegionRun, region, region_summary
from .suppression import SuppressionRun, flutter_suppression
from .simulate import simulate_cases, transient, transient_summary, verify, verify_summary
from .tune import TuneRun, tune, tune_summary

__all__ = ["DelayRun", "FlutterRun", "RegionRun", "delay_margin", "delay_summary", "flutter",
           "flutter_summary", "lyapunov", "lyapunov_summary", "model_export", "config_design",
           "export_mat", "region",
           "region_summary", "simulate_cases", "transient", "transient_summary", "verify",
           "verify_summary", "SuppressionRun", "flutter_suppression", "TuneRun", "tune",
           "tune_summary"]
