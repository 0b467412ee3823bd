"""``ocmsweep region CONFIG.yaml``: parse arguments, call :func:`ocmsweep.workflows.region`."""

from __future__ import annotations

from . import app
from ._common import (JOBS, OUT, BackendName, BackendOpt, ChunkSizeOpt, ConfigArg, FormatOpt,
                      JobsOpt, JsonOpt, NoPlotOpt, OutOpt, OutputFormat, ProgressOpt, ResumeOpt,
                      SchedulerOpt, fmt_interval, user_errors)

__all__ = ["region_cli", "region_tables"]


@app.command("region", short_help="Where A_cl∞ (Eq. 18) is stable over (ν_x, ν_y) and scenario axes.")
def region_cli(config: ConfigArg, out: OutOpt = OUT, jobs: JobsOpt = JOBS,
               json_out: JsonOpt = False, fmt: FormatOpt = None,
               no_plot: NoPlotOpt = False, progress: ProgressOpt = True,
               backend: BackendOpt = BackendName.loky, scheduler: SchedulerOpt = None,
               chunk_size: ChunkSizeOpt = None, resume: ResumeOpt = False) -> None:
    """Map where OCM's asymptotic closed loop A_cl∞ (Eq. 18) is stable.

    Writes NAME.h5 and the region figures (Figs. 6, 7, 9); prints per scenario the exact
    stable ν interval on the diagonal ν_x = ν_y, the critical ν and ‖L‖₂.
    \f
    Calls :func:`ocmsweep.workflows.region.region` and prints :func:`region_tables` of its
    summary (or the summary itself with ``--format json``).  The files: ``NAME.h5`` (the
    stability mask over (ν_x, ν_y) and the scenario axes) and, unless ``--no-plot``,
    ``NAME_region.png`` (more pages ``NAME_region_pageK.png`` beyond 12 scenarios),
    ``NAME_max_nu_vs_norm.png`` (one perturbation axis, Fig. 7) and ``NAME_ltr_trend.png``
    (one ``rho`` axis).

    Examples
    --------
    In a shell::

        $ ocmsweep region configs/two_state.yaml --out results
        $ ocmsweep region configs/two_state_ltr.yaml --format csv --no-plot

    The two-state system of Eq. (29) with the Fig. 6(b) perturbation: the exact boundary
    on the diagonal is ν = 1.1767434 (the paper prints 1.175):

    >>> import tempfile
    >>> from typer.testing import CliRunner
    >>> from ocmsweep.cli import app
    >>> out = tempfile.mkdtemp()
    >>> res = CliRunner().invoke(app, ["region", "configs/two_state.yaml", "--out", out,
    ...                                "--no-plot", "--format", "csv", "--jobs", "1"])
    >>> res.exit_code
    0
    >>> print(res.stdout, end="")                        # doctest: +ELLIPSIS
    baseline_stable,nu_diagonal_stable,nu_critical,observer_gain_norm
    false,"[[0.0, 1.176743...]]",[1.176743...],9.533...
    >>> print(res.stderr, end="")                        # doctest: +ELLIPSIS
    wrote .../two_state.h5
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..workflows.region import region

        with reporter("region", enabled=progress) as rep:
            run = region(config=config, out_dir=out, jobs=jobs, plot=not no_plot,
                         backend=backend.value, scheduler=scheduler, chunk_size=chunk_size,
                         resume=resume, progress=rep, status=rep.status)
        emit(f, summary=run.summary, tables=region_tables(run.summary),
             files=[run.h5_path, *run.png_paths])


def region_tables(s: dict) -> list:
    """The region summary as one table (one row per scenario).

    Columns: one per extra sweep axis (see :func:`._output.scenario_columns`), then
    whether the baseline LQG closed loop is stable, the exact stable ν intervals on the
    diagonal ν_x = ν_y (joined with ∪), the critical ν (where A_cl∞ of Eq. (18) changes
    stability) and the observer gain norm ‖L‖₂.

    Parameters
    ----------
    s : dict
        The summary of :func:`ocmsweep.workflows.region.region_summary`: ``name``,
        ``sigma`` and ``scenarios``, each with ``params``, ``baseline_stable``,
        ``nu_diagonal_stable`` (list of ``[lo, hi]``, ``hi`` ``None``: ∞), ``nu_critical``
        and ``observer_gain_norm``.

    Returns
    -------
    list of TableData
        One table, titled ``"NAME: stable set of A_cl∞ (σ = ...)"``.

    Examples
    --------
    The scalar system of Eqs. (19)-(21): A_cl∞ is stable for every ν, and ‖L‖₂ is the
    Kalman gain l = 1 + √2 = 2.4142 the paper prints:

    >>> import tempfile
    >>> from ocmsweep.workflows.region import region
    >>> run = region(config="configs/scalar.yaml", out_dir=tempfile.mkdtemp(), jobs=1,
    ...              plot=False)
    >>> table, = region_tables(run.summary)
    >>> table.title
    'scalar: stable set of A_cl∞ (σ = 2)'
    >>> [c.header for c in table.columns]
    ['baseline', 'stable ν (ν_x = ν_y)', 'critical ν', '‖L‖₂']
    >>> [c.fmt(v) for c, v in zip(table.columns, table.rows[0])]
    ['stable', '(0, ∞)', '—', '2.414']
    """
    from ._output import Column, TableData, scenario_columns

    scols, scells = scenario_columns([sc["params"] for sc in s["scenarios"]])
    ivs = lambda v: " ∪ ".join(fmt_interval(iv) for iv in v) or "none"  # noqa: E731
    cols = scols + [
        Column("baseline", "baseline_stable", lambda v: "stable" if v else "unstable"),
        Column("stable ν (ν_x = ν_y)", "nu_diagonal_stable", ivs),
        Column("critical ν", "nu_critical", lambda v: ", ".join(f"{x:.6g}" for x in v) or "—"),
        Column("‖L‖₂", "observer_gain_norm", lambda v: f"{v:.4g}"),
    ]
    rows = [cells + [sc["baseline_stable"], sc["nu_diagonal_stable"],
                     sc["nu_critical"], sc["observer_gain_norm"]]
            for cells, sc in zip(scells, s["scenarios"])]
    return [TableData(f"{s['name']}: stable set of A_cl∞ (σ = {s['sigma']:.4g})", cols, rows)]
