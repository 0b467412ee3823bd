"""Each result type's variables, declared once (:class:`~ocmsweep.io.variables.ResultData`).

``region_data``, ``delay_data``, ``flutter_data``, ``simulation_data`` (the root table of a
simulation file) and ``case_data`` (one simulated case) declare every variable of their
result: the HDF5 writers (:mod:`ocmsweep.io.hdf5`, :mod:`ocmsweep.io.simulation`) write
exactly this, the studies' ``to_xarray()`` return exactly this, and the tables of the CLI
take their columns from the variables with a ``label``.  The ``*_from_data`` functions
rebuild the result from what a file holds (:func:`ocmsweep.io.open_result`).

Explicit flags instead of sentinels:

* ``max_stable_nu_status`` (region): ``bounded`` (``max_stable_nu`` is the exact supremum of
  the stable diagonal ν), ``unbounded`` (stable for every large ν: ``max_stable_nu`` holds the
  largest swept ν, a finite lower bound of the supremum), ``none`` (no stable ν:
  ``max_stable_nu`` is 0, the supremum of the empty set in ν ≥ 0).
* ``ltr`` (a boolean coordinate over ``rho``): False where the ``rho`` value is the "no LTR"
  entry (stored as ``inf``; select it with ``ds.sel(rho=np.inf)`` or ``ds.where(~ds.ltr)``).
* ``status`` (delay margin): ``finite``, ``unstable_at_zero`` (``delay_margin`` 0),
  ``delay_independent`` (``delay_margin`` inf; ``omega`` NaN where no crossing exists).
* ``flutter_found`` (aircraft map): whether a flutter Mach was found in the Mach range
  (wing: ``flutter_found``, ``divergence_found``).
* ``interval_valid``/``boundary_valid`` (region): the valid entries of the ragged lists
  (NaN padded past ``n_intervals``/``n_boundaries``, named in ``count_variable``).
* ``converged`` (simulation, transient): ``not_checked``, ``not_converged``, ``converged``.

The JSON summaries take their rows from these declarations (:mod:`ocmsweep.io.summary`) with
the headline variables of each kind (``*_SUMMARY``).
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np

from ..config.spec import ResolvedAxis
from ..sweeps.delay import STATUS_CODES, DelayResult, DelayScenarioResult
from ..sweeps.flutter import AircraftFlutterResult, WingFlutterResult
from ..sweeps.region import (LyapunovReading, LyapunovSummary, RegionResult,
                             ScenarioResult)
from .variables import ResultData, Variable

__all__ = ["region_data", "delay_data", "flutter_data", "simulation_data", "case_data",
           "region_from_data", "delay_from_data", "flutter_from_data", "axis_variable",
           "BOUND_LABELS", "MAX_NU_STATUS", "AXIS_LABELS", "common_attrs", "LABELS",
           "REGION_COLUMNS", "DELAY_COLUMNS", "AIRCRAFT_COLUMNS", "WING_COLUMNS",
           "SIMULATION_COLUMNS", "CASE_OUTCOMES", "max_nu_status", "case_from_data",
           "transient_data", "transient_from_data", "TRANSIENT_LABELS", "per_scenario",
           "REGION_SUMMARY", "DELAY_SUMMARY", "AIRCRAFT_SUMMARY", "WING_SUMMARY",
           "SIMULATION_SUMMARY", "TRANSIENT_SUMMARY", "TRANSIENT_COLUMNS",
           "CASE_PARAMETERS",
           "verify_data", "verify_from_data", "VERIFY_LABELS", "VERIFY_COLUMNS",
           "VERIFY_BOUNDARY_COLUMNS", "VERIFY_CHECKED"]

#: Labels of the ``bound`` axis of interval variables.
BOUND_LABELS = ("lower", "upper")

#: Flags of ``max_stable_nu_status``.
MAX_NU_STATUS = ((0, "bounded"), (1, "unbounded"), (2, "none"))

#: Short labels of the config axes (their explanations go to ``description``).
AXIS_LABELS = {"nu_x": "nu_x", "nu_y": "nu_y", "nu": "nu", "rho": "LTR rho",
               "delta_A": "delta_A", "delta_B": "delta_B", "delta_C": "delta_C",
               "delta_D": "delta_D", "mach": "Mach", "altitude_ft": "altitude",
               "n_modes": "elastic modes", "speed": "speed", "tau": "delay tau",
               "gamma_scale": "Gamma scale"}

#: Table labels (headers) of the variables that are table columns; their CSV name is the
#: variable name.  The CLI tables, the studies' repr and ``ResultData.table_columns`` use it.
LABELS = {
    # region (one row per scenario)
    "baseline_stable": "baseline", "nu_diagonal_stable": "stable ν (ν_x = ν_y)",
    "nu_critical": "critical ν", "max_stable_nu": "max stable ν",
    "max_stable_nu_status": "max ν status",
    "observer_gain_norm": "‖L‖₂", "model_difference_norm": "‖G_p − G_c‖_σ2",
    # delay margin (one row per point)
    "nu_x": "ν_x", "nu_y": "ν_y", "delay_margin": "t_d [s]", "omega": "ω [rad/s]",
    "status": "status",
    # flutter
    "n_modes": "modes", "altitude_ft": "altitude [ft]", "flutter_mach": "flutter Mach",
    "flutter_omega": "flutter ω [rad/s]", "density": "ρ [kg/m³]",
    "flutter_speed": "flutter speed [m/s]",
    "divergence_speed": "divergence speed [m/s]",
    # simulation (one row per case)
    "case": "case", "tau": "τ [s]", "gamma_scale": "Γ scale", "gamma_x_norm": "‖Γ_x‖",
    "rho": "ρ (LTR)",
    "t_final": "t_final [s]", "growth_rate": "growth [1/s]", "max_abs_output": "max |y|",
    "final_gain_norm": "‖K‖ final", "frozen_abscissa": "frozen α [1/s]",
    "diverged": "diverged",
    "diverged_time": "diverged at [s]", "dt": "dt [s]", "converged": "converged",
    # transient (one row per grid point; tau, gamma_scale, growth_rate, final_gain_norm and
    # diverged as above)
    "nu": "ν", "peak_abs_u": "peak |u|", "peak_abs_y": "peak |y|",
    "settling_time": "settling [s]", "control_activity": "activity",
    "step_change": "change vs 2 dt",
}


#: The declared table columns of each result (in table order, after the scenario axes).
REGION_COLUMNS = ("baseline_stable", "nu_diagonal_stable", "nu_critical", "max_stable_nu",
                  "max_stable_nu_status", "observer_gain_norm", "model_difference_norm")
DELAY_COLUMNS = ("nu_x", "nu_y", "delay_margin", "omega", "status")
AIRCRAFT_COLUMNS = ("n_modes", "altitude_ft", "flutter_mach")
WING_COLUMNS = ("density", "flutter_speed", "flutter_omega", "divergence_speed")
SIMULATION_COLUMNS = ("case", "nu_x", "nu_y", "tau", "gamma_scale", "gamma_x_norm", "rho",
                      "t_final",
                      "growth_rate", "max_abs_output", "final_gain_norm", "frozen_abscissa",
                      "diverged", "diverged_time", "dt", "converged")
TRANSIENT_COLUMNS = ("tau", "gamma_scale", "nu", "peak_abs_u", "peak_abs_y", "settling_time",
                     "control_activity", "final_gain_norm", "growth_rate", "diverged",
                     "step_change", "converged")


#: The headline variables of each result's JSON summary, per row (a name, or ``(JSON key,
#: variable)``; ``params``: the row's scenario axes), read off the declaration by
#: :func:`ocmsweep.io.summary.summary_rows`.
REGION_SUMMARY = ("params", "s_stable", "nu_diagonal_stable", "nu_critical", "max_stable_nu",
                  "max_stable_nu_status", "baseline_stable", "observer_gain_norm",
                  "model_difference_norm")
DELAY_SUMMARY = ("nu_x", "nu_y", "params", "delay_margin", "omega",
                 "status")
AIRCRAFT_SUMMARY = ("altitude_ft", "flutter_mach", ("omega", "flutter_omega"), "n_modes")
WING_SUMMARY = ("flutter_speed", "flutter_omega", "divergence_speed", "density")
SIMULATION_SUMMARY = (("name", "case"), "growth_rate", "max_abs_output", "final_gain_norm",
                      "diverged", "diverged_time", "diverged_norm", "frozen_abscissa", "nu_x",
                      "nu_y", "tau", "gamma_scale", "rho", "gamma_x_norm", "gamma_y_norm",
                      "t_final", "t_end", "dt", "n_steps", "allow_divergence", "dt_check",
                      "max_relative_change", "converged")
TRANSIENT_SUMMARY = ("tau", "gamma_scale", "nu", "peak_abs_u", "peak_abs_y", "settling_time",
                     "control_activity", "final_gain_norm", "growth_rate", "diverged",
                     "step_change", "converged")


def _labelled(d: ResultData, columns) -> ResultData:
    """``d`` with the table ``label`` of :data:`LABELS` on the variables in ``columns``."""
    def lab(v):
        return replace(v, label=LABELS[v.name]) if v.name in columns else v
    return replace(d, coords=tuple(map(lab, d.coords)), data_vars=tuple(map(lab, d.data_vars)))


def common_attrs(kind: str, name: str, config_yaml: str) -> dict:
    """The attributes every result carries (``title``, ``name``, ``kind``, ``config_yaml``).

    Parameters
    ----------
    kind : str
        Result kind (``region``, ``delay_margin``, ...).
    name : str
        The study's name.
    config_yaml : str
        The resolved config as YAML text.

    Returns
    -------
    dict

    Examples
    --------
    >>> common_attrs("region", "demo", "name: demo")["title"]
    'ocmsweep region: demo'
    """
    return {"title": f"ocmsweep {kind}: {name}", "name": name, "kind": kind,
            "config_yaml": config_yaml}


def axis_variable(a: ResolvedAxis) -> Variable:
    """A sweep axis as an index coordinate: short ``long_name``, the long one as description.

    Parameters
    ----------
    a : ResolvedAxis
        A config axis (values, units, long name).

    Returns
    -------
    Variable

    Examples
    --------
    >>> v = axis_variable(ResolvedAxis("rho", np.array([np.inf, 1.0]), "1", "LTR parameter"))
    >>> v.long_name, v.description
    ('LTR rho', 'LTR parameter')
    """
    values = np.asarray(a.values)
    if a.name == "n_modes":
        values = np.rint(values).astype(np.int64)
    short = AXIS_LABELS.get(a.name, a.long_name)
    return Variable(a.name, (a.name,), values, a.units, short,
                    a.long_name if a.long_name != short else "", json="finite")


def _axis_of(data: ResultData, name: str) -> ResolvedAxis:
    v = data.variable(name)
    return ResolvedAxis(name, np.asarray(v.values, dtype=float), v.units,
                        v.description or v.long_name)


def _flag(name, dims, values, long_name, description, flags) -> Variable:
    return Variable(name, tuple(dims), np.asarray(values, dtype=np.int8), "1", long_name,
                    description, flags=tuple(flags))


def _bool(name, dims, values, long_name, description,
          meanings=("false", "true")) -> Variable:
    return Variable(name, tuple(dims), np.asarray(values, dtype=bool), "1", long_name,
                    description, flags=((0, meanings[0]), (1, meanings[1])))


# ---- region ---------------------------------------------------------------------------------


def max_nu_status(nu_diagonal_stable: np.ndarray, nu_top: float) -> tuple[float, int]:
    """``(max_stable_nu, status)`` of one scenario (see the module docstring).

    Parameters
    ----------
    nu_diagonal_stable : ndarray, shape (k, 2)
        Exact stable intervals of the diagonal nu.
    nu_top : float
        Largest swept nu (the value where unbounded).

    Returns
    -------
    tuple of (float, int)

    Examples
    --------
    >>> max_nu_status(np.array([[0.0, 1.5]]), 1e3), max_nu_status(np.empty((0, 2)), 1e3)
    ((1.5, 0), (0.0, 2))
    >>> max_nu_status(np.array([[0.0, np.inf]]), 1e3)
    (1000.0, 1)
    """
    iv = np.asarray(nu_diagonal_stable, dtype=float).reshape(-1, 2)
    if iv.size == 0:
        return 0.0, 2
    sup = float(iv[:, 1].max())
    if np.isinf(sup):
        return float(nu_top), 1
    return sup, 0


def region_data(r: RegionResult) -> ResultData:
    """The declared variables of a region sweep (Eq. 18).

    Maps over (extra axes…, ``nu_y``, ``nu_x``) — ``nu_x`` last, so xarray's 2-D ``plot()``
    puts ν_x on the horizontal axis; per-scenario results over the extra axes; ragged lists
    (stable intervals, boundaries) NaN-padded along ``interval``/``boundary`` with their
    counts in ``n_intervals``/``n_boundaries``.

    Parameters
    ----------
    r : RegionResult

    Returns
    -------
    ResultData

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.region import run_region
    >>> cfg = parse_config({"name": "toy", "model": {"A": [[-1]], "B": [[1]], "C": [[1]]},
    ...                     "sweep": {"nu_x": [0.1, 1.0], "rho": [None, 1.0]}})
    >>> d = region_data(run_region(cfg, jobs=1))
    >>> d.variable("stable").dims, d["ltr"].tolist()
    (('rho', 'nu_y', 'nu_x'), [False, True])
    """
    extra = [a.name for a in r.extra_axes]
    shape = r.shape
    coords = [axis_variable(a) for a in r.extra_axes]
    for a in r.extra_axes:
        if a.name == "rho":
            coords.append(_bool("ltr", ["rho"], np.isfinite(a.values), "LTR applied",
                                "False for the no-LTR entry of the rho axis (stored as inf)",
                                ("no_ltr", "ltr")))
    grid = (["nu_y"] if r.nu_y is not None else []) + ["nu_x"]
    if r.nu_y is not None:
        coords.append(axis_variable(r.nu_y))
    coords.append(axis_variable(r.nu_x))

    def to_grid(a):                   # (extra…, nu_x, nu_y) -> (extra…, nu_y, nu_x)
        a = np.asarray(a)
        return np.swapaxes(a, -1, -2) if r.nu_y is not None else a

    k_int = max(1, max(s.s_stable.shape[0] for s in r.scenarios))
    k_bnd = max(1, max(s.s_boundaries.size for s in r.scenarios))
    coords += [
        Variable("interval", ("interval",), np.arange(k_int), "1", "interval index",
                 "index of a stable interval (sorted; valid where interval_valid, the first "
                 "n_intervals)"),
        Variable("bound", ("bound",), np.array(BOUND_LABELS, dtype=object), "1",
                 "interval bound", "lower or upper end of an interval"),
        Variable("boundary", ("boundary",), np.arange(k_bnd), "1", "boundary index",
                 "index of a stability boundary (sorted; valid where boundary_valid, the "
                 "first n_boundaries)"),
    ]
    n_int = per_scenario(r, lambda sc: sc.s_stable.shape[0], np.int64)
    n_bnd = per_scenario(r, lambda sc: sc.s_boundaries.size, np.int64)
    coords += [
        _bool("interval_valid", extra + ["interval"], np.arange(k_int) < n_int[..., None],
              "valid interval", "True for the first n_intervals entries along interval (the "
              "rest is NaN padding): ds.nu_diagonal_stable.where(ds.interval_valid)",
              ("padding", "valid")),
        _bool("boundary_valid", extra + ["boundary"], np.arange(k_bnd) < n_bnd[..., None],
              "valid boundary", "True for the first n_boundaries entries along boundary (the "
              "rest is NaN padding): ds.nu_critical.where(ds.boundary_valid)",
              ("padding", "valid"))]
    s_iv = np.full(shape + (k_int, 2), np.nan)
    nu_iv = np.full(shape + (k_int, 2), np.nan)
    s_b = np.full(shape + (k_bnd,), np.nan)
    nu_c = np.full(shape + (k_bnd,), np.nan)
    for i, sc in enumerate(r.scenarios):
        idx = np.unravel_index(i, shape) if shape else ()
        s_iv[idx][: sc.s_stable.shape[0]] = sc.s_stable
        nu_iv[idx][: sc.nu_diagonal_stable.shape[0]] = sc.nu_diagonal_stable
        s_b[idx][: sc.s_boundaries.size] = sc.s_boundaries
        nu_c[idx][: sc.nu_critical.size] = sc.nu_critical
    per = lambda f, dtype=float: per_scenario(r, f, dtype)   # noqa: E731
    nu_top = float(np.max(r.nu_x.values))
    mx = [max_nu_status(sc.nu_diagonal_stable, nu_top) for sc in r.scenarios]
    data = []
    alpha = r.spectral_abscissa
    if alpha is not None:
        data.append(Variable("spectral_abscissa", tuple(extra + grid), to_grid(alpha), "1/s",
                             "spectral abscissa",
                             "largest real part of the eigenvalues of A_cl_inf (Eq. 18)"))
    data += [
        _bool("stable", extra + grid, to_grid(r.stable), "stable",
              "True where A_cl_inf (Eq. 18) is Hurwitz (from the exact s intervals)",
              ("unstable", "stable")),
        _bool("baseline_stable", extra, per(lambda sc: bool(sc.baseline_stable), bool),
              "baseline stable", "True where the non-adaptive LQG loop is stable",
              ("unstable", "stable")),
        Variable("nu_diagonal_stable", tuple(extra + ["interval", "bound"]), nu_iv, "1",
                 "stable diagonal nu interval",
                 "exact stable intervals of nu on nu_x = nu_y (valid where interval_valid, "
                 "NaN padded past n_intervals; an upper bound inf means unbounded)",
                 json="upper", count="n_intervals"),
        Variable("nu_critical", tuple(extra + ["boundary"]), nu_c, "1", "critical diagonal nu",
                 "nu on nu_x = nu_y at which stability changes (valid where boundary_valid, "
                 "NaN padded past n_boundaries)", count="n_boundaries"),
        Variable("max_stable_nu", tuple(extra),
                 np.array([m for m, _ in mx], dtype=float).reshape(shape), "1", "max stable nu",
                 "supremum of the stable diagonal nu; see max_stable_nu_status (unbounded: "
                 "the largest swept nu_x, none: 0)"),
        _flag("max_stable_nu_status", extra, np.array([s for _, s in mx]).reshape(shape),
              "max stable nu status", "bounded: exact supremum; unbounded: stable for "
              "every large nu; none: no stable nu", MAX_NU_STATUS),
        Variable("observer_gain_norm", tuple(extra), per(lambda sc: sc.observer_gain_norm),
                 "1", "||L||_2", "2-norm of the Kalman gain L"),
        Variable("model_difference_norm", tuple(extra),
                 per(lambda sc: sc.model_difference_norm), "1", "||G_p - G_c||_sigma-2",
                 "H_sigma-2 norm of G_p - G_c (Eq. 30) at the attribute sigma "
                 "(inf: D_p != D_c)", json="upper"),
        Variable("s_stable", tuple(extra + ["interval", "bound"]), s_iv, "1",
                 "stable s interval",
                 "exact stable intervals of s = 1/nu_x + 1/nu_y (valid where interval_valid, "
                 "NaN padded past n_intervals)", json="upper", count="n_intervals"),
        Variable("s_boundaries", tuple(extra + ["boundary"]), s_b, "1", "boundary s",
                 "s = 1/nu_x + 1/nu_y at which stability changes (valid where "
                 "boundary_valid, NaN padded past n_boundaries)", count="n_boundaries"),
        Variable("n_intervals", tuple(extra), n_int, "1", "stable s intervals",
                 "number of stable s-intervals: the valid entries along interval of "
                 "s_stable and nu_diagonal_stable (interval_valid)"),
        Variable("n_boundaries", tuple(extra), n_bnd, "1", "stability boundaries",
                 "number of stability boundaries: the valid entries along boundary of "
                 "s_boundaries, nu_critical and boundary_nu_y (boundary_valid)"),
    ]
    if r.nu_y is not None:
        curves = np.full(shape + (k_bnd, r.nu_x.values.size), np.nan)
        for i, sc in enumerate(r.scenarios):
            idx = np.unravel_index(i, shape) if shape else ()
            curves[idx][: sc.boundary_nu_y.shape[0]] = sc.boundary_nu_y
        data.append(Variable("boundary_nu_y", tuple(extra + ["boundary", "nu_x"]), curves, "1",
                             "boundary nu_y",
                             "exact boundary curves: nu_y with 1/nu_x + 1/nu_y = s_boundary "
                             "(valid boundaries where boundary_valid; NaN also where a curve "
                             "has no nu_y at this nu_x)", count="n_boundaries"))
    L0, K0 = np.asarray(r.scenarios[0].L), np.asarray(r.scenarios[0].K_lqr)
    if all(np.shape(sc.L) == L0.shape and np.shape(sc.K_lqr) == K0.shape for sc in r.scenarios):
        coords += [
            Variable("model_state", ("model_state",), np.arange(L0.shape[0]), "1",
                     "model state", "index of a controller-model state"),
            Variable("output_channel", ("output_channel",), np.arange(L0.shape[1]), "1",
                     "output", "index of an output"),
            Variable("input_channel", ("input_channel",), np.arange(K0.shape[0]), "1", "input",
                     "index of an input"),
            *_model_name_coords(r.signal_names, L0.shape[0], L0.shape[1], K0.shape[0])]
        data += [
            Variable("L", tuple(extra + ["model_state", "output_channel"]),
                     np.stack([sc.L for sc in r.scenarios]).reshape(shape + L0.shape), "1",
                     "Kalman gain L",
                     "observer gain L of the scenario's design (LTR rho applied)"),
            Variable("K_lqr", tuple(extra + ["input_channel", "model_state"]),
                     np.stack([sc.K_lqr for sc in r.scenarios]).reshape(shape + K0.shape),
                     "1", "LQR gain K_lqr",
                     "state feedback u = K_lqr x_hat (K = -R^-1 B^T P)")]
    data += _lyapunov_vars(r, extra)
    attrs = {**common_attrs("region", r.name, r.config_yaml), "adapt_y": int(r.adapt_y),
             "sigma": float(r.sigma),
             "conventions": "u = K x (K = -R^-1 B^T P); s = 1/nu_x + 1/nu_y; rho = inf "
                            "(ltr False) means no LTR; nu bounds 0 and inf mean unbounded"}
    return _labelled(ResultData("region", tuple(coords), tuple(data), attrs), REGION_COLUMNS)


def per_scenario(r: RegionResult, f, dtype=float) -> np.ndarray:
    """``f(scenario)`` of every scenario as an array over the extra axes (C order).

    Parameters
    ----------
    r : RegionResult
    f : callable
        Scenario -> scalar.
    dtype : numpy dtype

    Returns
    -------
    numpy.ndarray
        Shape ``r.shape``.
    """
    return np.array([f(sc) for sc in r.scenarios], dtype=dtype).reshape(r.shape)


def _model_name_coords(names, n, p, m) -> list:
    """``model_state_name``, ``output_name``, ``input_name`` (auxiliary coordinates) from
    the controller model's :meth:`LinearModel.signal_names` (none when not known or not
    of these sizes)."""
    if names is None:
        return []
    got = {k: tuple(names.get(k, ())) for k in ("states", "outputs", "inputs")}
    if (len(got["states"]), len(got["outputs"]), len(got["inputs"])) != (n, p, m):
        return []
    return [Variable("model_state_name", ("model_state",), np.array(got["states"], dtype=object),
                     "1", "model state name", "name of a controller-model state"),
            Variable("output_name", ("output_channel",), np.array(got["outputs"], dtype=object),
                     "1", "output name", "name of an output"),
            Variable("input_name", ("input_channel",), np.array(got["inputs"], dtype=object),
                     "1", "input name", "name of an input")]


def _lyapunov_vars(r: RegionResult, extra: list) -> list:
    """Lyapunov bounds (Eqs. 8-14): c1..c12 and, per reading, feasibility and ν ranges."""
    summaries = [sc.lyapunov for sc in r.scenarios]
    if all(s is None for s in summaries):
        return []
    shape = r.shape
    first = next(s for s in summaries if s is not None)
    out = []
    for name in first.c:
        vals = np.array([np.nan if s is None else s.c[name] for s in summaries]).reshape(shape)
        out.append(Variable(f"lyapunov_{name}", tuple(extra), vals, "1", f"Lyapunov {name}",
                            f"Lyapunov constant {name} (Eq. 11)"))
    out.append(_flag("lyapunov_assumptions_hold", extra,
                     np.array([-1 if s is None else int(s.assumptions_hold)
                               for s in summaries]).reshape(shape),
                     "Lyapunov assumptions hold",
                     "1 where the assumptions of the bound hold (-1: not computed)",
                     ((-1, "not_computed"), (0, "violated"), (1, "hold"))))
    out.append(Variable("lyapunov_notes", tuple(extra),
                        np.array(["" if s is None else "\n".join(s.notes) for s in summaries],
                                 dtype=object).reshape(shape), "1", "Lyapunov notes",
                        "remarks of the derivation, one a line"))
    for reading in ("corrected", "literal"):
        rd = [None if s is None else s.reading(reading) for s in summaries]
        out.append(_flag(f"lyapunov_{reading}_feasible", extra,
                         np.array([-1 if x is None else int(x.feasible) for x in rd])
                         .reshape(shape), f"{reading} Eq. 14 feasible",
                         f"1 where the {reading} reading of Eq. (14) is feasible "
                         "(-1: not computed)",
                         ((-1, "not_computed"), (0, "infeasible"), (1, "feasible"))))
        out.append(Variable(f"lyapunov_{reading}_reason", tuple(extra),
                            np.array(["" if x is None else x.reason for x in rd],
                                     dtype=object).reshape(shape), "1",
                            f"{reading} reading reason",
                            "which inequality fails, or why the range is what it is"))
        for axis in ("nu_x", "nu_y"):
            rng = np.full(shape + (2,), np.nan)
            for i, x in enumerate(rd):
                bound = None if x is None else getattr(x, f"{axis}_range")
                if bound is not None:
                    rng[np.unravel_index(i, shape) if shape else ()] = bound
            out.append(Variable(f"lyapunov_{reading}_{axis}_range", tuple(extra + ["bound"]),
                                rng, "1", f"{reading} certified {axis}",
                                f"{axis} range certified by the {reading} reading of "
                                "Eq. (14) (NaN: none)"))
    return out


def region_from_data(d: ResultData) -> RegionResult:
    """Rebuild a :class:`RegionResult` from :func:`region_data` as a file holds it.

    Parameters
    ----------
    d : ResultData
        What :func:`region_data` declared, as read from a file.

    Returns
    -------
    RegionResult

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.region import run_region
    >>> cfg = parse_config({"name": "toy", "model": {"A": [[-1]], "B": [[1]], "C": [[1]]},
    ...                     "sweep": {"nu_x": [0.1, 1.0]}})
    >>> r = run_region(cfg, jobs=1)
    >>> back = region_from_data(region_data(r))
    >>> back.scenarios[0].nu_diagonal_stable.tolist(), back.sigma == r.sigma
    ([[0.0, inf]], True)
    """
    a = d.attrs
    adapt_y = bool(int(a["adapt_y"]))
    has_y = "nu_y" in d
    extra_names = list(d.variable("n_intervals").dims)
    extra = [_axis_of(d, n) for n in extra_names]
    shape = tuple(ax.values.size for ax in extra)
    n_x = d["nu_x"].size

    def at(name, i):
        v = np.asarray(d[name])
        return v[np.unravel_index(i, shape)] if shape else v

    def from_grid(x):
        return np.swapaxes(x, -1, -2) if has_y else x

    lyap = "lyapunov_corrected_feasible" in d
    scenarios = []
    for i in range(int(np.prod(shape, dtype=np.int64))):
        idx = np.unravel_index(i, shape) if shape else ()
        k, b = int(at("n_intervals", i)), int(at("n_boundaries", i))
        alpha = from_grid(at("spectral_abscissa", i)) if "spectral_abscissa" in d else None
        curves = at("boundary_nu_y", i)[:b] if has_y else np.empty((0, n_x))
        scenarios.append(ScenarioResult(
            params={ax.name: float(ax.values[j]) for ax, j in zip(extra, idx)},
            spectral_abscissa=alpha, s_stable=at("s_stable", i)[:k].copy(),
            s_boundaries=at("s_boundaries", i)[:b].copy(),
            nu_diagonal_stable=at("nu_diagonal_stable", i)[:k].copy(),
            nu_critical=at("nu_critical", i)[:b].copy(),
            observer_gain_norm=float(at("observer_gain_norm", i)),
            baseline_stable=bool(at("baseline_stable", i)),
            L=at("L", i).copy() if "L" in d else None,
            K_lqr=at("K_lqr", i).copy() if "K_lqr" in d else None,
            boundary_nu_y=np.array(curves), model_difference_norm=float(
                at("model_difference_norm", i)),
            lyapunov=_lyapunov_at(d, at, i) if lyap else None,
            stable=from_grid(np.asarray(at("stable", i), dtype=bool))))
    return RegionResult(name=str(a["name"]), config_yaml=str(a["config_yaml"]),
                        extra_axes=extra, nu_x=_axis_of(d, "nu_x"),
                        nu_y=_axis_of(d, "nu_y") if has_y else None, adapt_y=adapt_y,
                        sigma=float(a["sigma"]), scenarios=scenarios,
                        signal_names=_names_of(d))


def _names_of(d: ResultData):
    """The signal names a file declares (:func:`_model_name_coords`), or None."""
    keys = {"states": "model_state_name", "inputs": "input_name", "outputs": "output_name"}
    if not all(v in d for v in keys.values()):
        return None
    return {k: tuple(str(x) for x in np.asarray(d[v]).tolist()) for k, v in keys.items()}


def _lyapunov_at(d, at, i):
    if int(at("lyapunov_corrected_feasible", i)) < 0:
        return None
    names = [v.name[len("lyapunov_"):] for v in d.data_vars
             if v.name.startswith("lyapunov_") and v.long_name.startswith("Lyapunov ")
             and v.name not in ("lyapunov_assumptions_hold", "lyapunov_notes")]

    def rng(reading, axis):
        v = at(f"lyapunov_{reading}_{axis}_range", i)
        return None if np.all(np.isnan(v)) else (float(v[0]), float(v[1]))

    readings = {rd: LyapunovReading(bool(at(f"lyapunov_{rd}_feasible", i) == 1),
                                    rng(rd, "nu_x"), rng(rd, "nu_y"),
                                    str(at(f"lyapunov_{rd}_reason", i)))
                for rd in ("corrected", "literal")}
    notes = str(at("lyapunov_notes", i))
    return LyapunovSummary(c={n: float(at(f"lyapunov_{n}", i)) for n in names},
                           assumptions_hold=bool(at("lyapunov_assumptions_hold", i) == 1),
                           notes=tuple(notes.split("\n")) if notes else (),
                           corrected=readings["corrected"], literal=readings["literal"])


# ---- delay margin ---------------------------------------------------------------------------


def delay_data(r: DelayResult) -> ResultData:
    """The declared variables of a delay-margin sweep (Eq. 22).

    ``delay_margin`` [s], ``omega`` [rad/s] and the flag ``status`` over (extra axes…, ``nu``)
    or (…, ``nu_y``, ``nu_x``) for a full grid.

    Parameters
    ----------
    r : DelayResult
        A delay-margin sweep (:func:`ocmsweep.sweeps.delay.run_delay`).

    Returns
    -------
    ResultData

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.delay import run_delay
    >>> cfg = parse_config({"name": "toy", "model": {"A": [[-1]], "B": [[1]], "C": [[1]]},
    ...                     "sweep": {"nu_x": [0.1, 1.0]}})
    >>> d = delay_data(run_delay(cfg, jobs=1))
    >>> d.variable("status").flags[2]
    (2, 'delay_independent')
    """
    full = len(r.nu_axes) == 2
    axes = list(r.extra_axes) + (list(r.nu_axes)[::-1] if full else list(r.nu_axes))
    dims = [a.name for a in axes]
    coords = [axis_variable(a) for a in axes]
    if not full:                      # the diagonal points as (nu_x, nu_y) coordinates
        nu = np.asarray(r.nu_axes[0].values, dtype=float)
        nxs, nys = (nu, nu) if r.points is None else (r.points[:, 0], r.points[:, 1])
        coords += [Variable("nu_x", (dims[-1],), np.asarray(nxs, dtype=float), "1", "nu_x",
                            "OCM parameter nu_x of the point", json="upper"),
                   Variable("nu_y", (dims[-1],), np.asarray(nys, dtype=float), "1", "nu_y",
                            "OCM parameter nu_y of the point (inf: K_y not adapted)",
                            json="upper")]

    def grid(x):
        x = np.asarray(x)
        return np.swapaxes(x, -1, -2) if full else x

    codes = np.vectorize(STATUS_CODES.__getitem__, otypes=[np.int8])(r.stacked("status"))
    order = tuple(sorted(((v, k) for k, v in STATUS_CODES.items())))
    data = (
        Variable("delay_margin", tuple(dims), grid(r.stacked("tau")), "s", "delay margin t_d",
                 "time-delay margin t_d of A_cl_inf (Eq. 22); see status (0: unstable at "
                 "tau = 0; inf: stable for every delay)", json="upper"),
        Variable("omega", tuple(dims), grid(r.stacked("omega")), "rad/s", "crossing frequency",
                 "frequency of the imaginary-axis crossing that sets t_d (NaN where status is "
                 "not finite)", json="optional"),
        _flag("status", dims, grid(codes), "delay-margin status",
              "finite; unstable_at_zero: unstable without delay; delay_independent: stable "
              "for every delay", order),
    )
    attrs = {**common_attrs("delay_margin", r.name, r.config_yaml), "delay_at": r.at,
             "methods": ",".join(sorted({sc.method for sc in r.scenarios})),
             "status_codes": json.dumps(STATUS_CODES)}
    if r.points is not None:          # explicit diagonal points (--nu); nu_y not adapted: inf
        attrs["explicit_points"] = 1
        attrs["points_adapt_y"] = int(bool(np.all(np.isfinite(r.points[:, 1]))))
    return _labelled(ResultData("delay_margin", tuple(coords), data, attrs), DELAY_COLUMNS)


def delay_from_data(d: ResultData) -> DelayResult:
    """Rebuild a :class:`DelayResult` from :func:`delay_data` as a file holds it.

    Parameters
    ----------
    d : ResultData
        What :func:`delay_data` declared, as read from a file.

    Returns
    -------
    DelayResult
    """
    dims = list(d.variable("delay_margin").dims)
    full = "nu_x" in dims and "nu_y" in dims
    nu_names = ["nu_x", "nu_y"] if full else dims[-1:]
    extra = [_axis_of(d, n) for n in dims if n not in nu_names]
    nu_axes = [_axis_of(d, n) for n in nu_names]
    shape = tuple(a.values.size for a in extra)
    names = {v: k for k, v in STATUS_CODES.items()}
    methods = str(d.attrs.get("methods", "")).split(",")
    scenarios = []
    for i in range(int(np.prod(shape, dtype=np.int64))):
        idx = np.unravel_index(i, shape) if shape else ()

        def get(name):
            x = np.asarray(d[name])[idx]
            return np.swapaxes(x, -1, -2) if full else x

        scenarios.append(DelayScenarioResult(
            params={a.name: float(a.values[j]) for a, j in zip(extra, idx)},
            tau=get("delay_margin").copy(), omega=get("omega").copy(),
            status=np.vectorize(names.__getitem__, otypes=[object])(get("status")).astype(str),
            method=methods[0] if len(methods) == 1 else ",".join(methods)))
    points = None
    if int(d.attrs.get("explicit_points", 0)) and not full:
        nu = nu_axes[0].values
        ny = nu if int(d.attrs.get("points_adapt_y", 1)) else np.full(nu.shape, np.inf)
        points = np.column_stack([nu, ny])
    return DelayResult(name=str(d.attrs["name"]), config_yaml=str(d.attrs["config_yaml"]),
                       extra_axes=extra, nu_axes=nu_axes, at=str(d.attrs["delay_at"]),
                       scenarios=scenarios, points=points)


# ---- flutter --------------------------------------------------------------------------------


def flutter_data(r) -> ResultData:
    """The declared variables of a flutter result (wing speed sweep or aircraft map).

    Aircraft: ``growth_rate`` [1/s] and ``stable`` over (``n_modes``, ``mach``,
    ``altitude_ft``); ``flutter_mach``, ``flutter_omega`` [rad/s] and ``flutter_found`` over
    (``n_modes``, ``altitude_ft``) (Fig. 11).  Wing: ``growth_rate`` over ``speed`` [m/s];
    ``flutter_speed``, ``flutter_omega``, ``divergence_speed`` as attributes (NaN: not in the
    speed range) with ``flutter_found`` and ``divergence_found``.

    Parameters
    ----------
    r : WingFlutterResult or AircraftFlutterResult
        The flutter sweep.

    Returns
    -------
    ResultData

    Examples
    --------
    >>> from ocmsweep.config.spec import ResolvedAxis
    >>> U = np.linspace(50.0, 200.0, 4)
    >>> w = WingFlutterResult("w", "name: w", 1.225, ResolvedAxis("speed", U, "m/s", "speed"),
    ...                       U - 137.0, 137.0, 70.0, None)
    >>> d = flutter_data(w)
    >>> bool(d["flutter_found"]), bool(d["divergence_found"]), float(d["flutter_speed"])
    (True, False, 137.0)
    """
    if isinstance(r, AircraftFlutterResult):
        coords = (axis_variable(r.n_modes), axis_variable(r.mach),
                  axis_variable(r.altitude))
        dims = ("n_modes", "mach", "altitude_ft")
        fm = np.asarray(r.flutter_mach, dtype=float)
        data = (
            Variable("growth_rate", dims, r.growth, "1/s", "elastic growth rate",
                     "largest real part of the elastic-mode eigenvalues"),
            _bool("stable", dims, r.growth < 0, "stable",
                  "True where every elastic mode is damped", ("flutter", "stable")),
            Variable("flutter_mach", ("n_modes", "altitude_ft"), fm, "1", "flutter Mach",
                     "exact flutter Mach (NaN where flutter_found is false)", json="optional"),
            Variable("flutter_omega", ("n_modes", "altitude_ft"), r.omega, "rad/s",
                     "flutter frequency", "frequency of the flutter mode at the flutter Mach "
                     "(NaN where flutter_found is false)", json="optional"),
            _bool("flutter_found", ("n_modes", "altitude_ft"), np.isfinite(fm),
                  "flutter found", "True where flutter occurs in the Mach range",
                  ("none_in_range", "found")),
        )
        attrs = {**common_attrs("flutter", r.name, r.config_yaml), "flutter_kind": "aircraft",
                 "fuel_fraction": float(r.fuel_fraction)}
        return _labelled(ResultData("flutter", coords, data, attrs), AIRCRAFT_COLUMNS)
    attrs = {**common_attrs("flutter", r.name, r.config_yaml), "flutter_kind": "wing"}

    def opt(v):
        return np.float64(np.nan if v is None else v)

    data = (Variable("growth_rate", ("speed",), r.growth, "1/s", "elastic growth rate",
                     "largest real part of the elastic-mode eigenvalues"),
            Variable("density", (), np.float64(r.density), "kg/m^3", "air density",
                     "air density of the speed sweep"),
            Variable("flutter_speed", (), opt(r.flutter_speed), "m/s", "flutter speed",
                     "lowest speed at which an elastic mode is undamped (NaN where "
                     "flutter_found is false)", json="optional"),
            Variable("flutter_omega", (), opt(r.flutter_omega), "rad/s", "flutter frequency",
                     "frequency of the flutter mode at the flutter speed (NaN where "
                     "flutter_found is false)", json="optional"),
            Variable("divergence_speed", (), opt(r.divergence_speed), "m/s",
                     "divergence speed", "lowest speed of a real unstable root (NaN where "
                     "divergence_found is false)", json="optional"),
            _bool("flutter_found", (), r.flutter_speed is not None, "flutter found",
                  "True where flutter occurs in the speed range", ("none_in_range", "found")),
            _bool("divergence_found", (), r.divergence_speed is not None, "divergence found",
                  "True where divergence occurs in the speed range",
                  ("none_in_range", "found")))
    return _labelled(ResultData("flutter", (axis_variable(r.speed),), data, attrs),
                     WING_COLUMNS)


def flutter_from_data(d: ResultData):
    """Rebuild a wing or aircraft flutter result from :func:`flutter_data`.

    Parameters
    ----------
    d : ResultData
        What :func:`flutter_data` declared, as read from a file.

    Returns
    -------
    WingFlutterResult or AircraftFlutterResult
    """
    a = d.attrs
    if "mach" in d:
        return AircraftFlutterResult(
            name=str(a["name"]), config_yaml=str(a["config_yaml"]), mach=_axis_of(d, "mach"),
            altitude=_axis_of(d, "altitude_ft"), n_modes=_axis_of(d, "n_modes"),
            fuel_fraction=float(a["fuel_fraction"]), growth=np.asarray(d["growth_rate"]),
            flutter_mach=np.asarray(d["flutter_mach"]), omega=np.asarray(d["flutter_omega"]))

    def opt(k):
        v = float(d[k])
        return None if np.isnan(v) else v

    return WingFlutterResult(str(a["name"]), str(a["config_yaml"]), float(d["density"]),
                             _axis_of(d, "speed"), np.asarray(d["growth_rate"]),
                             opt("flutter_speed"), opt("flutter_omega"), opt("divergence_speed"))


# ---- simulation -----------------------------------------------------------------------------

#: Per-case outcomes of the root table of a simulation file: name -> (units, long_name,
#: description).
CASE_OUTCOMES = {
    "nu_x": ("1", "nu_x", "OCM parameter nu_x"),
    "nu_y": ("1", "nu_y", "OCM parameter nu_y"),
    "tau": ("s", "delay tau", "input delay at the plant and observer inputs"),
    "rho": ("1", "LTR rho", "LTR parameter of the run (Eq. 31; inf where ltr is false)"),
    "gamma_scale": ("1", "Gamma scale", "factor on Gamma_x and Gamma_y"),
    "gamma_x_norm": ("1", "||Gamma_x||", "2-norm of the learning rate Gamma_x (0: baseline)"),
    "t_final": ("s", "run length", "requested run length"),
    "growth_rate": ("1/s", "growth rate",
                    "envelope growth rate of |[x; x_hat]| over the last part of the run"),
    "max_abs_output": ("1", "peak |y|", "max |y| over time and outputs"),
    "final_gain_norm": ("1", "final gain norm", "sqrt(|K_x|_F^2 + |K_y|_F^2) at the end"),
    "frozen_abscissa": ("1/s", "frozen abscissa",
                        "largest real part of the loop eigenvalues with the final gains held"),
    "diverged_time": ("s", "divergence time",
                      "time the state norm first exceeded the threshold (NaN where diverged "
                      "is false)"),
    "dt": ("s", "time step", "sample step of the run"),
    "gamma_y_norm": ("1", "||Gamma_y||", "2-norm of the learning rate Gamma_y"),
    "diverged_norm": ("1", "norm at divergence",
                      "state norm when the run was stopped (NaN where diverged is false)"),
    "t_end": ("s", "last sample", "time of the last sample (t_final unless diverged)"),
    "dt_check": ("s", "check step", "step of the convergence check run (twice dt; NaN where "
                 "converged is not_checked)"),
    "max_relative_change": ("1", "change vs 2 dt",
                            "largest relative change of the metrics against the run at "
                            "dt_check (inf: a verdict flipped; NaN: not checked)"),
}

#: Parameters of a case (JSON: numbers; the rest of CASE_OUTCOMES: null where not finite).
CASE_PARAMETERS = ("nu_x", "nu_y", "tau", "gamma_scale", "gamma_x_norm", "gamma_y_norm",
                   "t_final", "dt")


def simulation_data(name: str, config_yaml: str, runs, results) -> ResultData:
    """The root table of a simulation file: one row per case (``case`` coordinate).

    ``xarray.open_dataset(file)`` shows it; each case's histories are in the group
    ``cases/<name>`` (:func:`case_data`).

    Parameters
    ----------
    name : str
        Config name.
    config_yaml : str
        Resolved config as YAML text.
    runs : list of ResolvedRun
        The cases.
    results : list of SimulationResult
        Their simulations, same order.

    Returns
    -------
    ResultData

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.simulation import resolve_cases, run_cases
    >>> cfg = parse_config({"name": "s", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "simulation": {"cases": [{"name": "ocm", "nu": 1.0, "gamma_x": 10.0,
    ...                               "gamma_y": 10.0, "x0": [1.0], "t_final": 1.0}]}})
    >>> runs = resolve_cases(cfg)
    >>> d = simulation_data("s", "", runs, run_cases(runs))
    >>> d["case"].tolist(), d["diverged"].tolist()
    (['ocm'], [False])
    """
    coords = [Variable("case", ("case",), np.array([r.name for r in runs], dtype=object), "1",
                       "case", "name of the simulated case (group cases/<case>)"),
              _bool("ltr", ["case"], [r.params["rho"] is not None for r in runs],
                    "LTR applied", "False where the case has no LTR (rho stored as inf)",
                    ("no_ltr", "ltr"))]

    def value(k, run, res):
        cv = res.convergence
        if k == "rho":
            return np.inf if run.params["rho"] is None else float(run.params["rho"])
        if k in ("nu_x", "nu_y", "tau", "gamma_scale", "gamma_x_norm", "gamma_y_norm",
                 "t_final"):
            return float(run.params[k])
        if k in ("dt", "dt_check", "max_relative_change"):
            return (float(res.dt) if k == "dt" else np.nan if cv is None
                    else float(getattr(cv, k)))
        if k == "t_end":
            return float(res.t[-1])
        return float(getattr(res, k)[0])

    data = [Variable(k, ("case",), np.array([value(k, run, res)
                                             for run, res in zip(runs, results)]),
                     units, long_name, text,
                     json="number" if k in CASE_PARAMETERS else "finite")
            for k, (units, long_name, text) in CASE_OUTCOMES.items()]
    data.insert(7, _bool("diverged", ["case"], [bool(res.diverged[0]) for res in results],
                         "diverged", "True where the run blew up (norm above the threshold)",
                         ("bounded", "diverged")))
    data += [
        Variable("n_steps", ("case",), np.array([int(res.n_steps) for res in results],
                                                dtype=np.int64), "1", "steps",
                 "integration steps taken"),
        _bool("allow_divergence", ["case"], [bool(run.allow_divergence) for run in runs],
              "divergence allowed", "True where the case expects to diverge (no non-zero exit "
              "status)", ("expected_bounded", "allowed")),
        Variable("converged", ("case",),
                 np.array([-1 if res.convergence is None else int(res.convergence.converged)
                           for res in results], dtype=np.int8), "1", "converged",
                 "the run against the same run at twice its step (dt_check): within the "
                 "tolerance or not, or not checked",
                 flags=((-1, "not_checked"), (0, "not_converged"), (1, "converged")),
                 json="bool_or_null")]
    return _labelled(ResultData("simulation", tuple(coords), tuple(data),
                                common_attrs("simulation", name, config_yaml)),
                     SIMULATION_COLUMNS)


def _signal_name_coords(run):
    """Auxiliary coordinates with the signal names of the run's models
    (:meth:`LinearModel.signal_names`: python-control's ``x[i]``/``u[i]``/``y[i]`` where a
    model has none): ``plant_state_name``, ``model_state_name``, ``output_name``,
    ``input_name``."""
    plant, model = run.plant, run.design.model

    def names(mdl, kind):
        return np.array(mdl.signal_names(kind), dtype=object)

    return (Variable("plant_state_name", ("plant_state",), names(plant, "states"), "1",
                     "plant state name", "name of a plant state"),
            Variable("model_state_name", ("model_state",), names(model, "states"), "1",
                     "model state name", "name of a controller-model state"),
            Variable("output_name", ("output_channel",), names(plant, "outputs"), "1",
                     "output name", "name of an output"),
            Variable("input_name", ("input_channel",), names(plant, "inputs"), "1",
                     "input name", "name of an input"))


def case_data(run, res) -> ResultData:
    """One simulated case (group ``cases/<name>``): histories over ``time``.

    ``x`` (Eq. 1), ``x_hat`` (Eq. 2), ``x_ref`` (Eq. 4), ``e`` (tracking error), ``y``,
    ``u`` (commanded, Eq. 5), ``u_applied``, ``K_x`` (Eq. 6), ``K_y`` (Eq. 7) and
    ``state_norm``; the case's parameters and outcome as attributes.

    Parameters
    ----------
    run : ResolvedRun
        The case.
    res : SimulationResult
        Its simulation (the first batch member is declared).

    Returns
    -------
    ResultData
    """
    n_p = res.x.shape[2]
    n, p, m = res.x_hat.shape[2], res.y.shape[2], res.u.shape[2]
    V = Variable
    coords = (
        V("time", ("time",), np.asarray(res.t, dtype=float), "s", "time"),
        V("plant_state", ("plant_state",), np.arange(n_p), "1", "plant state",
          "index of a plant state"),
        V("model_state", ("model_state",), np.arange(n), "1", "model state",
          "index of a controller-model state"),
        V("output_channel", ("output_channel",), np.arange(p), "1", "output",
          "index of an output"),
        V("input_channel", ("input_channel",), np.arange(m), "1", "input",
          "index of an input"),
        *_signal_name_coords(run))
    data = (
        V("x", ("time", "plant_state"), res.x[0], "1", "plant state x", "plant state (Eq. 1)"),
        V("x_hat", ("time", "model_state"), res.x_hat[0], "1", "observer state x_hat",
          "observer state (Eq. 2)"),
        V("x_ref", ("time", "model_state"), res.x_ref[0], "1", "reference state x_ref",
          "reference-model state (Eq. 4)"),
        V("e", ("time", "model_state"), res.e[0], "1", "tracking error e", "e = x_ref - x_hat"),
        V("y", ("time", "output_channel"), res.y[0], "1", "output y", "plant output y"),
        V("u", ("time", "input_channel"), res.u[0], "1", "input u",
          "commanded input u (Eq. 5)"),
        V("u_applied", ("time", "input_channel"), res.u_applied[0], "1", "applied input",
          "input reaching the plant, lim(u(t - tau))"),
        V("K_x", ("time", "input_channel", "model_state"), res.K_x[0], "1", "K_x",
          "adaptive gain K_x (Eq. 6)"),
        V("K_y", ("time", "input_channel", "output_channel"), res.K_y[0], "1", "K_y",
          "adaptive gain K_y (Eq. 7)"),
        V("state_norm", ("time",), res.state_norm[0], "1", "state norm", "|[x; x_hat]|"))
    p_ = run.params
    attrs = {"name": run.name, "kind": "simulation_case"}
    attrs.update({k: float(p_[k]) for k in ("nu_x", "nu_y", "tau", "gamma_scale", "gamma_x_norm",
                                       "gamma_y_norm", "t_final")})
    attrs.update(rho=np.inf if p_["rho"] is None else float(p_["rho"]),
                 ltr=int(p_["rho"] is not None),
                 perturbation_json=json.dumps(p_["perturbation"]), dt=float(res.dt),
                 n_steps=int(res.n_steps), growth_rate=float(res.growth_rate[0]),
                 max_abs_output=float(res.max_abs_output[0]),
                 final_gain_norm=float(res.final_gain_norm[0]),
                 diverged=int(res.diverged[0]), diverged_time=float(res.diverged_time[0]),
                 diverged_norm=float(res.diverged_norm[0]),
                 frozen_abscissa=float(res.frozen_abscissa[0]),
                 frozen_eigenvalues_real=np.asarray(res.frozen_eigenvalues[0].real),
                 frozen_eigenvalues_imag=np.asarray(res.frozen_eigenvalues[0].imag),
                 method=str(res.method), time_scale=float(res.time_scale),
                 stats_json=json.dumps({str(k): v.item() if hasattr(v, "item") else v
                                          for k, v in res.stats.items()}, default=str))
    if res.convergence is not None:
        cv = res.convergence
        attrs.update(dt_check=cv.dt_check, max_relative_change=cv.max_relative_change,
                     converged=int(cv.converged), convergence_rtol=float(cv.rtol),
                     convergence_changes_json=json.dumps(
                         {k: float(v) for k, v in cv.changes.items()}))
    return ResultData("simulation_case", coords, data, attrs)


def case_from_data(d: ResultData):
    """Rebuild the :class:`~ocmsweep.core.simulate.SimulationResult` of one case (batch 1).

    Parameters
    ----------
    d : ResultData
        What :func:`case_data` declared, as read from a file.

    Returns
    -------
    SimulationResult

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.simulation import resolve_cases, run_cases
    >>> cfg = parse_config({"name": "s", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "simulation": {"cases": [{"name": "ocm", "nu": 1.0, "gamma_x": 10.0,
    ...                               "gamma_y": 10.0, "x0": [1.0], "t_final": 1.0}]}})
    >>> runs = resolve_cases(cfg)
    >>> res = run_cases(runs)[0]
    >>> back = case_from_data(case_data(runs[0], res))
    >>> bool(np.array_equal(back.y, res.y)), back.growth_rate == res.growth_rate
    (True, array([ True]))
    """
    from ..core.convergence import Convergence
    from ..core.simulate import SimulationResult
    a = d.attrs

    def hist(name):
        return np.asarray(d[name], dtype=float)[None]

    def one(k):
        return np.array([float(a[k])])

    conv = None
    if "dt_check" in a:
        changes = json.loads(str(a.get("convergence_changes_json", "{}")))
        conv = Convergence(float(a["dt"]), float(a["dt_check"]), float(a["max_relative_change"]),
                           {str(k): float(v) for k, v in dict(changes).items()},
                           bool(int(a["converged"])), float(a.get("convergence_rtol", 0.01)))
    stats = json.loads(str(a.get("stats_json", "{}")))
    eig = (np.asarray(a["frozen_eigenvalues_real"], dtype=float)
           + 1j * np.asarray(a["frozen_eigenvalues_imag"], dtype=float))
    return SimulationResult(
        t=np.asarray(d["time"], dtype=float), x=hist("x"), x_hat=hist("x_hat"),
        x_ref=hist("x_ref"), e=hist("e"), y=hist("y"), u=hist("u"), u_applied=hist("u_applied"),
        K_x=hist("K_x"), K_y=hist("K_y"), dt=float(a["dt"]), n_steps=int(a["n_steps"]),
        time_scale=float(a.get("time_scale", np.nan)), nu_x=one("nu_x"), nu_y=one("nu_y"),
        gamma_scale=one("gamma_scale"), delay=float(a["tau"]), growth_rate=one("growth_rate"),
        max_abs_output=one("max_abs_output"), final_gain_norm=one("final_gain_norm"),
        diverged=np.array([bool(int(a["diverged"]))]), diverged_time=one("diverged_time"),
        diverged_norm=one("diverged_norm"), frozen_eigenvalues=eig.reshape(1, -1),
        frozen_abscissa=one("frozen_abscissa"), method=str(a.get("method", "fixed")),
        stats={str(k): v for k, v in dict(stats).items()}, convergence=conv)


# ---- transient ------------------------------------------------------------------------------

#: Short labels of the transient metrics (their explanations: TRANSIENT_METRICS).
TRANSIENT_LABELS = {"peak_abs_u": "peak |u|", "peak_abs_y": "peak |y|",
                    "settling_time": "settling time", "control_activity": "control activity",
                    "final_gain_norm": "final gain norm", "growth_rate": "growth rate",
                    "diverged": "diverged", "step_change": "step change"}


def transient_data(r) -> ResultData:
    """The declared variables of a transient map: every metric over (``tau``,
    ``gamma_scale``, ``nu``), ``diverged`` as a boolean, and the flag ``settled`` (False
    where ``settling_time`` is inf: unstable, diverged or not settled by the end).

    Parameters
    ----------
    r : TransientResult
        A transient map (:func:`ocmsweep.sweeps.simulation.run_transient`).

    Returns
    -------
    ResultData

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.simulation import run_transient
    >>> cfg = parse_config({"name": "t", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "transient": {"run": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
    ...                           "t_final": 5.0}, "nu": [0.0, 1.0], "gamma_scale": [1.0],
    ...                   "tau": [0.0]}})
    >>> d = transient_data(run_transient(cfg, jobs=1))
    >>> d.variable("settling_time").dims, d["settled"].tolist()
    (('tau', 'gamma_scale', 'nu'), [[[True, True]]])
    """
    from ..sweeps.simulation import TRANSIENT_METRICS
    coords = (Variable("tau", ("tau",), np.asarray(r.tau, dtype=float), "s", "delay tau",
                       "input delay tau at plant and observer inputs"),
              Variable("gamma_scale", ("gamma_scale",), np.asarray(r.gamma_scale, dtype=float),
                       "1", "Gamma scale", "factor on Gamma_x and Gamma_y"),
              Variable("nu", ("nu",), np.asarray(r.nu, dtype=float), "1", "nu",
                       "OCM parameter nu = nu_x = nu_y (0: MRAC)"))
    dims = ("tau", "gamma_scale", "nu")
    from ..core.convergence import CONVERGENCE_RTOL
    data = []
    for k, (units, text) in TRANSIENT_METRICS.items():
        v = np.asarray(r.metrics[k])
        if k == "diverged":
            data.append(_bool(k, dims, v.astype(bool), TRANSIENT_LABELS[k], text,
                              ("bounded", "diverged")))
        else:
            data.append(Variable(k, dims, v.astype(float), units, TRANSIENT_LABELS[k], text,
                                 json="finite"))
    data.append(_bool("settled", dims, np.isfinite(np.asarray(r.metrics["settling_time"])),
                      "settled", "False where settling_time is inf (unstable, diverged or not "
                      "settled by the end of the run)", ("not_settled", "settled")))
    ch = np.asarray(r.metrics["step_change"], dtype=float)
    data.append(Variable("converged", dims,
                         np.where(np.isnan(ch), -1, ch <= CONVERGENCE_RTOL).astype(np.int8),
                         "1", "converged",
                         f"step_change at most {CONVERGENCE_RTOL:g} (the point's metrics at "
                         "half the step against the full step), or not checked",
                         flags=((-1, "not_checked"), (0, "not_converged"), (1, "converged")),
                         json="bool_or_null"))
    attrs = {**common_attrs("transient", r.name, r.config_yaml),
             "settling_fraction": float(r.settling_fraction),
             "activity_frequency_hz": float(r.activity_frequency),
             "n_batches": int(r.n_batches), "params_json": json.dumps(r.params, default=str)}
    return _labelled(ResultData("transient", coords, tuple(data), attrs), TRANSIENT_COLUMNS)


def transient_from_data(d: ResultData):
    """Rebuild a :class:`~ocmsweep.sweeps.simulation.TransientResult` from
    :func:`transient_data`.

    Parameters
    ----------
    d : ResultData
        What :func:`transient_data` declared, as read from a file.

    Returns
    -------
    TransientResult
    """
    from ..sweeps.simulation import TRANSIENT_METRICS, TransientResult
    a = d.attrs
    metrics = {k: np.asarray(d[k], dtype=float) for k in TRANSIENT_METRICS}
    params = json.loads(str(a.get("params_json", "{}")))
    return TransientResult(name=str(a["name"]), config_yaml=str(a["config_yaml"]),
                           tau=np.asarray(d["tau"], dtype=float),
                           gamma_scale=np.asarray(d["gamma_scale"], dtype=float),
                           nu=np.asarray(d["nu"], dtype=float), metrics=metrics,
                           settling_fraction=float(a["settling_fraction"]),
                           activity_frequency=float(a["activity_frequency_hz"]),
                           n_batches=int(a["n_batches"]),
                           params=params if isinstance(params, dict) else {})


# ---- verify ---------------------------------------------------------------------------------

#: Table labels of the verify variables (added to :data:`LABELS`).
VERIFY_LABELS = {"parameter": "parameter", "nu": "ν", "boundary": "boundary", "value": "value",
                 "amplitude": "amplitude", "predicted_stable": "predicted",
                 "measured_stable": "measured", "frozen_stable": "frozen", "verdict": "verdict",
                 "boundary_parameter": "parameter", "boundary_nu": "ν", "predicted": "predicted",
                 "boundary_amplitude": "amplitude", "simulated_last_stable": "last stable",
                 "simulated_first_unstable": "first unstable", "ratio_lower": "ratio lower",
                 "ratio_upper": "ratio upper"}
LABELS.update({k: v for k, v in VERIFY_LABELS.items() if k not in LABELS})

#: Table columns of the verify comparisons and of the boundary search (in table order).
VERIFY_COLUMNS = ("parameter", "nu", "boundary", "value", "amplitude", "t_final",
                  "predicted_stable", "growth_rate", "frozen_stable", "verdict", "dt")
VERIFY_BOUNDARY_COLUMNS = ("boundary_parameter", "boundary_nu", "predicted",
                           "boundary_amplitude", "simulated_last_stable",
                           "simulated_first_unstable", "ratio_lower", "ratio_upper")

#: Flags of the verify result (value, meaning).
VERIFY_PARAMETER = ((0, "nu"), (1, "tau"))
VERIFY_VERDICT = ((0, "agrees"), (1, "conservative"), (2, "failed"))
VERIFY_FROZEN = ((-1, "not_computed"), (0, "unstable"), (1, "stable"))
VERIFY_CONVERGENCE = ((0, "converged"), (1, "not_converged"), (2, "verdict_changed"),
                      (3, "not_checked"))
VERIFY_SIDE = ((0, "above"), (1, "below"))
VERIFY_SKIP = ((1, "unstable_at_zero"), (2, "delay_independent"))

#: The verdicts and metrics compared under step refinement (``checked`` coordinate).
VERIFY_CHECKED = ("growth_rate", "frozen_abscissa", "final_gain_norm", "diverged", "stable")

_NU_OR_TAU = "1 (nu) or s (tau)"

#: Float variables of the comparisons: name -> (units, long_name, description).
VERIFY_CASE_FLOATS = {
    "value": (_NU_OR_TAU, "simulated value", "simulated nu (parameter nu) or delay tau [s]"),
    "boundary": (_NU_OR_TAU, "predicted boundary",
                 "critical nu on nu_x = nu_y (exact intervals of A_cl_inf, Eq. 18) or the "
                 "delay margin t_d [s] (Eq. 22)"),
    "factor": ("1", "factor", "value / boundary"),
    "amplitude": ("1", "amplitude", "multiple of x0 the run starts from"),
    "t_final": ("s", "run length", "requested run length"),
    "nu": ("1", "nu", "OCM parameter nu = nu_x = nu_y of the run"),
    "tau": ("s", "delay tau", "input delay at the plant and observer inputs"),
    "growth_rate": ("1/s", "growth rate",
                    "envelope growth rate of |[x; x_hat]| over the last part of the run "
                    "(NaN where not finite: see diverged)"),
    "frozen_abscissa": ("1/s", "frozen abscissa",
                        "largest real part of the loop eigenvalues with the final gains held "
                        "(NaN where not finite)"),
    "final_gain_norm": ("1", "final gain norm",
                        "sqrt(|K_x|_F^2 + |K_y|_F^2) at the end (NaN where not finite)"),
    "predicted_abscissa": ("1/s", "predicted abscissa",
                           "spectral abscissa of A_cl_inf at value (Eq. 18; parameter nu only, "
                           "NaN for tau)"),
    "omega_predicted": ("rad/s", "crossing frequency",
                        "crossing frequency of the delay margin (parameter tau only, NaN for "
                        "nu)"),
    "frozen_delay_margin": ("s", "frozen delay margin",
                            "delay margin of the loop with the final gains held (parameter tau; "
                            "NaN for nu and where frozen_stable is not_computed or it is "
                            "unbounded)"),
    "dt": ("s", "time step", "step of the reported run (the error-controlled engine: its "
                             "sample step)"),
    "dt_check": ("s", "check step", "step of the check run, 2 dt (NaN where not checked)"),
    "max_relative_change": ("1", "max relative change",
                            "largest relative change of the checked metrics against the run "
                            "at dt_check (inf: a verdict changed, NaN: not checked; see "
                            "convergence_status)"),
}


#: The step check of a searched bracket (``boundary_<name>``): name -> (units, long_name,
#: description).
VERIFY_BOUNDARY_CHECK = {
    "dt": ("s", "bracket time step", "step of the checked end's reported run (NaN: not "
                                     "checked)"),
    "dt_check": ("s", "bracket check step", "step of its check run, 2 dt (NaN: not checked)"),
    "max_relative_change": ("1", "bracket max relative change",
                            "largest relative change at the checked end with the larger change "
                            "(inf: a verdict changed, NaN: not checked)"),
}


def _verify_code(flags, meaning) -> int:
    return next(v for v, m in flags if m == meaning)


def _verify_meaning(flags, code) -> str:
    return next(m for v, m in flags if v == int(code))


def _step_changes(convs) -> np.ndarray:
    """``(len(convs), len(VERIFY_CHECKED))``: each check's change per checked metric."""
    return np.array([[np.nan if cv is None else cv.changes.get(k, np.nan)
                      for k in VERIFY_CHECKED] for cv in convs],
                    dtype=float).reshape(len(convs), len(VERIFY_CHECKED))


