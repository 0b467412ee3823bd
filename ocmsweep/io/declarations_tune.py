"""The tune result's variables, declared once (:class:`~ocmsweep.io.variables.ResultData`).

:func:`tune_data` declares every variable of a :class:`~ocmsweep.sweeps.tune.TuneResult`;
the HDF5 file (:func:`ocmsweep.io.tune.write_tune`), ``TuneStudy.to_xarray()``, the JSON
summary (:func:`ocmsweep.workflows.tune.tune_summary`) and the candidate table are built
from it, and :func:`tune_from_data` rebuilds the result from what a file holds
(:func:`ocmsweep.io.open_result`, ``ocm.open``).

Dimensions: ``nu`` (the candidates), ``perturbation`` (``delta_A`` … ``delta_D``),
``interval``/``bound`` (the robust stable set, NaN padded past its count), ``boundary`` (the
finite ends of the robust set), ``stage`` (``vertices``, ``coarse_grid``, ``grid``: the search
stages an end is also computed from) and ``pareto_point``.  The recommendation (``best_*``)
and the check in time (``verification_*``) are scalars.

Explicit flags instead of sentinels:

* ``worst_delay_margin_status`` (and ``best_delay_margin_status``): ``finite``,
  ``not_robustly_stable`` (some plant of the box is unstable without delay:
  ``worst_delay_margin`` 0) or ``delay_independent`` (stable for every delay: inf).
* ``robust_stable`` masks ``worst_tracking`` (inf where false: an unstable loop has no H2
  norm); ``nominal_stable`` masks ``tracking_nominal`` the same way.
* ``has_best`` / ``has_verification``: whether there is a recommendation (none when no
  candidate is robustly stable) and a check in time; the scalars are NaN where false.
* ``boundary_stage_found``: whether a search stage saw the end (``boundary_stage_nu`` NaN
  where false).
* The ``tune.require`` thresholds are the attributes ``requirement_delay_margin`` and
  ``requirement_tracking``, written only when required; ``nu_y`` only with a fixed ``nu_y``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..core.robust import PERTURBATION_NAMES, PerturbationBox, RobustEnd, RobustSet, nu_to_s
from ..sweeps.tune import (CandidateResult, TuneBoundary, TuneChoice, TuneRequirement,
                           TuneResult, TuneVerification)
from .declarations import BOUND_LABELS, common_attrs
from .variables import ResultData, Variable

__all__ = ["tune_data", "tune_from_data", "TUNE_COLUMNS", "TUNE_LABELS", "SEARCH_SOURCES",
           "DELAY_MARGIN_STATUS", "STAGES"]

#: Flags of ``boundary_source`` and ``delay_source``: which search stage found the point.
SEARCH_SOURCES = ((0, "vertex"), (1, "grid"), (2, "refined"), (3, "audit"), (4, "unstable"))

#: Flags of ``worst_delay_margin_status`` and ``best_delay_margin_status``.
DELAY_MARGIN_STATUS = ((0, "finite"), (1, "not_robustly_stable"), (2, "delay_independent"))

#: The search stages each end of the robust set is also computed from.
STAGES = ("vertices", "coarse_grid", "grid")

#: Table labels of the candidate table's columns (CSV name: the variable name).
TUNE_LABELS = {"nu": "ν", "robust_stable": "robust", "worst_delay_margin": "worst t_d [s]",
               "worst_tracking": "worst tracking", "tracking_nominal": "nominal tracking",
               "pareto": "Pareto"}

#: The declared columns of the candidate table, in order.
TUNE_COLUMNS = tuple(TUNE_LABELS)

_NU_TEXT = {"diagonal": "candidate OCM parameter nu = nu_x = nu_y",
            "no_K_y": "candidate nu_x (no K_y adaptation)"}


def _f(name, dims, values, units, long_name, description="") -> Variable:
    return Variable(name, tuple(dims), np.asarray(values, dtype=float), units, long_name,
                    description)


def _flag(name, dims, values, long_name, description, flags) -> Variable:
    return Variable(name, tuple(dims), np.asarray(values, dtype=np.int8), "1", long_name,
                    description, flags=tuple(flags))


def _bool(name, dims, values, long_name, description, meanings) -> Variable:
    return Variable(name, tuple(dims), np.asarray(values, dtype=bool), "1", long_name,
                    description, flags=((0, meanings[0]), (1, meanings[1])))


def _deltas(dicts) -> np.ndarray:
    """``(n, 4)`` perturbations (NaN where a dict has no such entry)."""
    return np.array([[d.get(n, np.nan) for n in PERTURBATION_NAMES] for d in dicts],
                    dtype=float).reshape(-1, len(PERTURBATION_NAMES))


def _td_status(td: float, robust: bool) -> int:
    return 1 if not robust else (2 if np.isinf(td) else 0)


def _code(flags, meaning: str) -> int:
    return next(v for v, m in flags if m == meaning)


def _pad(iv, n):
    out = np.full((n, 2), np.nan)
    iv = np.asarray(iv, dtype=float).reshape(-1, 2)
    out[:len(iv)] = iv
    return out


def tune_data(r: TuneResult) -> ResultData:
    """The declared variables of a tune run (see the module docstring).

    Parameters
    ----------
    r : TuneResult
        From :func:`ocmsweep.sweeps.tune.run_tune`.

    Returns
    -------
    ResultData

    Examples
    --------
    Eq. (29) with ``δ_A ∈ [0, 0.1]``, ``δ_C = -0.05``: robustly stable below ν = 1.334, so
    the candidate 2.0 has no worst-case delay margin (flag ``not_robustly_stable``):

    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.tune import run_tune
    >>> cfg = parse_config({"name": "t",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "tune": {"perturbations": {"delta_A": [0.0, 0.1], "delta_C": -0.05},
    ...              "nu": [0.1, 1.0, 2.0], "search": {"audit": 4}}})
    >>> d = tune_data(run_tune(cfg, jobs=1))
    >>> d["robust_stable"].tolist(), d["worst_delay_margin_status"].tolist()
    ([True, True, False], [0, 0, 1])
    >>> d.variable("boundary_worst_delta").dims, d["boundary_worst_delta"][0].tolist()
    (('boundary', 'perturbation'), [0.1, 0.0, -0.05, 0.0])
    """
    cands, rb, names = r.candidates, r.robust, PERTURBATION_NAMES
    nu_text = (f"candidate nu_x (nu_y = {r.nu_y:g})" if r.mode == "fixed_nu_y"
               else _NU_TEXT[r.mode])
    n_iv = max(len(r.robust_nu), len(rb.intervals), 1)
    nb = len(r.boundaries)
    free = [n in r.box.names for n in names]
    lower = [r.box.lower[r.box.names.index(n)] if f else r.box.fixed[n]
             for n, f in zip(names, free)]
    upper = [r.box.upper[r.box.names.index(n)] if f else r.box.fixed[n]
             for n, f in zip(names, free)]
    coords = (
        Variable("nu", ("nu",), np.array([c.nu for c in cands], dtype=float), "1", "nu",
                 nu_text),
        Variable("perturbation", ("perturbation",), np.array(names, dtype=object), "1",
                 "perturbation", "relative perturbation of A, B, C, D (Section III.B)"),
        Variable("interval", ("interval",), np.arange(n_iv), "1", "interval",
                 "index of a robust stable interval (NaN padded past the counts)"),
        Variable("bound", ("bound",), np.array(BOUND_LABELS, dtype=object), "1",
                 "interval bound", "lower or upper end of an interval"),
        Variable("boundary", ("boundary",), np.arange(nb), "1", "boundary",
                 "index of a finite end of the robust stable set (ascending nu)"),
        Variable("stage", ("stage",), np.array(STAGES, dtype=object), "1", "search stage",
                 "vertices alone, the coarse grid (every second point), the full grid "
                 "before refinement"),
        Variable("pareto_point", ("pareto_point",), np.arange(len(r.pareto)), "1",
                 "Pareto point", "index along the Pareto front (ascending nu)"),
    )
    td = np.array([c.delay_margin for c in cands], dtype=float)
    robust = np.array([c.robust_stable for c in cands], dtype=bool)
    nominal = np.array([c.tracking_nominal for c in cands], dtype=float)
    on_front = np.zeros(len(cands), dtype=bool)
    on_front[list(r.pareto)] = True
    src = dict((m, v) for v, m in SEARCH_SOURCES)
    stage_nu = np.array([[b.nu_vertices, b.nu_coarse_grid, b.nu_grid] for b in r.boundaries],
                        dtype=float).reshape(nb, len(STAGES))
    data = [
        # the box
        _bool("perturbation_free", ["perturbation"], free, "free axis",
              "True for a free axis of the box (tune.perturbations as [lo, hi])",
              ("fixed", "free")),
        _f("perturbation_lower", ["perturbation"], lower, "1", "box lower bound",
           "lower bound of the box (the fixed value of a fixed perturbation)"),
        _f("perturbation_upper", ["perturbation"], upper, "1", "box upper bound",
           "upper bound of the box (the fixed value of a fixed perturbation)"),
        _bool("perturbation_reported", ["perturbation"],
              [n in r.delta_keys for n in names], "reported",
              "True for the perturbations the summary lists in each worst delta",
              ("not_reported", "reported")),
        # per candidate
        _f("s", ["nu"], [c.s for c in cands], "1", "s",
           "s = 1/nu_x + 1/nu_y of each candidate (Eq. 17)"),
        _bool("robust_stable", ["nu"], robust, "robust stable",
              "True where A_cl_inf (Eq. 18) is stable at every evaluated delta of the box",
              ("unstable_somewhere", "robustly_stable")),
        _f("worst_delay_margin", ["nu"], td, "s", "worst-case t_d",
           "minimum over the box of the delay margin of A_cl_inf (Eq. 22); see "
           "worst_delay_margin_status (not_robustly_stable: 0; delay_independent: inf)"),
        _flag("worst_delay_margin_status", ["nu"],
              [_td_status(t, ok) for t, ok in zip(td, robust)], "worst-case t_d status",
              "finite; not_robustly_stable: some plant of the box is unstable without "
              "delay; delay_independent: stable for every delay", DELAY_MARGIN_STATUS),
        _flag("delay_source", ["nu"], [src[c.delay_source] for c in cands],
              "worst t_d found by", "search stage that found the worst delay margin",
              SEARCH_SOURCES),
        _f("delay_worst_delta", ["nu", "perturbation"], _deltas([c.delay_delta for c in cands]),
           "1", "worst delta for t_d", "the perturbation attaining the worst-case t_d "
           "(not robustly stable: a perturbation at which the candidate is unstable)"),
        _f("worst_tracking", ["nu"], [c.tracking for c in cands], "1", "worst-case tracking",
           "maximum over the box of ||T_r->e||_2 / ||T_r->y_ref||_2 (e = y_ref - y); inf "
           "where robust_stable is false"),
        _f("tracking_worst_delta", ["nu", "perturbation"],
           _deltas([c.tracking_delta for c in cands]), "1", "worst delta for tracking",
           "the perturbation attaining the worst-case tracking"),
        _f("tracking_nominal", ["nu"], nominal, "1", "nominal tracking",
           "the tracking measure on the nominal plant (plant.perturbation); inf where "
           "nominal_stable is false"),
        _bool("nominal_stable", ["nu"], np.isfinite(nominal), "nominal stable",
              "True where the loop on the nominal plant is stable", ("unstable", "stable")),
        Variable("n_evaluations", ("nu",), np.array([c.n_evaluations for c in cands],
                                                    dtype=np.int64), "1", "evaluations",
                 "model evaluations of the worst-case searches at the candidate"),
        _bool("pareto", ["nu"], on_front, "Pareto optimal",
              "True on the Pareto front of worst-case t_d (max) against tracking (min)",
              ("dominated", "pareto_optimal")),
        Variable("pareto_index", ("pareto_point",), np.array(r.pareto, dtype=np.int64), "1",
                 "candidate index", "index into nu of each Pareto-optimal candidate"),
        # the robust set
        _f("robust_nu_stable", ["interval", "bound"], _pad(r.robust_nu, n_iv), "1",
           "robust stable nu", "intervals of nu stable for every evaluated delta (NaN padded "
           "past n_robust_nu; a lower bound 0 and an upper bound inf mean unbounded)"),
        Variable("n_robust_nu", (), np.int64(len(r.robust_nu)), "1", "robust nu intervals",
                 "number of robust stable intervals of nu"),
        _f("robust_s_stable", ["interval", "bound"], _pad(rb.intervals, n_iv), "1",
           "robust stable s", "the same set in s (Eq. 17; NaN padded past n_robust_s)"),
        Variable("n_robust_s", (), np.int64(len(rb.intervals)), "1", "robust s intervals",
                 "number of robust stable intervals of s"),
        _f("boundary_nu", ["boundary"], [b.nu for b in r.boundaries], "1", "boundary nu",
           "end of the robust stable set: the exact stability boundary at its worst delta"),
        _f("boundary_s", ["boundary"], [b.s for b in r.boundaries], "1", "boundary s",
           "the same end in s (Eq. 17)"),
        _f("boundary_worst_delta", ["boundary", "perturbation"],
           _deltas([b.worst_delta for b in r.boundaries]), "1", "worst delta at the boundary",
           "the perturbation of the box that sets the end"),
        _flag("boundary_side", ["boundary"], [0 if b.side == "lower" else 1
                                              for b in r.boundaries], "boundary side",
              "lower or upper end of its nu interval", ((0, "lower"), (1, "upper"))),
        _flag("boundary_source", ["boundary"], [src[b.source] for b in r.boundaries],
              "boundary found by", "search stage that found the end", SEARCH_SOURCES),
        _f("boundary_stage_nu", ["boundary", "stage"], stage_nu, "1", "end at a stage",
           "the end as each search stage alone gives it (NaN where boundary_stage_found is "
           "false)"),
        _bool("boundary_stage_found", ["boundary", "stage"], np.isfinite(stage_nu),
              "stage found the end", "True where the stage saw this end",
              ("not_found", "found")),
    ]
    data += _best_vars(r.best) + _verification_vars(r.verification)
    q = r.requirement
    data += [_bool("requirement_satisfied", [], bool(q.satisfied), "requirement met",
                   "True where some candidate meets tune.require (then the recommendation "
                   "does)", ("not_met", "met")),
             Variable("requirement_n_satisfying", (), np.int64(q.n_satisfying), "1",
                      "candidates meeting the requirement",
                      "number of candidates meeting every requirement")]
    attrs = {**common_attrs("tune", r.name, r.config_yaml), "mode": r.mode,
             "objective": r.objective, "free_axes": ",".join(r.box.names),
             "search_grid": int(rb.grid), "search_evaluations": int(rb.n_evaluations),
             "search_grid_points": int(rb.n_grid), "search_audit_points": int(rb.n_audit),
             "search_audit_changed": int(rb.audit_changed), "search_rounds": int(rb.rounds),
             "requirement_message": q.message, "verification_note": r.verification_note}
    if r.nu_y is not None:
        attrs["nu_y"] = float(r.nu_y)
    if q.delay_margin is not None:
        attrs["requirement_delay_margin"] = float(q.delay_margin)
    if q.tracking is not None:
        attrs["requirement_tracking"] = float(q.tracking)
    return ResultData("tune", tuple(map(_labelled, coords)), tuple(map(_labelled, data)), attrs)


def _labelled(v: Variable) -> Variable:
    return replace(v, label=TUNE_LABELS[v.name]) if v.name in TUNE_LABELS else v


def _best_vars(b) -> list:
    """The recommendation as scalars (NaN where ``has_best`` is false)."""
    nan = float("nan")
    get = (lambda k: nan) if b is None else (lambda k: float(getattr(b, k)))  # noqa: E731
    delta = (lambda k: {}) if b is None else (lambda k: getattr(b, k))        # noqa: E731
    td = get("delay_margin")
    return [
        _bool("has_best", [], b is not None, "recommendation",
              "True where there is a recommendation (some candidate is robustly stable)",
              ("none", "recommended")),
        _f("best_nu", [], get("nu"), "1", "recommended nu",
           "the recommended nu (refined between the candidates when best_refined)"),
        _f("best_s", [], get("s"), "1", "recommended s", "s of the recommendation (Eq. 17)"),
        _f("best_delay_margin", [], td, "s", "recommended worst-case t_d",
           "worst-case delay margin at the recommendation (Eq. 22); see "
           "best_delay_margin_status"),
        _flag("best_delay_margin_status", [],
              _td_status(td, b is not None), "recommended t_d status",
              "as worst_delay_margin_status (not_robustly_stable: no recommendation)",
              DELAY_MARGIN_STATUS),
        _f("best_worst_delta", ["perturbation"], _deltas([delta("worst_delta")])[0], "1",
           "worst delta for t_d", "the perturbation of the worst-case t_d at the "
           "recommendation"),
        _f("best_tracking", [], get("tracking"), "1", "recommended worst-case tracking",
           "worst-case relative H2 tracking error at the recommendation"),
        _f("best_tracking_worst_delta", ["perturbation"],
           _deltas([delta("tracking_delta")])[0], "1", "worst delta for tracking",
           "the perturbation of the worst-case tracking at the recommendation"),
        _bool("best_refined", [], b is not None and bool(b.refined), "refined",
              "True where nu was refined between the candidates (golden-section search in "
              "log nu, 4 significant digits)", ("candidate", "refined")),
        _f("best_worst_abscissa", [], get("worst_abscissa"), "1/s", "worst spectral abscissa",
           "largest max Re lambda(A_cl_inf) over the box at the recommendation (the slowest "
           "decay rate)"),
        _f("best_abscissa_worst_delta", ["perturbation"],
           _deltas([delta("abscissa_delta")])[0], "1", "worst delta for the abscissa",
           "where the worst spectral abscissa is attained"),
        _f("best_boundary_ratio", [], get("boundary_ratio"), "1", "distance to the boundary",
           "min(nu / nu_end, nu_end / nu) over the ends of the robust set (1: on the "
           "boundary; inf where there is no boundary)"),
    ]


def _verification_vars(v) -> list:
    """The check in time as scalars (NaN where ``has_verification`` is false)."""
    nan = float("nan")
    get = (lambda k: nan) if v is None else (lambda k: float(getattr(v, k)))  # noqa: E731
    flag = (lambda k: False) if v is None else (lambda k: bool(getattr(v, k)))  # noqa: E731
    return [
        _bool("has_verification", [], v is not None, "check in time",
              "True where the recommendation was simulated (tune.check); else see the "
              "attribute verification_note", ("none", "simulated")),
        _f("verification_nu", [], get("nu"), "1", "check nu", "nu of the simulated run"),
        _f("verification_worst_delta", ["perturbation"],
           _deltas([{} if v is None else v.worst_delta])[0], "1", "check plant",
           "the worst-case perturbation the run was simulated on"),
        _f("verification_tau", [], get("tau"), "s", "check delay tau",
           "input delay of the run"),
        _f("verification_t_final", [], get("t_final"), "s", "check run length",
           "length of the run"),
        _f("verification_predicted_abscissa", [], get("predicted_abscissa"), "1/s",
           "predicted abscissa", "max Re lambda(A_cl_inf) (Eq. 18) on the run's plant: the "
           "Gamma -> inf prediction"),
        _bool("verification_predicted_stable", [], flag("predicted_stable"),
              "predicted stable", "max Re lambda < 0 and tau below the worst-case t_d",
              ("unstable", "stable")),
        _f("verification_growth_rate", [], get("growth_rate"), "1/s", "measured growth rate",
           "growth rate of the run at finite Gamma (Eqs. 1-7)"),
        _bool("verification_diverged", [], flag("diverged"), "diverged",
              "True where the run blew up", ("bounded", "diverged")),
        _bool("verification_measured_stable", [], flag("measured_stable"), "measured stable",
              "growth rate <= 0 and not diverged", ("unstable", "stable")),
        _bool("verification_agrees", [], v is not None and v.verdict == "agrees",
              "prediction agrees", "True where the prediction and the run agree",
              ("disagrees", "agrees")),
    ]


def _delta_dict(row) -> dict:
    return {n: float(x) for n, x in zip(PERTURBATION_NAMES, np.asarray(row, dtype=float))
            if not np.isnan(x)}


def tune_from_data(d: ResultData) -> TuneResult:
    """Rebuild a :class:`~ocmsweep.sweeps.tune.TuneResult` from :func:`tune_data`.

    The search record keeps its counts; ``robust.samples`` (every evaluated point) is not
    stored and comes back empty, and ``robust.ends`` are the finite ends that are ν
    boundaries (the stage values converted to ``s``, Eq. 17).

    Parameters
    ----------
    d : ResultData
        What :func:`tune_data` declared, as read from a file.

    Returns
    -------
    TuneResult

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.tune import run_tune
    >>> cfg = parse_config({"name": "t",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "tune": {"perturbations": {"delta_A": [0.0, 0.1], "delta_C": -0.05},
    ...              "nu": [0.1, 1.0, 2.0], "search": {"audit": 4}}})
    >>> r = run_tune(cfg, jobs=1)
    >>> back = tune_from_data(tune_data(r))
    >>> back.best == r.best, back.candidates == r.candidates, back.box.names
    (True, True, ('delta_A',))
    """
    a = d.attrs
    names = [str(n) for n in d["perturbation"]]
    if tuple(names) != PERTURBATION_NAMES:
        raise ValueError(f"perturbation axis {names} is not {list(PERTURBATION_NAMES)}")
    mode = str(a["mode"])
    if mode not in ("diagonal", "fixed_nu_y", "no_K_y"):
        raise ValueError(f"unknown mode {mode[:40]!r}")
    nu_y = float(a["nu_y"]) if mode == "fixed_nu_y" else None
    free = np.asarray(d["perturbation_free"], dtype=bool)
    lo, hi = np.asarray(d["perturbation_lower"]), np.asarray(d["perturbation_upper"])
    box = PerturbationBox(tuple(n for n, f in zip(names, free) if f),
                          np.array([x for x, f in zip(lo, free) if f], dtype=float),
                          np.array([x for x, f in zip(hi, free) if f], dtype=float),
                          {n: float(x) for n, x, f in zip(names, lo, free) if not f})
    src = dict(SEARCH_SOURCES)
    nu = np.asarray(d["nu"], dtype=float)
    cands = [CandidateResult(
        nu=float(nu[i]), s=float(d["s"][i]), robust_stable=bool(d["robust_stable"][i]),
        delay_margin=float(d["worst_delay_margin"][i]),
        delay_delta=_delta_dict(d["delay_worst_delta"][i]),
        delay_source=src[int(d["delay_source"][i])], tracking=float(d["worst_tracking"][i]),
        tracking_delta=_delta_dict(d["tracking_worst_delta"][i]),
        tracking_nominal=float(d["tracking_nominal"][i]),
        n_evaluations=int(d["n_evaluations"][i])) for i in range(nu.size)]
    stage = np.asarray(d["boundary_stage_nu"], dtype=float)
    boundaries = [TuneBoundary(
        nu=float(d["boundary_nu"][j]), s=float(d["boundary_s"][j]),
        side="lower" if int(d["boundary_side"][j]) == 0 else "upper",
        worst_delta=_delta_dict(d["boundary_worst_delta"][j]),
        source=src[int(d["boundary_source"][j])], nu_vertices=float(stage[j, 0]),
        nu_coarse_grid=float(stage[j, 1]), nu_grid=float(stage[j, 2]))
        for j in range(np.asarray(d["boundary_nu"]).size)]

    def unit(delta):
        v = np.array([delta[n] for n in box.names], dtype=float)
        return (v - box.lower) / (box.upper - box.lower)

    def s_of(x):
        return float(nu_to_s(x, mode=mode, nu_y=nu_y)) if np.isfinite(x) else float("nan")

    ends = sorted((RobustEnd(s=b.s, side="upper" if b.side == "lower" else "lower",
                             u=unit(b.worst_delta), delta=b.worst_delta, source=b.source,
                             vertex_value=s_of(b.nu_vertices),
                             coarse_value=s_of(b.nu_coarse_grid), grid_value=s_of(b.nu_grid))
                   for b in boundaries), key=lambda e: e.s)
    robust = RobustSet(intervals=np.asarray(d["robust_s_stable"])[:int(d["n_robust_s"])].copy(),
                       ends=ends, n_evaluations=int(a["search_evaluations"]),
                       n_grid=int(a["search_grid_points"]), n_audit=int(a["search_audit_points"]),
                       audit_changed=bool(int(a["search_audit_changed"])),
                       rounds=int(a["search_rounds"]), grid=int(a["search_grid"]))
    def scalars(prefix, names):
        return {k: float(d[f"{prefix}_{k}"]) for k in names}

    best = None
    if bool(d["has_best"]):
        best = TuneChoice(**scalars("best", ("nu", "s", "delay_margin", "tracking",
                                             "worst_abscissa", "boundary_ratio")),
                          worst_delta=_delta_dict(d["best_worst_delta"]),
                          tracking_delta=_delta_dict(d["best_tracking_worst_delta"]),
                          abscissa_delta=_delta_dict(d["best_abscissa_worst_delta"]),
                          refined=bool(d["best_refined"]))
    verification = None
    if bool(d["has_verification"]):
        verification = TuneVerification(
            **scalars("verification", ("nu", "tau", "predicted_abscissa", "growth_rate",
                                       "t_final")),
            **{k: bool(d[f"verification_{k}"]) for k in ("predicted_stable", "diverged",
                                                         "measured_stable")},
            worst_delta=_delta_dict(d["verification_worst_delta"]),
            verdict="agrees" if bool(d["verification_agrees"]) else "disagrees")
    req = TuneRequirement(delay_margin=_opt(a, "requirement_delay_margin"),
                          tracking=_opt(a, "requirement_tracking"),
                          satisfied=bool(d["requirement_satisfied"]),
                          n_satisfying=int(d["requirement_n_satisfying"]),
                          message=str(a["requirement_message"]))
    reported = np.asarray(d["perturbation_reported"], dtype=bool)
    return TuneResult(
        name=str(a["name"]), config_yaml=str(a["config_yaml"]), box=box, mode=mode, nu_y=nu_y,
        objective=str(a["objective"]), robust=robust,
        robust_nu=np.asarray(d["robust_nu_stable"])[:int(d["n_robust_nu"])].copy(),
        boundaries=boundaries, candidates=cands, best=best,
        pareto=[int(i) for i in d["pareto_index"]], requirement=req,
        verification=verification, verification_note=str(a.get("verification_note", "")),
        delta_keys=tuple(n for n, f in zip(names, reported) if f))


def _opt(attrs, key):
    return float(attrs[key]) if key in attrs else None
