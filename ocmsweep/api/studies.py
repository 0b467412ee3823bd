"""The public analysis functions: ``region``, ``delay_margin``, ``simulate``, ``flutter``.

Each takes a model (python-control ``StateSpace``, :class:`~ocmsweep.models.LinearModel`,
a tuple ``(A, B, C[, D])`` or a generator of :mod:`ocmsweep.models`) with design options
mirroring the YAML schema, or a :class:`~ocmsweep.config.Config` (or a YAML path).  It
builds the config the YAML would give and runs the sweep the CLI runs, in this process by
default (``jobs=1``), and returns a typed result (:mod:`ocmsweep.api.results`).  Nothing is
written unless you call ``.save(path)``.
"""

from __future__ import annotations

from typing import Callable, Optional

import numpy as np

from ..defaults import API_JOBS
from ..config.limits import check_config_size
from ..config.spec import Config
from ..errors import ConfigError
from ..models.builtin import BuiltinModel
from ..sweeps.delay import run_delay
from ..sweeps.engine import Backend
from ..sweeps.budget import check_cases
from ..sweeps.flutter import run_flutter, validate_flutter
from ..sweeps.region import run_region
from ..sweeps.simulation import resolve_cases, run_cases
from .configure import coerce_config, design_section, suggest_keywords
from .results import DelayStudy, FlutterStudy, RegionStudy, SimulationStudy

__all__ = ["region", "delay_margin", "simulate", "flutter"]


@suggest_keywords
def region(model, *, plant=None, perturbation: Optional[dict] = None, nu_x=None, nu_y=None,
           sweep: Optional[dict] = None, lqr: Optional[dict] = None,
           kalman: Optional[dict] = None, lyapunov_Q=None, reference_A=None,
           adapt_y: Optional[bool] = None, adapt_mask=None, norm: Optional[dict] = None,
           lyapunov: Optional[dict] = None, name: str = "region", jobs: int = API_JOBS,
           progress: Optional[Callable[[int, int], None]] = None) -> RegionStudy:
    """Exact stable region of the asymptotic OCM loop ``A_cl∞`` (Eq. 18) over ν.

    Parameters
    ----------
    model : control.StateSpace, LinearModel, tuple, BuiltinModel, Config or str
        The controller's model ``(A_c, B_c, C_c, D_c)``; or a whole config (a
        :class:`~ocmsweep.config.Config` or a YAML path), then no other model or design
        keyword may be given.
    plant : same model forms, optional
        The true plant (default: the model).
    perturbation : dict, optional
        ``{"delta_A": ..., "delta_B": ..., "delta_C": ..., "delta_D": ...}`` applied to the
        plant (Section III.B), as ``plant.perturbation`` in YAML.
    nu_x : array_like or dict, optional
        The ``nu_x`` axis (values > 0, or ``{"log": [lo, hi], "num": N}``); default
        ``{log: [1e-3, 1e3], num: 201}``.
    nu_y : array_like or dict, optional
        The ``nu_y`` axis; default the ``nu_x`` axis.
    sweep : dict, optional
        Further ``sweep`` keys: ``delta_A`` … ``delta_D`` and ``rho`` axes (a ``rho`` value
        ``None`` is no LTR), ``diagonal``.
    lqr : dict, optional
        ``{"Q": ..., "R": ...}`` LQR weights (default identity); a matrix is a nested list or
        array, ``"identity"``, a scalar (times identity) or ``{"diag": [...]}``.
    kalman : dict, optional
        ``{"Q": ..., "R": ..., "rho": ...}`` Kalman weights (default identity) and LTR
        ``rho`` (Eq. 31; default ``None``, no LTR).
    lyapunov_Q : array_like or str, optional
        ``Q`` of the reference-model Lyapunov equation (default identity).
    reference_A : array_like, optional
        Explicit Hurwitz reference model ``A_ref`` (default ``A_c + B_c K_lqr``, Eq. 4).
    adapt_y : bool, optional
        ``False`` drops the ``K_y`` term (then ``s = 1/nu_x``, Eq. 50); default ``True``.
    adapt_mask : list, optional
        Diagonal of ``G_x`` (0/1 per state, or state/group names; Eq. 50).
    norm : dict, optional
        ``{"sigma": ...}`` or ``{"margin": ...}`` of the model-difference norm (Eq. 30).
    lyapunov : dict, optional
        ``{"R": ..., "ideal": "observer" | "plant"}`` of the Lyapunov bounds (Eqs. 8-14).
    name : str
        Name of the study (file names, titles).
    jobs : int
        Worker processes for the scenarios (1: this process; results are bit-identical).
    progress : callable, optional
        ``progress(done, total)`` after each chunk of scenarios.

    Returns
    -------
    RegionStudy

    Raises
    ------
    ConfigError
        For bad input, with the YAML key path (``design.lqr.Q: ...``).
    DesignError
        When the LQR/Kalman design fails.

    Examples
    --------
    >>> import numpy as np, control as ct, ocmsweep as ocm
    >>> m = ct.ss([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]], 0)
    >>> p = ocm.perturb(m, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
    >>> r = ocm.region(m, plant=p, nu_x=np.logspace(-3, 3, 31))
    >>> r.nu_critical.round(6)
    array([1.176743])
    """
    design = design_section(lqr=lqr, kalman=kalman, lyapunov_Q=lyapunov_Q,
                            reference_A=reference_A, adapt_y=adapt_y, adapt_mask=adapt_mask)
    given = {"plant": plant, "perturbation": perturbation, "nu_x": nu_x, "nu_y": nu_y,
             "sweep": sweep, "norm": norm, "lyapunov": lyapunov, **design}
    cfg = coerce_config(model, name=name, given=given, plant=plant, perturbation=perturbation,
                        design=design, sweep=_sweep(sweep, nu_x=nu_x, nu_y=nu_y), norm=norm,
                        lyapunov=lyapunov)
    check_config_size(cfg, "region")             # the CLI's limits, before allocating
    return RegionStudy(config=cfg, result=run_region(cfg, backend=_backend(jobs),
                                                     progress=progress))