def _convergence_code(cv) -> int:
    if cv is None:
        return _verify_code(VERIFY_CONVERGENCE, "not_checked")
    if cv.converged:
        return _verify_code(VERIFY_CONVERGENCE, "converged")
    flipped = any(np.isinf(cv.changes.get(k, 0.0)) for k in ("diverged", "stable"))
    return _verify_code(VERIFY_CONVERGENCE, "verdict_changed" if flipped else "not_converged")


def verify_data(r) -> ResultData:
    """The declared variables of a verify result (``ocmsweep verify``).

    One entry per comparison over ``comparison`` (the predicted boundary times a factor, one
    amplitude): the values, the prediction and the measured verdict, the frozen-loop check
    and the step check (``dt``, ``dt_check``, ``max_relative_change``, the flag
    ``convergence_status`` and ``step_changes`` per checked metric); one entry per searched
    boundary over ``search`` (``boundary_*``, the simulated bracket); one per skipped delay
    point over ``skipped``.  Sections without entries are left out.  Verdicts are flags
    (``verdict``, ``frozen_stable``, ``parameter``, …), never text or NaN sentinels.

    Parameters
    ----------
    r : VerifyResult
        From :func:`ocmsweep.sweeps.simulation.run_verify`.

    Returns
    -------
    ResultData

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.simulation import run_verify
    >>> cfg = parse_config({"name": "v", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "verify": {"run": {"gamma_x": 1.0e4, "gamma_y": 1.0e4, "x0": [1.0], "t_final": 2.0},
    ...                "tau_at_nu": [1.0], "search": {"enabled": False}}})
    >>> d = verify_data(run_verify(cfg, jobs=1))
    >>> d.variable("verdict").flags, d["measured_stable"].tolist()
    (((0, 'agrees'), (1, 'conservative'), (2, 'failed')), [True, False])
    """
    coords, data = [], []
    cases, bounds, skips = r.cases, r.boundaries, r.skipped
    if cases or bounds:
        coords.append(Variable("checked", ("checked",), np.array(VERIFY_CHECKED, dtype=object),
                               "1", "checked metric",
                               "metric or verdict compared under step refinement"))
    if cases:
        dims = ("comparison",)
        coords.append(Variable("comparison", dims, np.arange(len(cases)), "1", "comparison",
                               "index of a simulated comparison"))

        def num(v):
            return np.nan if v is None else float(v)

        conv = [c.convergence for c in cases]
        data.append(_flag("parameter", dims,
                          [_verify_code(VERIFY_PARAMETER, c.parameter) for c in cases],
                          "parameter", "what is varied: nu on nu_x = nu_y (no delay) or the "
                          "input delay tau at nu", VERIFY_PARAMETER))
        floats = {k: [num(getattr(c, k)) for c in cases] for k in VERIFY_CASE_FLOATS
                  if k not in ("dt_check", "max_relative_change")}
        floats["dt_check"] = [np.nan if cv is None else cv.dt_check for cv in conv]
        floats["max_relative_change"] = [np.nan if cv is None else cv.max_relative_change
                                         for cv in conv]
        for k, (units, long_name, text) in VERIFY_CASE_FLOATS.items():
            data.append(Variable(k, dims, np.array(floats[k], dtype=float), units, long_name,
                                 text))
        data += [
            _bool("predicted_stable", dims, [c.predicted_stable for c in cases],
                  "predicted stable", "the asymptotic prediction (Eq. 18 intervals, or "
                  "tau < t_d, Eq. 22)", ("unstable", "stable")),
            _bool("measured_stable", dims, [c.measured_stable for c in cases],
                  "measured stable", "not diverged and growth_rate below the tolerance",
                  ("unstable", "stable")),
            _bool("diverged", dims, [c.diverged for c in cases], "diverged",
                  "True where the run blew up (norm above the threshold)",
                  ("bounded", "diverged")),
            _flag("verdict", dims, [_verify_code(VERIFY_VERDICT, c.verdict) for c in cases],
                  "verdict", "agrees: prediction and simulation match; conservative: "
                  "predicted unstable, simulated stable; failed: predicted stable, simulated "
                  "unstable", VERIFY_VERDICT),
            _flag("frozen_stable", dims,
                  [-1 if c.frozen_stable is None else int(c.frozen_stable) for c in cases],
                  "frozen loop stable", "the loop with the final gains held: stable (tau "
                  "cases: tau below its delay margin); not_computed: a neutral delay equation "
                  "or non-finite gains", VERIFY_FROZEN),
            _flag("convergence_status", dims, [_convergence_code(cv) for cv in conv],
                  "convergence", "the reported run (at half the step) against the run at "
                  "dt_check: converged (max_relative_change <= 0.01), not_converged, "
                  "verdict_changed (diverged or measured_stable flips), not_checked",
                  VERIFY_CONVERGENCE),
            Variable("step_changes", ("comparison", "checked"), _step_changes(conv), "1",
                     "step change",
                     "relative change of each checked metric against the run at dt_check "
                     "(verdicts: 0 or inf; NaN: not checked)"),
        ]
    if bounds:
        dims = ("search",)
        coords.append(Variable("search", dims, np.arange(len(bounds)), "1", "searched boundary",
                               "index of a searched boundary (per amplitude)"))
        first = [b.simulated_first_unstable for b in bounds]
        data += [
            _flag("boundary_parameter", dims,
                  [_verify_code(VERIFY_PARAMETER, b.parameter) for b in bounds],
                  "parameter", "nu boundary or delay margin", VERIFY_PARAMETER),
            Variable("predicted", dims, np.array([b.predicted for b in bounds], dtype=float),
                     _NU_OR_TAU, "predicted boundary", "critical nu or delay margin t_d [s]"),
            Variable("boundary_nu", dims,
                     np.array([np.nan if b.nu is None else b.nu for b in bounds], dtype=float),
                     "1", "nu", "nu of a delay margin (NaN for nu boundaries)"),
            Variable("boundary_amplitude", dims,
                     np.array([b.amplitude for b in bounds], dtype=float), "1", "amplitude",
                     "multiple of x0 the runs start from"),
            Variable("boundary_t_final", dims,
                     np.array([b.t_final for b in bounds], dtype=float), "s", "run length",
                     "requested run length"),
            Variable("simulated_last_stable", dims,
                     np.array([b.simulated_last_stable for b in bounds], dtype=float),
                     _NU_OR_TAU, "last stable",
                     "last simulated value that was stable walking into the predicted-unstable "
                     "side"),
            Variable("simulated_first_unstable", dims,
                     np.array([np.nan if v is None else v for v in first], dtype=float),
                     _NU_OR_TAU, "first unstable",
                     "first simulated value that was not (NaN where first_unstable_found is "
                     "false)"),
            _bool("first_unstable_found", dims, [v is not None for v in first],
                  "first unstable found", "False where the runs were stable up to the search "
                  "limit", ("stable_to_limit", "found")),
            Variable("ratio_lower", dims, np.array([b.ratio_lower for b in bounds], dtype=float),
                     "1", "ratio lower", "simulated_last_stable / predicted (towards the "
                     "unstable side, >= 1)"),
            Variable("ratio_upper", dims,
                     np.array([np.nan if b.ratio_upper is None else b.ratio_upper
                               for b in bounds], dtype=float), "1", "ratio upper",
                     "simulated_first_unstable / predicted (NaN where first_unstable_found is "
                     "false)"),
            _flag("unstable_side", dims,
                  [_verify_code(VERIFY_SIDE, b.unstable_side) for b in bounds],
                  "unstable side", "side of the boundary predicted unstable", VERIFY_SIDE),
        ]
        bconv = [b.convergence for b in bounds]
        data += [
            Variable(f"boundary_{k}", dims,
                     np.array([np.nan if cv is None else getattr(cv, k) for cv in bconv],
                              dtype=float), units, long_name, text)
            for k, (units, long_name, text) in VERIFY_BOUNDARY_CHECK.items()]
        data += [
            _flag("boundary_convergence_status", dims, [_convergence_code(cv) for cv in bconv],
                  "bracket convergence", "the simulated ends of the bracket, each at its step "
                  "and at half of it (the end with the larger change): converged, "
                  "not_converged, verdict_changed (the bracket does not hold), not_checked",
                  VERIFY_CONVERGENCE),
            Variable("boundary_step_changes", ("search", "checked"), _step_changes(bconv),
                     "1", "bracket step change",
                     "relative change of each checked metric at that end (NaN: not checked; "
                     "a bracket checks its verdicts and growth rate only)"),
        ]
    if skips:
        dims = ("skipped",)
        coords.append(Variable("skipped", dims, np.arange(len(skips)), "1", "skipped point",
                               "index of a tau_at_nu point without a finite delay margin"))
        data += [
            Variable("skipped_nu", dims, np.array([k.nu for k in skips], dtype=float), "1",
                     "nu", "nu of the skipped delay check"),
            _flag("skipped_status", dims, [_verify_code(VERIFY_SKIP, k.status) for k in skips],
                  "delay-margin status", "unstable_at_zero: unstable without delay; "
                  "delay_independent: stable for every delay", VERIFY_SKIP),
            Variable("skipped_reason", dims, np.array([k.reason for k in skips], dtype=object),
                     "1", "reason", "why the delay check was skipped"),
        ]
    attrs = {**common_attrs("verify", r.name, r.config_yaml), "tolerance": float(r.tolerance),
             "n_failed": int(r.n_failed), "n_not_converged": int(r.n_not_converged)}
    d = ResultData("verify", tuple(coords), tuple(data), attrs)
    return _labelled(d, VERIFY_COLUMNS + VERIFY_BOUNDARY_COLUMNS)


