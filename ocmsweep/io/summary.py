"""JSON summaries read off the declared variables (:class:`~ocmsweep.io.variables.ResultData`).

A command's summary (``--json``, ``summary_json`` in the HDF5 file) is a few top-level
values and a list of rows (one per scenario, point or case).  :func:`summary_rows` builds
the rows from a result's declaration: one row per index of the row dims, each selected
variable at that index, encoded by its declared ``json`` rule (:func:`json_value`, the rules
of :mod:`ocmsweep.io.jsonenc`), ragged variables cut at their declared ``count``.  Each
result kind only chooses its headline variables (``*_SUMMARY`` in
:mod:`ocmsweep.io.declarations`), so the summary, the tables (built from it), the file and
``to_xarray()`` hold the same values under the same names.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .jsonenc import number, optional, upper
from .variables import ResultData, Variable

__all__ = ["json_value", "summary_rows", "summary_values"]


def _finite(x):
    f = float(x)
    return f if math.isfinite(f) else None


_FLOAT = {"number": number, "upper": upper, "optional": optional, "finite": _finite}
_TRISTATE = {-1: None, 0: False, 1: True}


def json_value(v: Variable, x):
    """One value (or array of values) of ``v`` as its JSON summary has it.

    Parameters
    ----------
    v : Variable
        The declared variable (its dtype, ``flags`` and ``json`` rule).
    x : scalar or numpy.ndarray
        Values of ``v`` (an array becomes nested lists).

    Returns
    -------
    object
        bool for a boolean, the flag meaning (or ``None``/``False``/``True`` with
        ``json="bool_or_null"``) for a flag, ``int`` for an integer, ``str`` for text and for
        a float the number by the ``json`` rule.

    Raises
    ------
    ValueError
        A non-finite value where the rule wants a number.

    Examples
    --------
    >>> v = Variable("t_d", ("nu",), np.array([0.1, np.inf]), "s", "t_d", json="upper")
    >>> json_value(v, v.values)
    [0.1, None]
    >>> s = Variable("st", (), np.int8(1), "1", "st", flags=((0, "ok"), (1, "none")))
    >>> json_value(s, s.values)
    'none'
    """
    a = np.asarray(x)
    if a.ndim:
        return [json_value(v, e) for e in a]
    if a.dtype == bool:
        return bool(a)
    if v.flags is not None:
        if v.json == "bool_or_null":
            return _TRISTATE[int(a)]
        return dict(v.flags)[int(a)]
    kind = a.dtype.kind
    if kind in "iu":
        return int(a)
    if kind in "USO":
        return str(a)
    return _FLOAT[v.json](a)


def _at(d: ResultData, v: Variable, index: dict):
    """``v`` at the row ``index`` ({dim: position}); a ragged variable cut at its count."""
    vals = np.asarray(v.values)
    key = tuple(index[dim] if dim in index else slice(None) for dim in v.dims)
    out = vals[key] if key else vals
    if v.count is not None:
        c = d.variable(v.count)
        n = int(np.asarray(c.values)[tuple(index[dim] for dim in c.dims)])
        out = out[:n]
    return out


def summary_rows(d: ResultData, dims: Sequence[str], keys: Sequence,
                 params: Sequence[str] = ()) -> list:
    """One dict per index of ``dims`` (C order in the order given) with the ``keys``.

    Parameters
    ----------
    d : ResultData
        The declared result.
    dims : sequence of str
        The row dims (each a dim of ``d``); none: one row.
    keys : sequence of str or (str, str)
        A variable name (also the key), ``(key, variable name)``, or ``"params"``: a dict of
        the coordinates ``params`` at the row (the scenario's axis values).
    params : sequence of str
        Coordinates collected under ``"params"``.

    Returns
    -------
    list of dict

    Examples
    --------
    >>> nu = Variable("nu", ("nu",), np.array([0.5, 1.0]), "1", "nu")
    >>> td = Variable("td", ("nu",), np.array([0.1, np.inf]), "s", "t_d", json="upper")
    >>> summary_rows(ResultData("x", (nu,), (td,)), ["nu"], ["nu", ("delay", "td")])
    [{'nu': 0.5, 'delay': 0.1}, {'nu': 1.0, 'delay': None}]
    """
    sizes = [np.asarray(d[dim]).size for dim in dims]
    rows = []
    for idx in np.ndindex(*sizes):
        index = dict(zip(dims, idx))
        row = {}
        for k in keys:
            if k == "params":
                row["params"] = {p: json_value(d.variable(p), _at(d, d.variable(p), index))
                                 for p in params}
                continue
            key, name = (k, k) if isinstance(k, str) else k
            v = d.variable(name)
            row[key] = json_value(v, _at(d, v, index))
        rows.append(row)
    return rows


def summary_values(d: ResultData, keys: Sequence) -> dict:
    """The single row of the variables ``keys`` without dims (see :func:`summary_rows`).

    Parameters
    ----------
    d : ResultData
    keys : sequence of str or (str, str)

    Returns
    -------
    dict
    """
    return summary_rows(d, (), keys)[0]