@suggest_keywords
def delay_margin(model, *, plant=None, perturbation: Optional[dict] = None, nu=None,
                 sweep: Optional[dict] = None, at: Optional[str] = None,
                 method: Optional[str] = None, lqr: Optional[dict] = None,
                 kalman: Optional[dict] = None, lyapunov_Q=None, reference_A=None,
                 adapt_y: Optional[bool] = None, adapt_mask=None, name: str = "delay",
                 jobs: int = API_JOBS,
                 progress: Optional[Callable[[int, int], None]] = None) -> DelayStudy:
    """Time-delay margins ``t_d`` [s] of ``A_cl∞`` on ``nu_x = nu_y = nu`` (Eq. 22, Fig. 1).

    Parameters
    ----------
    model : control.StateSpace, LinearModel, tuple, BuiltinModel, Config or str
        The controller's model, or a whole config (see :func:`region`).
    plant : same model forms, optional
        The true plant (default: the model).
    perturbation : dict, optional
        ``delta_A`` … ``delta_D`` applied to the plant.
    nu : array_like or dict, optional
        The diagonal ``nu`` points (> 0), as the ``sweep.nu_x`` axis; default
        ``{log: [1e-3, 1e3], num: 201}``.
    sweep : dict, optional
        Further ``sweep`` keys (``delta_*``, ``rho`` axes).
    at : {"both", "plant"}, optional
        Where the delay acts: plant and observer inputs (default, Eq. 22) or plant only.
    method : {"auto", "pencil", "frequency"}, optional
        Margin method (default ``auto``).
    lqr : dict, optional
        LQR weights, as :func:`region`.
    kalman : dict, optional
        Kalman weights and LTR ``rho``, as :func:`region`.
    lyapunov_Q : array_like or str, optional
        As :func:`region`.
    reference_A : array_like, optional
        As :func:`region`.
    adapt_y : bool, optional
        As :func:`region`; without ``K_y`` the margin is over ``nu_x``.
    adapt_mask : list, optional
        As :func:`region`.
    name : str
        Name of the study.
    jobs : int
        Worker processes for the scenarios (1: this process).
    progress : callable, optional
        ``progress(done, total)`` after each chunk of scenarios.

    Returns
    -------
    DelayStudy

    Raises
    ------
    ConfigError
        For bad input, with the YAML key path (``sweep.nu_x`` for ``nu``).

    Examples
    --------
    >>> import control as ct, ocmsweep as ocm
    >>> m = ct.ss([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]], 0)
    >>> p = ocm.perturb(m, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
    >>> d = ocm.delay_margin(m, plant=p, nu=[0.1])
    >>> d.delay_margin.round(6)
    array([0.043655])
    """
    design = design_section(lqr=lqr, kalman=kalman, lyapunov_Q=lyapunov_Q,
                            reference_A=reference_A, adapt_y=adapt_y, adapt_mask=adapt_mask)
    delay = {k: v for k, v in (("at", at), ("method", method)) if v is not None} or None
    given = {"plant": plant, "perturbation": perturbation, "nu": nu, "sweep": sweep,
             "at": at, "method": method, **design}
    cfg = coerce_config(model, name=name, given=given, plant=plant, perturbation=perturbation,
                        design=design, sweep=_sweep(sweep, names={"nu_x": "nu"}, nu_x=nu),
                        delay=delay)
    check_config_size(cfg, "delay-margin")       # the CLI's limits, before allocating
    return DelayStudy(config=cfg, result=run_delay(cfg, backend=_backend(jobs),
                                                   progress=progress))


