"""Typed results of the public API: one interface over every study.

Each class wraps the result of the sweep the CLI runs (``result``) and the validated
config (``config``; ``None`` for a study read by :func:`ocmsweep.open` whose stored config
no longer validates, e.g. a model file that moved).  Every study has

* ``data()``: its declared variables (:mod:`ocmsweep.io.declarations`), the one model behind
  the HDF5 file, ``to_xarray()`` and the table columns;
* ``to_xarray()`` (needs the optional ``xarray``), ``plot()`` (a figure; nothing is written),
  ``save(path)`` (the HDF5 file the CLI writes, atomically), ``summary()`` (the JSON summary
  the CLI prints with ``--json`` and stores as ``summary_json``), ``to_mat(path)`` (MATLAB);
* a short ``repr`` (what was computed and the headline numbers) and ``_repr_html_``.
"""

from __future__ import annotations

import html
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ..config.spec import Config
from ..core.simulate import SimulationResult
from ..sweeps.delay import DelayResult
from ..sweeps.flutter import AircraftFlutterResult, WingFlutterResult
from ..sweeps.region import RegionResult, ScenarioResult
from ..sweeps.simulation import ResolvedRun

__all__ = ["Study", "RegionStudy", "DelayStudy", "SimulationStudy", "SimulationCases",
           "FlutterStudy", "LyapunovStudy", "TransientStudy", "VerifyStudy"]

_MAX_ROWS = 8                     # rows of the repr table (the rest is counted)


class Study:
    """The interface every study shares (subclasses give ``data``, ``summary``, ``save``).

    Examples
    --------
    >>> import ocmsweep as ocm
    >>> r = ocm.region(([[-1.0]], [[1.0]], [[1.0]]), nu_x=[0.1, 1.0])
    >>> isinstance(r, ocm.Study), len(repr(r).splitlines()) <= 15
    (True, True)
    """

    #: What the study computed, for the first line of the repr.
    def data(self):
        """The declared variables (:class:`~ocmsweep.io.variables.ResultData`).

        Returns
        -------
        ResultData

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> r = ocm.region(([[-1.0]], [[1.0]], [[1.0]]), nu_x=[0.1, 1.0])
        >>> r.data().kind, "max_stable_nu" in r.data()
        ('region', True)
        """
        raise NotImplementedError

    def summary(self) -> dict:
        """The JSON summary (what ``--json`` prints and ``summary_json`` stores).

        Returns
        -------
        dict

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> ocm.region(([[-1.0]], [[1.0]], [[1.0]]), nu_x=[0.1, 1.0]).summary()["name"]
        'region'
        """
        raise NotImplementedError

    def save(self, path) -> Path:
        """Write the study's HDF5 file (atomically).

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
        >>> r = ocm.region(([[-1.0]], [[1.0]], [[1.0]]), nu_x=[0.1, 1.0])
        >>> r.save(pathlib.Path(tempfile.mkdtemp()) / "r.h5").suffix
        '.h5'
        """
        raise NotImplementedError

    def to_xarray(self):
        """The declared variables as an :class:`xarray.Dataset` (same names, dims, units,
        long_names and dtypes as ``xarray.open_dataset`` of the saved file).

        Returns
        -------
        xarray.Dataset

        Raises
        ------
        ImportError
            When xarray is not installed.

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> ds = ocm.region(([[-1.0]], [[1.0]], [[1.0]]), nu_x=[0.1, 1.0]).to_xarray()
        >>> ds["stable"].dtype, ds["stable"].dims
        (dtype('bool'), ('nu_y', 'nu_x'))
        """
        return self.data().to_xarray()

    def to_mat(self, path) -> Path:
        """Write the saved file's content as MATLAB v5 ``.mat`` (atomically).

        Every variable of the HDF5 file becomes a MATLAB variable (see
        :func:`ocmsweep.io.matlab.export_result_mat`).

        Parameters
        ----------
        path : str or Path
            Target ``.mat`` file (its folder must exist).

        Returns
        -------
        Path

        Examples
        --------
        >>> import ocmsweep as ocm, tempfile, pathlib, scipy.io
        >>> r = ocm.region(([[-1.0]], [[1.0]], [[1.0]]), nu_x=[0.1, 1.0])
        >>> p = r.to_mat(pathlib.Path(tempfile.mkdtemp()) / "r.mat")
        >>> scipy.io.loadmat(p)["max_stable_nu"].item()          # unbounded: top of the axis
        1.0
        """
        from ..io.matlab import export_result_mat
        with tempfile.TemporaryDirectory() as tmp:
            h5 = self.save(Path(tmp) / "study.h5")
            return export_result_mat(h5, path)

    def _headline(self) -> tuple[str, list, list]:
        """(first line, column headers, rows of text) of the repr."""
        raise NotImplementedError

    def __repr__(self) -> str:
        title, headers, rows = self._headline()
        lines = [title]
        if headers:
            shown = rows[:_MAX_ROWS]
            widths = [max(len(str(h)), *(len(r[i]) for r in shown)) for i, h in enumerate(headers)]
            lines.append("  " + "  ".join(h.ljust(w) for h, w in zip(headers, widths)).rstrip())
            lines += ["  " + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip()
                      for r in shown]
            if len(rows) > _MAX_ROWS:
                lines.append(f"  … {len(rows) - _MAX_ROWS} more (.summary(), .to_xarray())")
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        title, headers, rows = self._headline()
        head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>"
                       for r in rows[:50])
        more = (f"<p>… {len(rows) - 50} more rows</p>" if len(rows) > 50 else "")
        table = f"<table><tr>{head}</tr>{body}</table>" if headers else ""
        return f"<div><b>{html.escape(title)}</b>{table}{more}</div>"


