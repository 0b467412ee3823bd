"""``ocmsweep region CONFIG.yaml``: parse arguments, call :func:`ocmsweep.workflows.region`."""

from __future__ import annotations

from . import app
from ._common import (JOBS, OUT, BackendName, BackendOpt, ChunkSizeOpt, ConfigArg, FormatOpt,
                      JobsOpt, JsonOpt, NoPlotOpt, OutOpt, OutputFormat, ProgressOpt, ResumeOpt,
                      SchedulerOpt, user_errors)

__all__ = ["region_cli"]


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
    Calls :func:`ocmsweep.workflows.region.region` and prints
    :func:`~ocmsweep.workflows.region.region_tables` of its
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
    baseline_stable,nu_diagonal_stable,nu_critical,max_stable_nu,max_stable_nu_status,observer_gain_norm,model_difference_norm
    false,"[[0.0, 1.176743...]]",[1.176743...],1.176743...,bounded,9.533...,0.0...
    >>> print(res.stderr, end="")                        # doctest: +ELLIPSIS
    wrote .../two_state.h5
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..workflows.region import region, region_tables

        with reporter("region", enabled=progress) as rep:
            run = region(config=config, out_dir=out, jobs=jobs, plot=not no_plot,
                         backend=backend.value, scheduler=scheduler, chunk_size=chunk_size,
                         resume=resume, progress=rep, status=rep.status)
        emit(f, summary=run.summary, tables=region_tables(run.summary),
             files=[run.h5_path, *run.png_paths])

