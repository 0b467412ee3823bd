"""``SuppressionStudy``: the flutter-suppression study (Sections IV.B-V, Figs. 12-14)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ..config.spec import Config
from ..suppression.result import SuppressionAnalysis, SuppressionResult
from .results import Study

__all__ = ["SuppressionStudy"]


@dataclass(frozen=True, repr=False)
class SuppressionStudy(Study):
    """Flutter suppression on ``gtm_like``: the designs, the exact stable ``nu_x`` set of
    A_cl∞ (Eq. 50) and, when simulated, the runs (a), (b), (c) of Figs. 12-14.

    Its variables are declared once (:mod:`ocmsweep.io.suppression`): ``to_xarray()``, the
    HDF5 file of ``save()``, ``summary()``, ``to_mat()`` and the tables all come from that
    declaration, and :func:`ocmsweep.open` of a saved file gives an equal study.

    Attributes
    ----------
    config : Config or None
        The validated config (``None`` when a stored config no longer validates).
    result : SuppressionResult
        ``analysis`` (poles, spectral abscissa over ``nu_x``, exact stable set) and ``runs``
        (None without ``simulate``).

    Examples
    --------
    A study made from a hand-written result (the real one: ``ocm.flutter_suppression``):

    >>> import ocmsweep as ocm
    >>> from ocmsweep.suppression.result import SuppressionResult
    >>> a = _EXAMPLE
    >>> s = ocm.SuppressionStudy(config=None, result=SuppressionResult("demo", "", a))
    >>> s.nu_x_stable, s.to_xarray()["stable"].values.tolist()
    ([(5.73, inf)], [False, True])
    """

    config: Optional[Config]
    result: SuppressionResult

    @property
    def nu_x(self) -> np.ndarray:
        """The ``suppression.nu_x`` axis."""
        return self.result.analysis.nu_x

    @property
    def spectral_abscissa(self) -> np.ndarray:
        """Spectral abscissa of A_cl∞ (Eq. 50) at each ``nu_x`` [1/s]."""
        return self.result.analysis.spectral_abscissa

    @property
    def nu_x_stable(self) -> list:
        """Exact stable intervals of ``nu_x`` as ``(lo, hi)`` (``inf``: unbounded)."""
        return [(float(lo), float(hi)) for lo, hi in self.result.analysis.nu_x_stable]

    @property
    def simulated(self) -> bool:
        """Whether the runs of Figs. 12-14 were made (``simulate=True``)."""
        return self.result.runs is not None

    @property
    def cases(self) -> dict:
        """``{name: CaseResult}`` of the runs (a) ``tracking_only``, (b)
        ``nominal_flutter``, (c) ``adaptive`` (empty without ``simulate``)."""
        runs = self.result.runs
        return {} if runs is None else {c.name: c for c in runs.cases}

    @property
    def converged(self) -> Optional[bool]:
        """Whether every run's metrics moved by at most 1 % at twice its step (None: no
        runs, or not checked)."""
        runs = self.result.runs
        conv = [] if runs is None else [c.convergence for c in runs.cases]
        if not conv or any(c is None for c in conv):
            return None
        return all(c.converged for c in conv)

    def data(self):
        """The declared variables (:func:`ocmsweep.io.suppression.suppression_data`).

        Returns
        -------
        ResultData

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> from ocmsweep.suppression.result import SuppressionResult
        >>> a = _EXAMPLE
        >>> ocm.SuppressionStudy(None, SuppressionResult("d", "", a)).data().kind
        'flutter_suppression'
        """
        from ..io.suppression import suppression_data
        return suppression_data(self.result)

    def summary(self) -> dict:
        """The JSON summary: ``ocmsweep flutter-suppression --json``'s keys, and with the
        runs also ``runs`` (what ``--simulate --json`` prints).

        Returns
        -------
        dict

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> from ocmsweep.suppression.result import SuppressionResult
        >>> a = _EXAMPLE
        >>> ocm.SuppressionStudy(None, SuppressionResult("d", "", a)).summary()["nu_x_stable"]
        [[5.73, None]]
        """
        from ..io.suppression import suppression_summary
        return suppression_summary(self.data())

    def save(self, path) -> Path:
        """Write the study's HDF5 file (atomically): what ``ocmsweep flutter-suppression``
        writes as ``<name>_suppression_runs.h5`` with ``--simulate`` (analysis and runs),
        as ``<name>_suppression.h5`` without.

        Parameters
        ----------
        path : str or Path
            Target file (its folder must exist).

        Returns
        -------
        Path

        Examples
        --------
        >>> import ocmsweep as ocm, tempfile, pathlib
        >>> from ocmsweep.suppression.result import SuppressionResult
        >>> a = _EXAMPLE
        >>> s = ocm.SuppressionStudy(None, SuppressionResult("d", "", a))
        >>> repr(ocm.open(s.save(pathlib.Path(tempfile.mkdtemp()) / "s.h5"))) == repr(s)
        True
        """
        from ..io.suppression import write_suppression
        return write_suppression(self.result, path, summary=self.summary())

    def plot(self, kind: Optional[str] = None):
        """One figure (nothing is computed or written).

        Parameters
        ----------
        kind : str, optional
            ``fig12_tracking_only`` (``"fig12"``), ``fig13_nominal_flutter`` (``"fig13"``),
            ``fig14_adaptive`` (``"fig14"``), ``accel_last_window`` (the last window of
            every run), ``transient_map`` (with a map), ``spectral_abscissa`` (A_cl∞ over
            ``nu_x``).  Default: Fig. 14 when simulated, else ``spectral_abscissa``.

        Returns
        -------
        matplotlib.figure.Figure

        Raises
        ------
        ValueError
            A ``kind`` this study cannot draw (e.g. a run's figure without runs).

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> from ocmsweep.suppression.result import SuppressionResult
        >>> a = _EXAMPLE
        >>> type(ocm.SuppressionStudy(None, SuppressionResult("d", "", a)).plot()).__name__
        'Figure'
        """
        from ..plots.suppression import suppression_figure
        if kind is None:
            kind = ("fig14_adaptive" if self.simulated and "adaptive" in self.cases
                    and self.cases["adaptive"].run is not None else "spectral_abscissa")
        return suppression_figure(self.result, kind)

    def _headline(self):
        from ..io.tables import fmt_interval, table_text
        from ..io.jsonenc import intervals
        from ..workflows.suppression import suppression_run_tables, suppression_tables
        s = self.summary()
        ivs = " ∪ ".join(fmt_interval(iv) for iv in intervals(self.result.analysis.nu_x_stable))
        if "runs" in s:
            n = len(s["runs"]["cases"]) + len(s["runs"].get("readings", []))
            title = (f"SuppressionStudy {self.result.name!r}: flutter suppression on gtm_like, "
                     f"stable ν_x {ivs or 'none'} (Eq. 50); {n} runs (Figs. 12-14)")
            table = suppression_run_tables(s["runs"])[0]
        else:
            title = (f"SuppressionStudy {self.result.name!r}: flutter suppression on gtm_like "
                     f"(Eqs. 34-50), {len(s['nu_x'])} ν_x points, no runs")
            table = suppression_tables(s)[0][0]
        headers, rows = table_text(table)
        return title, headers, rows


# A hand-made analysis (numbers of configs/gtm_suppression.yaml, rounded; two nu_x points):
# the examples of SuppressionStudy.
_EXAMPLE = SuppressionAnalysis(np.array([1.0, 10.0]), np.array([0.5, -0.2]),
                               np.array([0.18 + 39.9j]), np.array([-2.2 + 160.5j]), -0.26, -0.32,
                               np.array([[5.73, np.inf]]), np.array([5.73]))