@dataclass(frozen=True, repr=False)
class RegionStudy(Study):
    """Exact stability of ``A_cl∞`` (Eq. 18) over ``(nu_x, nu_y)`` and the scenario axes.

    Attributes
    ----------
    config : Config
        The validated config that was run (``config_to_yaml`` reproduces it).
    result : RegionResult
        The sweep result (one :class:`~ocmsweep.sweeps.region.ScenarioResult` per point of
        the extra axes, in C order).

    Examples
    --------
    >>> import ocmsweep as ocm
    >>> r = ocm.region(([[-1.0]], [[1.0]], [[1.0]]), nu_x=[0.1, 1.0, 10.0])
    >>> r.nu_diagonal_stable
    [(0.0, inf)]
    """

    config: Config
    result: RegionResult

    @property
    def scenarios(self) -> list[ScenarioResult]:
        """One result per scenario (point of the ``delta_*``/``rho`` axes), C order."""
        return list(self.result.scenarios)

    @property
    def params(self) -> list[dict]:
        """Values of the extra axes of each scenario (``rho`` ``inf``: no LTR)."""
        return [dict(sc.params) for sc in self.result.scenarios]

    @property
    def nu_critical(self):
        """Diagonal ``nu`` (``nu_x = nu_y``) where stability changes, ascending.

        An array for a single scenario; a list of arrays (one per scenario, C order over the
        extra axes) when the sweep has ``delta_*``/``rho`` axes.
        """
        out = [np.array(sc.nu_critical, dtype=float) for sc in self.result.scenarios]
        return out[0] if not self.result.extra_axes else out

    @property
    def nu_diagonal_stable(self):
        """Exact stable intervals of the diagonal ``nu`` as ``(lo, hi)`` tuples.

        Lower bound ``0.0`` and upper bound ``inf`` where unbounded.  A list of tuples for
        a single scenario; a list of such lists with extra axes.
        """
        out = [[(float(lo), float(hi)) for lo, hi in sc.nu_diagonal_stable]
               for sc in self.result.scenarios]
        return out[0] if not self.result.extra_axes else out

    @property
    def max_stable_nu(self):
        """Supremum of the stable diagonal ``nu`` (``inf``: unbounded, NaN: none).

        A float for a single scenario, an array over the extra axes otherwise.
        """
        vals = np.array([sc.max_stable_nu for sc in self.result.scenarios]).reshape(
            self.result.shape)
        return float(vals) if not self.result.extra_axes else vals

    @property
    def stable(self) -> np.ndarray:
        """``spectral_abscissa < 0`` over (extra axes…, nu_x, nu_y)."""
        return self.result.stable

    @property
    def spectral_abscissa(self) -> np.ndarray:
        """Largest real part of the eigenvalues of ``A_cl∞`` [1/s], (extra…, nu_x, nu_y)."""
        return self.result.spectral_abscissa

    def data(self):
        """The declared variables (:func:`ocmsweep.io.declarations.region_data`).

        Maps over (extra axes…, ``nu_y``, ``nu_x``) (``nu_y`` absent without ``K_y``
        adaptation); per scenario over the extra axes ``baseline_stable``,
        ``nu_diagonal_stable``, ``nu_critical``, ``max_stable_nu`` with
        ``max_stable_nu_status``, ``observer_gain_norm``, ``model_difference_norm``,
        ``L``, ``K_lqr`` and the Lyapunov bounds; a boolean coordinate ``ltr`` over ``rho``.

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> r = ocm.region(([[-1.0]], [[1.0]], [[1.0]]), nu_x=[0.1, 1.0])
        >>> ds = r.to_xarray()
        >>> ds["stable"].dims, str(ds["max_stable_nu_status"].attrs["flag_meanings"])
        (('nu_y', 'nu_x'), 'bounded unbounded none')
        """
        from ..io.declarations import region_data
        return region_data(self.result)

    def summary(self) -> dict:
        """The JSON summary of ``ocmsweep region --json`` (docs/json/region.schema.json).

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> r = ocm.region(([[-1.0]], [[1.0]], [[1.0]]), nu_x=[0.1, 1.0])
        >>> r.summary()["scenarios"][0]["max_stable_nu_status"]
        'unbounded'
        """
        from ..workflows.region import region_summary
        return region_summary(self.result)

    def _headline(self):
        from ..io.tables import table_text
        from ..workflows.region import region_tables
        r = self.result
        grid = f"{r.nu_x.values.size}" + (f" × {r.nu_y.values.size} (ν_x, ν_y)"
                                          if r.nu_y is not None else " ν_x")
        n = len(r.scenarios)
        title = (f"RegionStudy {r.name!r}: stability of A_cl∞ (Eq. 18) on {grid} points, "
                 f"{n} scenario{'s' * (n != 1)}")
        headers, rows = table_text(region_tables(self.summary())[0])
        return title, headers, rows

    def plot(self, kind: str = "region"):
        """A figure of the result (nothing is computed or written).

        Parameters
        ----------
        kind : {"region", "max_nu_vs_norm", "ltr_trend"}
            ``region``: stable regions with the exact boundary (Figs. 6, 9);
            ``max_nu_vs_norm``: max stable nu against the model-difference norm along one
            perturbation axis (Fig. 7); ``ltr_trend``: critical nu and ``||L||`` against rho.

        Returns
        -------
        matplotlib.figure.Figure

        Raises
        ------
        ValueError
            For an unknown ``kind``.

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> fig = ocm.region(([[-1.0]], [[1.0]], [[1.0]]), nu_x=[0.1, 1.0]).plot()
        >>> type(fig).__name__
        'Figure'
        """
        from ..plots import region as figures
        draw = {"region": figures.region_figure, "max_nu_vs_norm": figures.max_nu_vs_norm_figure,
                "ltr_trend": figures.ltr_trend_figure}
        if kind not in draw:
            raise ValueError(f"kind must be one of {sorted(draw)}, got {kind!r}")
        return draw[kind](self.result)

    def save(self, path) -> Path:
        """Write the HDF5 file ``ocmsweep region`` writes (atomically).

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
        >>> r = ocm.region(([[-1.0]], [[1.0]], [[1.0]]), nu_x=[0.1, 1.0])
        >>> r.save(pathlib.Path(tempfile.mkdtemp()) / "toy.h5").name
        'toy.h5'
        """
        from ..io.hdf5 import write_region
        return write_region(self.result, path, summary=self.summary())