@suggest_keywords
def simulate(model, *, plant=None, perturbation: Optional[dict] = None, nu=None, nu_x=None,
             nu_y=None, gamma=None, gamma_x=None, gamma_y=None, gamma_scale=None, tau=None,
             t_final=None, x0=None, x_hat0=None, rho=None, limits: Optional[dict] = None,
             command: Optional[dict] = None, observer_input: Optional[str] = None, dt=None,
             record_every=None, divergence_threshold=None, growth_fraction=None,
             method: Optional[str] = None, rtol=None, atol=None,
             lqr: Optional[dict] = None, kalman: Optional[dict] = None, lyapunov_Q=None,
             reference_A=None, adapt_y: Optional[bool] = None, adapt_mask=None,
             name: str = "run") -> SimulationStudy:
    """Simulate the adaptive OCM loop (Eqs. 1-7) with finite learning rates Γ.

    Parameters
    ----------
    model : control.StateSpace, LinearModel, tuple, BuiltinModel, Config or str
        The controller's model; or a config whose ``simulation`` section has exactly one
        case.
    plant : same model forms, optional
        The true plant (default: the model).
    perturbation : dict, optional
        ``delta_A`` … ``delta_D`` applied to the plant.
    nu : float, optional
        ``nu_x = nu_y = nu`` (≥ 0; 0 is MRAC).  Default 0.
    nu_x : float, optional
        ``nu_x`` alone (instead of ``nu``).
    nu_y : float, optional
        ``nu_y`` alone (default ``nu_x``).
    gamma : float or array_like, optional
        Learning rate for both ``Γ_x`` and ``Γ_y`` (scalar × I, diagonal list or matrix;
        only ``Γ_x`` when ``adapt_y`` is false).
    gamma_x : float or array_like, optional
        ``Γ_x`` (instead of ``gamma``); default 0 (no adaptation).
    gamma_y : float or array_like, optional
        ``Γ_y`` (instead of ``gamma``).
    gamma_scale : float, optional
        Factor on both Γ (default 1).
    tau : float, optional
        Input delay [s] at the plant and observer inputs (default 0).
    t_final : float, optional
        Run length [s] (default 10).
    x0 : array_like, optional
        Initial plant state (default zeros; a regulator then needs a command).
    x_hat0 : array_like, optional
        Initial observer state (default zeros).
    rho : float, optional
        LTR ``rho`` of this run (Eq. 31); default ``kalman["rho"]``.
    limits : dict, optional
        Input limits as the YAML ``limits`` (``bound``, ``lower``/``upper``, ``chains``,
        ``eq33``).
    command : dict, optional
        A tracking command as the YAML ``command`` (``kind: step | doublet | samples``).
    observer_input : {"commanded", "applied"}, optional
        What input the observer sees (default the commanded one).
    dt : float, optional
        Integration step [s] (default from the loop's time scales).
    record_every : int, optional
        Store every k-th step (default 1).
    divergence_threshold : float, optional
        The run stops when ``‖[x; x̂; x_ref]‖`` exceeds it (default 1e8).
    growth_fraction : float, optional
        Last part of the run used for the growth rate (default 0.5).
    method : {"fixed", "adaptive"}, optional
        Integrator (default "fixed", the splitting engine); "adaptive" is the
        error-controlled engine (RODAS5P for small loops: faster than scipy's LSODA on the
        Fig. 5 run, see ``docs/simulation.md``).
    rtol, atol : float, optional
        Tolerances of the adaptive engine (default 3e-6, 1e-9).
    lqr : dict, optional
        LQR weights, as :func:`region`.
    kalman : dict, optional
        Kalman weights and LTR ``rho``, as :func:`region`.
    lyapunov_Q : array_like or str, optional
        As :func:`region`.
    reference_A : array_like, optional
        As :func:`region`.
    adapt_y : bool, optional
        As :func:`region`.
    adapt_mask : list, optional
        As :func:`region`.
    name : str
        Name of the run.

    Returns
    -------
    SimulationStudy

    Raises
    ------
    ConfigError
        For bad input, with the YAML key path (``simulation.cases.0.x0: ...``).

    Examples
    --------
    >>> import control as ct, ocmsweep as ocm
    >>> m = ct.ss([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]], 0)
    >>> p = ocm.perturb(m, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
    >>> s = ocm.simulate(m, plant=p, nu=0.1, gamma=1e4, t_final=10.0, x0=[10.0, -1.0])
    >>> s.growth_rate < 0
    True
    """
    design = design_section(lqr=lqr, kalman=kalman, lyapunov_Q=lyapunov_Q,
                            reference_A=reference_A, adapt_y=adapt_y, adapt_mask=adapt_mask)
    if gamma is not None and (gamma_x is not None or gamma_y is not None):
        raise ConfigError("give either gamma or gamma_x/gamma_y", key="gamma")
    if gamma is not None:
        gamma_x = gamma
        gamma_y = gamma if adapt_y is not False else None
    case = {"name": name, "nu": nu, "nu_x": nu_x, "nu_y": nu_y, "gamma_x": gamma_x,
            "gamma_y": gamma_y, "gamma_scale": gamma_scale, "tau": tau, "t_final": t_final,
            "x0": x0, "x_hat0": x_hat0, "limits": limits, "command": command,
            "observer_input": observer_input, "dt": dt, "record_every": record_every,
            "divergence_threshold": divergence_threshold, "growth_fraction": growth_fraction,
            "method": method, "rtol": rtol, "atol": atol, "allow_divergence": True}
    if rho is not None:
        case["rho"] = rho
    given = {k: v for k, v in case.items() if k not in ("name", "allow_divergence")}
    cfg = coerce_config(model, name=name,
                        given={"plant": plant, "perturbation": perturbation, **given, **design},
                        plant=plant, perturbation=perturbation, design=design,
                        simulation={"cases": [{k: v for k, v in case.items()
                                               if v is not None}]})
    if cfg.simulation is None or len(cfg.simulation.cases) != 1:
        raise ConfigError("simulate(config) needs a simulation section with exactly one case "
                          "(use ocmsweep simulate for several)", key="simulation.cases")
    runs = resolve_cases(cfg)
    check_cases(runs, cfg.resources, check=True)    # the CLI's limits, before allocating
    return SimulationStudy(config=cfg, run=runs[0], result=run_cases(runs)[0])


