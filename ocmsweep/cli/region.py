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
    """The region summary as one table (one row per scenario)."""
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
