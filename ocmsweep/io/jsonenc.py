"""The one JSON encoding of every command's summary (``--json``, ``summary_json`` in HDF5).

Rules (documented in ``docs/cli.md`` and checked by the schemas in ``docs/json/``):

* Numbers stay numbers.  A lower bound of 0 is ``0``; nothing finite is ever ``null``.
* ``null`` is used in exactly two documented ways, each field's schema says which:
  an **upper bound** ``null`` means +∞ (:func:`upper`, e.g. an interval ``[0, null]`` is
  ``(0, ∞)``); an **optional** value ``null`` means "none / not applicable" (:func:`optional`,
  e.g. no flutter in the Mach range, a crossing frequency that does not exist).
* Any other non-finite value is an error (:func:`number` raises), so no ``NaN``/``Infinity``
  token can be produced and none is silently turned into ``null``.
* Complex numbers are objects ``{"re": .., "im": ..}`` (:func:`complex_number`).
* Values common to a whole sweep sit at the top level, not in every entry.
* NumPy scalars and arrays become plain numbers and lists.
"""

from __future__ import annotations

import json
import math
from typing import Any, Iterable, Optional

__all__ = ["number", "upper", "optional", "interval", "intervals", "complex_number", "to_jsonable",
           "dumps", "write_summary_json"]


def number(v) -> float:
    """A finite number as a Python ``float`` (``int`` stays ``int``).

    Parameters
    ----------
    v : int, float or NumPy scalar
        The value.  Python and NumPy integers are returned as ``int``; anything else is
        converted with ``float(v)``.

    Returns
    -------
    int or float
        ``v`` as a plain Python number.

    Raises
    ------
    TypeError
        If ``v`` is a ``bool`` (a flag is not a number in a summary).
    ValueError
        If ``v`` is NaN or ±∞ (encode those with :func:`upper` or :func:`optional`).

    Examples
    --------
    >>> import numpy as np
    >>> number(0.0), number(3), number(np.int64(3)), number(np.float32(0.5))
    (0.0, 3, 3, 0.5)
    >>> number(float("nan"))
    Traceback (most recent call last):
    ...
    ValueError: non-finite value nan where the schema wants a number
    """
    if isinstance(v, bool):
        raise TypeError("a bool is not a number here")
    if isinstance(v, int):
        return v
    if hasattr(v, "dtype") and getattr(v.dtype, "kind", "") in "iu":
        return int(v)
    f = float(v)
    if not math.isfinite(f):
        raise ValueError(f"non-finite value {f!r} where the schema wants a number")
    return f


def upper(v) -> Optional[float]:
    """An upper bound: +∞ → ``None`` (JSON ``null``); NaN or −∞ is an error.

    Parameters
    ----------
    v : float or NumPy scalar
        Upper end of an interval, e.g. a delay margin t_d [s] or a stable ``nu`` bound;
        +∞ means unbounded.

    Returns
    -------
    float or None
        ``None`` for +∞, else ``float(v)`` (a finite value is returned as a ``float``, so
        an integer bound ``2`` becomes ``2.0``).

    Raises
    ------
    ValueError
        If ``v`` is NaN or −∞.

    Examples
    --------
    >>> upper(float("inf")), upper(2.5), upper(2)
    (None, 2.5, 2.0)
    >>> upper(float("-inf"))
    Traceback (most recent call last):
    ...
    ValueError: non-finite value -inf where the schema wants a number
    """
    f = float(v)
    if f == math.inf:
        return None
    return number(f)


def optional(v) -> Optional[float]:
    """A value that may not exist: ``None`` or NaN → ``None``; ±∞ is an error.

    Parameters
    ----------
    v : int, float, NumPy scalar or None
        A value that is "none / not applicable" when ``None`` or NaN, e.g. a flutter Mach
        outside the swept range or a crossing frequency ω [rad/s] that does not exist.

    Returns
    -------
    int, float or None
        ``None`` for ``None`` or NaN, else :func:`number` of ``v``.

    Raises
    ------
    ValueError
        If ``v`` is ±∞.

    Examples
    --------
    >>> optional(float("nan")), optional(None), optional(1)
    (None, None, 1)
    >>> optional(float("inf"))
    Traceback (most recent call last):
    ...
    ValueError: non-finite value inf where the schema wants a number
    """
    if v is None:
        return None
    if not isinstance(v, int) and math.isnan(float(v)):
        return None
    return number(v)


def interval(lo, hi) -> list:
    """``[lo, hi]`` with ``hi`` = +∞ as ``null``; ``lo`` is always a number (0 stays 0).

    Parameters
    ----------
    lo : int, float or NumPy scalar
        Lower end; must be finite (an unbounded-below ``nu`` interval starts at 0).
    hi : float or NumPy scalar
        Upper end; +∞ is encoded as ``None`` (see :func:`upper`).

    Returns
    -------
    list
        ``[number(lo), upper(hi)]``.

    Raises
    ------
    ValueError
        If ``lo`` is not finite, or ``hi`` is NaN or −∞.

    Examples
    --------
    >>> interval(0.0, float("inf"))
    [0.0, None]
    >>> interval(0, 1.17674)
    [0, 1.17674]
    """
    return [number(lo), upper(hi)]


def intervals(ivs: Iterable) -> list:
    """A union of intervals, each as :func:`interval`.

    Parameters
    ----------
    ivs : iterable of (lo, hi) pairs
        The intervals, e.g. the rows of a ``(k, 2)`` array of stable ``s`` or ``nu``
        intervals; their order is kept.

    Returns
    -------
    list of list
        ``[interval(lo, hi) for lo, hi in ivs]`` (empty for no interval).

    Raises
    ------
    ValueError
        As :func:`interval`, for a non-finite lower end or a NaN/−∞ upper end.

    Examples
    --------
    >>> intervals([(0.0, 1.5), (3.0, float("inf"))])
    [[0.0, 1.5], [3.0, None]]
    >>> intervals([])
    []
    """
    return [interval(lo, hi) for lo, hi in ivs]


