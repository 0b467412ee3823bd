"""The one result model: a result type's variables, declared once, in every output form.

A :class:`ResultData` is what a result *is* on the outside: its coordinates and variables
(:class:`Variable`: name, dims, values, ``units``, a short ``long_name``, a ``description``,
CF ``flag_values``/``flag_meanings``, a table label) and its flat attributes.  Each result
type builds one (:mod:`ocmsweep.io.declarations`), and the same object is

* written to HDF5 (:meth:`ResultData.write`: dimension scales, variables, attributes),
* turned into an :class:`xarray.Dataset` (:meth:`ResultData.to_xarray`),
* read back from a file with h5py only (:func:`read_data`: bounded, validated),

so the file, ``to_xarray()`` and ``xarray.open_dataset(file)`` cannot disagree on names,
dims, units, labels or dtypes.  Conventions:

* Boolean variables are stored as ``int8`` with the attribute ``dtype = "bool"`` (the
  netCDF/xarray convention: ``xarray.open_dataset`` decodes them to ``bool``) and
  ``flag_values``/``flag_meanings``.
* A non-index coordinate (``ltr`` over ``rho``) is a variable named in the ``coordinates``
  attribute of every variable that shares its dimension.
* Missing or unbounded values are never left to NaN/inf alone: a ``*_status`` flag variable
  says which (see the declarations).
* A ragged variable (a different number of entries per scenario, NaN padded) names its count
  variable (``count``, the attribute ``count_variable``) and comes with a boolean validity
  coordinate over the same dims (``interval_valid``, ``boundary_valid``).
* Each variable's ``json`` rule says how its values read in the JSON summary
  (:mod:`ocmsweep.io.summary`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..errors import ConfigError

__all__ = ["Variable", "ResultData", "read_data", "stored", "MAX_READ_ELEMENTS"]

#: Largest number of elements :func:`read_data` reads from one variable (about 4 GB of
#: float64 in total is refused long before: see ``max_elements``).
MAX_READ_ELEMENTS = 50_000_000


def stored(values) -> np.ndarray:
    """Values as xarray reads them back: text as NumPy unicode strings, else unchanged.

    Parameters
    ----------
    values : array_like

    Returns
    -------
    numpy.ndarray
        String (or object) arrays as ``str_`` arrays; others unchanged.

    Examples
    --------
    >>> stored(np.array(["lower", "upper"], dtype=object)).dtype, stored([1.0]).dtype
    (dtype('<U5'), dtype('float64'))
    """
    v = np.asarray(values)
    if v.dtype.kind in "USO":
        return np.array([str(x) for x in v.ravel()], dtype=str).reshape(v.shape)
    return v


@dataclass(frozen=True)
class Variable:
    """One declared variable (or coordinate) of a result.

    Attributes
    ----------
    name : str
        Variable name (HDF5 dataset, xarray variable, JSON/CSV column).
    dims : tuple of str
        Dimension names, one per axis of ``values``.
    values : numpy.ndarray
        The data (bool for ``boolean`` variables).
    units : str
        ``units`` (``"1"``: dimensionless).
    long_name : str
        Short label (xarray labels axes "<long_name> [<units>]").
    description : str
        The longer explanation (equation numbers).
    flags : tuple of (int, str), optional
        ``(flag value, meaning)`` pairs of a flag variable.
    label : str, optional
        Table header where the variable is a table column.
    json : str
        How a value reads in the JSON summary (:func:`ocmsweep.io.summary.json_value`):
        ``number`` (finite, else an error), ``upper`` (+inf is ``null``), ``optional``
        (NaN is ``null``), ``finite`` (NaN and ±inf are ``null``); a flag variable gives
        its meaning, or with ``bool_or_null`` the flags -1/0/1 as ``null``/false/true.
    count : str, optional
        A ragged variable: the name of the count variable (over the other dims) saying
        how many entries along the variable's first dim that the count lacks are valid;
        the rest is padding (NaN).  Shown as the attribute ``count_variable``.
    """

    name: str
    dims: tuple
    values: np.ndarray
    units: str
    long_name: str
    description: str = ""
    flags: Optional[tuple] = None
    label: Optional[str] = None
    json: str = "number"
    count: Optional[str] = None

    @property
    def boolean(self) -> bool:
        """Whether the values are booleans (stored int8 with ``dtype = "bool"``)."""
        return np.asarray(self.values).dtype == bool

    def attrs(self) -> dict:
        """The variable's attributes as xarray shows them (``units``, ``long_name``, …)."""
        out = {"units": self.units, "long_name": self.long_name}
        if self.description:
            out["description"] = self.description
        if self.flags is not None:
            dtype = np.int8 if self.boolean else np.asarray(self.values).dtype
            out["flag_values"] = np.array([v for v, _ in self.flags], dtype=dtype)
            out["flag_meanings"] = " ".join(m for _, m in self.flags)
        if self.count is not None:
            out["count_variable"] = self.count
        return out


