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
from typing import Optional, Sequence

from ..io.tables import Column, TableData, num_text, param_text, scenario_columns
from ._common import OutputFormat

__all__ = ["Column", "TableData", "resolve_format", "emit", "param_text", "scenario_columns",
           "num_text"]


def resolve_format(fmt: Optional[OutputFormat], json_flag: bool) -> OutputFormat:
    """``--json`` is ``--format json``; both given and different is a usage error.

    Parameters
    ----------
    fmt : OutputFormat or None
        The ``--format`` option (``None``: not given).
    json_flag : bool
        The ``--json`` flag.

    Returns
    -------
    OutputFormat
        ``json`` when ``json_flag`` is set, else ``fmt``, else ``table``.

    Raises
    ------
    ConfigError
        ``--format``: when ``--json`` is given with a ``--format`` other than ``json``.

    Examples
    --------
    >>> from ocmsweep.cli._common import OutputFormat
    >>> resolve_format(None, False).value, resolve_format(None, True).value
    ('table', 'json')
    >>> resolve_format(OutputFormat.csv, False).value
    'csv'
    >>> resolve_format(OutputFormat.csv, True)
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: --format: --json contradicts --format csv
    """
    from ..errors import ConfigError

    if json_flag:
        if fmt not in (None, OutputFormat.json):
            raise ConfigError(f"--json contradicts --format {fmt.value}", key="--format")
        return OutputFormat.json
    return fmt or OutputFormat.table


def emit(fmt: OutputFormat, *, summary: dict, tables: Sequence[TableData] = (),
         notes: Sequence[str] = (), files: Sequence = ()) -> None:
    """Print the command's output on stdout in ``fmt`` (see the module docstring).

    Parameters
    ----------
    fmt : OutputFormat
        ``table``: each table's title and a rich table (cells through ``Column.fmt``),
        then ``notes`` and ``wrote PATH`` lines; ``csv``: the tables as CSV (raw values,
        ``Column.csv`` headers, a ``# title`` line before each when there are several),
        ``wrote PATH`` on stderr; ``json``: ``summary`` plus ``"files"``.
    summary : dict
        The workflow's JSON summary (only printed for ``json``).
    tables : sequence of TableData, optional
        The tables of ``table`` and ``csv`` output (default: none).
    notes : sequence of str, optional
        Extra lines after the tables (``table`` only; default: none).
    files : sequence of str or Path, optional
        Files the run wrote (``None`` entries are skipped; default: none).

    Raises
    ------
    ValueError
        For ``json``, if ``summary`` holds a NaN or ±∞ (see :mod:`ocmsweep.io.jsonenc`).

    Examples
    --------
    >>> import math
    >>> from ocmsweep.cli._common import OutputFormat
    >>> t = TableData("demo", [Column("ν", "nu"), Column("stable", "stable")],
    ...               [[0.5, True], [math.inf, None]])
    >>> emit(OutputFormat.csv, summary={"name": "demo"}, tables=[t])
    nu,stable
    0.5,true
    inf,
    >>> emit(OutputFormat.json, summary={"name": "demo"}, files=["results/demo.h5"])
    {
      "name": "demo",
      "files": [
        "results/demo.h5"
      ]
    }
    >>> emit(OutputFormat.table, summary={}, tables=[t], notes=["a note"])
    demo
    ┏━━━━━┳━━━━━━━━┓
    ┃ ν   ┃ stable ┃
    ┡━━━━━╇━━━━━━━━┩
    │ 0.5 │ yes    │
    │ ∞   │ —      │
    └─────┴────────┘
    a note
    """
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
