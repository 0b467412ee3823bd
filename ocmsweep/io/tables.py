"""Tables of results: one model (title, columns, rows of raw values) for every output form.

The CLI renders a :class:`TableData` as a rich table, CSV or (through the summary) JSON; the
studies' ``repr`` and ``_repr_html_`` show the same rows.  Column headers of declared
variables come from :data:`ocmsweep.io.declarations.LABELS`, their CSV names are the
variable names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

__all__ = ["Column", "TableData", "num_text", "param_text", "scenario_columns",
           "fmt_interval", "declared_column", "table_text", "convergence_text"]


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


def num_text(v, spec: str = ".6g") -> str:
    """A cell: ``None`` → "—", ±inf → "∞", bool → yes/no, numbers with ``spec``.

    Parameters
    ----------
    v : object
        The raw cell value.  Python ``int`` and ``float`` (NumPy ``float64`` too) are
        formatted with ``spec``; anything else that is not ``None`` or a bool is shown
        with ``str(v)``.
    spec : str, optional
        Format specification of :func:`format` (default ``".6g"``: 6 significant digits).

    Returns
    -------
    str
        The table text.

    Examples
    --------
    >>> [num_text(v) for v in (None, True, float("inf"), -float("inf"), 3, 1 / 3, "x")]
    ['—', 'yes', '∞', '-∞', '3', '0.333333', 'x']
    >>> num_text(2 / 3, ".3f")
    '0.667'
    """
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
    """A scenario-axis value (``None``: the axis value ``none``, e.g. no LTR).

    Parameters
    ----------
    v : float or None
        The value of one extra sweep axis (``rho``, ``delta_A``, ...) in a scenario.

    Returns
    -------
    str
        ``"none"`` for ``None``, else ``format(v, "g")``.

    Examples
    --------
    >>> param_text(None), param_text(1e-4), param_text(0.05)
    ('none', '0.0001', '0.05')
    """
    return "none" if v is None else f"{v:g}"


def scenario_columns(params_list: Sequence[dict]) -> tuple[list[Column], list[list]]:
    """One column per extra sweep axis (none when there are no extra axes) and their cells.

    Parameters
    ----------
    params_list : sequence of dict
        One ``{axis name: value}`` dict per table row (the ``params`` of each scenario
        or point of a summary); the axis names (and their order) are those of the first.

    Returns
    -------
    columns : list of Column
        One column per axis, header and CSV name the axis name, cells through
        :func:`param_text`.
    cells : list of list
        Per row, the raw axis values in column order (a missing axis: ``None``).

    Examples
    --------
    >>> cols, cells = scenario_columns([{"rho": None}, {"rho": 1e-4}])
    >>> [c.header for c in cols], cells
    (['rho'], [[None], [0.0001]])
    >>> [cols[0].fmt(row[0]) for row in cells]
    ['none', '0.0001']
    >>> scenario_columns([{}, {}])
    ([], [[], []])
    """
    names = list(params_list[0]) if params_list else []
    cols = [Column(n, n, param_text) for n in names]
    return cols, [[p.get(n) for n in names] for p in params_list]


def fmt_interval(iv) -> str:
    """``(lo, hi)`` with ``hi`` ``None`` shown as ∞ (and a ``None`` lower bound as 0).

    The table text of one stable interval of ν (the JSON encoding's ``[lo, null]`` is
    ``(lo, ∞)``); the bounds are printed with 6 significant digits.

    Parameters
    ----------
    iv : sequence of two float or None
        ``(lo, hi)``: lower and upper bound of the interval.  ``hi = None`` means +∞,
        ``lo = None`` means 0.

    Returns
    -------
    str
        ``"(lo, hi)"`` with ``format(x, ".6g")`` bounds.

    Examples
    --------
    >>> fmt_interval((0.0, None))
    '(0, ∞)'
    >>> fmt_interval((1.1767434, 2.0))
    '(1.17674, 2)'
    >>> fmt_interval((None, 6.8629150101524))
    '(0, 6.86292)'
    """
    lo, hi = iv
    return f"({'0' if lo is None else f'{lo:.6g}'}, {'∞' if hi is None else f'{hi:.6g}'})"




def declared_column(name: str, fmt: Callable[[Any], str] | None = None) -> Column:
    """The column of a declared variable: header its table label, CSV name the variable name.

    Parameters
    ----------
    name : str
        A variable with a label in :data:`ocmsweep.io.declarations.LABELS`.
    fmt : callable, optional
        How a raw cell reads in the table (default :func:`num_text`).

    Returns
    -------
    Column

    Examples
    --------
    >>> c = declared_column("model_difference_norm")
    >>> c.header, c.csv
    ('‖G_p − G_c‖_σ2', 'model_difference_norm')
    """
    from .declarations import LABELS
    return Column(LABELS[name], name, fmt or num_text)


def table_text(table: TableData, max_rows: int | None = None) -> tuple[list, list]:
    """Headers and rows of text of ``table`` (cells through each column's ``fmt``).

    Parameters
    ----------
    table : TableData
        The table.
    max_rows : int, optional
        Rows kept (default all).

    Returns
    -------
    headers, rows : list of str, list of list of str

    Examples
    --------
    >>> table_text(TableData("t", [Column("ν", "nu")], [[0.5], [math.inf]]))
    (['ν'], [['0.5'], ['∞']])
    """
    rows = table.rows if max_rows is None else table.rows[:max_rows]
    return ([c.header for c in table.columns],
            [[c.fmt(v) for v, c in zip(row, table.columns)] for row in rows])


def convergence_text(cv) -> str:
    """A result's ``convergence`` JSON for tables: converged or not, and by how much.

    Parameters
    ----------
    cv : dict or None
        ``{"dt", "dt_check", "max_relative_change", "converged"}``
        (:meth:`ocmsweep.core.convergence.Convergence.to_dict`), or None (not checked).

    Returns
    -------
    str

    Examples
    --------
    >>> convergence_text({"dt": 5e-4, "dt_check": 1e-3, "max_relative_change": 0.002,
    ...                   "converged": True})
    'yes, 0.2 % against 2 dt'
    >>> convergence_text({"dt": 5e-4, "dt_check": 1e-3, "max_relative_change": None,
    ...                   "converged": False})
    'NOT CONVERGED, verdict changes against 2 dt'
    >>> convergence_text(None)
    'not checked'
    """
    if cv is None:
        return "not checked"
    mrc = cv["max_relative_change"]
    change = "verdict changes" if mrc is None else f"{100 * mrc:.2g} %"
    return ("yes, " if cv["converged"] else "NOT CONVERGED, ") + change + " against 2 dt"