@dataclass(frozen=True, repr=False)
class DelayStudy(Study):
    """Time-delay margins of ``A_cl∞`` (Eq. 22) over ``nu`` and the scenario axes.

    Attributes
    ----------
    config : Config
        The validated config that was run.
    result : DelayResult
        The sweep result.

    Examples
    --------
    >>> import ocmsweep as ocm
    >>> d = ocm.delay_margin(([[-1.0]], [[1.0]], [[1.0]]), nu=[1.0])
    >>> d.status.tolist()
    ['finite']
    """

    config: Config
    result: DelayResult

    @property
    def nu(self) -> np.ndarray:
        """The ``nu`` axis (``nu_x = nu_y``), or ``nu_x`` for a full-grid sweep."""
        return self.result.nu_axes[0].values

    @property
    def delay_margin(self) -> np.ndarray:
        """Delay margin ``t_d`` [s], shape (extra axes…, nu axes…).

        0 where the loop is unstable without delay, ``inf`` where stable for every delay.
        """
        return self.result.stacked("tau")

    @property
    def omega(self) -> np.ndarray:
        """Crossing frequency [rad/s] (NaN where ``t_d`` is 0 or ``inf``)."""
        return self.result.stacked("omega")

    @property
    def status(self) -> np.ndarray:
        """``finite``, ``unstable_at_zero`` or ``delay_independent`` per point."""
        return self.result.stacked("status")

    def data(self):
        """The declared variables (:func:`ocmsweep.io.declarations.delay_data`):
        ``delay_margin`` [s], ``omega`` [rad/s] and the flag ``status`` over (extra axes…,
        ``nu``) or (…, ``nu_y``, ``nu_x``).

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> d = ocm.delay_margin(([[-1.0]], [[1.0]], [[1.0]]), nu=[1.0, 2.0])
        >>> d.to_xarray()["delay_margin"].dims
        ('nu',)
        """
        from ..io.declarations import delay_data
        return delay_data(self.result)

    def summary(self) -> dict:
        """The JSON summary of ``ocmsweep delay-margin --json``.

        Returns
        -------
        dict

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> d = ocm.delay_margin(([[-1.0]], [[1.0]], [[1.0]]), nu=[1.0])
        >>> d.summary()["points"][0]["status"]
        'finite'
        """
        from ..workflows.delay_margin import delay_summary
        return delay_summary(self.result)

    def _headline(self):
        from ..io.tables import table_text
        from ..workflows.delay_margin import delay_tables
        r = self.result
        n = int(np.prod([a.values.size for a in r.extra_axes + r.nu_axes]))
        title = (f"DelayStudy {r.name!r}: time-delay margins t_d of A_cl∞ (Eq. 22) at "
                 f"{n} point{'s' * (n != 1)}, delay at {r.at}")
        (table,), _ = delay_tables(self.summary())
        headers, rows = table_text(table)
        return title, headers, rows

    def plot(self, *, tau_bounds=None):
        """Delay margin against ``nu`` on a log axis (Fig. 1); nothing is written.

        Parameters
        ----------
        tau_bounds : tuple of float, optional
            y-range [s]; default the config's ``delay.tau_bounds`` (or from 0).

        Returns
        -------
        matplotlib.figure.Figure

        Raises
        ------
        ValueError
            For a full (nu_x, nu_y) grid (the figure is drawn over one nu axis).

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> d = ocm.delay_margin(([[-1.0]], [[1.0]], [[1.0]]), nu=[1.0, 2.0])
        >>> type(d.plot()).__name__
        'Figure'
        """
        if len(self.result.nu_axes) != 1:
            raise ValueError("the delay figure needs one nu axis (delay.grid: diagonal)")
        from ..plots.delay import delay_figure
        bounds = tau_bounds if tau_bounds is not None else self.config.delay.tau_bounds
        return delay_figure(self.result, tau_bounds=bounds)

    def save(self, path) -> Path:
        """Write the HDF5 file ``ocmsweep delay-margin`` writes (atomically).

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
        >>> d = ocm.delay_margin(([[-1.0]], [[1.0]], [[1.0]]), nu=[1.0])
        >>> d.save(pathlib.Path(tempfile.mkdtemp()) / "d.h5").suffix
        '.h5'
        """
        from ..io.hdf5 import write_delay
        return write_delay(self.result, path, summary=self.summary())


