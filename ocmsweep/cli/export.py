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
    \f
    Calls :func:`ocmsweep.workflows.model_export.export_mat` and prints ``wrote PATH``
    on stdout.

    Examples
    --------
    In a shell::

        $ ocmsweep export results/two_state.h5              # results/two_state.mat
        $ ocmsweep export configs/two_state.yaml -o two_state_design.mat

    A config's design: the scalar system's K_lqr = 1.3874 (Eqs. 19-21):

    >>> import tempfile
    >>> from scipy.io import loadmat
    >>> from typer.testing import CliRunner
    >>> from ocmsweep.cli import app
    >>> out = tempfile.mkdtemp()
    >>> res = CliRunner().invoke(app, ["export", "configs/scalar.yaml",
    ...                                "--out", f"{out}/scalar.mat"])
    >>> print(res.exit_code, res.stdout, end="")         # doctest: +ELLIPSIS
    0 wrote .../scalar.mat
    >>> loadmat(f"{out}/scalar.mat")["design_K_lqr"].round(4)
    array([[1.3874]])
    >>> res = CliRunner().invoke(app, ["export", "missing.h5"])
    >>> print(res.exit_code, res.stderr, end="")
    2 error: RESULT: no such result file: missing.h5
    """
    with user_errors():
        from ..workflows.model_export import export_mat

        path = export_mat(source=source, out=out, design=design,
                          note=lambda text: typer.echo(f"note: {text}", err=True))
    typer.echo(f"wrote {path}")


@app.command("export-mat", short_help="Same as export --format mat.")
def export_mat_cli(source: _Source, out: _MatOut = None, design: _Design = None) -> None:
    """Same as ``ocmsweep export SOURCE --format mat``.
    \f
    Examples
    --------
    In a shell::

        $ ocmsweep export-mat results/two_state.h5 --out matlab/

    >>> import tempfile
    >>> from typer.testing import CliRunner
    >>> from ocmsweep.cli import app
    >>> out = tempfile.mkdtemp()
    >>> res = CliRunner().invoke(app, ["export-mat", "configs/scalar.yaml", "--out", out,
    ...                                "--no-design"])
    >>> print(res.exit_code, res.stdout, end="")         # doctest: +ELLIPSIS
    0 wrote .../scalar_models.mat
    """
    export_cli(source=source, out=out, fmt=ExportFormat.mat, design=design)


@app.command("schema", short_help="Print the config's JSON Schema (for editor completion).")
def schema_cli(
    out: Annotated[Optional[Path], typer.Option("--out", "-o", show_default="stdout",
                                                help="Write the schema to this file.")] = None,
) -> None:
    """Print the JSON Schema of the YAML config (pydantic), for editor completion.

    For example, in VS Code with the YAML extension: ocmsweep schema -o ocmsweep.schema.json,
    then put "# yaml-language-server: $schema=ocmsweep.schema.json" at the top of a config.
    \f
    The schema is pydantic's ``Config.model_json_schema()`` with a ``$schema`` key
    (draft 2020-12) added.

    Examples
    --------
    In a shell::

        $ ocmsweep schema -o ocmsweep.schema.json

    >>> import json
    >>> from typer.testing import CliRunner
    >>> from ocmsweep.cli import app
    >>> res = CliRunner().invoke(app, ["schema"])
    >>> schema = json.loads(res.stdout)
    >>> schema["$schema"]
    'https://json-schema.org/draft/2020-12/schema'
    >>> "sweep" in schema["properties"], schema["additionalProperties"]
    (True, False)
    """
    import json

    with user_errors():
        from ..config.spec import Config

        schema = Config.model_json_schema()
        schema.setdefault("$schema", "https://json-schema.org/draft/2020-12/schema")
        schema["title"] = "ocmsweep config"          # pydantic's default is the class name
        text = json.dumps(schema, indent=2, ensure_ascii=False) + "\n"
        if out is None:
            typer.echo(text, nl=False)
            return
        from ..io.hdf5 import atomic_path, ensure_out_dir

        ensure_out_dir(out.parent)
        with atomic_path(out) as tmp:
            Path(tmp).write_text(text)
    typer.echo(f"wrote {out}", err=True)