def complex_number(z) -> dict:
    """``{"re": Re z, "im": Im z}``.

    Parameters
    ----------
    z : complex, float or NumPy scalar
        The value, converted with ``complex(z)`` (e.g. an eigenvalue [1/s]).

    Returns
    -------
    dict
        ``{"re": float, "im": float}``.

    Raises
    ------
    ValueError
        If the real or imaginary part is not finite.

    Examples
    --------
    >>> complex_number(1 - 2j)
    {'re': 1.0, 'im': -2.0}
    >>> complex_number(3)
    {'re': 3.0, 'im': 0.0}
    """
    z = complex(z)
    return {"re": number(z.real), "im": number(z.imag)}


def to_jsonable(obj: Any) -> Any:
    """Plain JSON types for ``obj`` (dicts, lists, numbers, strings, bools, ``None``).

    NumPy scalars/arrays are converted; complex values become ``{"re", "im"}``; a non-finite
    float raises :class:`ValueError` (encode it with :func:`upper` or :func:`optional` first).

    Parameters
    ----------
    obj : object
        ``None``, ``str``, ``bool``, ``int``, ``float``, ``complex``, a ``dict`` (keys are
        turned into ``str``), a ``list`` or ``tuple`` (becomes a list), a NumPy array or
        scalar (via ``tolist()``), or a path-like object (becomes ``str``), nested freely.

    Returns
    -------
    object
        The same structure built only from ``dict``, ``list``, ``str``, ``int``, ``float``,
        ``bool`` and ``None``.

    Raises
    ------
    ValueError
        For a NaN or ±∞ anywhere in ``obj``.
    TypeError
        For a value of any other type (e.g. a ``set``).

    Examples
    --------
    >>> import numpy as np, pathlib
    >>> to_jsonable({"a": np.array([1.0, 2.0]), 1: np.bool_(True), "z": np.array([1 + 2j]),
    ...              "p": pathlib.PurePosixPath("r/x.h5"), "t": (1, None)})
    {'a': [1.0, 2.0], '1': True, 'z': [{'re': 1.0, 'im': 2.0}], 'p': 'r/x.h5', 't': [1, None]}
    >>> to_jsonable([float("nan")])
    Traceback (most recent call last):
    ...
    ValueError: non-finite value nan where the schema wants a number
    """
    if obj is None or isinstance(obj, (str, bool)):
        return obj
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, complex):
        return complex_number(obj)
    if hasattr(obj, "tolist") and hasattr(obj, "dtype"):       # numpy array or scalar
        if obj.dtype.kind == "b":
            return obj.tolist()
        if obj.dtype.kind == "c":
            return to_jsonable(obj.tolist())
        return to_jsonable(obj.tolist())
    if isinstance(obj, (int, float)):
        return number(obj)
    if hasattr(obj, "__fspath__"):
        return str(obj)
    raise TypeError(f"cannot encode {type(obj).__name__} as JSON")


def dumps(obj: Any, *, indent: Optional[int] = 2) -> str:
    """Strict JSON text of ``obj`` (see :func:`to_jsonable`; never ``NaN``/``Infinity``).

    Parameters
    ----------
    obj : object
        Anything :func:`to_jsonable` accepts.
    indent : int or None, optional
        Indentation of :func:`json.dumps` (default 2; ``None``: one line).  Non-ASCII
        characters are written as they are (``ensure_ascii=False``).

    Returns
    -------
    str
        The JSON text.

    Raises
    ------
    ValueError
        For a NaN or ±∞ anywhere in ``obj``.
    TypeError
        For a value :func:`to_jsonable` cannot encode.

    Examples
    --------
    >>> dumps({"lo": 0.0, "hi": upper(float("inf"))}, indent=None)
    '{"lo": 0.0, "hi": null}'
    >>> print(dumps({"unit": "µs", "x": [1, 2]}))
    {
      "unit": "µs",
      "x": [
        1,
        2
      ]
    }
    """
    return json.dumps(to_jsonable(obj), indent=indent, allow_nan=False, ensure_ascii=False)


def write_summary_json(summary: dict, out_dir, kind: str, *, status=None):
    """Write ``summary`` to ``<out_dir>/<name>_<kind>.json`` atomically (see :func:`dumps`).

    What ``ocmsweep lyapunov`` and ``ocmsweep verify`` write; ``out_dir`` is created if
    missing (after the summary is known to be valid JSON).

    Parameters
    ----------
    summary : dict
        A JSON summary with a ``name``.
    out_dir : str or Path
        Output directory.
    kind : str
        File-name suffix (``lyapunov``, ``verify``).
    status : callable, optional
        ``status(text)`` before writing.

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        If ``summary`` holds NaN or ±∞ (nothing is written).

    Examples
    --------
    >>> import tempfile, json
    >>> p = write_summary_json({"name": "demo", "cases": []}, tempfile.mkdtemp(), "verify")
    >>> p.name, json.loads(p.read_text())["name"]
    ('demo_verify.json', 'demo')
    """
    from pathlib import Path

    from .hdf5 import atomic_path, ensure_out_dir
    text = dumps(summary) + "\n"
    path = ensure_out_dir(out_dir) / f"{summary['name']}_{kind}.json"
    if status is not None:
        status(f"writing {path}")
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text)
    return path
