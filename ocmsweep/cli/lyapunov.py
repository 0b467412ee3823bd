"""``ocmsweep lyapunov CONFIG.yaml``: parse arguments, call :func:`ocmsweep.workflows.lyapunov`."""

from __future__ import annotations

from . import app
from ._common import (JOBS, OUT, ConfigArg, FormatOpt, JobsOpt, JsonOpt, OutOpt, ProgressOpt,
                      user_errors)

__all__ = ["lyapunov_cli"]


@app.command("lyapunov", short_help="Lyapunov bounds on ν (Eqs. 8-14) beside the exact intervals.")
def lyapunov_cli(config: ConfigArg, out: OutOpt = OUT, jobs: JobsOpt = JOBS,
                 json_out: JsonOpt = False, fmt: FormatOpt = None,
                 progress: ProgressOpt = True) -> None:
    """Lyapunov bounds on ν (corrected reading of Eq. 14) beside the exact asymptotic intervals.

    Writes NAME_lyapunov.json (the summary) under --out.
    \f
    Calls :func:`ocmsweep.workflows.lyapunov.lyapunov`, writes its
    :func:`~ocmsweep.workflows.lyapunov.lyapunov_summary` atomically to
    ``NAME_lyapunov.json`` and prints :func:`~ocmsweep.workflows.lyapunov.lyapunov_tables` of it (or the summary with
    ``--format json``).

    Examples
    --------
    In a shell::

        $ ocmsweep lyapunov configs/two_state.yaml --out results

    The scalar system of Eqs. (19)-(21): the corrected Eq. (14) is feasible with
    ν_x ∈ (0, ∞), ν_y ∈ (0, c4 c5 / c6²) = (0, 6.8629) (docs/lyapunov_bounds.md), the
    paper's literal Eq. (14) is not, and A_cl∞ is stable for every ν:

    >>> import tempfile
    >>> from typer.testing import CliRunner
    >>> from ocmsweep.cli import app
    >>> out = tempfile.mkdtemp()
    >>> res = CliRunner().invoke(app, ["lyapunov", "configs/scalar.yaml", "--out", out,
    ...                                "--format", "csv", "--jobs", "1"])
    >>> res.exit_code
    0
    >>> print(res.stdout, end="")                        # doctest: +ELLIPSIS
    feasible,nu_x_range,nu_y_range,literal_feasible,asymptotic_nu_diagonal_stable
    true,"[0.0, null]","[0.0, 6.86291...]",false,"[[0.0, null]]"
    >>> print(res.stderr, end="")                        # doctest: +ELLIPSIS
    wrote .../scalar_lyapunov.json
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..io.jsonenc import write_summary_json
        from ..workflows.lyapunov import lyapunov, lyapunov_summary, lyapunov_tables

        with reporter("lyapunov", enabled=progress) as rep:
            rep.status("computing")
            summary = lyapunov_summary(lyapunov(config=config, jobs=jobs))
            path = write_summary_json(summary, out, "lyapunov", status=rep.status)
        tables, notes = lyapunov_tables(summary)
        emit(f, summary=summary, tables=tables, notes=notes, files=[path])