def _convergence_from(d, i, prefix, status, changes, checked):
    from ..core.convergence import CONVERGENCE_RTOL, Convergence
    if _verify_meaning(VERIFY_CONVERGENCE, d[status][i]) == "not_checked":
        return None
    mrc = float(d[f"{prefix}max_relative_change"][i])
    return Convergence(dt=float(d[f"{prefix}dt"][i]), dt_check=float(d[f"{prefix}dt_check"][i]),
                       max_relative_change=mrc,
                       changes={k: float(v) for k, v in zip(checked, np.asarray(d[changes])[i])},
                       converged=bool(mrc <= CONVERGENCE_RTOL))


def verify_from_data(d: ResultData):
    """Rebuild a :class:`~ocmsweep.sweeps.simulation.VerifyResult` from :func:`verify_data`.

    Parameters
    ----------
    d : ResultData
        What :func:`verify_data` declared, as read from a file.

    Returns
    -------
    VerifyResult

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.simulation import run_verify
    >>> cfg = parse_config({"name": "v", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "verify": {"run": {"gamma_x": 1.0e4, "gamma_y": 1.0e4, "x0": [1.0], "t_final": 2.0},
    ...                "tau_at_nu": [1.0], "search": {"enabled": False}}})
    >>> r = run_verify(cfg, jobs=1)
    >>> verify_from_data(verify_data(r)) == r
    True
    """
    from ..sweeps.simulation import VerifyBoundary, VerifyCase, VerifyResult, VerifySkip
    a = d.attrs
    checked = [str(x) for x in d["checked"]] if "checked" in d else []

    def opt(x):
        x = float(x)
        return None if np.isnan(x) else x

    cases = []
    if "comparison" in d:
        for i in range(d["comparison"].size):
            get = {k: float(d[k][i]) for k in VERIFY_CASE_FLOATS}
            par = _verify_meaning(VERIFY_PARAMETER, d["parameter"][i])
            frozen = int(d["frozen_stable"][i])
            conv = _convergence_from(d, i, "", "convergence_status", "step_changes", checked)
            nu_case = par == "nu"
            cases.append(VerifyCase(
                parameter=par, value=get["value"],
                predicted_stable=bool(d["predicted_stable"][i]),
                growth_rate=opt(get["growth_rate"]),
                verdict=_verify_meaning(VERIFY_VERDICT, d["verdict"][i]),
                boundary=get["boundary"], factor=get["factor"], amplitude=get["amplitude"],
                t_final=get["t_final"], nu=get["nu"], tau=get["tau"],
                measured_stable=bool(d["measured_stable"][i]), diverged=bool(d["diverged"][i]),
                frozen_abscissa=opt(get["frozen_abscissa"]),
                frozen_stable=None if frozen < 0 else bool(frozen),
                final_gain_norm=opt(get["final_gain_norm"]),
                predicted_abscissa=opt(get["predicted_abscissa"]) if nu_case else None,
                omega_predicted=None if nu_case else opt(get["omega_predicted"]),
                frozen_delay_margin=None if nu_case else opt(get["frozen_delay_margin"]),
                dt=opt(get["dt"]), convergence=conv))
    bounds = []
    if "search" in d:
        for i in range(d["search"].size):
            par = _verify_meaning(VERIFY_PARAMETER, d["boundary_parameter"][i])
            found = bool(d["first_unstable_found"][i])
            bounds.append(VerifyBoundary(
                parameter=par, predicted=float(d["predicted"][i]),
                amplitude=float(d["boundary_amplitude"][i]),
                t_final=float(d["boundary_t_final"][i]),
                simulated_last_stable=float(d["simulated_last_stable"][i]),
                simulated_first_unstable=float(d["simulated_first_unstable"][i]) if found
                else None,
                ratio_lower=float(d["ratio_lower"][i]),
                ratio_upper=float(d["ratio_upper"][i]) if found else None,
                unstable_side=_verify_meaning(VERIFY_SIDE, d["unstable_side"][i]),
                nu=None if par == "nu" else float(d["boundary_nu"][i]),
                convergence=_convergence_from(d, i, "boundary_", "boundary_convergence_status",
                                              "boundary_step_changes", checked)))
    skips = []
    if "skipped" in d:
        for i in range(d["skipped"].size):
            skips.append(VerifySkip(parameter="tau", nu=float(d["skipped_nu"][i]),
                                    status=_verify_meaning(VERIFY_SKIP, d["skipped_status"][i]),
                                    reason=str(d["skipped_reason"][i])))
    return VerifyResult(name=str(a["name"]), config_yaml=str(a["config_yaml"]), cases=cases,
                        boundaries=bounds, skipped=skips, tolerance=float(a["tolerance"]))
