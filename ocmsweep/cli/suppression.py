"""``ocmsweep flutter-suppression CONFIG.yaml``: parse arguments, call the workflow."""

from __future__ import annotations

from typing import Annotated

import typer

from . import app
from ._common import (JOBS, OUT, ConfigArg, FormatOpt, JobsOpt, JsonOpt, NoCheckOpt, OutOpt,
                      ProgressOpt, user_errors)

__all__ = ["flutter_suppression_cli"]

SimulateOpt = Annotated[bool, typer.Option(
    "--simulate", help="Also run the three cases of Figs. 12-14 (suppression.runs): HDF5, PNGs; "
                       "--json then prints {open_loop, cases}.")]


@app.command("flutter-suppression",
             short_help="Sections IV.B-V: tracking + flutter LQG and OCM's exact stable ν_x set.")
def flutter_suppression_cli(config: ConfigArg, out: OutOpt = OUT, json_out: JsonOpt = False,
                            fmt: FormatOpt = None, progress: ProgressOpt = True,
                            simulate: SimulateOpt = False, jobs: JobsOpt = JOBS,
                            no_check: NoCheckOpt = False) -> None:
    """Sections IV.B-V on gtm_like: tracking + flutter LQG, and the exact stable ν_x set of OCM.

    The config needs model/plant builtin: gtm_like and a suppression section.  Writes
    NAME_suppression.h5 (the analysis); with --simulate also NAME_suppression_runs.h5 (the
    analysis and the runs) and the figures NAME_fig12_tracking_only.png,
    NAME_fig13_nominal_flutter.png, NAME_fig14_adaptive.png.  Both files open with
    ocm.open(path) as a SuppressionStudy.
    \f
    Calls :func:`ocmsweep.workflows.suppression.flutter_suppression` and prints
    :func:`~ocmsweep.workflows.suppression.suppression_tables` of its summary; with
    ``--simulate`` it prints :func:`~ocmsweep.workflows.suppression.suppression_run_tables`
    of the runs instead (``--format json``: the summary,
    or ``{open_loop, cases[, transient_map]}`` with ``--simulate``).  With ``--simulate``
    the figures also include ``NAME_accel_last_window.png`` and, when
    ``suppression.runs.map`` is set, ``NAME_transient_map.png``.

    Examples
    --------
    In a shell::

        $ ocmsweep flutter-suppression configs/gtm_suppression.yaml --out results
        $ ocmsweep flutter-suppression configs/gtm_suppression.yaml --simulate --json

    The shipped config (about 10 s): the exact stable set of Eq. (50) is ν_x > 5.73369:

    >>> from typer.testing import CliRunner                           # doctest: +SKIP
    >>> from ocmsweep.cli import app                                   # doctest: +SKIP
    >>> res = CliRunner().invoke(app, ["flutter-suppression",          # doctest: +SKIP
    ...                                "configs/gtm_suppression.yaml", "--json"])
    >>> import json; json.loads(res.stdout)["nu_x_stable"]             # doctest: +SKIP
    [[5.733686298861531, None]]

    A config without a ``suppression`` section is refused at once:

    >>> from typer.testing import CliRunner
    >>> from ocmsweep.cli import app
    >>> res = CliRunner().invoke(app, ["flutter-suppression", "configs/scalar.yaml"])
    >>> print(res.exit_code, res.stderr, end="")
    2 error: suppression: missing suppression section
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..workflows.suppression import (flutter_suppression, suppression_run_tables,
                                             suppression_tables)

        with reporter("flutter-suppression", enabled=progress) as rep:
            rep.status("designing and solving")
            if simulate:
                rep.status("designing, solving and simulating the three runs")
            run = flutter_suppression(config=config, out_dir=out, simulate=simulate, jobs=jobs,
                                      check=not no_check)
        if simulate:
            emit(f, summary=run.runs, tables=suppression_run_tables(run.runs), notes=[],
                 files=[run.h5_path, run.runs_h5_path, *run.figures])
            return
        tables, notes = suppression_tables(run.summary)
        emit(f, summary=run.summary, tables=tables, notes=notes, files=[run.h5_path])
