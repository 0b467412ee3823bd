"""``ocmsweep export`` (results and designs to MATLAB) and ``ocmsweep schema``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from . import app
from ._common import ExportFormat, user_errors

__all__ = ["export_cli", "export_mat_cli", "schema_cli"]

_Source = Annotated[Path, typer.Argument(
    help="A result file (.h5) or a YAML config (.yaml: its models and design).",
    show_default=False)]
_MatOut = Annotated[Optional[Path], typer.Option(
    "--out", "-o", show_default="beside the result; results/ for a config",
    help="A .mat file name, or a directory for STEM.mat.")]
_Design = Annotated[Optional[bool], typer.Option(
    "--design/--no-design", show_default="when the config has one",
    help="With a config: include the OCM design (--design: fail without one).")]


@app.command("export", short_help="Convert a result file (or a config's design) to MATLAB .mat.")
def export_cli(source: _Source, out: _MatOut = None,
               fmt: Annotated[ExportFormat, typer.Option("--format", "-f", case_sensitive=False,
                                                         help="Target format.")] = ExportFormat.mat,
               design: _Design = None) -> None:
    """Convert a result file (.h5) to MATLAB .mat, or export a config's models and design.

    A result file: one variable per dataset, file attributes in the struct attrs, per-variable
    units, long_name and dimension names in meta.VARIABLE.  A config: model_*, plant_* and the
    design (design_K_lqr, design_L, design_P, design_A_ref, design_K_ad_inf_unit, design_A_0,
    design_A_1, ...), the same file as model export --format mat.
    """
    with user_errors():
        from ..workflows.model_export import export_mat

        path = export_mat(source=source, out=out, design=design,
                          note=lambda text: typer.echo(f"note: {text}", err=True))
    typer.echo(f"wrote {path}")


@app.command("export-mat", short_help="Same as export --format mat.")
def export_mat_cli(source: _Source, out: _MatOut = None, design: _Design = None) -> None:
    """Same as ``ocmsweep export SOURCE --format mat``."""
    export_cli(source=source, out=out, fmt=ExportFormat.mat, design=design)


@app.command("schema", short_help="Print the config's JSON Schema (for editor completion).")
def schema_cli(
    out: Annotated[Optional[Path], typer.Option("--out", "-o", show_default="stdout",
                                                help="Write the schema to this file.")] = None,
) -> None:
    """Print the JSON Schema of the YAML config (pydantic), for editor completion.

    For example, in VS Code with the YAML extension: ocmsweep schema -o ocmsweep.schema.json,
    then put "# yaml-language-server: $schema=ocmsweep.schema.json" at the top of a config.
    """
    import json

    with user_errors():
        from ..config.spec import Config

        schema = Config.model_json_schema()
        schema.setdefault("$schema", "https://json-schema.org/draft/2020-12/schema")
        schema.setdefault("title", "ocmsweep config")
        text = json.dumps(schema, indent=2, ensure_ascii=False) + "\n"
        if out is None:
            typer.echo(text, nl=False)
            return
        from ..io.hdf5 import atomic_path, ensure_out_dir

        ensure_out_dir(out.parent)
        with atomic_path(out) as tmp:
            Path(tmp).write_text(text)
    typer.echo(f"wrote {out}", err=True)
