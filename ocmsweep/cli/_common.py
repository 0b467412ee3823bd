"""Shared CLI pieces: the options every command declares the same way, user errors.

Every option that means the same thing on several commands is declared once here as an
``Annotated`` alias (same name, same help, same default constant), so ``--jobs`` defaults to
:data:`JOBS` everywhere, ``--out`` to :data:`OUT` and so on.  Output rendering lives in
:mod:`._output`, progress in :mod:`._progress`.  Nothing heavy is imported here (``--help``
must stay fast): numpy, scipy and the sweeps are imported inside the commands.
"""

from __future__ import annotations

import contextlib
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..defaults import JOBS, OUT_DIR
from ..errors import OcmSweepError
from ..io.tables import convergence_text, fmt_interval

__all__ = ["BackendName", "DelayMethod", "OutputFormat", "ModelFormat", "ExportFormat",
           "OUT", "JOBS", "ConfigArg", "OutOpt", "JobsOpt", "JsonOpt", "FormatOpt",
           "ProgressOpt", "NoPlotOpt", "BackendOpt", "SchedulerOpt", "ChunkSizeOpt", "ResumeOpt",
           "fmt_interval", "print_json", "user_errors"]


class BackendName(str, Enum):
    """Where sweep chunks run."""

    loky = "loky"
    dask = "dask"


class DelayMethod(str, Enum):
    """How delay margins are computed (``delay.method``)."""

    auto = "auto"
    pencil = "pencil"
    frequency = "frequency"


class OutputFormat(str, Enum):
    """What a command prints on stdout."""

    table = "table"
    csv = "csv"
    json = "json"


class ModelFormat(str, Enum):
    """File formats of ``model export``."""

    mat = "mat"
    npz = "npz"
    h5 = "h5"


class ExportFormat(str, Enum):
    """File formats of ``export`` (a result file converted)."""

    mat = "mat"


#: Default output directory and worker count of every command (:mod:`ocmsweep.defaults`).
OUT = Path(OUT_DIR)

_SWEEP = "Sweep execution"
_OUTPUT = "Output"

ConfigArg = Annotated[Path, typer.Argument(help="YAML scenario file.", show_default=False)]
OutOpt = Annotated[Path, typer.Option("--out", "-o", help="Output directory (created if missing).",
                                      rich_help_panel=_OUTPUT)]
def _cap_jobs(value):
    """``--jobs`` capped at the CPUs this process may use, before anything is sized."""
    from ..sweeps.engine import cap_jobs

    return value if value is None else cap_jobs(value)


JobsOpt = Annotated[int, typer.Option("--jobs", "-j", min=1, callback=_cap_jobs,
                                      help="Parallel worker processes (at most the CPUs).",
                                      rich_help_panel=_SWEEP)]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print the JSON summary (= --format json).",
                                       rich_help_panel=_OUTPUT)]
FormatOpt = Annotated[Optional[OutputFormat], typer.Option(
    "--format", "-f", case_sensitive=False, rich_help_panel=_OUTPUT, show_default="table",
    help="stdout: table (full width when piped), csv or json.")]
ProgressOpt = Annotated[bool, typer.Option(
    "--progress/--no-progress", rich_help_panel=_OUTPUT,
    help="Progress on stderr: a bar with ETA on a terminal, else a line every 10 s.")]
NoPlotOpt = Annotated[bool, typer.Option("--no-plot", help="Do not write PNG figures.",
                                         rich_help_panel=_OUTPUT)]
BackendOpt = Annotated[BackendName, typer.Option(
    "--backend", case_sensitive=False, rich_help_panel=_SWEEP,
    help="loky: local processes; dask: a dask.distributed cluster (--scheduler).")]
SchedulerOpt = Annotated[Optional[str], typer.Option(
    "--scheduler", rich_help_panel=_SWEEP, help="Dask scheduler address, tcp://HOST:PORT.")]
ChunkSizeOpt = Annotated[Optional[int], typer.Option(
    "--chunk-size", min=1, rich_help_panel=_SWEEP, help="Items per saved chunk (the resume unit).")]
ResumeOpt = Annotated[bool, typer.Option("--resume", rich_help_panel=_SWEEP,
                                         help="Continue an interrupted sweep.")]
NoCheckOpt = Annotated[bool, typer.Option(
    "--no-check", rich_help_panel=_SWEEP,
    help="Skip the half-step rerun that checks convergence of time-domain results.")]


def _linalg_error():
    """``numpy.linalg.LinAlgError`` (numpy imported only when an error is being handled)."""
    import numpy as np

    return np.linalg.LinAlgError


@contextlib.contextmanager
def user_errors():
    """Turn :class:`OcmSweepError` into ``error: key: message`` on stderr and exit status 2.

    The message is always one line.  An operating-system error (disk full, permission denied
    on a file the workflow opens) and running out of memory are reported the same way:
    ``error: <file>: <reason>`` / ``error: memory: ...``, exit status 2; so is a numerical
    failure caused by values beyond floating-point range (an overflow, a ``LinAlgError``
    "Array must not contain infs or NaNs"): ``error: numerics: ...``.
    """
    try:
        yield
    except OcmSweepError as exc:
        typer.echo(f"error: {_one_line(str(exc))}", err=True)
        raise typer.Exit(code=exc.exit_code) from None
    except MemoryError:
        typer.echo("error: memory: out of memory; use a smaller grid or fewer points",
                   err=True)
        raise typer.Exit(code=2) from None
    except (OverflowError, FloatingPointError, _linalg_error()) as exc:   # out-of-range input
        why = _one_line(str(exc) or type(exc).__name__)
        typer.echo(f"error: numerics: {why}; the model, plant, weights or settings hold values "
                   "beyond floating-point range", err=True)
        raise typer.Exit(code=2) from None
    except OSError as exc:
        where = exc.filename if exc.filename is not None else "io"
        typer.echo(f"error: {where}: {_one_line(exc.strerror or str(exc))}", err=True)
        raise typer.Exit(code=2) from None
    except KeyboardInterrupt:
        typer.echo("error: interrupted", err=True)
        raise typer.Exit(code=130) from None


def print_json(obj) -> None:
    """Print ``obj`` on stdout in the encoding of :mod:`ocmsweep.io.jsonenc`.

    Parameters
    ----------
    obj : object
        A summary: dicts, lists, numbers (NumPy scalars and arrays too), strings, ``None``
        -- anything :func:`ocmsweep.io.jsonenc.dumps` accepts.  It is written indented by
        2, followed by a newline, to ``sys.stdout``.

    Raises
    ------
    ValueError
        If ``obj`` holds a NaN or ±∞ (the encoding has no token for them; write an upper
        bound +∞ as ``None``).
    TypeError
        If ``obj`` holds a value the encoding cannot represent (e.g. a ``set``).

    Examples
    --------
    >>> import numpy as np
    >>> print_json({"nu": np.float64(1.5), "n": np.int64(3), "ok": True})
    {
      "nu": 1.5,
      "n": 3,
      "ok": true
    }
    """
    import sys

    from ..io.jsonenc import dumps

    sys.stdout.write(dumps(obj) + "\n")


def _one_line(msg: str) -> str:
    return "; ".join(line.strip() for line in msg.splitlines() if line.strip())