@suggest_keywords
def flutter(model, *, density: Optional[float] = None, speed=None, mach=None,
            altitude_ft=None, n_modes=None, name: str = "flutter",
            jobs: int = API_JOBS) -> FlutterStudy:
    """Open-loop flutter: a wing's flutter and divergence speed, or an aircraft's map.

    Parameters
    ----------
    model : BuiltinModel, Config or str
        :func:`ocmsweep.models.wing` (flutter speed at ``density``; a wing given without
        ``speed``/``density`` gets the lowest speed of the axis and ``density`` as the
        flight condition of its state-space model, which the search does not use) or
        :func:`ocmsweep.models.gtm_like` (flutter Mach over a Mach × altitude grid), or a
        config with a ``flutter`` section.
    density : float, optional
        Air density [kg/m^3] (wing).
    speed : array_like or dict, optional
        Evenly spaced airspeeds [m/s] (wing), e.g. ``np.linspace(50, 300, 60)`` or
        ``{"linear": [50, 300], "num": 60}``; the search brackets the first crossing on this
        grid and refines it.
    mach : array_like or dict, optional
        Mach axis in (0, 1) (aircraft).
    altitude_ft : array_like or dict, optional
        Altitude axis [ft] (aircraft).
    n_modes : list of int, optional
        Mode counts of the aircraft map (default the model's ``n_modes``).
    name : str
        Name of the study.
    jobs : int
        Worker processes for the aircraft altitudes (1: this process).

    Returns
    -------
    FlutterStudy

    Raises
    ------
    ConfigError
        For bad input (``flutter.speed: ...``) or a model that is not a built-in generator.

    Examples
    --------
    >>> import numpy as np, ocmsweep as ocm
    >>> f = ocm.flutter(ocm.models.wing(preset="goland"), density=1.225,
    ...                 speed=np.linspace(50, 300, 60))
    >>> round(f.flutter_speed, 1)
    137.7
    """
    given = {"density": density, "speed": speed, "mach": mach, "altitude_ft": altitude_ft,
             "n_modes": n_modes}
    axis = _even_axis(speed, "flutter.speed")
    fl = {"density": density, "speed": axis, "mach": mach, "altitude_ft": altitude_ft,
          "n_modes": n_modes}
    cfg = coerce_config(_with_flight_condition(model, density, axis), name=name, given=given,
                        flutter={k: v for k, v in fl.items() if v is not None})
    check_config_size(cfg, "flutter")            # the CLI's limits, before allocating
    validate_flutter(cfg)
    return FlutterStudy(config=cfg, result=run_flutter(cfg, backend=_backend(jobs)))