@dataclass(frozen=True, repr=False)
class SimulationStudy(Study):
    """One simulation of the adaptive loop (Eqs. 1-7) with finite learning rates.

    Attributes
    ----------
    config : Config
        The validated config (its ``simulation`` section holds the one case).
    run : ResolvedRun
        The resolved case (design, plant, integrator settings).
    result : SimulationResult
        Histories (batch index first) and metrics.

    Examples
    --------
    >>> import ocmsweep as ocm
    >>> s = ocm.simulate(([[-1.0]], [[1.0]], [[1.0]]), nu=0.1, gamma=10.0, t_final=2.0,
    ...                  x0=[1.0])
    >>> s.diverged
    False
    """

    config: Config
    run: ResolvedRun
    result: SimulationResult

    @property
    def t(self) -> np.ndarray:
        """Stored times [s]."""
        return self.result.t

    @property
    def x(self) -> np.ndarray:
        """Plant state, shape (k, n_p)."""
        return self.result.x[0]

    @property
    def y(self) -> np.ndarray:
        """Plant output, shape (k, p)."""
        return self.result.y[0]

    @property
    def u(self) -> np.ndarray:
        """Commanded input (Eq. 5), shape (k, m)."""
        return self.result.u[0]

    @property
    def growth_rate(self) -> float:
        """Envelope growth rate of ``‖[x; x̂]‖`` over the last part of the run [1/s]."""
        return float(self.result.growth_rate[0])

    @property
    def diverged(self) -> bool:
        """Whether the run blew up (norm above the divergence threshold)."""
        return bool(self.result.diverged[0])

    def data(self):
        """The declared histories (:func:`ocmsweep.io.declarations.case_data`): ``x``,
        ``x_hat``, ``x_ref``, ``e``, ``y``, ``u``, ``u_applied``, ``K_x``, ``K_y``,
        ``state_norm`` over ``time`` and their component dimensions; the case ``name``,
        parameters and outcome (``growth_rate``, ``diverged``, ``nu_x``, ``nu_y``, ``tau``,
        ``dt``, …) as attributes.  The saved file holds it in the group ``cases/<name>``;
        its root holds :meth:`cases` and the config (``config_yaml``).

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> s = ocm.simulate(([[-1.0]], [[1.0]], [[1.0]]), nu=0.1, gamma=10.0, t_final=2.0,
        ...                  x0=[1.0])
        >>> s.to_xarray()["y"].dims
        ('time', 'output_channel')
        """
        from ..io.declarations import case_data
        return case_data(self.run, self.result)

    def cases(self):
        """The root table of the saved file (one row: this case) as declared variables.

        Returns
        -------
        ResultData

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> s = ocm.simulate(([[-1.0]], [[1.0]], [[1.0]]), nu=0.1, gamma=10.0, t_final=2.0,
        ...                  x0=[1.0])
        >>> s.cases()["case"].tolist(), s.cases()["diverged"].tolist()
        (['run'], [False])
        """
        from ..io.declarations import simulation_data
        return simulation_data(self._name(), _config_yaml(self.config), [self.run],
                               [self.result])

    def summary(self) -> dict:
        """The JSON summary of ``ocmsweep simulate --json`` with this one case.

        Returns
        -------
        dict

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> s = ocm.simulate(([[-1.0]], [[1.0]], [[1.0]]), nu=0.1, gamma=10.0, t_final=2.0,
        ...                  x0=[1.0])
        >>> s.summary()["cases"][0]["diverged"]
        False
        """
        from ..workflows.simulate import simulation_summary
        return simulation_summary(self._name(), [self.run], [self.result])

    def _name(self) -> str:
        return self.config.name if self.config is not None else self.run.name

    def _headline(self):
        from ..io.tables import table_text
        from ..workflows.simulate import simulate_tables
        title = (f"SimulationStudy {self.run.name!r}: adaptive OCM loop (Eqs. 1-7), "
                 f"{self.t.size} samples to t = {self.t[-1]:g} s, "
                 f"{'diverged' if self.diverged else 'bounded'}")
        headers, rows = table_text(simulate_tables(self.summary())[0])
        return title, headers, rows

    def plot(self):
        """Output, input and adaptive gains against time; nothing is written.

        Returns
        -------
        matplotlib.figure.Figure

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> s = ocm.simulate(([[-1.0]], [[1.0]], [[1.0]]), nu=0.1, gamma=10.0, t_final=2.0,
        ...                  x0=[1.0])
        >>> len(s.plot().axes)
        3
        """
        from ..plots.simulation import case_figure
        return case_figure(self.run, self.result)

    def save(self, path) -> Path:
        """Write the HDF5 file ``ocmsweep simulate`` writes (atomically).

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
        >>> s = ocm.simulate(([[-1.0]], [[1.0]], [[1.0]]), nu=0.1, gamma=10.0, t_final=2.0,
        ...                  x0=[1.0])
        >>> s.save(pathlib.Path(tempfile.mkdtemp()) / "s.h5").name
        's.h5'
        """
        from ..io.simulation import write_simulation
        return write_simulation(self._name(), _config_yaml(self.config), [self.run],
                                [self.result], path, summary=self.summary())


