"""Typed results of the public API: the sweep result plus ``to_xarray``, ``plot``, ``save``.

Each class wraps the result of the sweep the CLI runs (``result``) and the validated
config (``config``).  ``to_xarray()`` needs the optional ``xarray`` package (imported
lazily); ``plot()`` draws with :mod:`ocmsweep.plots` and returns the figure (it computes and
writes nothing); ``save(path)`` writes the same HDF5 file the CLI writes (with the same
JSON summary attribute), atomically.
"""

from __future__ import annotations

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

__all__ = ["RegionStudy", "DelayStudy", "SimulationStudy", "FlutterStudy"]


@dataclass(frozen=True)
class RegionStudy:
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

    def to_xarray(self):
        """The maps and per-scenario results as an :class:`xarray.Dataset`.

        Returns
        -------
        xarray.Dataset
            ``stable`` and ``spectral_abscissa`` over (extra axes…, ``nu_x``, ``nu_y``)
            (``nu_y`` absent without ``K_y`` adaptation); ``max_stable_nu``,
            ``baseline_stable``, ``observer_gain_norm``, ``model_difference_norm`` over the
            extra axes.  Attributes: ``name``, ``adapt_y``, ``sigma``, the design
            (``lqr_Q``, ``kalman_rho``, ...) and ``config_yaml``.

        Raises
        ------
        ImportError
            When xarray is not installed.

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> r = ocm.region(([[-1.0]], [[1.0]], [[1.0]]), nu_x=[0.1, 1.0])
        >>> ds = r.to_xarray()
        >>> ds["stable"].dims
        ('nu_x', 'nu_y')
        """
        xr = _xarray()
        r = self.result
        extra = [a.name for a in r.extra_axes]
        grid = ["nu_x"] + (["nu_y"] if r.nu_y is not None else [])
        axes = list(r.extra_axes) + [r.nu_x] + ([r.nu_y] if r.nu_y is not None else [])
        coords = {a.name: (a.name, a.values, {"units": a.units, "long_name": a.long_name})
                  for a in axes}
        alpha = r.spectral_abscissa
        data = {
            "spectral_abscissa": (extra + grid, alpha,
                                  {"units": "1/s",
                                   "long_name": "spectral abscissa of A_cl_inf (Eq. 18)"}),
            "stable": (extra + grid, alpha < 0, {"long_name": "A_cl_inf is Hurwitz"}),
            "max_stable_nu": (extra, np.array([sc.max_stable_nu for sc in r.scenarios])
                              .reshape(r.shape),
                              {"long_name": "sup of the stable diagonal nu (inf: unbounded)"}),
            "baseline_stable": (extra, r.stacked("baseline_stable").astype(bool),
                                {"long_name": "non-adaptive LQG loop stable"}),
            "observer_gain_norm": (extra, r.stacked("observer_gain_norm"),
                                   {"long_name": "2-norm of the Kalman gain L"}),
            "model_difference_norm": (extra, r.stacked("model_difference_norm"),
                                      {"long_name": "H_sigma-2 norm of G_p - G_c (Eq. 30)"}),
        }
        attrs = {"name": r.name, "adapt_y": int(r.adapt_y), "sigma": float(r.sigma),
                 **_design_attrs(self.config), "config_yaml": r.config_yaml}
        return xr.Dataset(data, coords=coords, attrs=attrs)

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
        from ..workflows.region import region_summary
        return write_region(self.result, path, summary=region_summary(self.result))


@dataclass(frozen=True)
class DelayStudy:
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

    def to_xarray(self):
        """Delay margins as an :class:`xarray.Dataset`.

        Returns
        -------
        xarray.Dataset
            ``delay_margin`` [s], ``omega`` [rad/s] and ``status`` over (extra axes…,
            ``nu``) or (…, ``nu_x``, ``nu_y``); attributes ``name``, ``delay_at``, the design
            and ``config_yaml``.

        Raises
        ------
        ImportError
            When xarray is not installed.

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> d = ocm.delay_margin(([[-1.0]], [[1.0]], [[1.0]]), nu=[1.0, 2.0])
        >>> d.to_xarray()["delay_margin"].dims
        ('nu',)
        """
        xr = _xarray()
        r = self.result
        axes = list(r.extra_axes) + list(r.nu_axes)
        dims = [a.name for a in axes]
        coords = {a.name: (a.name, a.values, {"units": a.units, "long_name": a.long_name})
                  for a in axes}
        data = {"delay_margin": (dims, self.delay_margin,
                                 {"units": "s", "long_name": "time-delay margin t_d (Eq. 22)"}),
                "omega": (dims, self.omega, {"units": "rad/s", "long_name": "crossing frequency"}),
                "status": (dims, self.status.astype(str), {"long_name": "margin kind"})}
        attrs = {"name": r.name, "delay_at": r.at, **_design_attrs(self.config),
                 "config_yaml": r.config_yaml}
        return xr.Dataset(data, coords=coords, attrs=attrs)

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
        from ..workflows.delay_margin import delay_summary
        return write_delay(self.result, path, summary=delay_summary(self.result))


