"""What ``flutter-suppression`` computes: the analysis of Sections IV.B-V and, with
``--simulate``, the runs of Figs. 12-14 (:class:`SuppressionResult`).

Its variables are declared once in :mod:`ocmsweep.io.suppression` (HDF5, ``to_xarray()``,
the JSON summary and the tables).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .runs import TransientMap

__all__ = ["SuppressionAnalysis", "SuppressionRuns", "SuppressionResult"]


@dataclass(frozen=True)
class SuppressionAnalysis:
    """The designs' poles and the exact stable ``nu_x`` set (Eqs. 34-50).

    Attributes
    ----------
    nu_x : numpy.ndarray
        The ``suppression.nu_x`` axis [-].
    spectral_abscissa : numpy.ndarray
        Largest real part of the eigenvalues of A_cl∞ (Eq. 50) at each ``nu_x`` [1/s].
    elastic_poles_tracking_only : numpy.ndarray of complex
        The (up to three) least-damped elastic poles with the tracking LQG only [1/s].
    elastic_poles_nominal_flutter_control : numpy.ndarray of complex
        The same with the nominal flutter LQR (Eq. 45) [1/s].
    nominal_abscissa : float
        Spectral abscissa of the nominal flutter loop (``nu_x`` → ∞) [1/s].
    reference_abscissa : float
        Spectral abscissa of the reference model A_ref [1/s].
    nu_x_stable : numpy.ndarray, shape (k, 2)
        Exact stable intervals of ``nu_x`` (upper bound ``inf``: unbounded).
    nu_x_boundaries : numpy.ndarray
        ``nu_x`` at which stability changes.
    """

    nu_x: np.ndarray
    spectral_abscissa: np.ndarray
    elastic_poles_tracking_only: np.ndarray
    elastic_poles_nominal_flutter_control: np.ndarray
    nominal_abscissa: float
    reference_abscissa: float
    nu_x_stable: np.ndarray
    nu_x_boundaries: np.ndarray


@dataclass(frozen=True)
class SuppressionRuns:
    """The time-domain runs of Figs. 12-14 (``--simulate``).

    Attributes
    ----------
    flutter_mach : float or None
        Open-loop flutter Mach of the plant's model at its altitude (None: none in range).
    unstable_pair : complex
        The plant's least-damped elastic pole [1/s].
    cases : tuple of CaseResult
        Runs (a), (b), (c) (:data:`ocmsweep.suppression.runs.CASE_NAMES`, in that order).
    window : float
        Final window of the metrics [s] (``suppression.runs.window``).
    readings : tuple of (str, CaseResult or None, str or None)
        Run (c) under each requested reading of the paper's ``Γ_x`` units, or why it was
        not run.
    transient_map : TransientMap or None
        Run (c) over ``Γ_x`` scale × ``nu_x``.
    """

    flutter_mach: Optional[float]
    unstable_pair: complex
    cases: tuple
    window: float = 15.0
    readings: tuple = ()
    transient_map: Optional[TransientMap] = None


@dataclass(frozen=True)
class SuppressionResult:
    """The flutter-suppression study of one config.

    Attributes
    ----------
    name : str
        The config's name.
    config_yaml : str
        The resolved config as YAML text.
    analysis : SuppressionAnalysis
    runs : SuppressionRuns or None
        None without ``--simulate``.
    """

    name: str
    config_yaml: str
    analysis: SuppressionAnalysis
    runs: Optional[SuppressionRuns] = None
