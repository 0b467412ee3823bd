"""What a command prints on stdout: one table model rendered as a table, CSV or JSON.

* ``table``: rich tables on a terminal; when stdout is not a terminal (a pipe, a log, CI) the
  same tables at their natural width (never cut to 80 columns, no colour).
* ``csv``: each table as CSV with snake_case headers and raw numbers (full precision, ``inf``
  for +∞, empty for none); several tables are separated by a blank line and each is preceded
  by a ``# title`` line; a list cell (intervals) holds its JSON text (``null``: +∞).
* ``json``: the workflow's summary in the encoding of :mod:`ocmsweep.io.jsonenc`, plus
  ``"files"``: the files this run produced.

Files written are listed at the end: after the table on stdout (``wrote PATH``), in
``"files"`` for JSON, on stderr for CSV (so stdout stays one CSV document).
"""

from __future__ import annotations

import csv
import io
import math
import sys
from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Sequence

from ._common import OutputFormat

__all__ = ["Column", "TableData", "resolve_format", "emit", "param_text", "scenario_columns",
           "num_text"]


@dataclass(frozen=True)
class Column:
    """A column: rich header, CSV header, and how a raw cell reads in the table."""

    header: str
    csv: str
    fmt: Callable[[Any], str] = field(default=lambda v: num_text(v))


@dataclass(frozen=True)
class TableData:
    """Title, columns and rows of raw values (numbers, strings, bools, ``None``)."""

    title: str
    columns: Sequence[Column]
    rows: Sequence[Sequence[Any]]


def resolve_format(fmt: Optional[OutputFormat], json_flag: bool) -> OutputFormat:
    """``--json`` is ``--format json``; both given and different is a usage error."""
    from ..errors import ConfigError

    if json_flag:
        if fmt not in (None, OutputFormat.json):
            raise ConfigError(f"--json contradicts --format {fmt.value}", key="--format")
        return OutputFormat.json
    return fmt or OutputFormat.table


def emit(fmt: OutputFormat, *, summary: dict, tables: Sequence[TableData] = (),
         notes: Sequence[str] = (), files: Sequence = ()) -> None:
    """Print the command's output on stdout in ``fmt`` (see the module docstring)."""
    files = [str(p) for p in files if p is not None]
    if fmt == OutputFormat.json:
        from ..io.jsonenc import dumps

        sys.stdout.write(dumps({**summary, "files": files}) + "\n")
        return
    if fmt == OutputFormat.csv:
        buf = io.StringIO()
        for k, t in enumerate(tables):
            if len(tables) > 1:
                buf.write(("\n" if k else "") + f"# {t.title}\n")
            w = csv.writer(buf, lineterminator="\n")
            w.writerow([c.csv for c in t.columns])
            for row in t.rows:
                w.writerow([_csv_cell(v, c) for v, c in zip(row, t.columns)])
        sys.stdout.write(buf.getvalue())
        for p in files:
            sys.stderr.write(f"wrote {p}\n")
        return
    console = _stdout_console()
    from rich.markup import escape
    from rich.table import Table

    for t in tables:
        console.print(escape(t.title), soft_wrap=True, highlight=False)   # never wrapped
        rt = Table()
        for c in t.columns:
            rt.add_column(escape(c.header), overflow="fold", no_wrap=not console.is_terminal)
        for row in t.rows:
            rt.add_row(*(escape(c.fmt(v)) for v, c in zip(row, t.columns)))
        console.print(rt)
    for line in notes:
        console.print(escape(line), soft_wrap=True)
    for p in files:
        console.print(escape(f"wrote {p}"), soft_wrap=True, highlight=False)


def num_text(v, spec: str = ".6g") -> str:
    """A cell: ``None`` → "—", ±inf → "∞", bool → yes/no, numbers with ``spec``."""
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and math.isinf(v):
            return "∞" if v > 0 else "-∞"
        return format(v, spec)
    return str(v)


def param_text(v) -> str:
    """A scenario-axis value (``None``: the axis value ``none``, e.g. no LTR)."""
    return "none" if v is None else f"{v:g}"


def scenario_columns(params_list: Sequence[dict]) -> tuple[list[Column], list[list]]:
    """One column per extra sweep axis (none when there are no extra axes) and their cells."""
    names = list(params_list[0]) if params_list else []
    cols = [Column(n, n, param_text) for n in names]
    return cols, [[p.get(n) for n in names] for p in params_list]


def _csv_cell(v, col: Column) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "inf" if v == math.inf else ("-inf" if v == -math.inf else repr(v))
    if isinstance(v, str):
        return v
    from ..io.jsonenc import dumps

    return dumps(v, indent=None)            # lists (intervals): their JSON text


def _stdout_console():
    from rich.console import Console

    probe = Console(file=sys.stdout)
    if probe.is_terminal:
        return probe
    return Console(file=sys.stdout, width=100_000, no_color=True, highlight=False,
                   emoji=False, force_terminal=False)
