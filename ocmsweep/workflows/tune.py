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
from ..io.jsonenc import intervals, optional, upper
from ..io.tune import write_tune
from ..sweeps.engine import Backend
from ..sweeps.tune import TuneResult, build_tune_task, run_tune

__all__ = ["TuneRun", "tune", "tune_summary", "certification_text"]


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

    The keys ``name``, ``robust_nu_stable``, ``boundaries``, ``best``,
    ``pareto``, ``verification``, ``objective``, ``mode``, ``nu_y``,
    ``requirement`` and ``certification``.  ``null`` is +∞ for upper ends, delay margins
    (stable for every delay) and tracking (unstable).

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
    r = result
    keys = r.delta_keys

    def dl(d):
        return {k: float(d[k]) for k in keys}

    best = None
    if r.best is not None:
        b = r.best
        best = {"nu": float(b.nu), "delay_margin": upper(b.delay_margin),
                "worst_delta": dl(b.worst_delta), "tracking": upper(b.tracking),
                "tracking_worst_delta": dl(b.tracking_delta), "refined": b.refined,
                "worst_abscissa": optional(b.worst_abscissa),
                "abscissa_worst_delta": dl(b.abscissa_delta) if b.abscissa_delta else None,
                "boundary_ratio": upper(b.boundary_ratio)}
    ver = None
    if r.verification is not None:
        v = r.verification
        ver = {"nu": float(v.nu), "worst_delta": dl(v.worst_delta),
               "growth_rate": optional(v.growth_rate), "diverged": v.diverged,
               "tau": float(v.tau), "predicted_abscissa": optional(v.predicted_abscissa),
               "predicted_stable": v.predicted_stable, "measured_stable": v.measured_stable,
               "verdict": v.verdict, "t_final": float(v.t_final)}
    q = r.requirement
    return {
        "name": r.name,
        "robust_nu_stable": intervals(r.robust_nu),
        "boundaries": [{"nu": float(x.nu), "worst_delta": dl(x.worst_delta), "side": x.side,
                        "s": float(x.s), "source": x.source,
                        "nu_vertices": optional(x.nu_vertices),
                        "nu_coarse_grid": optional(x.nu_coarse_grid),
                        "nu_grid": optional(x.nu_grid)} for x in r.boundaries],
        "best": best,
        "pareto": _pareto_points(r),
        "verification": ver,
        "verification_note": r.verification_note or None,
        "objective": r.objective, "mode": r.mode, "nu_y": optional(r.nu_y),
        "requirement": {"delay_margin": optional(q.delay_margin),
                        "tracking": optional(q.tracking), "satisfied": q.satisfied,
                        "n_satisfying": q.n_satisfying, "message": q.message},
        "certification": certification_text(r),
    }


def _pareto_points(r: TuneResult) -> list:
    """The Pareto front with the recommendation on it (``recommended: true``), ascending ν."""
    pts = [(float(r.candidates[i].nu), r.candidates[i].delay_margin, r.candidates[i].tracking)
           for i in r.pareto]
    b = r.best
    if b is not None and np.isfinite(b.tracking) and not any(p[0] == b.nu for p in pts):
        pts.append((float(b.nu), b.delay_margin, b.tracking))
    pts.sort()
    return [{"nu": nu, "delay_margin": upper(td), "tracking": upper(tr),
             "recommended": b is not None and nu == float(b.nu)} for nu, td, tr in pts]


def certification_text(result: TuneResult) -> dict:
    """How the robust set was found, what is exact and what is sampled (docs/tune.md).

    Parameters
    ----------
    result : TuneResult

    Returns
    -------
    dict
        ``method``, ``evaluations``, ``certified``, ``sampled``, ``denser_grid`` (one
        sentence each) and ``audit_changed``.

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.tune import run_tune
    >>> cfg = parse_config({"name": "t",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "tune": {"perturbations": {"delta_A": [0.0, 0.1], "delta_C": -0.05},
    ...              "nu": [1.0], "search": {"audit": 4}}})
    >>> certification_text(run_tune(cfg, jobs=1))["denser_grid"]      # doctest: +ELLIPSIS
    'the vertices, the coarse grid and the full grid all give the same ends (set at a vertex)...'
    """
    rb = result.robust
    k = result.box.k
    method = (f"{2 ** k} vertices and a {rb.grid}-point-per-axis grid over {k} free "
              f"axes ({rb.n_grid} points), L-BFGS-B refinement of each end with the exact "
              f"boundary as objective ({rb.rounds} round(s)), then {rb.n_audit} scrambled-"
              f"Halton audit points")
    certified = ("each finite end is the exact stability boundary of A_cl_inf (Eq. 18) at "
                 "its worst delta, a point of the box: the robust set cannot extend past it")
    sampled = ("that no delta of the box destabilises a nu inside the set is checked at the "
               f"{rb.n_evaluations} evaluated deltas (exact stable sets), not proven for "
               "every delta; the worst-case t_d and tracking at each candidate are the "
               "worst found by the same kind of search (attained values)")
    notes = []
    same = True
    for b in result.boundaries:
        vals = [b.nu_vertices, b.nu_coarse_grid, b.nu_grid]
        if all(np.isfinite(v) and abs(v - b.nu) <= 1e-12 * b.nu for v in vals):
            continue
        same = False
        moved = b.nu_grid - b.nu if np.isfinite(b.nu_grid) else float("nan")
        coarse = (b.nu_grid - b.nu_coarse_grid
                  if np.isfinite(b.nu_grid) and np.isfinite(b.nu_coarse_grid) else float("nan"))
        notes.append(f"{b.side} end nu = {b.nu:.6g} ({b.source}): the coarse grid gave "
                     f"{b.nu_coarse_grid:.6g}, the full grid {b.nu_grid:.6g} (grid "
                     f"doubling moved it by {coarse:.3g}, refinement by {-moved:.3g})")
    if not result.boundaries:
        dense = "the robust set has no finite end set by a perturbation"
    elif same:
        dense = ("the vertices, the coarse grid and the full grid all give the same ends (set "
                 "at a vertex): a denser grid is not expected to change them; it could only "
                 "find a worse interior delta the refinement missed")
    else:
        dense = ("; ".join(notes) + ": a denser grid could move an end further only by as "
                 "much as grid doubling did")
    return {"method": method, "evaluations": rb.n_evaluations, "certified": certified,
            "sampled": sampled, "denser_grid": dense, "audit_changed": rb.audit_changed}


def _tell(status, text):
    if status is not None:
        status(text)