@dataclass(frozen=True, repr=False)
class FlutterStudy(Study):
    """Open-loop flutter of a built-in ASE model: a wing's flutter speed or an aircraft map.

    Attributes
    ----------
    config : Config
        The validated config that was run.
    result : WingFlutterResult or AircraftFlutterResult
        The sweep result.

    Examples
    --------
    >>> import numpy as np, ocmsweep as ocm
    >>> f = ocm.flutter(ocm.models.wing(preset="goland"), density=1.225,
    ...                 speed=np.linspace(50, 300, 60))
    >>> 130 < f.flutter_speed < 145
    True
    """

    config: Config
    result: object

    @property
    def flutter_speed(self) -> Optional[float]:
        """Wing flutter speed [m/s] (None: no flutter in the speed range)."""
        return self._wing().flutter_speed

    @property
    def flutter_omega(self):
        """Flutter frequency [rad/s]: a float (wing; None if none), or an array over
        (n_modes, altitude) for an aircraft map (NaN where none)."""
        if isinstance(self.result, AircraftFlutterResult):
            return self.result.omega
        return self.result.flutter_omega

    @property
    def divergence_speed(self) -> Optional[float]:
        """Wing divergence speed [m/s] (None: not in the speed range)."""
        return self._wing().divergence_speed

    @property
    def flutter_mach(self) -> np.ndarray:
        """Aircraft flutter Mach over (n_modes, altitude) (NaN: none in the Mach range)."""
        if not isinstance(self.result, AircraftFlutterResult):
            raise AttributeError("flutter_mach belongs to an aircraft map (gtm_like); a wing "
                                 "has flutter_speed")
        return self.result.flutter_mach

    @property
    def growth_rate(self) -> np.ndarray:
        """Largest real part of the elastic eigenvalues [1/s] over the speed (wing) or
        (n_modes, Mach, altitude) (aircraft)."""
        return self.result.growth

    def data(self):
        """The declared variables (:func:`ocmsweep.io.declarations.flutter_data`).

        Wing: ``growth_rate`` over ``speed``; without dims ``flutter_speed``,
        ``flutter_omega``, ``divergence_speed`` (NaN: none, with the flags ``flutter_found``
        and ``divergence_found``) and ``density``.  Aircraft: ``growth_rate`` and ``stable`` over
        (``n_modes``, ``mach``, ``altitude_ft``), ``flutter_mach``, ``flutter_omega`` and
        ``flutter_found`` over (``n_modes``, ``altitude_ft``).

        Examples
        --------
        >>> import numpy as np, ocmsweep as ocm
        >>> f = ocm.flutter(ocm.models.wing(preset="goland"), density=1.225,
        ...                 speed=np.linspace(50, 300, 11))
        >>> f.to_xarray()["growth_rate"].dims
        ('speed',)
        """
        from ..io.declarations import flutter_data
        return flutter_data(self.result)

    def summary(self) -> dict:
        """The JSON summary of ``ocmsweep flutter --json``.

        Returns
        -------
        dict

        Examples
        --------
        >>> import numpy as np, ocmsweep as ocm
        >>> f = ocm.flutter(ocm.models.wing(preset="goland"), density=1.225,
        ...                 speed=np.linspace(50, 300, 11))
        >>> f.summary()["kind"]
        'wing'
        """
        from ..workflows.flutter import flutter_summary
        return flutter_summary(self.result)

    def _headline(self):
        from ..io.tables import table_text
        from ..workflows.flutter import flutter_tables
        r = self.result
        if isinstance(r, AircraftFlutterResult):
            title = (f"FlutterStudy {r.name!r}: open-loop flutter Mach over {r.mach.values.size} "
                     f"Mach × {r.altitude.values.size} altitudes, "
                     f"{r.n_modes.values.size} mode count(s)")
        else:
            title = (f"FlutterStudy {r.name!r}: open-loop wing flutter over "
                     f"{r.speed.values.size} speeds")
        headers, rows = table_text(flutter_tables(self.summary())[0])
        return title, headers, rows

    def plot(self):
        """Elastic damping against speed (wing) or the Mach-altitude map (Fig. 11).

        Returns
        -------
        matplotlib.figure.Figure

        Examples
        --------
        >>> import numpy as np, ocmsweep as ocm
        >>> f = ocm.flutter(ocm.models.wing(preset="goland"), density=1.225,
        ...                 speed=np.linspace(50, 300, 11))
        >>> type(f.plot()).__name__
        'Figure'
        """
        from ..plots.flutter import flutter_figure
        return flutter_figure(self.result)

    def save(self, path) -> Path:
        """Write the HDF5 file ``ocmsweep flutter`` writes (atomically).

        Parameters
        ----------
        path : str or Path
            Target file (its folder must exist).

        Returns
        -------
        Path

        Examples
        --------
        >>> import numpy as np, ocmsweep as ocm, tempfile, pathlib
        >>> f = ocm.flutter(ocm.models.wing(preset="goland"), density=1.225,
        ...                 speed=np.linspace(50, 300, 11))
        >>> f.save(pathlib.Path(tempfile.mkdtemp()) / "f.h5").name
        'f.h5'
        """
        from ..io.hdf5 import write_flutter
        return write_flutter(self.result, path, summary=self.summary())

    def _wing(self) -> WingFlutterResult:
        if not isinstance(self.result, WingFlutterResult):
            raise AttributeError("flutter_speed/divergence_speed belong to a wing; an aircraft "
                                 "map has flutter_mach and flutter_omega")
        return self.result


