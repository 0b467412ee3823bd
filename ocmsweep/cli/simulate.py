"""``ocmsweep simulate | verify | transient CONFIG.yaml``: parse arguments, call the workflows."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from . import app
from ._common import (JOBS, OUT, BackendName, BackendOpt, ChunkSizeOpt, ConfigArg, FormatOpt,
                      JobsOpt, JsonOpt, NoPlotOpt, OutOpt, ProgressOpt, ResumeOpt, SchedulerOpt,
                      user_errors)

__all__ = ["simulate_cli", "verify_cli", "transient_cli", "simulate_tables", "verify_tables",
           "transient_tables"]


@app.command("simulate", short_help="Simulate the OCM adaptive loop (Eqs. 1-7) for each case.")
def simulate_cli(
    config: ConfigArg, out: OutOpt = OUT, jobs: JobsOpt = JOBS, json_out: JsonOpt = False,
    fmt: FormatOpt = None, no_plot: NoPlotOpt = False, progress: ProgressOpt = True,
    nu: Annotated[Optional[float], typer.Option("--nu", help="Override ν_x = ν_y of every case.")] = None,
    tau: Annotated[Optional[float], typer.Option("--tau", help="Override the input delay τ (s).")] = None,
    gamma_scale: Annotated[Optional[float], typer.Option(
        "--gamma-scale", help="Override the factor on Γ_x, Γ_y.")] = None,
) -> None:
    """Simulate the full OCM adaptive loop (Eqs. 1-7) for each case of the simulation section.

    Writes NAME_sim.h5 and plots; the cases run in --jobs processes.  Exit status 3 when a
    case without allow_divergence blew up (its computed part is kept).
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..workflows.simulate import simulate_cases

        with reporter("simulate", enabled=progress) as rep:
            run = simulate_cases(config=config, out_dir=out, nu=nu, tau=tau,
                                 gamma_scale=gamma_scale, plot=not no_plot, progress=rep,
                                 status=rep.status, jobs=jobs)
        emit(f, summary=run.summary, tables=simulate_tables(run.summary),
             files=[run.h5_path, *run.png_paths])
        err = run.divergence_error()
        if err is not None:
            raise err


def simulate_tables(s: dict) -> list:
    """One row per case."""
    from ._output import Column, TableData, num_text

    g = lambda v: num_text(v, ".4g")  # noqa: E731
    cols = [Column("case", "name", str), Column("ν_x", "nu_x", lambda v: f"{v:g}"),
            Column("ν_y", "nu_y", lambda v: f"{v:g}"), Column("τ [s]", "tau", lambda v: f"{v:g}"),
            Column("Γ scale", "gamma_scale", lambda v: f"{v:g}"),
            Column("‖Γ_x‖", "gamma_x_norm", lambda v: "0 (baseline)" if v == 0 else f"{v:.3g}"),
            Column("ρ (LTR)", "rho", lambda v: "none" if v is None else f"{v:g}"),
            Column("t_final [s]", "t_final", lambda v: f"{v:g}"),
            Column("growth [1/s]", "growth_rate", g), Column("max |y|", "max_abs_output", g),
            Column("‖K‖ final", "final_gain_norm", g), Column("frozen α", "frozen_abscissa", g),
            Column("diverged at [s]", "diverged_time", lambda v: "no" if v is None else f"{v:.4g}")]
    rows = [[c["name"], c["nu_x"], c["nu_y"], c["tau"], c["gamma_scale"], c.get("gamma_x_norm"),
             c.get("rho"), c["t_final"],
             c["growth_rate"], c["max_abs_output"], c["final_gain_norm"], c["frozen_abscissa"],
             c["diverged_time"] if c["diverged"] else None] for c in s["cases"]]
    return [TableData(f"{s['name']}: adaptive-loop simulations", cols, rows)]


@app.command("verify", short_help="Simulate both sides of each predicted boundary and classify.")
def verify_cli(config: ConfigArg, out: OutOpt = OUT, jobs: JobsOpt = JOBS,
               json_out: JsonOpt = False, fmt: FormatOpt = None,
               progress: ProgressOpt = True) -> None:
    """Simulate both sides of each predicted boundary (critical ν, delay margin) and classify.

    Writes NAME_verify.json (the summary) under --out.  Exit status 1 when any comparison
    is 'failed' (unstable where stability is predicted).
    """
    from pathlib import Path

    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..io.hdf5 import atomic_path, ensure_out_dir
        from ..io.jsonenc import dumps
        from ..workflows.simulate import verify

        with reporter("verify", enabled=progress) as rep:
            run = verify(config=config, jobs=jobs, progress=rep)
            s = run.summary
            path = ensure_out_dir(out) / f"{s['name']}_verify.json"
            rep.status(f"writing {path}")
            with atomic_path(path) as tmp:
                Path(tmp).write_text(dumps(s) + "\n")
        tables, notes = verify_tables(s)
        emit(f, summary=s, tables=tables, notes=notes, files=[path])
    if s["n_failed"]:
        typer.echo(f"error: verify: {s['n_failed']} comparison(s) failed (unstable where "
                   "stability is predicted)", err=True)
        raise typer.Exit(code=1)


