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
        help="Delay-margin algorithm: pencil (Chen-Gu-Nett), frequency (broken loop), "
             "auto (pencil up to delay.max_pencil_states states, else frequency).")] = None,
) -> None:
    """Time-delay margins t_d (s) of A_cl∞ and crossing frequencies ω (rad/s) versus ν.

    Eqs. 22-27, Fig. 1.  Writes NAME_delay.h5 and NAME_delay.png (with --nu:
    NAME_delay_nu.h5 only, the full sweep's file is left alone).  The table shows at most
    40 evenly spaced points; --format csv/json and the HDF5 file hold all.
    \f
    Calls :func:`ocmsweep.workflows.delay_margin.delay_margin` and prints
    :func:`delay_tables` of its summary (or the summary itself with ``--format json``).
    ``NAME_delay.png`` (Fig. 1) is drawn for a sweep with one ν axis only.

    Examples
    --------
    In a shell::

        $ ocmsweep delay-margin configs/scalar.yaml --out results
        $ ocmsweep delay-margin configs/scalar.yaml --nu 1 --nu 2 --method frequency

    The scalar system of Eqs. (19)-(27) at ν_x = ν_y = 1: t_d = 0.141325 s at
    ω = 10.439 rad/s (the paper prints 0.160 s, a sign error in Eq. (27);
    docs/delay_margins.md):

    >>> import tempfile
    >>> from typer.testing import CliRunner
    >>> from ocmsweep.cli import app
    >>> out = tempfile.mkdtemp()
    >>> res = CliRunner().invoke(app, ["delay-margin", "configs/scalar.yaml", "--nu", "1",
    ...                                "--out", out, "--format", "csv", "--jobs", "1"])
    >>> res.exit_code
    0
    >>> print(res.stdout, end="")                        # doctest: +ELLIPSIS
    nu_x,nu_y,delay_margin,omega,status
    1.0,1.0,0.141324566...,10.43904...,finite
    >>> print(res.stderr, end="")                        # doctest: +ELLIPSIS
    wrote .../scalar_delay_nu.h5
    >>> res = CliRunner().invoke(app, ["delay-margin", "configs/scalar.yaml", "--nu", "-1",
    ...                                "--out", out])
    >>> res.exit_code, res.stderr
    (2, 'error: --nu: nu must be finite and > 0, got [-1.0]\\n')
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
    """The delay summary as one table (every point, or about ``limit`` evenly spaced).

    Columns: one per extra sweep axis, then ν_x, ν_y (∞ for a missing value), the delay
    margin t_d [s] (∞: stable for every delay), the crossing frequency ω [rad/s] and the
    status (``finite``, ``unstable at τ = 0``, ``stable for every τ``).

    Parameters
    ----------
    s : dict
        The summary of :func:`ocmsweep.workflows.delay_margin.delay_summary`: ``name``,
        ``delay_at``, ``method`` and ``points``, each with ``params``, ``nu_x``, ``nu_y``,
        ``delay_margin`` [s] (``None``: ∞), ``omega`` [rad/s] and ``status``.
    limit : int, optional
        Show every ``ceil(len(points) / limit)``-th point when there are more than
        ``limit`` points (so at most ``limit`` rows); default ``None``: all.

    Returns
    -------
    tables : list of TableData
        One table, titled ``"NAME: delay margins at DELAY_AT (METHOD)"``.
    notes : list of str
        ``"(K of N points shown; ...)"`` when points were left out, else empty.

    Examples
    --------
    The scalar system of Eqs. (19)-(27) (docs/delay_margins.md: t_d = 0.141325 s at
    ν_x = ν_y = 1):

    >>> import tempfile
    >>> from ocmsweep.workflows.delay_margin import delay_margin
    >>> run = delay_margin(config="configs/scalar.yaml", nu=[0.5, 1.0, 2.0],
    ...                    out_dir=tempfile.mkdtemp(), jobs=1)
    >>> (table,), notes = delay_tables(run.summary)
    >>> table.title, notes
    ('scalar: delay margins at both (pencil)', [])
    >>> for row in table.rows:
    ...     print([c.fmt(v) for c, v in zip(table.columns, row)])
    ['0.5', '0.5', '0.0900555', '16.7816', 'finite']
    ['1', '1', '0.141325', '10.439', 'finite']
    ['2', '2', '0.197609', '7.25597', 'finite']
    """
    from ._output import Column, TableData, num_text, scenario_columns

    pts = s["points"]
    shown = pts if limit is None or len(pts) <= limit else pts[:: -(-len(pts) // limit)]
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