@dataclass(frozen=True)
class ResultData:
    """A result's coordinates, variables and attributes (see the module docstring).

    Attributes
    ----------
    kind : str
        Result kind (``region``, ``delay_margin``, ``flutter``, ``simulation``, ...).
    coords : tuple of Variable
        Index coordinates (``dims == (name,)``, HDF5 dimension scales) and non-index
        coordinates (``ltr``).
    data_vars : tuple of Variable
        The variables.
    attrs : dict
        Flat attributes (numbers and strings).
    """

    kind: str
    coords: tuple
    data_vars: tuple
    attrs: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        for v in self.coords + self.data_vars:
            if v.name == name:
                return v.values
        raise KeyError(name)

    def __contains__(self, name: str) -> bool:
        return any(v.name == name for v in self.coords + self.data_vars)

    def variable(self, name: str) -> Variable:
        """The declared variable or coordinate ``name`` (KeyError if absent).

        Parameters
        ----------
        name : str
            Variable or coordinate name.

        Returns
        -------
        Variable
        """
        for v in self.coords + self.data_vars:
            if v.name == name:
                return v
        raise KeyError(name)

    @property
    def table_columns(self) -> list:
        """The variables that are table/CSV columns (those with a ``label``), in order."""
        return [v for v in self.coords + self.data_vars if v.label is not None]

    def write(self, group) -> None:
        """Write the coordinates (dimension scales), variables and attributes to ``group``.

        Parameters
        ----------
        group : h5py.File or h5py.Group
            Open, writable; none of the names may exist in it yet.
        """
        from .hdf5 import write_scale, write_variable
        index = [c for c in self.coords if tuple(c.dims) == (c.name,)]
        aux = [c for c in self.coords if tuple(c.dims) != (c.name,)]
        for c in index:
            write_scale(group, c.name, c.values, c.units, c.long_name,
                        description=c.description or "")
            _extra_attrs(group[c.name], c)
        for v in aux + list(self.data_vars):
            values = np.asarray(v.values)
            if v.boolean:
                values = values.astype(np.int8)
            ds = write_variable(group, v.name, values, list(v.dims), v.units, v.long_name,
                                description=v.description or None)
            _extra_attrs(ds, v)
            names = [c.name for c in aux if c is not v and set(c.dims) <= set(v.dims)]
            if names:
                ds.attrs["coordinates"] = " ".join(names)
        for k, val in self.attrs.items():
            group.attrs[k] = val

    def to_xarray(self):
        """The same content as an :class:`xarray.Dataset` (needs xarray).

        Returns
        -------
        xarray.Dataset

        Raises
        ------
        ImportError
            When xarray is not installed.
        """
        try:
            import xarray as xr
        except ImportError:
            raise ImportError("to_xarray() needs the optional package xarray: "
                              "pip install xarray") from None
        coords = {c.name: (tuple(c.dims), stored(c.values), c.attrs()) for c in self.coords}
        data = {v.name: (tuple(v.dims), stored(v.values), v.attrs()) for v in self.data_vars}
        return xr.Dataset(data, coords=coords, attrs=dict(self.attrs))


def _extra_attrs(ds, v: Variable) -> None:
    a = v.attrs()
    if v.flags is not None:
        ds.attrs["flag_values"] = a["flag_values"]
        ds.attrs["flag_meanings"] = a["flag_meanings"]
    if v.count is not None:
        ds.attrs["count_variable"] = v.count
    if v.boolean:
        ds.attrs["dtype"] = "bool"