def verify_tables(s: dict):
    """The comparisons, and where the simulation becomes unstable."""
    from ._output import Column, TableData, num_text

    st = lambda v: "—" if v is None else ("stable" if v else "unstable")  # noqa: E731
    cols = [Column("parameter", "parameter", str), Column("ν", "nu", lambda v: f"{v:g}"),
            Column("boundary", "boundary"), Column("value", "value"),
            Column("amplitude", "amplitude", lambda v: f"{v:g}"),
            Column("run [s]", "t_final", lambda v: f"{v:g}"),
            Column("predicted", "predicted_stable", st),
            Column("growth [1/s]", "growth_rate", lambda v: num_text(v, ".4g")),
            Column("frozen", "frozen_stable", st), Column("verdict", "verdict", str)]
    rows = [[c["parameter"], c["nu"], c["boundary"], c["value"], c["amplitude"], c["t_final"],
             c["predicted_stable"], c["growth_rate"], c.get("frozen_stable"), c["verdict"]]
            for c in s["cases"]]
    tables = [TableData(f"{s['name']}: simulation vs asymptotic prediction", cols, rows)]
    if s["boundaries"]:
        bcols = [Column("parameter", "parameter", str),
                 Column("ν", "nu", lambda v: "—" if v is None else f"{v:g}"),
                 Column("predicted", "predicted"),
                 Column("amplitude", "amplitude", lambda v: f"{v:g}"),
                 Column("last stable", "simulated_last_stable"),
                 Column("first unstable", "simulated_first_unstable",
                        lambda v: "not found" if v is None else num_text(v)),
                 Column("ratio lower", "ratio_lower", lambda v: num_text(v, ".4g")),
                 Column("ratio upper", "ratio_upper",
                        lambda v: "not found" if v is None else num_text(v, ".4g"))]
        brows = [[b["parameter"], b.get("nu"), b["predicted"], b["amplitude"],
                  b["simulated_last_stable"], b["simulated_first_unstable"], b["ratio_lower"],
                  b["ratio_upper"]] for b in s["boundaries"]]
        tables.append(TableData("where the simulation becomes unstable", bcols, brows))
    notes = [f"skipped tau at nu = {sk['nu']:g}: {sk['reason']}" for sk in s["skipped"]]
    return tables, notes


@app.command("transient", short_help="Map transient metrics over ν, Γ scale and τ.")
def transient_cli(config: ConfigArg, out: OutOpt = OUT, jobs: JobsOpt = JOBS,
                  json_out: JsonOpt = False, fmt: FormatOpt = None, no_plot: NoPlotOpt = False,
                  progress: ProgressOpt = True, backend: BackendOpt = BackendName.loky,
                  scheduler: SchedulerOpt = None, chunk_size: ChunkSizeOpt = None,
                  resume: ResumeOpt = False) -> None:
    """Map transient metrics (peak |u|, |y|, settling, activity, gains) over ν, Γ scale, τ.

    Writes NAME_transient.h5 and NAME_transient.png; the table has one row per grid point.
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..workflows.simulate import transient

        with reporter("transient", enabled=progress) as rep:
            run = transient(config=config, out_dir=out, jobs=jobs, plot=not no_plot,
                            backend=backend.value, scheduler=scheduler, chunk_size=chunk_size,
                            resume=resume, progress=rep, status=rep.status)
        tables, notes = transient_tables(run.summary)
        emit(f, summary=run.summary, tables=tables, notes=notes,
             files=[run.h5_path, *run.png_paths])


_METRIC_HEADERS = {"peak_abs_u": "peak |u|", "peak_abs_y": "peak |y|",
                   "settling_time": "settling [s]", "control_activity": "activity",
                   "final_gain_norm": "‖K‖ final", "growth_rate": "growth [1/s]"}


def transient_tables(s: dict):
    """One row per (τ, Γ scale, ν) point; counts of diverged/unstable points as a note."""
    from ._output import Column, TableData, num_text

    pts = s["points"]
    keys = [k for k in (pts[0] if pts else {}) if k not in ("tau", "gamma_scale", "nu")]
    cols = ([Column("τ [s]", "tau", lambda v: f"{v:g}"),
             Column("Γ scale", "gamma_scale", lambda v: f"{v:g}"),
             Column("ν", "nu", lambda v: f"{v:g}")]
            + [Column(_METRIC_HEADERS.get(k, k), k, lambda v: num_text(v, ".4g")) for k in keys])
    rows = [[p["tau"], p["gamma_scale"], p["nu"], *[p[k] for k in keys]] for p in pts]
    ax = s["axes"]
    n_div = sum(1 for p in pts if p.get("diverged"))
    n_uns = sum(1 for p in pts if p.get("growth_rate") is None or p["growth_rate"] >= 0)
    notes = [f"{len(ax['tau'])} τ × {len(ax['gamma_scale'])} Γ scale × {len(ax['nu'])} ν = "
             f"{len(pts)} points; diverged: {n_div}; unstable (growth ≥ 0 or diverged): {n_uns}"]
    return [TableData(f"{s['name']}: transient metrics", cols, rows)], notes
