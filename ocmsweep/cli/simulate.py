"""``ocmsweep simulate | verify | transient CONFIG.yaml``: parse arguments, call the workflows."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from . import app
from ._common import (JOBS, OUT, BackendName, BackendOpt, ChunkSizeOpt, ConfigArg, FormatOpt,
                      JobsOpt, JsonOpt, NoCheckOpt, NoPlotOpt, OutOpt, ProgressOpt, ResumeOpt,
                      SchedulerOpt, convergence_text, user_errors)

__all__ = ["simulate_cli", "verify_cli", "transient_cli"]


@app.command("simulate", short_help="Simulate the OCM adaptive loop (Eqs. 1-7) for each case.")
def simulate_cli(
    config: ConfigArg, out: OutOpt = OUT, jobs: JobsOpt = JOBS, json_out: JsonOpt = False,
    fmt: FormatOpt = None, no_plot: NoPlotOpt = False, progress: ProgressOpt = True,
    nu: Annotated[Optional[float], typer.Option("--nu", help="Override ν_x = ν_y of every case (>= 0; 0 is MRAC).")] = None,
    tau: Annotated[Optional[float], typer.Option("--tau", help="Override the input delay τ (s) of every case (>= 0).")] = None,
    gamma_scale: Annotated[Optional[float], typer.Option(
        "--gamma-scale", help="Override the factor on Γ_x, Γ_y of every case (>= 0).")] = None,
    no_check: NoCheckOpt = False,
) -> None:
    """Simulate the full OCM adaptive loop (Eqs. 1-7) for each case of the simulation section.

    Writes NAME_sim.h5 and plots; the cases run in --jobs processes.  Exit status 3 when a
    case without allow_divergence blew up (its computed part is kept).
    \f
    Calls :func:`ocmsweep.workflows.simulate.simulate_cases` and prints
    :func:`~ocmsweep.workflows.simulate.simulate_tables` of its summary (or the summary itself with ``--format json``).
    The files: ``NAME_sim.h5`` and, unless ``--no-plot``, ``NAME_sim.png`` (all cases)
    and ``NAME_CASE.png`` per case.

    Examples
    --------
    In a shell::

        $ ocmsweep simulate configs/two_state_sim.yaml --out results      # Figs. 3-5, 8
        $ ocmsweep simulate configs/scalar_sim.yaml --nu 0.5 --tau 0.001

    The scalar system of Eqs. (19)-(20) with Γ = 100 for 2 s, MRAC and OCM ν = 1 with a
    10 ms delay: both settle; the frozen loop's spectral abscissa is the Kalman pole
    -√2 = -1.414214 of the design:

    >>> import json, pathlib, tempfile
    >>> import yaml
    >>> from typer.testing import CliRunner
    >>> from ocmsweep.cli import app
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> scalar = {"name": "tiny", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]}}
    >>> scalar["simulation"] = {
    ...     "defaults": {"gamma_x": 100.0, "gamma_y": 100.0, "x0": [1.0], "t_final": 2.0},
    ...     "cases": [{"name": "mrac", "nu": 0.0}, {"name": "ocm", "nu": 1.0, "tau": 0.01}]}
    >>> _ = (out / "tiny.yaml").write_text(yaml.safe_dump(scalar))
    >>> res = CliRunner().invoke(app, ["simulate", str(out / "tiny.yaml"), "--out", str(out),
    ...                                "--no-plot", "--json", "--jobs", "1"])
    >>> res.exit_code
    0
    >>> summary = json.loads(res.stdout)
    >>> [(c["name"], round(c["frozen_abscissa"], 6), c["diverged"]) for c in summary["cases"]]
    [('mrac', -1.414214, False), ('ocm', -1.414214, False)]
    >>> [pathlib.Path(f).name for f in summary["files"]]
    ['tiny_sim.h5']
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..workflows.simulate import simulate_cases, simulate_tables

        with reporter("simulate", enabled=progress) as rep:
            run = simulate_cases(config=config, out_dir=out, nu=nu, tau=tau,
                                 gamma_scale=gamma_scale, plot=not no_plot, progress=rep,
                                 status=rep.status, jobs=jobs, check=not no_check)
        emit(f, summary=run.summary, tables=simulate_tables(run.summary),
             files=[run.h5_path, *run.png_paths])
        err = run.divergence_error()
        if err is not None:
            raise err