@dataclass(frozen=True)
class SimulationStudy:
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

    def to_xarray(self):
        """The histories as an :class:`xarray.Dataset` over ``time``.

        Returns
        -------
        xarray.Dataset
            ``x``, ``x_hat``, ``y``, ``u``, ``u_applied``, ``K_x``, ``K_y`` over ``time`` and
            their component dimensions; attributes ``growth_rate``, ``diverged``, ``nu_x``,
            ``nu_y``, ``tau``, ``dt``, the design and ``config_yaml``.

        Raises
        ------
        ImportError
            When xarray is not installed.

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> s = ocm.simulate(([[-1.0]], [[1.0]], [[1.0]]), nu=0.1, gamma=10.0, t_final=2.0,
        ...                  x0=[1.0])
        >>> s.to_xarray()["y"].dims
        ('time', 'output')
        """
        xr = _xarray()
        r = self.result
        data = {"x": (("time", "plant_state"), r.x[0], {"long_name": "plant state"}),
                "x_hat": (("time", "state"), r.x_hat[0], {"long_name": "observer state"}),
                "y": (("time", "output"), r.y[0], {"long_name": "plant output"}),
                "u": (("time", "input"), r.u[0], {"long_name": "commanded input (Eq. 5)"}),
                "u_applied": (("time", "input"), r.u_applied[0],
                              {"long_name": "input reaching the plant"}),
                "K_x": (("time", "input", "state"), r.K_x[0], {"long_name": "adaptive gain K_x"}),
                "K_y": (("time", "input", "output"), r.K_y[0],
                        {"long_name": "adaptive gain K_y"})}
        p = self.run.params
        attrs = {"name": self.run.name, "growth_rate": self.growth_rate,
                 "diverged": int(self.diverged), "nu_x": p["nu_x"], "nu_y": p["nu_y"],
                 "tau": p["tau"], "dt": float(r.dt), **_design_attrs(self.config),
                 "config_yaml": _config_yaml(self.config)}
        coords = {"time": ("time", r.t, {"units": "s", "long_name": "time"})}
        return xr.Dataset(data, coords=coords, attrs=attrs)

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
        from ..sweeps.simulation import case_summary
        summary = {"name": self.config.name, "cases": [case_summary(self.run, self.result)]}
        return write_simulation(self.config.name, _config_yaml(self.config), [self.run],
                                [self.result], path, summary=summary)


@dataclass(frozen=True)
class FlutterStudy:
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

    def to_xarray(self):
        """The flutter result as an :class:`xarray.Dataset`.

        Returns
        -------
        xarray.Dataset
            Wing: ``growth_rate`` over ``speed``, attributes ``flutter_speed``,
            ``flutter_omega``, ``divergence_speed`` (NaN: none), ``density``.  Aircraft:
            ``growth_rate`` and ``stable`` over (``n_modes``, ``mach``, ``altitude_ft``),
            ``flutter_mach`` and ``flutter_omega`` over (``n_modes``, ``altitude_ft``).

        Raises
        ------
        ImportError
            When xarray is not installed.

        Examples
        --------
        >>> import numpy as np, ocmsweep as ocm
        >>> f = ocm.flutter(ocm.models.wing(preset="goland"), density=1.225,
        ...                 speed=np.linspace(50, 300, 11))
        >>> f.to_xarray()["growth_rate"].dims
        ('speed',)
        """
        xr = _xarray()
        r = self.result
        if isinstance(r, AircraftFlutterResult):
            axes = (r.n_modes, r.mach, r.altitude)
            coords = {a.name: (a.name, a.values, {"units": a.units, "long_name": a.long_name})
                      for a in axes}
            dims = ["n_modes", "mach", "altitude_ft"]
            data = {"growth_rate": (dims, r.growth, {"units": "1/s"}),
                    "stable": (dims, r.growth < 0, {}),
                    "flutter_mach": (["n_modes", "altitude_ft"], r.flutter_mach, {}),
                    "flutter_omega": (["n_modes", "altitude_ft"], r.omega, {"units": "rad/s"})}
            attrs = {"name": r.name, "fuel_fraction": r.fuel_fraction,
                     "config_yaml": r.config_yaml}
            return xr.Dataset(data, coords=coords, attrs=attrs)
        s = r.speed
        coords = {"speed": ("speed", s.values, {"units": s.units, "long_name": s.long_name})}
        data = {"growth_rate": (["speed"], r.growth,
                                {"units": "1/s",
                                 "long_name": "largest real part of the elastic eigenvalues"})}
        attrs = {"name": r.name, "density": r.density, "config_yaml": r.config_yaml,
                 **{k: np.nan if getattr(r, k) is None else float(getattr(r, k))
                    for k in ("flutter_speed", "flutter_omega", "divergence_speed")}}
        return xr.Dataset(data, coords=coords, attrs=attrs)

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
        from ..workflows.flutter import flutter_summary
        return write_flutter(self.result, path, summary=flutter_summary(self.result))

    def _wing(self) -> WingFlutterResult:
        if not isinstance(self.result, WingFlutterResult):
            raise AttributeError("flutter_speed/divergence_speed belong to a wing; an aircraft "
                                 "map has flutter_mach and flutter_omega")
        return self.result


def _xarray():
    try:
        import xarray
    except ImportError:
        raise ImportError("to_xarray() needs the optional package xarray: "
                          "pip install xarray") from None
    return xarray


def _design_attrs(cfg: Config) -> dict:
    """The design as flat attributes (matrices as their YAML text, rho NaN for no LTR)."""
    import json
    d = cfg.design.model_dump(mode="json")
    rho = d["kalman"]["rho"]
    return {"lqr_Q": json.dumps(d["lqr"]["Q"]), "lqr_R": json.dumps(d["lqr"]["R"]),
            "kalman_Q": json.dumps(d["kalman"]["Q"]), "kalman_R": json.dumps(d["kalman"]["R"]),
            "kalman_rho": np.nan if rho is None else float(rho),
            "lyapunov_Q": json.dumps(d["lyapunov_Q"]), "adapt_y": int(d["adapt_y"]),
            "reference_A": json.dumps(d["reference_A"]), "adapt_mask": json.dumps(d["adapt_mask"])}


def _config_yaml(cfg: Config) -> str:
    from ..config.spec import config_to_yaml
    return config_to_yaml(cfg)
