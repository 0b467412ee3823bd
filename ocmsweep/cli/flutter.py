"""``ocmsweep flutter`` and ``ocmsweep model export``: parse arguments, call workflows."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from . import app
from ._common import (JOBS, OUT, BackendName, BackendOpt, ChunkSizeOpt, ConfigArg, FormatOpt,
                      JobsOpt, JsonOpt, ModelFormat, NoPlotOpt, OutOpt, ProgressOpt, ResumeOpt,
                      SchedulerOpt, user_errors)

__all__ = ["flutter_cli", "model_export_cli"]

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
    \f
    Calls :func:`ocmsweep.workflows.flutter.flutter` and prints :func:`~ocmsweep.workflows.flutter.flutter_tables` of
    its summary (or the summary itself with ``--format json``).  For the aircraft the map
    runs one altitude per item (``--jobs``, ``--backend``, ``--resume`` apply); the wing's
    flutter-speed search runs in this process (``--backend dask`` is refused).

    Examples
    --------
    In a shell::

        $ ocmsweep flutter configs/gtm_flutter.yaml --out results     # Fig. 11

    The Goland wing at sea level: flutter at 137.7 m/s and 69.4 rad/s (published
    137.2 m/s at 70.7 rad/s; strip-theory codes give 135-141 m/s, docs/ase_model.md):

    >>> import tempfile
    >>> from typer.testing import CliRunner
    >>> from ocmsweep.cli import app
    >>> out = tempfile.mkdtemp()
    >>> res = CliRunner().invoke(app, ["flutter", "configs/goland.yaml", "--out", out,
    ...                                "--no-plot", "--format", "csv"])
    >>> res.exit_code
    0
    >>> print(res.stdout, end="")                        # doctest: +ELLIPSIS
    density,flutter_speed,flutter_omega,divergence_speed
    1.225,137.69...,69.40...,252.7...
    >>> res = CliRunner().invoke(app, ["flutter", "configs/scalar.yaml", "--out", out])
    >>> print(res.exit_code, res.stderr, end="")
    2 error: model.builtin: flutter needs a built-in ASE model (model.builtin: gtm_like or wing)
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..workflows.flutter import flutter, flutter_tables

        with reporter("flutter", enabled=progress) as rep:
            run = flutter(config=config, out_dir=out, jobs=jobs, plot=not no_plot,
                          backend=backend.value, scheduler=scheduler, chunk_size=chunk_size,
                          resume=resume, progress=rep, status=rep.status)
        emit(f, summary=run.summary, tables=flutter_tables(run.summary),
             files=[run.h5_path, *run.png_paths])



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
    \f
    Calls :func:`ocmsweep.workflows.model_export.model_export` and prints ``wrote PATH``.
    The plant is the config's plant with ``plant.perturbation`` applied (sweep axes are
    not).  The design variables are ``design_K_lqr``, ``design_L``, ``design_P``,
    ``design_A_ref``, ``design_K_ad_inf_unit``, ``design_G_x``, ``design_A_0``,
    ``design_A_1`` (A_cl∞ = A_0 + s A_1, Eq. 18) and ``design_rho``; in ``h5`` they form
    the group ``design``.

    Examples
    --------
    In a shell::

        $ ocmsweep model export configs/two_state.yaml --format mat --out results

    The scalar system of Eqs. (19)-(21): the file holds the paper's printed gains
    k_lqr = 1.3874 and l = 2.4142:

    >>> import tempfile
    >>> import numpy as np
    >>> from typer.testing import CliRunner
    >>> from ocmsweep.cli import app
    >>> out = tempfile.mkdtemp()
    >>> res = CliRunner().invoke(app, ["model", "export", "configs/scalar.yaml",
    ...                                "--format", "npz", "--out", out])
    >>> print(res.exit_code, res.stdout, end="")         # doctest: +ELLIPSIS
    0 wrote .../scalar_models.npz
    >>> z = np.load(f"{out}/scalar_models.npz")
    >>> z["design_K_lqr"].round(4), z["design_L"].round(4)
    (array([[1.3874]]), array([[2.4142]]))
    """
    with user_errors():
        from ..workflows.model_export import model_export

        written = model_export(config=config, fmt=fmt.value, out_dir=out, design=design,
                               note=lambda text: typer.echo(f"note: {text}", err=True))
    typer.echo(f"wrote {written.path}")