@app.command("verify", short_help="Simulate both sides of each predicted boundary and classify.")
def verify_cli(config: ConfigArg, out: OutOpt = OUT, jobs: JobsOpt = JOBS,
               json_out: JsonOpt = False, fmt: FormatOpt = None,
               progress: ProgressOpt = True, no_check: NoCheckOpt = False) -> None:
    """Simulate both sides of each predicted boundary (critical ν, delay margin) and classify.

    Writes NAME_verify.json (the summary) and NAME_verify.h5 under --out.  Exit status 1
    when any comparison is 'failed' (unstable where stability is predicted).
    \f
    Calls :func:`ocmsweep.workflows.simulate.verify` (the config's ``verify`` section), which
    writes the summary to ``NAME_verify.json`` and the declared variables to
    ``NAME_verify.h5`` (both atomically), and prints
    :func:`~ocmsweep.workflows.simulate.verify_tables` of the summary (or the summary with
    ``--format json``).

    Examples
    --------
    In a shell::

        $ ocmsweep verify configs/two_state_sim.yaml --out results

    The scalar system's delay margin t_d = 0.141325 s at ν = 1 (Eqs. 22-27), simulated at
    0.8 t_d and 1.25 t_d with Γ = 1e4 for 2 s: stable below, growing above, as predicted:

    >>> import json, pathlib, tempfile
    >>> import yaml
    >>> from typer.testing import CliRunner
    >>> from ocmsweep.cli import app
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> scalar = {"name": "tiny", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]}}
    >>> scalar["verify"] = {
    ...     "run": {"gamma_x": 1.0e4, "gamma_y": 1.0e4, "x0": [1.0], "t_final": 2.0},
    ...     "tau_at_nu": [1.0], "search": {"enabled": False}}
    >>> _ = (out / "tiny.yaml").write_text(yaml.safe_dump(scalar))
    >>> res = CliRunner().invoke(app, ["verify", str(out / "tiny.yaml"), "--out", str(out),
    ...                                "--json", "--jobs", "1"])
    >>> res.exit_code
    0
    >>> summary = json.loads(res.stdout)
    >>> [(round(c["value"], 6), c["predicted_stable"], c["measured_stable"], c["verdict"])
    ...  for c in summary["cases"]]
    [(0.11306, True, True, 'agrees'), (0.176656, False, False, 'agrees')]
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..workflows.simulate import verify, verify_tables

        with reporter("verify", enabled=progress) as rep:
            run = verify(config=config, jobs=jobs, progress=rep, check=not no_check,
                         out_dir=out, status=rep.status)
            s = run.summary
        tables, notes = verify_tables(s)
        emit(f, summary=s, tables=tables, notes=notes, files=run.paths)
    if s["n_failed"]:
        typer.echo(f"error: verify: {s['n_failed']} comparison(s) failed (unstable where "
                   "stability is predicted)", err=True)
        raise typer.Exit(code=1)



@app.command("transient", short_help="Map transient metrics over ν, Γ scale and τ.")
def transient_cli(config: ConfigArg, out: OutOpt = OUT, jobs: JobsOpt = JOBS,
                  json_out: JsonOpt = False, fmt: FormatOpt = None, no_plot: NoPlotOpt = False,
                  progress: ProgressOpt = True, backend: BackendOpt = BackendName.loky,
                  scheduler: SchedulerOpt = None, chunk_size: ChunkSizeOpt = None,
                  resume: ResumeOpt = False, no_check: NoCheckOpt = False) -> None:
    """Map transient metrics (peak |u|, |y|, settling, activity, gains) over ν, Γ scale, τ.

    Writes NAME_transient.h5 and NAME_transient.png; the table has one row per grid point.
    \f
    Calls :func:`ocmsweep.workflows.simulate.transient` (the config's ``transient``
    section) and prints :func:`~ocmsweep.workflows.simulate.transient_tables` of its summary
    (or the summary itself with ``--format json``).

    Examples
    --------
    In a shell::

        $ ocmsweep transient configs/two_state_transient.yaml --out results

    The scalar system with Γ = 100 for 2 s at ν = 0 (MRAC) and ν = 1:

    >>> import json, pathlib, tempfile
    >>> import yaml
    >>> from typer.testing import CliRunner
    >>> from ocmsweep.cli import app
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> scalar = {"name": "tiny", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]}}
    >>> scalar["transient"] = {
    ...     "run": {"gamma_x": 100.0, "gamma_y": 100.0, "x0": [1.0], "t_final": 2.0},
    ...     "nu": [0.0, 1.0], "gamma_scale": [1.0], "tau": [0.0]}
    >>> _ = (out / "tiny.yaml").write_text(yaml.safe_dump(scalar))
    >>> res = CliRunner().invoke(app, ["transient", str(out / "tiny.yaml"), "--out", str(out),
    ...                                "--no-plot", "--json", "--jobs", "1"])
    >>> res.exit_code
    0
    >>> summary = json.loads(res.stdout)
    >>> [(p["nu"], p["diverged"], p["growth_rate"] < 0) for p in summary["points"]]
    [(0.0, False, True), (1.0, False, True)]
    >>> [pathlib.Path(f).name for f in summary["files"]]
    ['tiny_transient.h5']
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..workflows.simulate import transient, transient_tables

        with reporter("transient", enabled=progress) as rep:
            run = transient(config=config, out_dir=out, jobs=jobs, plot=not no_plot,
                            backend=backend.value, scheduler=scheduler, chunk_size=chunk_size,
                            resume=resume, progress=rep, status=rep.status,
                            check=not no_check)
        tables, notes = transient_tables(run.summary)
        emit(f, summary=run.summary, tables=tables, notes=notes,
             files=[run.h5_path, *run.png_paths])