def _sweep(sweep: Optional[dict], names: Optional[dict] = None, **axes) -> dict:
    """The ``sweep`` section: ``sweep`` plus the axes given as keywords (not both)."""
    out = dict(sweep or {})
    for k, v in axes.items():
        if v is None:
            continue
        if k in out:
            raise ConfigError(f"given both as {(names or {}).get(k, k)}= and in sweep=",
                              key=f"sweep.{k}")
        out[k] = v
    return out


def _with_flight_condition(model, density, axis):
    """A wing without ``speed``/``density`` gets the search's density and lowest speed.

    They only define the state-space model of the config's ``model`` section; the flutter
    search itself uses ``flutter.density`` and ``flutter.speed``.
    """
    if not isinstance(model, BuiltinModel) or model.builtin != "wing" or density is None \
            or not isinstance(axis, dict) or "linear" not in axis:
        return model
    if not (isinstance(density, (int, float)) and np.isfinite(density) and density > 0):
        raise ConfigError(f"must be > 0 [kg/m^3], got {density}", key="flutter.density")
    params = dict(model.parameters)
    params.setdefault("speed", float(min(axis["linear"])))
    params.setdefault("density", float(density))
    order = ("wing", "speed", "density", "mach", "n_modes")
    return BuiltinModel("wing", {k: params[k] for k in sorted(params, key=order.index)})


def _even_axis(values, key: str):
    """An evenly spaced list as ``{linear: [lo, hi], num: N}`` (the schema's range axis)."""
    if values is None or isinstance(values, dict) or isinstance(values, Config):
        return values
    v = np.asarray(values, dtype=float).ravel()
    if v.size < 2 or not np.all(np.isfinite(v)):
        raise ConfigError("needs at least 2 finite values", key=key)
    grid = np.linspace(v[0], v[-1], v.size)
    if not np.allclose(v, grid, rtol=1e-9, atol=1e-12 * max(1.0, abs(v).max())):
        raise ConfigError("must be evenly spaced (e.g. np.linspace(lo, hi, n))", key=key)
    return {"linear": [float(v[0]), float(v[-1])], "num": int(v.size)}


def _backend(jobs: int) -> Backend:
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
        raise ConfigError(f"must be an integer >= 1, got {jobs!r}", key="jobs")
    return Backend("loky", jobs=jobs)