def read_data(group, *, path, kind: Optional[str] = None,
              max_elements: int = MAX_READ_ELEMENTS) -> ResultData:
    """Read the coordinates, variables and attributes of ``group`` (h5py only).

    Nothing is evaluated or unpickled: numbers and UTF-8 text only.  Every dataset's size is
    checked against ``max_elements`` before it is read, and their total against
    ``4 * max_elements``; every variable's dims must be scales of the group with matching
    lengths.

    Parameters
    ----------
    group : h5py.File or h5py.Group
        Open group written by :meth:`ResultData.write`.
    path : str or Path
        The file (error messages).
    kind : str, optional
        The result kind to record (default the group's ``kind`` attribute).
    max_elements : int
        Largest dataset read.

    Returns
    -------
    ResultData

    Raises
    ------
    ConfigError
        A dataset too large, of an unexpected type, or without dimension scales.
    """
    import h5py

    def bad(why):
        return ConfigError(f"{path}: {why}; not a result file ocmsweep can read", key="path")

    datasets = {k: v for k, v in group.items() if isinstance(v, h5py.Dataset)}
    total = 0
    for k, ds in datasets.items():
        if ds.size > max_elements:
            raise bad(f"dataset {k!r} has {ds.size} elements (more than {max_elements})")
        total += ds.size
    if total > 4 * max_elements:
        raise bad(f"{total} elements in all (more than {4 * max_elements})")
    scales = {k for k, ds in datasets.items() if ds.is_scale}
    coord_names = set()
    for ds in datasets.values():
        text = _text(ds.attrs.get("coordinates", ""))
        coord_names.update(text.split())
    coords, data_vars = [], []
    for k, ds in datasets.items():
        dims = [k] if k in scales else []
        if k in scales and ds.ndim != 1:
            raise bad(f"dimension scale {k!r} is not 1-D")
        for i, dim in enumerate([] if k in scales else ds.dims):
            if len(dim) == 0:
                raise bad(f"dataset {k!r} axis {i} has no dimension scale")
            name = dim[0].name.rsplit("/", 1)[-1]
            if name not in scales or datasets[name].shape != (ds.shape[i],):
                raise bad(f"dataset {k!r} axis {i} has a bad dimension scale")
            dims.append(name)
        values = _values(ds, bad)
        a = ds.attrs
        flags = None
        if "flag_values" in a and "flag_meanings" in a:
            fv = np.asarray(a["flag_values"]).ravel()
            fm = _text(a["flag_meanings"]).split()
            if fv.dtype.kind not in "iu" or len(fv) != len(fm) or len(fv) > 64:
                raise bad(f"dataset {k!r} has malformed flags")
            flags = tuple((int(x), m) for x, m in zip(fv, fm))
        if _text(a.get("dtype", "")) == "bool":
            if values.dtype.kind not in "iu":
                raise bad(f"dataset {k!r} is marked bool but is not integer")
            values = values.astype(bool)
        count = _text(a["count_variable"]) if "count_variable" in a else None
        var = Variable(k, tuple(dims), values, _text(a.get("units", "1")),
                       _text(a.get("long_name", k)), _text(a.get("description", "")), flags,
                       count=count)
        (coords if k in scales or k in coord_names else data_vars).append(var)
    attrs = {}
    for k, v in group.attrs.items():
        if isinstance(v, (bytes, str)):
            attrs[k] = _text(v)
        else:
            arr = np.asarray(v)
            if arr.dtype.kind not in "biuf" or arr.size > 4096:
                continue                     # references (dimension lists), large arrays
            attrs[k] = arr.item() if arr.ndim == 0 else arr
    return ResultData(kind or attrs.get("kind", ""), tuple(coords), tuple(data_vars), attrs)


def _text(v) -> str:
    if isinstance(v, bytes):
        try:
            return v.decode("utf-8")
        except UnicodeDecodeError:
            return ""
    return v if isinstance(v, str) else str(v)


def _values(ds, bad) -> np.ndarray:
    import h5py

    kind = ds.dtype.kind
    if h5py.check_string_dtype(ds.dtype) is not None:
        return stored(ds.asstr()[()])
    if kind not in "biuf":
        raise bad(f"dataset {ds.name!r} has an unsupported type {ds.dtype}")
    return np.asarray(ds[()])
