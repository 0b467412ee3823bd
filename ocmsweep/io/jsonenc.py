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
           "dumps"]


def number(v) -> float:
    """A finite number as a Python ``float`` (``int`` stays ``int``).

    Examples
    --------
    >>> number(0.0), number(3)
    (0.0, 3)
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

    Examples
    --------
    >>> upper(float("inf")), upper(2.5)
    (None, 2.5)
    """
    f = float(v)
    if f == math.inf:
        return None
    return number(f)


def optional(v) -> Optional[float]:
    """A value that may not exist: ``None`` or NaN → ``None``; ±∞ is an error.

    Examples
    --------
    >>> optional(float("nan")), optional(None), optional(1)
    (None, None, 1)
    """
    if v is None:
        return None
    if not isinstance(v, int) and math.isnan(float(v)):
        return None
    return number(v)


def interval(lo, hi) -> list:
    """``[lo, hi]`` with ``hi`` = +∞ as ``null``; ``lo`` is always a number (0 stays 0).

    Examples
    --------
    >>> interval(0.0, float("inf"))
    [0.0, None]
    """
    return [number(lo), upper(hi)]


def intervals(ivs: Iterable) -> list:
    """A union of intervals, each as :func:`interval`."""
    return [interval(lo, hi) for lo, hi in ivs]


def complex_number(z) -> dict:
    """``{"re": Re z, "im": Im z}``.

    Examples
    --------
    >>> complex_number(1 - 2j)
    {'re': 1.0, 'im': -2.0}
    """
    z = complex(z)
    return {"re": number(z.real), "im": number(z.imag)}


def to_jsonable(obj: Any) -> Any:
    """Plain JSON types for ``obj`` (dicts, lists, numbers, strings, bools, ``None``).

    NumPy scalars/arrays are converted; complex values become ``{"re", "im"}``; a non-finite
    float raises :class:`ValueError` (encode it with :func:`upper` or :func:`optional` first).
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

    Examples
    --------
    >>> dumps({"lo": 0.0, "hi": upper(float("inf"))}, indent=None)
    '{"lo": 0.0, "hi": null}'
    """
    return json.dumps(to_jsonable(obj), indent=indent, allow_nan=False, ensure_ascii=False)
