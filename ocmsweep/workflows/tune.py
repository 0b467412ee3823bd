"""``ocmsweep tune``: choose ν with worst-case guarantees over a box of perturbations."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..defaults import JOBS, OUT_DIR
from ..config.spec import Config, load_config
from ..config.tune import check_tune_size
from ..io.hdf5 import check_targets, ensure_out_dir
from ..io.declarations_tune import TUNE_COLUMNS, tune_data
from ..io.jsonenc import intervals, number, optional, upper
from ..io.tune import write_tune
from ..io.variables import ResultData
from ..sweeps.engine import Backend
from ..sweeps.tune import TuneResult, build_tune_task, run_tune

__all__ = ["TuneRun", "tune", "tune_summary", "summary_from_data", "tune_tables"]


@dataclass(frozen=True)
class TuneRun:
    """What :func:`tune` computed and wrote."""

    result: TuneResult
    summary: dict
    h5_path: Optional[Path]
    png_paths: list = field(default_factory=list)


def tune(*, config, out_dir=OUT_DIR, jobs: int = JOBS, plot: bool = True, write: bool = True,
         progress: Optional[Callable[[int, int], None]] = None,
         status: Optional[Callable[[str], None]] = None) -> TuneRun:
    """Robust stable set of ν, worst-case t_d and tracking over the box, the recommendation.

    Sizes are bounded first (:func:`ocmsweep.config.tune.check_tune_size`), the config is
    resolved and the design checked before the output folder is created; the computation
    is :func:`ocmsweep.sweeps.tune.run_tune`.  Writes ``<name>_tune.h5`` and
    ``<name>_tune.png`` (with ``write`` / ``plot``).

    Parameters
    ----------
    config : str, Path or Config
        YAML path or a validated config with a ``tune`` section.
    out_dir : str or Path
        Output directory (created if missing, only with ``write``).
    jobs : int
        Local worker processes for the candidates (>= 1).
    plot, write : bool
        Write the figure / the HDF5 file.
    progress : callable, optional
        ``progress(done, total)`` in candidates.
    status : callable, optional
        ``status(text)`` at each stage.

    Returns
    -------
    TuneRun

    Raises
    ------
    ConfigError
        ``tune`` when the section is missing; any bad value, keyed by its config path;
        a search larger than ``resources.max_model_evaluations``.

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "t",             # Eq. (29), delta_A in [0, 0.1]
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "tune": {"perturbations": {"delta_A": [0.0, 0.1], "delta_C": -0.05},
    ...              "nu": [0.1, 1.0, 2.0], "require": {"delay_margin": 0.05},
    ...              "search": {"audit": 4}}})
    >>> run = tune(config=cfg, jobs=1, write=False, plot=False)
    >>> round(run.summary["robust_nu_stable"][0][1], 10), round(run.summary["best"]["nu"], 3)
    (1.3339998038, 1.067)
    >>> round(run.summary["best"]["boundary_ratio"], 3)      # 1 / tune.boundary_factor
    0.8
    >>> run.summary["requirement"]["satisfied"]
    True
    """
    base = None
    if not isinstance(config, Config):
        base = Path(config).resolve().parent
        cfg = load_config(config)
    else:
        cfg = config
    if cfg.tune is None:
        from ..errors import ConfigError
        raise ConfigError("the config has no 'tune' section (perturbation box, candidates)",
                          key="tune")
    check_tune_size(cfg.tune, cfg.resources)           # sizes bounded before any allocation
    build_tune_task(cfg)                             # resolve and design: fail fast
    h5 = Path(out_dir) / f"{cfg.name}_tune.h5"
    png = h5.with_suffix(".png")
    if write:
        check_targets([h5] + ([png] if plot else []))
    if jobs < 1:
        from ..errors import ConfigError
        raise ConfigError(f"must be >= 1, got {jobs}", key="--jobs")
    result = run_tune(cfg, backend=Backend("loky", jobs=jobs), progress=progress,
                      status=status, base_dir=base)
    summary = tune_summary(result)
    if not write:
        return TuneRun(result=result, summary=summary, h5_path=None)
    out = ensure_out_dir(out_dir)
    _tell(status, f"writing {h5}")
    write_tune(result, h5, summary=summary)
    pngs = []
    if plot:
        _tell(status, "plotting")
        from ..plots.common import save_figure
        from ..plots.tune import tune_figure
        pngs.append(save_figure(tune_figure(result), out / png.name))
    return TuneRun(result=result, summary=summary, h5_path=h5, png_paths=pngs)


def tune_summary(result: TuneResult) -> dict:
    """JSON-ready (encoding :mod:`ocmsweep.io.jsonenc`, schema docs/json/tune.schema.json).

    Read from the declared variables (:func:`ocmsweep.io.declarations_tune.tune_data`), the
    same the HDF5 file and ``to_xarray()`` hold.  The keys ``name``, ``robust_nu_stable``,
    ``boundaries``, ``best``, ``pareto``, ``verification``, ``objective``, ``mode``,
    ``nu_y``, ``requirement`` and ``certification``.  ``null`` is +∞ for upper ends, delay
    margins (stable for every delay) and tracking (unstable).

    Parameters
    ----------
    result : TuneResult

    Returns
    -------
    dict

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.tune import run_tune
    >>> cfg = parse_config({"name": "t",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "tune": {"perturbations": {"delta_A": [0.0, 0.1], "delta_C": -0.05},
    ...              "nu": [0.1, 1.0, 2.0], "search": {"audit": 4}}})
    >>> s = tune_summary(run_tune(cfg, jobs=1))
    >>> s["boundaries"][0]["worst_delta"]
    {'delta_A': 0.1, 'delta_C': -0.05}
    >>> [(round(p["nu"], 3), p["recommended"]) for p in s["pareto"]], s["verification"]
    ([(0.1, False), (1.0, False), (1.067, True)], None)
    """
    return summary_from_data(tune_data(result))


def summary_from_data(d: ResultData) -> dict:
    """The summary of :func:`tune_summary` from the declared variables of a tune run.

    Parameters
    ----------
    d : ResultData
        :func:`ocmsweep.io.declarations_tune.tune_data` of the run (or read from its file).

    Returns
    -------
    dict
    """
    a = d.attrs
    names = [str(n) for n in d["perturbation"]]
    keys = [n for n, f in zip(names, d["perturbation_reported"]) if f]

    def dl(row):
        return {k: float(row[names.index(k)]) for k in keys}

    best = None
    if bool(d["has_best"]):
        ad = np.asarray(d["best_abscissa_worst_delta"])
        best = {"nu": number(d["best_nu"]), "delay_margin": upper(d["best_delay_margin"]),
                "worst_delta": dl(d["best_worst_delta"]),
                "tracking": upper(d["best_tracking"]),
                "tracking_worst_delta": dl(d["best_tracking_worst_delta"]),
                "refined": bool(d["best_refined"]),
                "worst_abscissa": optional(d["best_worst_abscissa"]),
                "abscissa_worst_delta": None if np.all(np.isnan(ad)) else dl(ad),
                "boundary_ratio": upper(d["best_boundary_ratio"])}
    ver = None
    if bool(d["has_verification"]):
        ver = {"nu": number(d["verification_nu"]),
               "worst_delta": dl(d["verification_worst_delta"]),
               "growth_rate": optional(d["verification_growth_rate"]),
               "diverged": bool(d["verification_diverged"]),
               "tau": number(d["verification_tau"]),
               "predicted_abscissa": optional(d["verification_predicted_abscissa"]),
               "predicted_stable": bool(d["verification_predicted_stable"]),
               "measured_stable": bool(d["verification_measured_stable"]),
               "verdict": "agrees" if bool(d["verification_agrees"]) else "disagrees",
               "t_final": number(d["verification_t_final"])}
    sides = dict(d.variable("boundary_side").flags)
    sources = dict(d.variable("boundary_source").flags)
    stage = np.asarray(d["boundary_stage_nu"])
    boundaries = [{"nu": number(d["boundary_nu"][j]), "worst_delta": dl(d["boundary_worst_delta"][j]),
                   "side": sides[int(d["boundary_side"][j])], "s": number(d["boundary_s"][j]),
                   "source": sources[int(d["boundary_source"][j])],
                   "nu_vertices": optional(stage[j, 0]), "nu_coarse_grid": optional(stage[j, 1]),
                   "nu_grid": optional(stage[j, 2])}
                  for j in range(np.asarray(d["boundary_nu"]).size)]
    return {
        "name": str(a["name"]),
        "robust_nu_stable": intervals(np.asarray(d["robust_nu_stable"])[:int(d["n_robust_nu"])]),
        "boundaries": boundaries,
        "best": best,
        "pareto": _pareto_points(d),
        "verification": ver,
        "verification_note": str(a.get("verification_note", "")) or None,
        "objective": str(a["objective"]), "mode": str(a["mode"]),
        "nu_y": optional(a.get("nu_y")),
        "requirement": {"delay_margin": optional(a.get("requirement_delay_margin")),
                        "tracking": optional(a.get("requirement_tracking")),
                        "satisfied": bool(d["requirement_satisfied"]),
                        "n_satisfying": number(d["requirement_n_satisfying"]),
                        "message": str(a["requirement_message"])},
        "certification": _certification(d, boundaries),
    }


def _pareto_points(d: ResultData) -> list:
    """The Pareto front with the recommendation on it (``recommended: true``), ascending ν."""
    nu, td, tr = (np.asarray(d[k]) for k in ("nu", "worst_delay_margin", "worst_tracking"))
    pts = [(float(nu[i]), float(td[i]), float(tr[i])) for i in np.asarray(d["pareto_index"])]
    has = bool(d["has_best"])
    b_nu = float(d["best_nu"])
    if has and np.isfinite(float(d["best_tracking"])) and not any(p[0] == b_nu for p in pts):
        pts.append((b_nu, float(d["best_delay_margin"]), float(d["best_tracking"])))
    pts.sort()
    return [{"nu": p_nu, "delay_margin": upper(p_td), "tracking": upper(p_tr),
             "recommended": has and p_nu == b_nu} for p_nu, p_td, p_tr in pts]


def tune_tables(result: TuneResult, *, limit: Optional[int] = None):
    """The tune run as tables: the robust set, the candidates, the recommendation.

    The candidate table's columns are the declared variables
    :data:`~ocmsweep.io.declarations_tune.TUNE_COLUMNS` (header: their table label, CSV
    name: the variable name, cells: the values the file holds); the robust set and the
    recommendation are read from the summary (itself read from the declaration).

    Parameters
    ----------
    result : TuneResult
    limit : int, optional
        Show about ``limit`` evenly spaced candidates (default: all).

    Returns
    -------
    tables : list of TableData
    notes : list of str
        The requirement, the certification and the verification in sentences.

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "t",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "tune": {"perturbations": {"delta_A": [0.0, 0.1], "delta_C": -0.05},
    ...              "nu": [0.1, 1.0, 2.0], "search": {"audit": 4}}})
    >>> run = tune(config=cfg, jobs=1, write=False, plot=False)
    >>> tables, notes = tune_tables(run.result)
    >>> [t.title for t in tables]                   # doctest: +NORMALIZE_WHITESPACE
    ['t: robust stable set of nu (every plant of the box)',
     't: worst cases over the box per candidate nu', 't: recommendation']
    >>> [c.csv for c in tables[1].columns]          # doctest: +NORMALIZE_WHITESPACE
    ['nu', 'robust_stable', 'worst_delay_margin', 'worst_tracking', 'tracking_nominal',
     'pareto']
    >>> tables[1].rows[2][:3]                      # nu = 2 > 1.334: not robustly stable
    [2.0, False, 0.0]
    """
    from ..io.tables import Column, TableData, num_text

    d = tune_data(result)
    s = summary_from_data(d)
    keys = sorted({k for b in s["boundaries"] for k in b["worst_delta"]})
    iv = TableData(f"{s['name']}: robust stable set of nu (every plant of the box)",
                   [Column("ν end", "nu", lambda v: num_text(v, ".8g")),
                    Column("side", "side", str), Column("found at", "source", str),
                    Column("grid only", "nu_grid", lambda v: num_text(v, ".8g"))]
                   + [Column(f"worst {k}", f"worst_{k}") for k in keys],
                   [[b["nu"], b["side"], b["source"], b["nu_grid"]]
                    + [b["worst_delta"].get(k) for k in keys] for b in s["boundaries"]])
    fmts = {"nu": lambda v: num_text(v, ".4g")}
    cols = [d.variable(n) for n in TUNE_COLUMNS]
    n = np.asarray(d["nu"]).size
    shown = range(n) if limit is None or n <= limit else range(0, n, -(-n // limit))
    cand = TableData(f"{s['name']}: worst cases over the box per candidate nu",
                     [Column(v.label, v.name, fmts.get(v.name, num_text)) for v in cols],
                     [[np.asarray(v.values)[i].item() for v in cols] for i in shown])
    tables = [iv, cand]
    b = s["best"]
    if b is not None:
        wd = ", ".join(f"{k}={v:g}" for k, v in b["worst_delta"].items())
        tables.append(TableData(
            f"{s['name']}: recommendation",
            [Column("ν", "nu", lambda v: num_text(v, ".6g")),
             Column("worst t_d [s]", "delay_margin", lambda v: "∞" if v is None else num_text(v)),
             Column("worst δ (t_d)", "worst_delta", str),
             Column("worst tracking", "tracking", lambda v: "∞" if v is None else num_text(v)),
             Column("worst max Re λ [1/s]", "worst_abscissa"),
             Column("ν / nearest end", "boundary_ratio")],
            [[b["nu"], b["delay_margin"], wd, b["tracking"], b["worst_abscissa"],
              b["boundary_ratio"]]]))
    notes = [f"requirement: {s['requirement']['message']}"]
    c = s["certification"]
    notes.append(f"search: {c['method']}; {c['evaluations']} exact stable sets")
    notes.append(f"certified: {c['certified']}")
    notes.append(f"sampled: {c['sampled']}")
    notes.append(f"denser grid: {c['denser_grid']}")
    v = s["verification"]
    if v is not None:
        notes.append(f"check in time (finite Γ, ν = {v['nu']:.6g}, worst-case plant, "
                     f"τ = {v['tau']:g} s, {v['t_final']:g} s): growth rate "
                     f"{num_text(v['growth_rate'])} 1/s, predicted "
                     f"{'stable' if v['predicted_stable'] else 'unstable'} (max Re λ = "
                     f"{num_text(v['predicted_abscissa'])} 1/s), measured "
                     f"{'stable' if v['measured_stable'] else 'unstable'}: {v['verdict']}")
    elif s.get("verification_note"):
        notes.append(f"check in time: none ({s['verification_note']})")
    return tables, notes


def _certification(d: ResultData, boundaries: list) -> dict:
    a = d.attrs
    k = int(np.sum(np.asarray(d["perturbation_free"], dtype=bool)))
    n_eval = int(a["search_evaluations"])
    method = (f"{2 ** k} vertices and a {int(a['search_grid'])}-point-per-axis grid over {k} "
              f"free axes ({int(a['search_grid_points'])} points), L-BFGS-B refinement of each "
              f"end with the exact boundary as objective ({int(a['search_rounds'])} round(s)), "
              f"then {int(a['search_audit_points'])} scrambled-Halton audit points")
    certified = ("each finite end is the exact stability boundary of A_cl_inf (Eq. 18) at "
                 "its worst delta, a point of the box: the robust set cannot extend past it")
    sampled = ("that no delta of the box destabilises a nu inside the set is checked at the "
               f"{n_eval} evaluated deltas (exact stable sets), not proven for "
               "every delta; the worst-case t_d and tracking at each candidate are the "
               "worst found by the same kind of search (attained values)")
    notes = []
    same = True
    nan = float("nan")
    for b in boundaries:
        nu_b = b["nu"]
        vals = [nan if b[x] is None else b[x] for x in ("nu_vertices", "nu_coarse_grid",
                                                        "nu_grid")]
        if all(np.isfinite(v) and abs(v - nu_b) <= 1e-12 * nu_b for v in vals):
            continue
        same = False
        _, coarse_nu, grid_nu = vals
        moved = grid_nu - nu_b if np.isfinite(grid_nu) else nan
        coarse = (grid_nu - coarse_nu
                  if np.isfinite(grid_nu) and np.isfinite(coarse_nu) else nan)
        notes.append(f"{b['side']} end nu = {nu_b:.6g} ({b['source']}): the coarse grid gave "
                     f"{coarse_nu:.6g}, the full grid {grid_nu:.6g} (grid "
                     f"doubling moved it by {coarse:.3g}, refinement by {-moved:.3g})")
    if not boundaries:
        dense = "the robust set has no finite end set by a perturbation"
    elif same:
        dense = ("the vertices, the coarse grid and the full grid all give the same ends (set "
                 "at a vertex): a denser grid is not expected to change them; it could only "
                 "find a worse interior delta the refinement missed")
    else:
        dense = ("; ".join(notes) + ": a denser grid could move an end further only by as "
                 "much as grid doubling did")
    return {"method": method, "evaluations": n_eval, "certified": certified,
            "sampled": sampled, "denser_grid": dense,
            "audit_changed": bool(int(a["search_audit_changed"]))}


def _tell(status, text):
    if status is not None:
        status(text)
