"""The flutter-suppression result's variables, declared once (Sections IV.B-V, Figs. 12-14).

:func:`suppression_data` declares everything a
:class:`~ocmsweep.suppression.result.SuppressionResult` holds; the HDF5 file
(:func:`write_suppression`), ``SuppressionStudy.to_xarray()``, the JSON summary
(:func:`suppression_summary`) and the tables are made from it, and
:func:`suppression_from_data` rebuilds the result from a file (``ocm.open``).

Layout (one :class:`xarray.Dataset`, the root of the file):

* the analysis: ``spectral_abscissa`` and ``stable`` over ``nu_x``; the exact stable set
  ``nu_x_stable`` over (``interval``, ``bound``) with ``n_intervals`` and
  ``nu_x_boundaries`` over ``boundary`` with ``n_boundaries`` (NaN padded past the counts, as
  the region result); the least-damped elastic poles ``elastic_pole_re``/``_im`` over
  (``loop``, ``pole``) with ``n_elastic_poles``; ``nominal_abscissa``,
  ``reference_abscissa``;
* with the runs (``--simulate``): one row per run over ``run`` — (a) ``tracking_only``,
  (b) ``nominal_flutter``, (c) ``adaptive``, then ``adaptive:<reading>`` for each
  ``suppression.runs.readings`` — with the coordinates ``case`` and ``reading``, the metrics
  (``accel_rms``, ``max_flap_command``, ``saturated_fraction``, ``gain_drift``, the
  least-damped pole, ``growth_rate``, ``diverged``), the step check (``dt``, ``checked``,
  ``dt_check``, ``max_relative_change``, ``converged``, ``relative_change`` per ``metric``)
  and the time histories over ``time`` (``gamma``, ``gamma_c``, ``gamma_ref``, ``accel``
  over ``sensor``, ``u_cmd``/``u_applied`` over ``input``, ``K_x_norm``, ``state_norm``;
  ``n_samples`` per run).  Where the runs do not share their sample times (a ``t_final``
  that is not a whole number of sample intervals) the histories are over ``sample`` and
  ``time`` is a coordinate over (``run``, ``sample``), NaN past ``n_samples``;
* with a transient map: ``map_accel_rms`` over (``map_gamma_scale``, ``map_nu_x``).

Flags instead of sentinels: ``run_done`` (False: a reading not run, the reason in
``skip_reason``), ``has_history`` (False: no time history, the run became non-finite or was
not run; its histories are NaN), ``checked`` (False: no step check; ``dt_check`` etc. NaN),
``map_status`` (``bounded``, ``diverged``: ``map_accel_rms`` inf, ``not_run``: NaN),
``open_loop_flutter_found``.  ``gain_drift`` is defined for the adaptive runs with a history
(NaN, JSON ``null``, otherwise).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..core.convergence import CONVERGENCE_RTOL, Convergence
from ..suppression.result import SuppressionAnalysis, SuppressionResult, SuppressionRuns
from ..suppression.runs import CaseResult, TransientMap
from .declarations import BOUND_LABELS, common_attrs
from .variables import ResultData, Variable

__all__ = ["suppression_data", "suppression_from_data", "suppression_summary",
           "write_suppression", "SUPPRESSION_LABELS", "RUN_COLUMNS", "MAP_STATUS",
           "INPUT_NAMES", "SENSOR_NAMES", "LOOP_NAMES"]

#: Names of the plant inputs (Eq. 33 channels) and accelerometers of ``gtm_like``.
INPUT_NAMES = ("elevator", "u1", "delta2", "delta3", "delta4")
SENSOR_NAMES = ("accel_fwd", "accel_aft")

#: The two loops whose least-damped elastic poles are reported (JSON keys
#: ``elastic_poles_<loop>``).
LOOP_NAMES = ("tracking_only", "nominal_flutter_control")

#: Flags of ``map_status``.
MAP_STATUS = ((0, "bounded"), (1, "diverged"), (2, "not_run"))

#: Table labels of the declared run variables (the runs table of the CLI and the repr).
SUPPRESSION_LABELS = {
    "run": "run", "diverged": "diverged", "accel_rms": "accel RMS last window [m/s²]",
    "max_flap_command": "max flap command [deg]", "saturated_fraction": "saturated fraction",
    "least_damped_pole": "least-damped elastic pole", "gain_drift": "gain drift last window",
    "dt": "dt [ms]", "converged": "converged",
}

#: The runs table's columns, in order (``least_damped_pole``: ``least_damped_pole_re`` and
#: ``_im`` in one cell; ``converged``: the step check).
RUN_COLUMNS = tuple(SUPPRESSION_LABELS)

_V = Variable


def _bool(name, dims, values, long_name, description, meanings) -> Variable:
    return _V(name, tuple(dims), np.asarray(values, dtype=bool), "1", long_name, description,
              flags=((0, meanings[0]), (1, meanings[1])))


def _padded(rows, width=None) -> np.ndarray:
    """Ragged 1-D float rows NaN-padded to one array (at least one column)."""
    n = max([1] + [len(r) for r in rows]) if width is None else width
    out = np.full((len(rows), n), np.nan)
    for i, r in enumerate(rows):
        out[i, :len(r)] = r
    return out


# ---- declaration ------------------------------------------------------------------------


def _analysis_vars(a: SuppressionAnalysis):
    nu = np.asarray(a.nu_x, dtype=float)
    alpha = np.asarray(a.spectral_abscissa, dtype=float)
    iv = np.asarray(a.nu_x_stable, dtype=float).reshape(-1, 2)
    bnd = np.asarray(a.nu_x_boundaries, dtype=float).ravel()
    poles = [np.asarray(a.elastic_poles_tracking_only, dtype=complex).ravel(),
             np.asarray(a.elastic_poles_nominal_flutter_control, dtype=complex).ravel()]
    k_int, k_bnd = max(1, iv.shape[0]), max(1, bnd.size)
    k_pole = max(1, max(p.size for p in poles))
    nu_iv = np.full((k_int, 2), np.nan)
    nu_iv[:iv.shape[0]] = iv
    nu_b = np.full(k_bnd, np.nan)
    nu_b[:bnd.size] = bnd
    coords = [
        _V("nu_x", ("nu_x",), nu, "1", "nu_x",
           "OCM parameter nu_x of the suppression.nu_x axis (only K_x adapted, Eq. 49)"),
        _V("interval", ("interval",), np.arange(k_int), "1", "interval index",
           "index of a stable interval (sorted, NaN padded)"),
        _V("bound", ("bound",), np.array(BOUND_LABELS, dtype=object), "1", "interval bound",
           "lower or upper end of an interval"),
        _V("boundary", ("boundary",), np.arange(k_bnd), "1", "boundary index",
           "index of a stability boundary (sorted, NaN padded)"),
        _V("loop", ("loop",), np.array(LOOP_NAMES, dtype=object), "1", "loop",
           "tracking_only: tracking LQG alone (Fig. 12's loop); nominal_flutter_control: "
           "with the nominal flutter LQR (Eq. 45, Fig. 13's loop), true plant"),
        _V("pole", ("pole",), np.arange(k_pole), "1", "pole index",
           "least-damped first (NaN padded past n_elastic_poles)"),
    ]
    data = [
        _V("spectral_abscissa", ("nu_x",), alpha, "1/s", "spectral abscissa",
           "largest real part of the eigenvalues of A_cl_inf with K_ad_inf (Eq. 50)"),
        _bool("stable", ["nu_x"], alpha < 0, "stable",
              "True where the asymptotic closed loop (Eq. 50) is stable at this nu_x",
              ("unstable", "stable")),
        _V("nu_x_stable", ("interval", "bound"), nu_iv, "1", "stable nu_x interval",
           "exact stable intervals of nu_x (Eq. 50; NaN padded past n_intervals; an upper "
           "bound inf means unbounded)"),
        _V("n_intervals", (), np.int64(iv.shape[0]), "1", "stable nu_x intervals",
           "number of stable nu_x intervals"),
        _V("nu_x_boundaries", ("boundary",), nu_b, "1", "boundary nu_x",
           "nu_x at which stability changes (NaN padded past n_boundaries)"),
        _V("n_boundaries", (), np.int64(bnd.size), "1", "stability boundaries",
           "number of stability boundaries"),
        _V("elastic_pole_re", ("loop", "pole"), _padded([p.real for p in poles], k_pole),
           "1/s", "elastic pole real part",
           "real part of the least-damped elastic poles (upper half plane) of the loop"),
        _V("elastic_pole_im", ("loop", "pole"), _padded([p.imag for p in poles], k_pole),
           "rad/s", "elastic pole imaginary part",
           "imaginary part of the least-damped elastic poles of the loop"),
        _V("n_elastic_poles", ("loop",), np.array([p.size for p in poles], dtype=np.int64),
           "1", "elastic poles", "number of poles reported (at most 3)"),
        _V("nominal_abscissa", (), np.float64(a.nominal_abscissa), "1/s",
           "nominal abscissa", "spectral abscissa of the nominal flutter loop (nu_x -> inf)"),
        _V("reference_abscissa", (), np.float64(a.reference_abscissa), "1/s",
           "reference abscissa", "spectral abscissa of the reference model A_ref "
           "(Section V.B)"),
    ]
    return coords, data


def _rows(runs: SuppressionRuns):
    """``(label, case, reading, CaseResult or None, skip reason)`` per run row."""
    rows = [(c.name, c.name, "", c, "") for c in runs.cases]
    rows += [(f"adaptive:{r}", "adaptive", r, c, why or "") for r, c, why in runs.readings]
    return rows


def _time_axis(cases):
    """``(dim, coordinate)`` of the histories: the index ``time`` the runs share (every run
    samples every ``sample_dt`` up to ``t_final``; their own times differ by rounding only),
    or, where they do not (a ``t_final`` that is not a whole number of sample intervals ends
    each run at its own last step), the index ``sample`` with ``time`` over (run, sample)."""
    ts = [c.run.t for c in cases if c is not None and c.run is not None]
    first = np.asarray(ts[0], dtype=float) if ts else np.zeros(0)
    if all(t.shape == first.shape and np.allclose(t, first, rtol=0, atol=1e-9) for t in ts):
        return "time", _V("time", ("time",), first, "s", "time", "sample time of the histories")
    k = max(t.size for t in ts)
    T = np.full((len(cases), k), np.nan)
    for i, c in enumerate(cases):
        if c is not None and c.run is not None:
            T[i, :c.run.t.size] = c.run.t
    return "sample", _V("time", ("run", "sample"), T, "s", "time",
                        "sample time of the histories of each run (NaN past n_samples)")


def _run_vars(runs: SuppressionRuns):
    rows = _rows(runs)
    cases = [c for _, _, _, c, _ in rows]
    tdim, tvar = _time_axis(cases)
    k = tvar.values.shape[-1]
    hist = [c is not None and c.run is not None for c in cases]
    first = next(c.run for c, h in zip(cases, hist) if h) if any(hist) else None
    m = first.u_cmd.shape[1] if first is not None else len(INPUT_NAMES)
    s = first.accel.shape[1] if first is not None else len(SENSOR_NAMES)
    shape_K = first.K_x.shape if first is not None else (m - 1, 0)
    inputs = INPUT_NAMES if m == len(INPUT_NAMES) else tuple(f"u[{i}]" for i in range(m))
    sensors = SENSOR_NAMES if s == len(SENSOR_NAMES) else tuple(f"a[{i}]" for i in range(s))
    present = [c for c in cases if c is not None]
    metric_names = list(present[0].metrics()) if present else []
    n = len(rows)

    def per(f, dtype=float, fill=np.nan):
        return np.array([f(c) if c is not None else fill for c in cases], dtype=dtype)

    def series(f, tail=()):
        out = np.full((n, k) + tuple(tail), np.nan)
        for i, (c, h) in enumerate(zip(cases, hist)):
            if h:
                v = f(c.run)
                out[i, :len(v)] = v
        return out

    conv = [c.convergence if c is not None else None for c in cases]
    changes = np.full((n, len(metric_names)), np.nan)
    for i, cv in enumerate(conv):
        if cv is not None:
            changes[i] = [cv.changes.get(name, np.nan) for name in metric_names]
    K = np.full((n,) + tuple(shape_K), np.nan)
    umax = np.full((n, m), np.nan)
    for i, (c, h) in enumerate(zip(cases, hist)):
        if h:
            K[i] = c.run.K_x
            umax[i] = c.run.u_cmd_abs_max
    rtols = {float(cv.rtol) for cv in conv if cv is not None}
    coords = [
        _V("run", ("run",), np.array([r[0] for r in rows], dtype=object), "1", "run",
           "(a) tracking_only, (b) nominal_flutter, (c) adaptive (Figs. 12-14); "
           "adaptive:<reading>: run (c) under a reading of the paper's Gamma_x units"),
        _V("case", ("run",), np.array([r[1] for r in rows], dtype=object), "1", "case",
           "the controller of the run (tracking_only, nominal_flutter or adaptive)"),
        _V("reading", ("run",), np.array([r[2] for r in rows], dtype=object), "1",
           "Gamma_x reading", "the suppression.runs.readings entry of the row (empty for "
           "the three runs of Figs. 12-14)"),
        _V("metric", ("metric",), np.array(metric_names, dtype=object), "1", "metric",
           "a reported metric compared under step refinement"),
        *([_V("sample", ("sample",), np.arange(k), "1", "sample",
              "index of a sample of the histories")] if tdim == "sample" else []),
        tvar,
        _V("input", ("input",), np.array(inputs, dtype=object), "1", "plant input",
           "elevator and the Eq. (33) flap channels u_1, delta_2..delta_4"),
        _V("sensor", ("sensor",), np.array(sensors, dtype=object), "1", "accelerometer",
           "forward and aft accelerometers"),
        _V("flap_channel", ("flap_channel",), np.arange(shape_K[0]), "1", "flap channel",
           "row of K_x: the Eq. (33) flap channels"),
        _V("regressor", ("regressor",), np.arange(shape_K[1]), "1", "regressor",
           "column of K_x: x_bar = [x_int; alpha, q, theta; x_hat_elastic]"),
    ]
    data = [
        _bool("run_done", ["run"], [c is not None for c in cases], "run done",
              "False where the run was not made (its reason: skip_reason)",
              ("not_run", "run")),
        _V("skip_reason", ("run",), np.array([r[4] for r in rows], dtype=object), "1",
           "skip reason", "why the run was not made (empty where it was)"),
        _V("n_samples", ("run",), np.array([c.run.t.size if h else 0
                                            for c, h in zip(cases, hist)], dtype=np.int64),
           "1", "samples", "number of samples of the run's histories"),
        _bool("has_history", ["run"], hist, "has history",
              "False where there is no time history (the run became non-finite, or was not "
              "made); its histories are NaN", ("no_history", "history")),
        _bool("diverged", ["run"], per(lambda c: bool(c.diverged), bool, False), "diverged",
              "True where the state became non-finite or the accelerometer envelope grows "
              "faster than divergence_rate", ("bounded", "diverged")),
        _V("accel_rms", ("run",), per(lambda c: c.accel_rms), "m/s^2", "accel RMS",
           "RMS of both accelerometers over the last window (inf: no history)"),
        _V("max_flap_command", ("run",), per(lambda c: c.max_flap_command_deg), "deg",
           "max flap command", "largest commanded flap channel |u_1|, |delta_k| before the "
           "Eq. (33) limits, over every step"),
        _V("saturated_fraction", ("run",), per(lambda c: c.saturated_fraction), "1",
           "saturated fraction", "fraction of samples with a flap channel limited"),
        _V("least_damped_pole_re", ("run",), per(lambda c: c.least_damped_elastic_pole.real),
           "1/s", "least-damped pole real part", "least-damped elastic pole of the linear "
           "loop without limits ((c): with the final K_x frozen)"),
        _V("least_damped_pole_im", ("run",), per(lambda c: c.least_damped_elastic_pole.imag),
           "rad/s", "least-damped pole imaginary part", "its imaginary part"),
        _V("gain_drift", ("run",),
           per(lambda c: np.nan if c.gain_drift is None else c.gain_drift), "1",
           "gain drift", "(max - min) / max of ||K_x||_F over the last window (adaptive "
           "runs with a history; NaN otherwise)"),
        _V("growth_rate", ("run",), per(lambda c: c.growth_rate), "1/s", "envelope growth",
           "least-squares growth rate of the accelerometer envelope over the last window"),
        _V("dt", ("run",), per(lambda c: c.dt), "s", "time step",
           "fixed step of the reported run"),
        _bool("checked", ["run"], [cv is not None for cv in conv], "step checked",
              "True where the run was repeated at another step (dt_check)",
              ("not_checked", "checked")),
        _V("dt_check", ("run",), np.array([np.nan if cv is None else cv.dt_check
                                           for cv in conv]), "s", "check step",
           "step of the check run (2 dt; NaN where not checked)"),
        _V("max_relative_change", ("run",),
           np.array([np.nan if cv is None else cv.max_relative_change for cv in conv]), "1",
           "max relative change", "largest relative change of the metrics against the check "
           "run (inf: a verdict flipped; NaN where not checked)"),
        _bool("converged", ["run"], [cv is not None and cv.converged for cv in conv],
              "converged", "True where every metric moved by at most convergence_rtol "
              "against the check run (False where not checked: see checked)",
              ("not_converged", "converged")),
        _V("relative_change", ("run", "metric"), changes, "1", "relative change",
           "relative change of each metric against the check run (NaN where not checked)"),
        _V("window", (), np.float64(runs.window), "s", "metrics window",
           "final window of the metrics (the paper's last 15 s of level flight)"),
        _bool("open_loop_flutter_found", [], runs.flutter_mach is not None, "flutter found",
              "whether the plant's model has a flutter Mach in the Mach range",
              ("no_flutter", "flutter")),
        _V("open_loop_flutter_mach", (), np.float64(np.nan if runs.flutter_mach is None
                                                   else runs.flutter_mach), "1",
           "open-loop flutter Mach", "flutter Mach of the plant's model at its altitude "
           "(NaN where open_loop_flutter_found is false)"),
        _V("open_loop_pair_re", (), np.float64(complex(runs.unstable_pair).real), "1/s",
           "open-loop pair real part", "the plant's least-damped elastic pole"),
        _V("open_loop_pair_im", (), np.float64(complex(runs.unstable_pair).imag), "rad/s",
           "open-loop pair imaginary part", "its imaginary part"),
        _V("gamma", ("run", tdim), series(lambda r: r.gamma), "rad", "flight path angle",
           "plant flight path angle gamma"),
        _V("gamma_c", ("run", tdim), series(lambda r: r.gamma_c), "rad", "command",
           "commanded gamma (the doublet)"),
        _V("gamma_ref", ("run", tdim), series(lambda r: r.gamma_ref), "rad",
           "reference-model gamma", "gamma of the reference model (Section V.B)"),
        _V("accel", ("run", tdim, "sensor"), series(lambda r: r.accel, (s,)), "m/s^2",
           "vertical acceleration", "accelerometers of the true plant (applied input)"),
        _V("u_cmd", ("run", tdim, "input"), series(lambda r: r.u_cmd, (m,)), "rad",
           "commanded input", "Eq. (33) channels, before the limits"),
        _V("u_applied", ("run", tdim, "input"), series(lambda r: r.u_applied, (m,)), "rad",
           "applied input", "Eq. (33) channels after the limits (what reaches the plant)"),
        _V("K_x_norm", ("run", tdim), series(lambda r: r.K_x_norm), "1", "||K_x||_F",
           "Frobenius norm of the adaptive gain K_x (Eq. 47)"),
        _V("state_norm", ("run", tdim), series(lambda r: r.state_norm), "1", "state norm",
           "||[x; x_int; x_hat; x_ref]||_2"),
        _V("max_abs_command", ("run", "input"), umax, "rad", "max |command|",
           "largest |u_cmd| per input over every step"),
        _V("K_x_final", ("run", "flap_channel", "regressor"), K, "1", "final K_x",
           "adaptive gain K_x at the end of the run (zero for runs (a), (b))"),
        _V("engine_stats", ("run",),
           np.array([json.dumps(c.run.stats, sort_keys=True, default=str) if h else ""
                     for c, h in zip(cases, hist)], dtype=object), "1", "engine statistics",
           "JSON of the integrator's statistics (method, n_steps, compiled)"),
    ]
    attrs = {"convergence_rtol": rtols.pop() if len(rtols) == 1 else CONVERGENCE_RTOL}
    return coords, data, attrs


def _map_vars(tm: TransientMap):
    rms = np.asarray(tm.accel_rms, dtype=float)
    status = np.where(np.isnan(rms), 2, np.where(np.asarray(tm.diverged, bool), 1, 0))
    dims = ("map_gamma_scale", "map_nu_x")
    coords = [
        _V("map_gamma_scale", ("map_gamma_scale",), np.asarray(tm.gamma_scale, dtype=float),
           "1", "Gamma_x scale", "multiplies the paper's Gamma_x (transient map)"),
        _V("map_nu_x", ("map_nu_x",), np.asarray(tm.nu_x, dtype=float), "1", "nu_x",
           "nu_x of run (c) (transient map)"),
    ]
    checked = tm.converged is not None
    data = [
        _V("map_accel_rms", dims, rms, "m/s^2", "accel RMS, last window",
           "run (c)'s accelerometer RMS over the last window (inf: diverged, NaN: not run; "
           "see map_status)"),
        _V("map_status", dims, status.astype(np.int8), "1", "map cell status",
           "bounded; diverged; not_run (a converged run needs more steps than the budget)",
           flags=MAP_STATUS),
        _bool("map_checked", [], checked, "map checked",
              "whether each cell was repeated at another step", ("not_checked", "checked")),
        _bool("map_converged", dims, tm.converged if checked else np.zeros(rms.shape, bool),
              "map cell converged", "metrics within convergence_rtol at the check step "
              "(False everywhere when not checked)", ("not_converged", "converged")),
        _V("map_reference_rms", (), np.float64(tm.reference_rms), "m/s^2",
           "reference RMS", "run (b)'s accelerometer RMS over the last window"),
    ]
    return coords, data


def suppression_data(result: SuppressionResult) -> ResultData:
    """The declared variables of a flutter-suppression result (see the module docstring).

    Parameters
    ----------
    result : SuppressionResult

    Returns
    -------
    ResultData

    Examples
    --------
    >>> a = _EXAMPLE
    >>> d = suppression_data(SuppressionResult("g", "", a))
    >>> d["stable"].tolist(), d.variable("nu_x_stable").dims
    ([False, True], ('interval', 'bound'))
    """
    coords, data = _analysis_vars(result.analysis)
    attrs = common_attrs("flutter_suppression", result.name, result.config_yaml)
    attrs["simulated"] = int(result.runs is not None)
    if result.runs is not None:
        c, d, a = _run_vars(result.runs)
        coords += c
        data += d
        attrs.update(a)
        if result.runs.transient_map is not None:
            c, d = _map_vars(result.runs.transient_map)
            coords += c
            data += d
    return ResultData("flutter_suppression", tuple(coords), tuple(data), attrs)


# ---- rebuild ----------------------------------------------------------------------------


def suppression_from_data(d: ResultData) -> SuppressionResult:
    """Rebuild the :class:`~ocmsweep.suppression.result.SuppressionResult` of
    :func:`suppression_data` (as read from a file).

    The runs' time histories come back on the shared ``time`` axis; the loop states ``z``
    (not stored) come back with no columns (shape ``(k, 0)``).

    Parameters
    ----------
    d : ResultData

    Returns
    -------
    SuppressionResult

    Examples
    --------
    >>> a = _EXAMPLE
    >>> back = suppression_from_data(suppression_data(SuppressionResult("g", "", a)))
    >>> back.analysis.nu_x_stable.tolist(), back.runs is None
    ([[5.73, inf]], True)
    """
    a = d.attrs
    f = lambda name: np.asarray(d[name], dtype=float)           # noqa: E731
    n_iv, n_b = int(d["n_intervals"]), int(d["n_boundaries"])
    n_p = np.asarray(d["n_elastic_poles"], dtype=int)
    re, im = f("elastic_pole_re"), f("elastic_pole_im")
    poles = [re[i, :n_p[i]] + 1j * im[i, :n_p[i]] for i in range(len(LOOP_NAMES))]
    analysis = SuppressionAnalysis(
        nu_x=f("nu_x"), spectral_abscissa=f("spectral_abscissa"),
        elastic_poles_tracking_only=poles[0], elastic_poles_nominal_flutter_control=poles[1],
        nominal_abscissa=float(d["nominal_abscissa"]),
        reference_abscissa=float(d["reference_abscissa"]),
        nu_x_stable=f("nu_x_stable")[:n_iv].reshape(-1, 2),
        nu_x_boundaries=f("nu_x_boundaries")[:n_b])
    runs = _runs_from_data(d) if "run" in d else None
    return SuppressionResult(name=str(a["name"]), config_yaml=str(a["config_yaml"]),
                             analysis=analysis, runs=runs)


def _runs_from_data(d: ResultData) -> SuppressionRuns:
    from ..suppression.servo import AdaptiveRun

    rtol = float(d.attrs.get("convergence_rtol", CONVERGENCE_RTOL))
    metric_names = [str(x) for x in d["metric"]]
    T = np.asarray(d["time"], dtype=float)
    col = {name: np.asarray(d[name]) for name in (
        "run_done", "has_history", "diverged", "accel_rms", "max_flap_command",
        "saturated_fraction", "least_damped_pole_re", "least_damped_pole_im", "gain_drift",
        "growth_rate", "dt", "checked", "dt_check", "max_relative_change", "converged",
        "relative_change", "gamma", "gamma_c", "gamma_ref", "accel", "u_cmd", "u_applied",
        "K_x_norm", "state_norm", "max_abs_command", "K_x_final", "engine_stats",
        "n_samples")}

    def case(i, name):
        if not bool(col["run_done"][i]):
            return None
        run = None
        if bool(col["has_history"][i]):
            stats = json.loads(str(col["engine_stats"][i]) or "{}")
            k = int(col["n_samples"][i])
            t = (T if T.ndim == 1 else T[i])[:k]
            h = lambda name: col[name][i][:k].astype(float)        # noqa: E731
            run = AdaptiveRun(
                t=t.copy(), gamma=h("gamma"), gamma_c=h("gamma_c"), gamma_ref=h("gamma_ref"),
                accel=h("accel"), u_cmd=h("u_cmd"), u_applied=h("u_applied"),
                K_x_norm=h("K_x_norm"), K_x=col["K_x_final"][i].astype(float),
                state_norm=h("state_norm"), z=np.zeros((t.size, 0)),
                dt=float(col["dt"][i]), stats=stats if isinstance(stats, dict) else {},
                u_cmd_abs_max=col["max_abs_command"][i].astype(float))
        conv = None
        if bool(col["checked"][i]):
            conv = Convergence(float(col["dt"][i]), float(col["dt_check"][i]),
                               float(col["max_relative_change"][i]),
                               {m: float(v) for m, v in zip(metric_names,
                                                            col["relative_change"][i])},
                               bool(col["converged"][i]), rtol)
        drift = float(col["gain_drift"][i])
        return CaseResult(
            name=name, run=run, diverged=bool(col["diverged"][i]),
            accel_rms=float(col["accel_rms"][i]),
            max_flap_command_deg=float(col["max_flap_command"][i]),
            saturated_fraction=float(col["saturated_fraction"][i]),
            least_damped_elastic_pole=complex(float(col["least_damped_pole_re"][i]),
                                              float(col["least_damped_pole_im"][i])),
            gain_drift=None if np.isnan(drift) else drift,
            growth_rate=float(col["growth_rate"][i]), dt=float(col["dt"][i]),
            convergence=conv)

    cases, readings = [], []
    names, readings_of = [str(x) for x in d["case"]], [str(x) for x in d["reading"]]
    reasons = [str(x) for x in d["skip_reason"]]
    for i, (name, reading) in enumerate(zip(names, readings_of)):
        c = case(i, name)
        if reading:
            readings.append((reading, c, reasons[i] or None))
        else:
            cases.append(c)
    tmap = _map_from_data(d) if "map_accel_rms" in d else None
    found = bool(d["open_loop_flutter_found"])
    return SuppressionRuns(
        flutter_mach=float(d["open_loop_flutter_mach"]) if found else None,
        unstable_pair=complex(float(d["open_loop_pair_re"]), float(d["open_loop_pair_im"])),
        cases=tuple(cases), window=float(d["window"]), readings=tuple(readings),
        transient_map=tmap)


def _map_from_data(d: ResultData) -> TransientMap:
    status = np.asarray(d["map_status"])
    return TransientMap(
        gamma_scale=np.asarray(d["map_gamma_scale"], dtype=float),
        nu_x=np.asarray(d["map_nu_x"], dtype=float),
        accel_rms=np.asarray(d["map_accel_rms"], dtype=float), diverged=status == 1,
        reference_rms=float(d["map_reference_rms"]),
        converged=np.asarray(d["map_converged"], dtype=bool) if bool(d["map_checked"])
        else None)


# ---- summary (the JSON of ``ocmsweep flutter-suppression``) -----------------------------


def _num(v):
    v = float(v)
    return v if np.isfinite(v) else None


def suppression_summary(d: ResultData) -> dict:
    """The JSON summary, made from the declared variables.

    Without runs: the JSON of ``ocmsweep flutter-suppression --json`` (``name``, ``nu_x``,
    ``spectral_abscissa``, ``elastic_poles_tracking_only``,
    ``elastic_poles_nominal_flutter_control``, ``nominal_abscissa``,
    ``reference_abscissa``, ``nu_x_stable`` (upper bound ``null``: +inf),
    ``nu_x_boundaries``).  With runs also ``runs``: the JSON of ``--simulate --json``
    (``open_loop``, ``cases``, optional ``readings`` and ``transient_map``; non-finite
    metrics are ``null``).

    Parameters
    ----------
    d : ResultData
        :func:`suppression_data` of a result.

    Returns
    -------
    dict

    Examples
    --------
    >>> a = _EXAMPLE
    >>> s = suppression_summary(suppression_data(SuppressionResult("g", "", a)))
    >>> s["nu_x_stable"], s["elastic_poles_tracking_only"]
    ([[5.73, None]], [{'re': 0.18, 'im': 39.9}])
    """
    from .jsonenc import intervals

    n_p = np.asarray(d["n_elastic_poles"], dtype=int)
    re, im = np.asarray(d["elastic_pole_re"]), np.asarray(d["elastic_pole_im"])

    def poles(i):
        return [{"re": float(re[i, j]), "im": float(im[i, j])} for j in range(n_p[i])]

    out = {
        "name": str(d.attrs["name"]),
        "nu_x": [float(v) for v in d["nu_x"]],
        "spectral_abscissa": [float(v) for v in d["spectral_abscissa"]],
        "elastic_poles_tracking_only": poles(0),
        "elastic_poles_nominal_flutter_control": poles(1),
        "nominal_abscissa": float(d["nominal_abscissa"]),
        "reference_abscissa": float(d["reference_abscissa"]),
        "nu_x_stable": intervals(np.asarray(d["nu_x_stable"])[:int(d["n_intervals"])]),
        "nu_x_boundaries": [float(v) for v in
                            np.asarray(d["nu_x_boundaries"])[:int(d["n_boundaries"])]],
    }
    if "run" in d:
        out["runs"] = _runs_summary(d)
    return out


def _runs_summary(d: ResultData) -> dict:
    def case_json(i):
        cv = None
        if bool(d["checked"][i]):
            mrc = float(d["max_relative_change"][i])
            cv = {"dt": float(d["dt"][i]), "dt_check": float(d["dt_check"][i]),
                  "max_relative_change": mrc if np.isfinite(mrc) else None,
                  "converged": bool(d["converged"][i])}
        return {"name": str(d["case"][i]), "diverged": bool(d["diverged"][i]),
                "accel_rms_last_15s": _num(d["accel_rms"][i]),
                "max_flap_command_deg": _num(d["max_flap_command"][i]),
                "saturated_fraction": _num(d["saturated_fraction"][i]),
                "least_damped_elastic_pole": {"re": _num(d["least_damped_pole_re"][i]),
                                              "im": _num(d["least_damped_pole_im"][i])},
                "gain_drift_last_15s": _num(d["gain_drift"][i]),
                "dt": float(d["dt"][i]), "convergence": cv}

    found = bool(d["open_loop_flutter_found"])
    out = {"open_loop": {"flutter_mach": float(d["open_loop_flutter_mach"]) if found else None,
                         "unstable_pair": {"re": float(d["open_loop_pair_re"]),
                                           "im": float(d["open_loop_pair_im"])}},
           "cases": []}
    readings = []
    for i, reading in enumerate(str(x) for x in d["reading"]):
        if not reading:
            out["cases"].append(case_json(i))
        elif bool(d["run_done"][i]):
            readings.append(dict(case_json(i), reading=reading))
        else:
            readings.append({"reading": reading, "name": str(d["case"][i]),
                             "skipped": str(d["skip_reason"][i])})
    if readings:
        out["readings"] = readings
    if "map_accel_rms" in d:
        tm = _map_from_data(d)
        g, nu, ratio = tm.best
        out["transient_map"] = {
            "gamma_scale": tm.gamma_scale.tolist(), "nu_x": tm.nu_x.tolist(),
            "accel_rms": [[_num(v) for v in row] for row in tm.accel_rms],
            "not_run": np.isnan(tm.accel_rms).tolist(),
            "converged": None if tm.converged is None else tm.converged.tolist(),
            "reference_rms": tm.reference_rms,
            "best": {"gamma_scale": g, "nu_x": nu, "rms_ratio_to_nominal": _num(ratio)}}
    return out


# ---- file -------------------------------------------------------------------------------


def write_suppression(result: SuppressionResult, path, *, summary: dict | None = None) -> Path:
    """Write :func:`suppression_data` of ``result`` to ``path`` (HDF5, atomically).

    Parameters
    ----------
    result : SuppressionResult
    path : str or Path
        Target ``.h5`` file (replaced atomically).
    summary : dict, optional
        Stored as the attribute ``summary_json`` (strict JSON).

    Returns
    -------
    Path

    Raises
    ------
    ConfigError
        If ``path`` cannot be written (key ``--out``).

    Examples
    --------
    >>> import tempfile, pathlib, h5py
    >>> a = _EXAMPLE
    >>> p = write_suppression(SuppressionResult("g", "", a),
    ...                       pathlib.Path(tempfile.mkdtemp()) / "g.h5")
    >>> with h5py.File(p) as f:
    ...     print(str(f.attrs["kind"]), f["stable"][()].tolist())
    flutter_suppression [0, 1]
    """
    from .hdf5 import write_declared

    return write_declared(suppression_data(result), path, summary=summary)


# A hand-made analysis (numbers of configs/gtm_suppression.yaml, rounded; two nu_x points):
# the examples of this module.
_EXAMPLE = SuppressionAnalysis(np.array([1.0, 10.0]), np.array([0.5, -0.2]),
                               np.array([0.18 + 39.9j]), np.array([-2.2 + 160.5j]), -0.26, -0.32,
                               np.array([[5.73, np.inf]]), np.array([5.73]))
