"""``ocmsweep region``: stability maps of A_cl∞ over (nu_x, nu_y) and scenario axes."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..defaults import JOBS, OUT_DIR
from ..config.spec import EXTRA_AXES, PERTURBATION_AXES, Config, config_to_yaml, load_config, resolve_axes
from ..config.limits import check_config_size
from ..errors import ConfigError
from ..io.declarations import REGION_COLUMNS, REGION_SUMMARY, region_data
from ..io.jsonenc import number
from ..io.summary import summary_rows
from ..io.tables import TableData, declared_column, fmt_interval, scenario_columns
from ..io.hdf5 import check_targets, config_hash, ensure_out_dir, write_region
from ..sweeps.delta_boundary import check_delta_boundary
from ..sweeps.region import RegionResult, run_region, scenario_grid, validate_region
from ..sweeps.resumable import Interrupted, make_backend, run_resumable, write_then_summary

__all__ = ["RegionRun", "Interrupted", "region", "region_summary", "region_tables"]


@dataclass(frozen=True)
class RegionRun:
    """What :func:`region` computed and wrote.

    ``result`` is None when ``resume`` found the result file already complete; ``summary``
    (see :func:`region_summary`) is always set.
    """

    result: Optional[RegionResult]
    summary: dict
    h5_path: Path
    png_paths: list = field(default_factory=list)


def region(*, config, out_dir=OUT_DIR, jobs: int = JOBS, plot: bool = True,
           backend: str = "loky", scheduler: Optional[str] = None,
           chunk_size: Optional[int] = None, resume: bool = False,
           progress: Optional[Callable[[int, int], None]] = None,
           status: Optional[Callable[[str], None]] = None) -> RegionRun:
    """Compute a region sweep and write ``<out_dir>/<name>.h5`` and PNG plots.

    Parameters
    ----------
    config : str, Path or Config
        YAML path or an already validated :class:`~ocmsweep.config.Config`.
    out_dir : str or Path
        Output directory (created if missing).
    jobs : int
        Local worker processes (loky backend, >= 1).
    plot : bool
        Also write ``<name>_region.png`` (Figs. 6/9) and, where the sweep allows, the Fig. 7
        and LTR-trend curves.
    backend : {"loky", "dask"}
        Local processes, or a dask.distributed cluster at ``scheduler`` (``tcp://HOST:PORT``).
    scheduler : str, optional
        ``--scheduler``: address ``tcp://HOST:PORT`` of the dask scheduler (only with
        ``backend="dask"``).
    chunk_size : int, optional
        Scenarios per chunk; each finished chunk is saved for ``resume``.
    resume : bool
        Continue an interrupted run: reuse the saved chunks in ``<name>.h5.partial/``; when
        ``<name>.h5`` is already complete for this config nothing is recomputed or plotted.
    progress : callable, optional
        ``progress(done, total)`` callback (scenarios).
    status : callable, optional
        ``status(text)`` before writing and plotting ("writing x.h5").

    Returns
    -------
    RegionRun
        The result (``None`` when resumed from a complete file), the summary
        (:func:`region_summary`), the HDF5 path and the PNG paths written.

    Raises
    ------
    OcmSweepError
        For invalid input (:class:`~ocmsweep.errors.ConfigError` keyed by the config path
        or option, e.g. ``plot.max_nu_vs_norm`` when the sweep has no single perturbation
        axis); nothing is written then.  :class:`Interrupted` on Ctrl-C.

    Examples
    --------
    The two-state system of Eq. (29) with the Fig. 5 perturbation (``configs/two_state.yaml``,
    paper: neutral stability at nu = 1.175):

    >>> import tempfile
    >>> run = region(config="configs/two_state.yaml", out_dir=tempfile.mkdtemp(), jobs=1,
    ...              plot=False)
    >>> run.h5_path.name, run.png_paths
    ('two_state.h5', [])
    >>> round(run.summary["scenarios"][0]["nu_critical"][0], 5)
    1.17674
    """
    cfg = config if isinstance(config, Config) else load_config(config)
    check_config_size(cfg, "region")             # sizes bounded before any allocation
    be = make_backend(backend, jobs, scheduler, chunk_size)
    want_norm_curve = _curve_wanted(cfg, "max_nu_vs_norm", PERTURBATION_AXES,
                                    "a single perturbation axis (delta_A..delta_D)")
    want_ltr = _curve_wanted(cfg, "ltr_trend", ("rho",), "a single rho axis")
    validate_region(cfg)
    want_db = bool(check_delta_boundary(cfg))    # delta_boundary: two delta axes
    n = len(scenario_grid(resolve_axes(cfg)[0]))
    h5 = Path(out_dir) / f"{cfg.name}.h5"
    plots = ([f"{cfg.name}_region.png"]
             + [f"{cfg.name}_max_nu_vs_norm.png"] * want_norm_curve
             + [f"{cfg.name}_ltr_trend.png"] * want_ltr
             + [f"{cfg.name}_delta_boundary.png"] * want_db) if plot else []
    check_targets([h5] + [h5.parent / p for p in plots], partial_dirs=[Path(f"{h5}.partial")])
    out = ensure_out_dir(out_dir)              # only once the config is known to be valid
    text = config_to_yaml(cfg)                 # serialised once: hashed and stored as is
    boundary: list = []                        # the delta_boundary curves, once computed
    result, summary = run_resumable(
        h5=h5, digest=config_hash(text), n_items=n, backend=be,
        chunk_size=chunk_size, resume=resume, command="region",
        compute=lambda done, save, size: run_region(cfg, backend=be, chunk_size=size,
                                                    completed=done, on_chunk=save,
                                                    progress=progress, config_yaml=text),
        finish=lambda r: _tell(status, f"writing {h5}")
        or _write(r, h5, cfg, boundary))
    if result is None:
        return RegionRun(result=None, summary=summary, h5_path=h5)
    pngs = []
    if plot:
        _tell(status, "plotting")
        from ..plots.common import save_figure
        from ..plots.region import ltr_trend_figure, max_nu_vs_norm_figure, region_figures
        for k, fig in enumerate(region_figures(result)):     # 12 panels a page
            suffix = "" if k == 0 else f"_page{k + 1}"
            pngs.append(save_figure(fig, out / f"{cfg.name}_region{suffix}.png"))
        if want_norm_curve:
            pngs.append(save_figure(max_nu_vs_norm_figure(result),
                                    out / f"{cfg.name}_max_nu_vs_norm.png"))
        if want_ltr:
            pngs.append(save_figure(ltr_trend_figure(result), out / f"{cfg.name}_ltr_trend.png"))
        if boundary:
            from ..plots.delta_boundary import delta_boundary_figure
            pngs.append(save_figure(delta_boundary_figure(boundary[0], name=cfg.name),
                                    out / f"{cfg.name}_delta_boundary.png"))
    return RegionRun(result=result, summary=summary, h5_path=h5, png_paths=pngs)


def _write(result, h5, cfg, boundary) -> dict:
    """Write the region file (with the ``delta_boundary`` curves when configured)."""
    summary = region_summary(result)
    if cfg.delta_boundary is None:
        return write_then_summary(write_region, result, h5, summary)
    from ..io.delta_boundary import delta_boundary_json, write_delta_boundary
    from ..sweeps.delta_boundary import run_delta_boundary
    db = run_delta_boundary(cfg, result)
    boundary.append(db)
    summary["delta_boundary"] = delta_boundary_json(db)
    write_region(result, h5, summary=summary, extra=lambda f: write_delta_boundary(f, db))
    return summary


def region_summary(result: RegionResult) -> dict:
    """JSON-ready summary (encoding: :mod:`ocmsweep.io.jsonenc`, schema: docs/json/region.schema.json).

    ``sigma`` (common to the sweep) is at the top level; in intervals an upper bound ``null``
    is +inf and a lower bound is a number (0 stays 0); a ``params`` value ``null`` is the axis
    value ``none`` (no LTR); ``model_difference_norm`` ``null`` is +inf.

    Parameters
    ----------
    result : RegionResult
        A region sweep (:func:`ocmsweep.sweeps.region.run_region`).

    Returns
    -------
    dict
        ``name``, ``sigma``, ``axes`` (extra axis names) and per scenario (C order):
        ``params``, ``s_stable`` (stable intervals of ``s``), ``nu_diagonal_stable``,
        ``nu_critical``, ``baseline_stable``, ``observer_gain_norm`` and
        ``model_difference_norm`` (Eq. 30).

    Examples
    --------
    >>> from ocmsweep.config.spec import load_config
    >>> from ocmsweep.sweeps.region import run_region
    >>> summary = region_summary(run_region(load_config("configs/two_state.yaml"), jobs=1))
    >>> sc = summary["scenarios"][0]
    >>> summary["axes"], sc["params"], sc["baseline_stable"]
    ([], {}, False)
    >>> [[round(lo, 4), hi] for lo, hi in sc["s_stable"]]      # s > 2 / 1.17674
    [[1.6996, None]]
    """
    extra = [a.name for a in result.extra_axes]
    scenarios = summary_rows(region_data(result), extra, REGION_SUMMARY, params=extra)
    return {"name": result.name, "sigma": number(result.sigma), "axes": extra,
            "scenarios": scenarios}


def region_tables(s: dict) -> list:
    """The region summary as one table (one row per scenario).

    Columns: one per extra sweep axis (see :func:`ocmsweep.io.tables.scenario_columns`),
    then the declared columns :data:`~ocmsweep.io.declarations.REGION_COLUMNS`: whether the
    baseline LQG closed loop is stable, the exact stable ν intervals on the diagonal
    ν_x = ν_y (joined with ∪), the critical ν (where A_cl∞ of Eq. (18) changes stability),
    the max stable ν and its status (``unbounded``: the largest swept ν; ``none``: 0, no
    stable ν; see :mod:`ocmsweep.io.declarations`), the observer gain
    norm ‖L‖₂ and the model-difference norm ‖G_p − G_c‖_σ2 (Eq. 30; Fig. 7's x axis).

    Parameters
    ----------
    s : dict
        The summary of :func:`region_summary`.

    Returns
    -------
    list of TableData
        One table, titled ``"NAME: stable set of A_cl∞ (σ = ...)"``.

    Examples
    --------
    The scalar system of Eqs. (19)-(21): A_cl∞ is stable for every ν, and ‖L‖₂ is the
    Kalman gain l = 1 + √2 = 2.4142 the paper prints:

    >>> from ocmsweep.config.spec import load_config
    >>> from ocmsweep.sweeps.region import run_region
    >>> s = region_summary(run_region(load_config("configs/scalar.yaml"), jobs=1))
    >>> table, = region_tables(s)
    >>> table.title
    'scalar: stable set of A_cl∞ (σ = 2)'
    >>> [c.csv for c in table.columns]                  # doctest: +NORMALIZE_WHITESPACE
    ['baseline_stable', 'nu_diagonal_stable', 'nu_critical', 'max_stable_nu',
     'max_stable_nu_status', 'observer_gain_norm', 'model_difference_norm']
    >>> [c.fmt(v) for c, v in zip(table.columns, table.rows[0])]
    ['stable', '(0, ∞)', '—', '1000', 'unbounded', '2.414', '0']
    """
    scols, scells = scenario_columns([sc["params"] for sc in s["scenarios"]])
    ivs = lambda v: " ∪ ".join(fmt_interval(iv) for iv in v) or "none"  # noqa: E731
    fmts = {"baseline_stable": lambda v: "stable" if v else "unstable",
            "nu_diagonal_stable": ivs,
            "nu_critical": lambda v: ", ".join(f"{x:.6g}" for x in v) or "—",
            "max_stable_nu": lambda v: f"{v:.6g}", "max_stable_nu_status": str,
            "observer_gain_norm": lambda v: f"{v:.4g}",
            "model_difference_norm": lambda v: "∞" if v is None else f"{v:.4g}"}
    cols = scols + [declared_column(n, fmts[n]) for n in REGION_COLUMNS]
    rows = [cells + [sc[n] for n in REGION_COLUMNS]
            for cells, sc in zip(scells, s["scenarios"])]
    return [TableData(f"{s['name']}: stable set of A_cl∞ (σ = {s['sigma']:.4g})", cols, rows)]


def _curve_wanted(cfg: Config, key: str, axes: tuple, what: str) -> bool:
    """Whether to draw a curve over one sweep axis; explicit requests are validated."""
    given = [name for name in EXTRA_AXES if getattr(cfg.sweep, name) is not None]
    sizes = {a.name: a.values.size for a in resolve_axes(cfg)[0]}
    fits = len(given) == 1 and given[0] in axes
    asked = getattr(cfg.plot, key)
    if asked is None:
        return fits and sizes[given[0]] >= 2
    if not asked:
        return False
    if not fits:
        raise ConfigError(f"needs {what} as the only extra sweep axis", key=f"plot.{key}")
    if sizes[given[0]] < 2:
        raise ConfigError(f"sweep.{given[0]} has one value; a curve needs at least 2",
                          key=f"plot.{key}")
    return True


def _tell(status, text):
    if status is not None:
        status(text)