def _config_yaml(cfg: Optional[Config]) -> str:
    from ..config.spec import config_to_yaml
    return "" if cfg is None else config_to_yaml(cfg)


@dataclass(frozen=True, repr=False)
class SimulationCases(Study):
    """Several simulations of one config (``ocmsweep simulate`` with many cases).

    ``cases[name]`` (or ``self[name]``) is the :class:`SimulationStudy` of one case; the
    study's own variables are the file's root table (one row per case).

    Attributes
    ----------
    config : Config
        The validated config (its ``simulation`` section).
    runs : list of ResolvedRun
        The resolved cases.
    results : list of SimulationResult
        Their simulations, in the same order.

    Examples
    --------
    >>> import ocmsweep as ocm, tempfile, pathlib
    >>> from ocmsweep.workflows.simulate import simulate_cases
    >>> run = simulate_cases(config="configs/scalar_sim.yaml", out_dir=tempfile.mkdtemp(),
    ...                      plot=False)
    >>> study = ocm.open(run.h5_path)
    >>> type(study).__name__, len(study.runs) == len(run.results)
    ('SimulationCases', True)
    """

    config: Config
    runs: list
    results: list

    @property
    def names(self) -> list:
        """The case names, in order."""
        return [r.name for r in self.runs]

    def __getitem__(self, name: str) -> SimulationStudy:
        i = self.names.index(name)
        return SimulationStudy(config=self.config, run=self.runs[i], result=self.results[i])

    def data(self):
        """The root table of the file: one row per case (``case`` coordinate).

        Returns
        -------
        ResultData

        Examples
        --------
        >>> import ocmsweep as ocm, tempfile
        >>> from ocmsweep.workflows.simulate import simulate_cases
        >>> run = simulate_cases(config="configs/scalar_sim.yaml", out_dir=tempfile.mkdtemp(),
        ...                      plot=False)
        >>> study = ocm.open(run.h5_path)
        >>> study.data()["case"].tolist() == study.names
        True
        """
        from ..io.declarations import simulation_data
        return simulation_data(self.config.name, _config_yaml(self.config), self.runs,
                               self.results)

    def summary(self) -> dict:
        """The JSON summary of ``ocmsweep simulate --json``.

        Returns
        -------
        dict

        Examples
        --------
        >>> import ocmsweep as ocm, tempfile
        >>> from ocmsweep.workflows.simulate import simulate_cases
        >>> run = simulate_cases(config="configs/scalar_sim.yaml", out_dir=tempfile.mkdtemp(),
        ...                      plot=False)
        >>> study = ocm.open(run.h5_path)
        >>> study.summary() == run.summary
        True
        """
        from ..workflows.simulate import simulation_summary
        return simulation_summary(self.config.name, self.runs, self.results)

    def save(self, path) -> Path:
        """Write the HDF5 file ``ocmsweep simulate`` writes (atomically).

        Parameters
        ----------
        path : str or Path
            Target file (its folder must exist).

        Returns
        -------
        Path

        Examples
        --------
        >>> import ocmsweep as ocm, tempfile
        >>> from ocmsweep.workflows.simulate import simulate_cases
        >>> run = simulate_cases(config="configs/scalar_sim.yaml", out_dir=tempfile.mkdtemp(),
        ...                      plot=False)
        >>> study = ocm.open(run.h5_path)
        >>> ocm.open(study.save(run.h5_path.with_name("copy.h5"))).names == study.names
        True
        """
        from ..io.simulation import write_simulation
        return write_simulation(self.config.name, _config_yaml(self.config), self.runs,
                                self.results, path, summary=self.summary())

    def plot(self):
        """Output, input and ‖K‖ against time, the cases overlaid; nothing is written.

        Returns
        -------
        matplotlib.figure.Figure

        Examples
        --------
        >>> import ocmsweep as ocm, tempfile
        >>> from ocmsweep.workflows.simulate import simulate_cases
        >>> run = simulate_cases(config="configs/scalar_sim.yaml", out_dir=tempfile.mkdtemp(),
        ...                      plot=False)
        >>> study = ocm.open(run.h5_path)
        >>> type(study.plot()).__name__
        'Figure'
        """
        from ..plots.simulation import cases_figure
        return cases_figure(self.config.name, self.runs, self.results)

    def _headline(self):
        from ..io.tables import table_text
        from ..workflows.simulate import simulate_tables
        title = (f"SimulationCases {self.config.name!r}: {len(self.runs)} simulations of the "
                 "adaptive OCM loop (Eqs. 1-7)")
        headers, rows = table_text(simulate_tables(self.summary())[0])
        return title, headers, rows


