"""``ocmsweep delay-margin CONFIG.yaml``: parse arguments, call the workflow."""

from __future__ import annotations

from typing import Annotated, List, Optional

import typer

from . import app
from ._common import (JOBS, OUT, BackendName, BackendOpt, ChunkSizeOpt, ConfigArg, DelayMethod,
                      FormatOpt, JobsOpt, JsonOpt, NoPlotOpt, OutOpt, ProgressOpt, ResumeOpt,
                      SchedulerOpt, user_errors)

__all__ = ["delay_margin_cli"]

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
    :func:`~ocmsweep.workflows.delay_margin.delay_tables` of its summary (or the summary itself with ``--format json``).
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
        from ..workflows.delay_margin import delay_margin, delay_tables

        with reporter("delay-margin", enabled=progress) as rep:
            run = delay_margin(config=config, nu=nu or None, out_dir=out, jobs=jobs,
                               plot=not no_plot, method=None if method is None else method.value,
                               backend=backend.value, scheduler=scheduler, chunk_size=chunk_size,
                               resume=resume, progress=rep, status=rep.status)
        tables, notes = delay_tables(run.summary, limit=_MAX_ROWS if f.value == "table" else None)
        emit(f, summary=run.summary, tables=tables, notes=notes,
             files=[run.h5_path, *run.png_paths])
