"""Command-line interface (typer).  Each command parses arguments and calls a workflow.

User errors (:class:`ocmsweep.errors.OcmSweepError`) are printed as one line
``error: key: message`` on stderr with exit status 2 (see :func:`._common.user_errors`);
typer's own usage errors (``--jobs abc``, an unknown option, a missing CONFIG) take the same
one-line form and Python warnings are not printed (see :mod:`._errors`).
"""

from __future__ import annotations

import os

import typer

from ._errors import OneLineErrors

__all__ = ["app", "main"]

app = typer.Typer(cls=OneLineErrors, add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  rich_markup_mode="rich", context_settings={"help_option_names": ["-h", "--help"]},
                  help="Analyse Optimal Control Modification (OCM) adaptive control.")


def _version(value: bool) -> None:
    if value:
        from .. import __version__

        typer.echo(f"ocmsweep {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: bool = typer.Option(False, "--version", "-V", is_eager=True,
                                       callback=_version, help="Print the version and exit.")
          ) -> None:
    """Analyse Optimal Control Modification (OCM) adaptive control.

    Every command reads a YAML config, writes its results under --out and prints a table,
    CSV or JSON (--format).  See docs/cli.md.
    """


def main() -> None:
    """Console-script entry point (figures are drawn off-screen: a non-interactive backend)."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    _matplotlib_config_dir()
    app(prog_name="ocmsweep")         # OneLineErrors: one-line usage errors, exit codes


def _matplotlib_config_dir() -> None:
    """A writable ``MPLCONFIGDIR`` when matplotlib's own (``~/.config/matplotlib``) is not.

    matplotlib then falls back to a new temporary directory per process and prints a
    two-line warning on stderr; a per-user folder in the temporary directory (mode 0700)
    is quieter and keeps its font cache.  A user's ``MPLCONFIGDIR`` is left alone.
    """
    import tempfile

    if os.environ.get("MPLCONFIGDIR"):
        return
    base = os.environ.get("XDG_CONFIG_HOME") or os.path.join(os.path.expanduser("~"), ".config")
    own = os.path.join(base, "matplotlib")
    try:
        os.makedirs(own, exist_ok=True)
        if os.access(own, os.W_OK | os.X_OK):
            return
    except OSError:
        pass
    tmp = os.path.join(tempfile.gettempdir(), f"ocmsweep-matplotlib-{os.getuid()}")
    try:
        os.makedirs(tmp, mode=0o700, exist_ok=True)
        st = os.stat(tmp)
        if st.st_uid == os.getuid() and not st.st_mode & 0o022:
            os.environ["MPLCONFIGDIR"] = tmp
    except OSError:
        pass


from . import delay_margin as _delay_margin  # noqa: E402,F401  (registers the commands)
from . import simulate as _simulate  # noqa: E402,F401
from . import lyapunov as _lyapunov  # noqa: E402,F401
from . import region as _region  # noqa: E402,F401
from . import flutter as _flutter  # noqa: E402,F401
from . import suppression as _suppression  # noqa: E402,F401
from . import export as _export  # noqa: E402,F401
from . import tune as _tune  # noqa: E402,F401
