"""``ocmsweep flutter`` and ``ocmsweep model export``: parse arguments, call workflows."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from . import app
from ._common import (JOBS, OUT, BackendName, BackendOpt, ChunkSizeOpt, ConfigArg, FormatOpt,
                      JobsOpt, JsonOpt, ModelFormat, NoPlotOpt, OutOpt, ProgressOpt, ResumeOpt,
                      SchedulerOpt, user_errors)

__all__ = ["flutter_cli", "model_export_cli", "flutter_tables"]

model_app = typer.Typer(help="Model utilities.", no_args_is_help=True)
app.add_typer(model_app, name="model", short_help="Model utilities (export).")


@app.command("flutter", short_help="Open-loop flutter boundary (Fig. 11) or a wing's flutter speed.")
def flutter_cli(config: ConfigArg, out: OutOpt = OUT, jobs: JobsOpt = JOBS,
                json_out: JsonOpt = False, fmt: FormatOpt = None, no_plot: NoPlotOpt = False,
                progress: ProgressOpt = True, backend: BackendOpt = BackendName.loky,
                scheduler: SchedulerOpt = None, chunk_size: ChunkSizeOpt = None,
                resume: ResumeOpt = False) -> None:
    """Open-loop flutter boundary of gtm_like (Fig. 11) or a wing's flutter speed.

    model.builtin must be gtm_like or wing.  Writes NAME_flutter.h5 and NAME_flutter.png.
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..workflows.flutter import flutter

        with reporter("flutter", enabled=progress) as rep:
            run = flutter(config=config, out_dir=out, jobs=jobs, plot=not no_plot,
                          backend=backend.value, scheduler=scheduler, chunk_size=chunk_size,
                          resume=resume, progress=rep, status=rep.status)
        emit(f, summary=run.summary, tables=flutter_tables(run.summary),
             files=[run.h5_path, *run.png_paths])


def flutter_tables(s: dict) -> list:
    """Aircraft: one row per (modes, altitude); wing: one row."""
    from ._output import Column, TableData, num_text

    none = lambda spec: (lambda v: "none in range" if v is None else num_text(v, spec))  # noqa: E731
    if "boundary" in s:
        cols = [Column("modes", "n_modes", str), Column("altitude [ft]", "altitude_ft",
                                                         lambda v: f"{v:.0f}"),
                Column("flutter Mach", "flutter_mach", none(".5f")),
                Column("ω [rad/s]", "omega", lambda v: num_text(v, ".4g"))]
        rows = [[r["n_modes"], r["altitude_ft"], r["flutter_mach"], r["omega"]]
                for r in s["boundary"]]
        return [TableData(f"{s['name']}: open-loop flutter boundary", cols, rows)]
    cols = [Column("ρ [kg/m³]", "density", lambda v: f"{v:g}"),
            Column("flutter speed [m/s]", "flutter_speed", none(".5g")),
            Column("flutter ω [rad/s]", "flutter_omega", none(".5g")),
            Column("divergence speed [m/s]", "divergence_speed", none(".5g"))]
    rows = [[s["density"], s["flutter_speed"], s["flutter_omega"], s["divergence_speed"]]]
    return [TableData(f"{s['name']}: flutter and divergence", cols, rows)]


@model_app.command("export", short_help="Write the resolved model, plant and design (.mat/.npz/.h5).")
def model_export_cli(
    config: ConfigArg,
    fmt: Annotated[ModelFormat, typer.Option("--format", "-f", case_sensitive=False,
                                             help="File format (mat: MATLAB v5).")] = ModelFormat.mat,
    out: OutOpt = OUT,
    design: Annotated[Optional[bool], typer.Option(
        "--design/--no-design", show_default="when the config has one",
        help="Include the OCM design (K_lqr, L, P, A_ref, …); --design: fail without one.")] = None,
) -> None:
    """Write NAME_models.FORMAT: the controller model, the perturbed plant and the design.

    Variables model_A …, plant_A … and, for a linear model config, the OCM design
    (K_lqr, L, P, A_ref, K_ad_inf, A_0, A_1 of A_cl∞; see docs/cli.md).
    """
    with user_errors():
        from ..workflows.model_export import model_export

        path = model_export(config=config, fmt=fmt.value, out_dir=out, design=design,
                            note=lambda text: typer.echo(f"note: {text}", err=True))
    typer.echo(f"wrote {path}")