@dataclass(frozen=True, repr=False)
class LyapunovStudy(RegionStudy):
    """Lyapunov bounds (Eqs. 8-14) beside the exact asymptotic intervals, per scenario.

    A :class:`RegionStudy` whose (ν_x, ν_y) grid was not evaluated (one point); each
    ``scenarios[i].lyapunov`` holds the bounds.  ``summary()`` is the JSON of
    ``ocmsweep lyapunov``; ``to_xarray()`` holds the ``lyapunov_*`` variables.

    Examples
    --------
    >>> import ocmsweep as ocm
    >>> s = ocm.lyapunov("configs/scalar.yaml")
    >>> s.scenarios[0].lyapunov.corrected.feasible, s.summary()["scenarios"][0]["feasible"]
    (True, True)
    """

    def summary(self) -> dict:
        """The JSON summary of ``ocmsweep lyapunov --json`` (docs/json/lyapunov.schema.json).

        Returns
        -------
        dict

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> ocm.lyapunov("configs/scalar.yaml").summary()["scenarios"][0]["nu_x_range"]
        [0.0, None]
        """
        from ..workflows.lyapunov import lyapunov_summary
        return lyapunov_summary(self.result)

    def save(self, path) -> Path:
        """Write the region HDF5 file with the ``lyapunov_*`` variables (atomically); its
        ``summary_json`` is :meth:`summary` and ``ocm.open`` returns a ``LyapunovStudy``.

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
        >>> s = ocm.lyapunov("configs/scalar.yaml")
        >>> type(ocm.open(s.save(pathlib.Path(tempfile.mkdtemp()) / "l.h5"))).__name__
        'LyapunovStudy'
        """
        from ..io.hdf5 import write_region

        def mark(f):
            f.attrs["study"] = "lyapunov"
        return write_region(self.result, path, summary=self.summary(), extra=mark)

    def to_json(self, out_dir) -> Path:
        """Write ``<out_dir>/<name>_lyapunov.json`` (what ``ocmsweep lyapunov`` writes).

        Parameters
        ----------
        out_dir : str or Path
            Output directory (created if missing).

        Returns
        -------
        Path

        Examples
        --------
        >>> import ocmsweep as ocm, tempfile
        >>> ocm.lyapunov("configs/scalar.yaml").to_json(tempfile.mkdtemp()).name
        'scalar_lyapunov.json'
        """
        from ..io.jsonenc import write_summary_json
        return write_summary_json(self.summary(), out_dir, "lyapunov")

    def _headline(self):
        from ..io.tables import table_text
        from ..workflows.lyapunov import lyapunov_tables
        n = len(self.result.scenarios)
        title = (f"LyapunovStudy {self.result.name!r}: Lyapunov bounds (Eqs. 8-14) beside the "
                 f"exact intervals of A_cl∞, {n} scenario{'s' * (n != 1)}")
        (table,), _ = lyapunov_tables(self.summary())
        headers, rows = table_text(table)
        return title, headers, rows


@dataclass(frozen=True, repr=False)
class TransientStudy(Study):
    """Transient metrics over a (τ, Γ scale, ν) grid of simulations (``ocm.transient``).

    Attributes
    ----------
    config : Config
        The validated config (its ``transient`` section).
    result : TransientResult
        ``metrics[name]`` over (tau, gamma_scale, nu).

    Examples
    --------
    >>> import ocmsweep as ocm
    >>> cfg = ocm.parse_config({"name": "t",
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "transient": {"run": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
    ...                           "t_final": 5.0}, "nu": [0.0, 1.0], "gamma_scale": [1.0],
    ...                   "tau": [0.0]}})
    >>> t = ocm.transient(cfg)
    >>> t.to_xarray()["settled"].values.tolist()
    [[[True, True]]]
    """

    config: Optional[Config]
    result: object

    def data(self):
        """The declared variables (:func:`ocmsweep.io.declarations.transient_data`).

        Returns
        -------
        ResultData

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> cfg = ocm.parse_config({"name": "t",
        ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
        ...     "transient": {"run": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
        ...                           "t_final": 5.0}, "nu": [0.0, 1.0], "gamma_scale": [1.0],
        ...                   "tau": [0.0]}})
        >>> t = ocm.transient(cfg)
        >>> t.data().variable("settling_time").units
        's'
        """
        from ..io.declarations import transient_data
        return transient_data(self.result)

    def summary(self) -> dict:
        """The JSON summary of ``ocmsweep transient --json``.

        Returns
        -------
        dict

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> cfg = ocm.parse_config({"name": "t",
        ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
        ...     "transient": {"run": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
        ...                           "t_final": 5.0}, "nu": [0.0, 1.0], "gamma_scale": [1.0],
        ...                   "tau": [0.0]}})
        >>> t = ocm.transient(cfg)
        >>> t.summary()["axes"]["nu"]
        [0.0, 1.0]
        """
        from ..workflows.simulate import transient_summary
        return transient_summary(self.result)

    def save(self, path) -> Path:
        """Write the HDF5 file ``ocmsweep transient`` writes (atomically).

        Parameters
        ----------
        path : str or Path
            Target file (its folder must exist).

        Returns
        -------
        Path

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> cfg = ocm.parse_config({"name": "t",
        ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
        ...     "transient": {"run": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
        ...                           "t_final": 5.0}, "nu": [0.0, 1.0], "gamma_scale": [1.0],
        ...                   "tau": [0.0]}})
        >>> t = ocm.transient(cfg)
        >>> import tempfile, pathlib
        >>> ocm.open(t.save(pathlib.Path(tempfile.mkdtemp()) / "t.h5")).summary() == t.summary()
        True
        """
        from ..io.simulation import write_transient
        return write_transient(self.result, path, summary=self.summary())

    def plot(self):
        """The metrics against ν, one panel row per τ; nothing is written.

        Returns
        -------
        matplotlib.figure.Figure

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> cfg = ocm.parse_config({"name": "t",
        ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
        ...     "transient": {"run": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
        ...                           "t_final": 5.0}, "nu": [0.0, 1.0], "gamma_scale": [1.0],
        ...                   "tau": [0.0]}})
        >>> t = ocm.transient(cfg)
        >>> type(t.plot()).__name__
        'Figure'
        """
        from ..plots.simulation import transient_figure
        return transient_figure(self.result)

    def _headline(self):
        from ..io.tables import table_text
        from ..workflows.simulate import transient_tables
        r = self.result
        title = (f"TransientStudy {r.name!r}: transient metrics over {r.tau.size} τ × "
                 f"{r.gamma_scale.size} Γ scale × {r.nu.size} ν")
        out = transient_tables(self.summary())
        tables = out[0] if isinstance(out, tuple) else out
        headers, rows = table_text(tables[0])
        return title, headers, rows


