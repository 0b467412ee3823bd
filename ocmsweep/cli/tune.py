"""``ocmsweep tune CONFIG.yaml``: parse arguments, call the workflow."""

from __future__ import annotations

import typer

from . import app
from ._common import (JOBS, OUT, ConfigArg, FormatOpt, JobsOpt, JsonOpt, NoPlotOpt, OutOpt,
                      ProgressOpt, user_errors)

__all__ = ["tune_cli"]

_MAX_ROWS = 40


@app.command("tune", short_help="Choose ν with worst-case guarantees over a box of plant "
                                 "perturbations (robust stable set, worst-case t_d, tracking).")
def tune_cli(config: ConfigArg, out: OutOpt = OUT, jobs: JobsOpt = JOBS,
             json_out: JsonOpt = False, fmt: FormatOpt = None, no_plot: NoPlotOpt = False,
             progress: ProgressOpt = True) -> None:
    """Robust design of ν over the config's tune.perturbations box (docs/tune.md).

    The robust stable set of ν with the worst δ at each end, the worst-case delay margin
    t_d (s) and tracking error at every candidate, the recommended ν on the Pareto front,
    and (with tune.check) the adaptive law simulated there on the worst-case plant.
    Writes NAME_tune.h5 and NAME_tune.png.
    \f
    Calls :func:`ocmsweep.workflows.tune.tune` and prints
    :func:`ocmsweep.workflows.tune.tune_tables` (or the summary itself with ``--format
    json``).  Exit status 1 after the output when no candidate meets ``tune.require`` or
    the simulation of the recommendation disagrees with the prediction.

    Examples
    --------
    In a shell::

        $ ocmsweep tune configs/two_state_tune.yaml --out results

    >>> import json, pathlib, tempfile
    >>> import yaml
    >>> from typer.testing import CliRunner
    >>> from ocmsweep.cli import app
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> cfg = {"name": "tiny", "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]],
    ...                                  "C": [[0, 1]]},
    ...        "tune": {"perturbations": {"delta_A": [0.0, 0.1], "delta_C": -0.05},
    ...                 "nu": [0.1, 1.0], "search": {"audit": 4}}}
    >>> _ = (out / "tiny.yaml").write_text(yaml.safe_dump(cfg))
    >>> res = CliRunner().invoke(app, ["tune", str(out / "tiny.yaml"), "--out", str(out),
    ...                                "--json", "--jobs", "1", "--no-plot"])
    >>> res.exit_code
    0
    >>> s = json.loads(res.stdout)
    >>> round(s["robust_nu_stable"][0][1], 10), s["boundaries"][0]["worst_delta"]
    (1.3339998038, {'delta_A': 0.1, 'delta_C': -0.05})
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..workflows.tune import tune, tune_tables

        with reporter("tune", enabled=progress) as rep:
            run = tune(config=config, out_dir=out, jobs=jobs, plot=not no_plot, progress=rep,
                       status=rep.status)
        tables, notes = tune_tables(run.result, limit=_MAX_ROWS if f.value == "table" else None)
        emit(f, summary=run.summary, tables=tables, notes=notes,
             files=[run.h5_path, *run.png_paths])
    s = run.summary
    req = s["requirement"]
    if not req["satisfied"] and (req["delay_margin"] is not None or req["tracking"] is not None
                                 or not s["robust_nu_stable"]):
        typer.echo(f"error: tune.require: {req['message']}", err=True)
        raise typer.Exit(code=1)
    if s["verification"] is not None and s["verification"]["verdict"] != "agrees":
        typer.echo("error: tune.check: the simulation of the recommendation disagrees with "
                   "the prediction", err=True)
        raise typer.Exit(code=1)
