"""``ocmsweep delay-margin CONFIG.yaml``: parse arguments, call the workflow."""

from __future__ import annotations

from typing import Annotated, List, Optional

import typer

from . import app
from ._common import (JOBS, OUT, BackendName, BackendOpt, ChunkSizeOpt, ConfigArg, DelayMethod,
                      FormatOpt, JobsOpt, JsonOpt, NoPlotOpt, OutOpt, ProgressOpt, ResumeOpt,
                      SchedulerOpt, user_errors)

__all__ = ["delay_margin_cli", "delay_tables"]

_MAX_ROWS = 40


@app.command("delay-margin", short_help="Time-delay margins t_d of A_cl∞ versus ν (Eqs. 22-27, Fig. 1).")
def delay_margin_cli(
    config: ConfigArg,
    nu: Annotated[Optional[List[float]], typer.Option(
        "--nu", help="Evaluate only ν_x = ν_y = V (repeatable); written to NAME_delay_nu.h5.")] = None,
    out: OutOpt = OUT, jobs: JobsOpt = JOBS, json_out: JsonOpt = False, fmt: FormatOpt = None,
    no_plot: NoPlotOpt = False, progress: ProgressOpt = True,
    backend: BackendOpt = BackendName.loky, scheduler: SchedulerOpt = None,
    chunk_size: ChunkSizeOpt = None, resume: ResumeOpt = False,
    method: Annotated[Optional[DelayMethod], typer.Option(
        "--method", case_sensitive=False, show_default="delay.method of the config",
        help="Delay-margin algorithm.")] = None,
) -> None:
    """Time-delay margins t_d (s) of A_cl∞ and crossing frequencies ω (rad/s) versus ν.

    Eqs. 22-27, Fig. 1.  Writes NAME_delay.h5 and NAME_delay.png (with --nu:
    NAME_delay_nu.h5 only, the full sweep's file is left alone).  The table shows at most
    40 evenly spaced points; --format csv/json and the HDF5 file hold all.
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..workflows.delay_margin import delay_margin

        with reporter("delay-margin", enabled=progress) as rep:
            run = delay_margin(config=config, nu=nu or None, out_dir=out, jobs=jobs,
                               plot=not no_plot, method=None if method is None else method.value,
                               backend=backend.value, scheduler=scheduler, chunk_size=chunk_size,
                               resume=resume, progress=rep, status=rep.status)
        tables, notes = delay_tables(run.summary, limit=_MAX_ROWS if f.value == "table" else None)
        emit(f, summary=run.summary, tables=tables, notes=notes,
             files=[run.h5_path, *run.png_paths])


def delay_tables(s: dict, limit: Optional[int] = None):
    """The delay summary as one table (every point, or about ``limit`` evenly spaced)."""
    from ._output import Column, TableData, num_text, scenario_columns

    pts = s["points"]
    shown = pts if limit is None or len(pts) <= limit else pts[:: max(1, len(pts) // limit)]
    scols, scells = scenario_columns([p["params"] for p in shown])
    td = {"unstable_at_zero": "unstable at τ = 0", "delay_independent": "stable for every τ"}
    cols = scols + [Column("ν_x", "nu_x", lambda v: num_text(v, ".4g") if v is not None else "∞"),
                    Column("ν_y", "nu_y", lambda v: num_text(v, ".4g") if v is not None else "∞"),
                    Column("t_d [s]", "delay_margin",
                           lambda v: "∞" if v is None else num_text(v)),
                    Column("ω [rad/s]", "omega"), Column("status", "status", lambda v: td.get(v, v))]
    rows = [cells + [p["nu_x"], p["nu_y"], p["delay_margin"], p["omega"],
                     p["status"]]
            for cells, p in zip(scells, shown)]
    notes = []
    if len(shown) < len(pts):
        notes.append(f"({len(shown)} of {len(pts)} points shown; --format csv or json and the "
                     "HDF5 file hold all)")
    return [TableData(f"{s['name']}: delay margins at {s['delay_at']} ({s['method']})", cols,
                      rows)], notes