@dataclass(frozen=True, repr=False)
class VerifyStudy(Study):
    """Simulations on both sides of each predicted boundary, classified (``ocm.verify``).

    Its variables are declared once (:func:`ocmsweep.io.declarations.verify_data`): per
    comparison the prediction, the measured and frozen-loop verdicts (flags) and the step
    check, per searched boundary the simulated bracket.  :meth:`save` writes them to HDF5
    (``ocm.open`` reads it back), :meth:`to_json` the summary ``ocmsweep verify`` writes.

    Attributes
    ----------
    config : Config or None
        The validated config (its ``verify`` section); ``None`` for a study read by
        ``ocm.open`` whose stored config no longer validates.
    result : VerifyResult
        ``cases``, ``boundaries``, ``skipped``.

    Examples
    --------
    >>> import ocmsweep as ocm
    >>> v = ocm.verify(ocm.parse_config(_SCALAR_VERIFY))
    >>> [c["verdict"] for c in v.summary()["cases"]]
    ['agrees', 'agrees']
    >>> v.to_xarray()["verdict"].attrs["flag_meanings"]
    'agrees conservative failed'
    """

    config: Optional[Config]
    result: object

    @property
    def n_failed(self) -> int:
        """Comparisons that failed (unstable where stability is predicted)."""
        return int(self.result.n_failed)

    @property
    def n_not_converged(self) -> int:
        """Comparisons whose half-step rerun changed them by more than 1 % (or flipped)."""
        return int(self.result.n_not_converged)

    def data(self):
        """The declared variables (:func:`ocmsweep.io.declarations.verify_data`).

        Returns
        -------
        ResultData

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> d = ocm.verify(ocm.parse_config(_SCALAR_VERIFY)).data()
        >>> d.kind, d.variable("convergence_status").flags[-1]
        ('verify', (3, 'not_checked'))
        """
        from ..io.declarations import verify_data
        return verify_data(self.result)

    def summary(self) -> dict:
        """The JSON summary of ``ocmsweep verify --json``.

        Returns
        -------
        dict

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> s = ocm.verify(ocm.parse_config(_SCALAR_VERIFY)).summary()
        >>> s["n_failed"], sorted(s["cases"][0]["convergence"])
        (0, ['converged', 'dt', 'dt_check', 'max_relative_change'])
        """
        from ..workflows.simulate import verify_summary
        return verify_summary(self.result)

    def save(self, path) -> Path:
        """Write the HDF5 file ``ocmsweep verify`` writes (atomically).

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
        >>> v = ocm.verify(ocm.parse_config(_SCALAR_VERIFY))
        >>> back = ocm.open(v.save(pathlib.Path(tempfile.mkdtemp()) / "v.h5"))
        >>> type(back).__name__, back.summary() == v.summary()
        ('VerifyStudy', True)
        """
        from ..io.simulation import write_verify
        return write_verify(self.result, path, summary=self.summary())

    def to_json(self, out_dir) -> Path:
        """Write ``<out_dir>/<name>_verify.json`` (what ``ocmsweep verify`` writes).

        Parameters
        ----------
        out_dir : str or Path
            Output directory (created if missing).

        Returns
        -------
        Path

        Examples
        --------
        >>> import ocmsweep as ocm, tempfile
        >>> ocm.verify(ocm.parse_config(_SCALAR_VERIFY)).to_json(tempfile.mkdtemp()).name
        'scalar_verify_verify.json'
        """
        from ..io.jsonenc import write_summary_json
        return write_summary_json(self.summary(), out_dir, "verify")

    def _headline(self):
        from ..io.tables import table_text
        from ..workflows.simulate import verify_tables
        s = self.summary()
        title = (f"VerifyStudy {s['name']!r}: {len(s['cases'])} simulations beside the "
                 f"predicted boundaries, {s['n_failed']} failed, "
                 f"{self.n_not_converged} not converged")
        tables, _ = verify_tables(s)
        headers, rows = table_text(tables[0])
        return title, headers, rows


# The scalar system's delay margin at nu = 1 (t_d = 0.141325 s, configs/scalar_sim.yaml)
# simulated at 0.8 and 1.25 t_d: the examples of VerifyStudy.
_SCALAR_VERIFY = {"name": "scalar_verify", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
                  "verify": {"run": {"gamma_x": 1.0e6, "gamma_y": 1.0e6, "x0": [1.0],
                                     "t_final": 2.0},
                             "tau_at_nu": [1.0], "factors": [0.8, 1.25],
                             "search": {"enabled": False}}}
