"""Users' state-space models from files: MATLAB ``.mat`` (v5 and v7.3), ``.npz`` and HDF5.

A file holds the matrices A, B, C, D under configurable variable names, optionally state,
input and output names, and optionally a *family* of models over trim conditions: matrices
stacked along the first axis (``A`` of shape (k, n, n)) in ``.npz``/HDF5 files, or along the
last axis (MATLAB's ``A(:, :, k)``) in ``.mat`` files, with one 1-D variable per trim
parameter (e.g. ``mach``, ``altitude_ft``, ``fuel``) giving each model's trim point.

MATLAB v7.3 files are HDF5 files with MATLAB's column-major layout: h5py reads each matrix
transposed, which :func:`read_arrays` undoes.
"""

from __future__ import annotations

import math
import os
import struct
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import h5py
import numpy as np
import scipy.io

from ..errors import ConfigError
from .linear_model import LinearModel
from .reader import check_hdf5, check_mat5, check_zip, open_regular

__all__ = ["NamedModel", "read_arrays", "variable_names", "load_model", "select_trim",
           "resolve_groups", "write_model", "MAX_VARIABLE_BYTES", "MAX_MODEL_FILE_BYTES"]

#: Largest variable [bytes] read from a model file (its declared shape x dtype, checked first).
MAX_VARIABLE_BYTES = 2 ** 30
#: Largest model file [bytes] opened at all (only the named variables are read from it).
MAX_MODEL_FILE_BYTES = 2 ** 40

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"

_MATRICES = ("A", "B", "C", "D")
_NAME_KEYS = ("state_names", "input_names", "output_names")


@dataclass(frozen=True)
class NamedModel:
    """A model with optional channel names and named groups of channels.

    Attributes
    ----------
    model : LinearModel
    state_names, input_names, output_names : tuple of str or None
    groups : dict
        ``{"states": {group: [indices]}, "inputs": {...}, "outputs": {...}}``.
    trim : dict
        Trim point of this model (e.g. ``{"mach": 0.78}``), empty when not from a family.

    The names given here are also set on ``model`` (its ``state_names``, ``input_names``,
    ``output_names``), so they travel with the :class:`LinearModel` into designs, results
    and figures; names not given here are taken from ``model``.
    """

    model: LinearModel
    state_names: Optional[tuple] = None
    input_names: Optional[tuple] = None
    output_names: Optional[tuple] = None
    groups: dict = field(default_factory=dict)
    trim: dict = field(default_factory=dict)

    def __post_init__(self):
        model = self.model.with_names(states=self.state_names, inputs=self.input_names,
                                      outputs=self.output_names)
        object.__setattr__(self, "model", model)
        for k in _NAME_KEYS:
            object.__setattr__(self, k, getattr(model, k))


def read_arrays(path, *, key: str = "model.file", names=None,
                max_bytes: int = MAX_VARIABLE_BYTES) -> dict:
    """Numeric arrays and string lists of a ``.mat``/``.npz``/``.h5`` file, by name.

    Parameters
    ----------
    path : str or Path
    key : str
        Config key for error messages.
    names : iterable of str, optional
        Read only these variables (missing ones are simply absent); default all.
    max_bytes : int
        Largest variable [bytes]: each variable's declared shape and dtype are checked
        before its data is read.  ``.npz`` files are read with ``allow_pickle=False``.

    Raises
    ------
    ConfigError
        If the file is missing, cannot be read as any of the supported formats (truncated,
        garbage), or declares a variable larger than ``max_bytes``.

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "m.npz")
    >>> np.savez(p, A=np.eye(2), big=np.zeros(10))
    >>> sorted(read_arrays(p, names=["A"]))
    ['A']
    """
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"file not found: {path}", key=key)
    suffix = path.suffix.lower()
    wanted = None if names is None else set(names)
    if suffix not in (".npz", ".mat", ".h5", ".hdf5"):
        raise ConfigError(f"unsupported model file type {suffix!r} (use .mat, .npz, .h5 or "
                          ".hdf5)", key=key)
    with open_regular(path, key=key, max_bytes=MAX_MODEL_FILE_BYTES, what="model file") as fh:
        try:
            if suffix == ".npz":
                return _read_npz(fh, path, wanted, max_bytes, key)
            if suffix == ".mat" and not _is_hdf5(fh):
                return _read_mat5(fh, path, wanted, max_bytes, key)
            return _read_hdf5(fh, path, matlab=(suffix == ".mat"), wanted=wanted,
                              max_bytes=max_bytes, key=key)
        except (OSError, ValueError, NotImplementedError, EOFError, KeyError, TypeError,
                RuntimeError, zipfile.BadZipFile, struct.error, zlib.error) as exc:
            why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ConfigError(f"cannot read {path}: {why}", key=key) from None


def variable_names(path, *, key: str = "model.file") -> list:
    """Names of the variables in a model file (nothing is read but the index).

    Parameters
    ----------
    path : str or Path
    key : str
        Config key for error messages.

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "m.npz")
    >>> np.savez(p, A=np.eye(2), B=np.ones((2, 1)))
    >>> variable_names(p)
    ['A', 'B']
    """
    return sorted(read_arrays(path, key=key, names=(), max_bytes=0).get("__names__", []))


def load_model(path, *, variables: Optional[dict] = None, names: Optional[dict] = None,
               trim_variables: tuple = (), key: str = "model.file") -> list[NamedModel]:
    """Load one model, or a family of models over trim points, from a file.

    Parameters
    ----------
    path : str or Path
    variables : dict, optional
        Variable names of the matrices, e.g. ``{"A": "Ac", "B": "Bc", "C": "Cc", "D": "Dc"}``;
        ``D`` may be missing from the file (zeros).
    names : dict, optional
        Variable names holding ``state_names``, ``input_names``, ``output_names``.
    trim_variables : tuple of str
        For a family (matrices stacked along axis 0): the variables giving each model's trim
        parameters.
    key : str
        Config key for error messages.

    Returns
    -------
    list of NamedModel
        One entry, or one per family member.
    """
    variables = {k: k for k in _MATRICES} | dict(variables or {})
    wanted = list(variables.values()) + [v for v in (names or {}).values() if v is not None]
    arrays = read_arrays(path, key=key, names=wanted + list(trim_variables))
    mats = {}
    for m in _MATRICES:
        var = variables[m]
        if var not in arrays:
            if m == "D":
                continue
            raise ConfigError(f"variable {var!r} (matrix {m}) not found in {path}; it has "
                              f"{variable_names(path, key=key)}", key=f"{key}")
        a = np.asarray(arrays[var])
        if not np.issubdtype(a.dtype, np.number):
            raise ConfigError(f"variable {var!r} in {path} is not numeric", key=key)
        if np.iscomplexobj(a):
            raise ConfigError(f"variable {var!r} (matrix {m}) in {path} is complex; "
                              "state-space matrices must be real", key=key)
        a = a.astype(float)
        if a.ndim == 3 and Path(path).suffix.lower() == ".mat":
            a = np.moveaxis(a, -1, 0)        # MATLAB stacks a family along the last axis
        mats[m] = a
    stacked = mats["A"].ndim == 3
    k = mats["A"].shape[0] if stacked else 1
    chan_names = {}
    for nk in _NAME_KEYS:
        var = (names or {}).get(nk)
        if var is not None:
            if var not in arrays:
                raise ConfigError(f"variable {var!r} ({nk}) not found in {path}", key=key)
            chan_names[nk] = tuple(str(x) for x in np.atleast_1d(arrays[var]).ravel())
    trims = {}
    for tv in trim_variables:
        if tv not in arrays:
            raise ConfigError(f"trim variable {tv!r} not found in {path}", key=key)
        if np.iscomplexobj(arrays[tv]) or not np.issubdtype(np.asarray(arrays[tv]).dtype, np.number):
            raise ConfigError(f"trim variable {tv!r} in {path} must be real numbers", key=key)
        vals = np.atleast_1d(np.asarray(arrays[tv], dtype=float)).ravel()
        if vals.size != k:
            raise ConfigError(f"trim variable {tv!r} has {vals.size} values for {k} models",
                              key=key)
        trims[tv] = vals
    out = []
    for i in range(k):
        get = (lambda m: mats[m][i]) if stacked else (lambda m: mats[m])
        if stacked and any(mats[m].ndim != 3 or mats[m].shape[0] != k for m in mats):
            raise ConfigError(f"matrices in {path} are not stacked consistently "
                              f"({ {m: mats[m].shape for m in mats} })", key=key)
        try:
            model = LinearModel.from_matrices(get("A"), get("B"), get("C"),
                                              get("D") if "D" in mats else None, key=key)
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc.message}", key=exc.key) from None
        _check_names(chan_names, model, path, key)
        out.append(NamedModel(model=model, **chan_names,
                              trim={t: float(v[i]) for t, v in trims.items()}))
    return out


def select_trim(family: list[NamedModel], point: dict, *, interpolate: bool = False,
                key: str = "model.trim") -> NamedModel:
    """The family member at ``point``, or a linear interpolation between neighbours.

    Interpolation (elementwise, along one trim parameter) is only meaningful when every member
    uses the same state basis; the caller must have that declared in the config.  A member
    matches when every coordinate of ``point`` agrees to ``rtol = 1e-9``.  Between members,
    with ``interpolate``, the matrices are ``(1 - f) X_j + f X_{j+1}`` of the two neighbours
    along the one parameter of ``point`` that varies in the family (the other coordinates
    of ``point`` select the members, :func:`numpy.isclose`); the
    result carries the lower neighbour's channel names and groups and ``trim = point``.

    Parameters
    ----------
    family : list of NamedModel
        The models of one file (:func:`load_model`), each with the same trim parameters.
    point : dict
        Trim point, e.g. ``{"mach": 0.78}`` (units as in the file); empty selects the only
        model of a one-model family.
    interpolate : bool, optional
        Allow linear interpolation between neighbouring members (default False).
    key : str, optional
        Config key of the errors (default ``"model.trim"``).

    Returns
    -------
    NamedModel
        The matching member itself, or a new interpolated model.

    Raises
    ------
    ConfigError
        If ``point`` is empty for a family of several models, names unknown parameters, lies
        outside the family, is between trim points without ``interpolate`` (or varies more
        than one parameter), or the two neighbours have different state counts.

    Examples
    --------
    A family ``x' = -M x + u`` over Mach 0.7 and 0.8; halfway between, ``A = -0.75``:

    >>> from ocmsweep.models.files import NamedModel, select_trim
    >>> from ocmsweep.models.linear_model import LinearModel
    >>> family = [NamedModel(model=LinearModel.from_matrices([[-m]], [[1.0]], [[1.0]]),
    ...                      trim={"mach": m}) for m in (0.7, 0.8)]
    >>> select_trim(family, {"mach": 0.8}) is family[1]
    True
    >>> mid = select_trim(family, {"mach": 0.75}, interpolate=True)
    >>> round(float(mid.model.A[0, 0]), 12), mid.trim
    (-0.75, {'mach': 0.75})
    >>> select_trim(family, {"mach": 0.9}, interpolate=True)
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: model.trim: mach = 0.9 is outside the family's range [0.7, 0.8]
    """
    if not point:
        if len(family) == 1:
            return family[0]
        raise ConfigError(f"the file holds {len(family)} models; choose one with a trim point",
                          key=key)
    params = sorted(family[0].trim)
    unknown = set(point) - set(params)
    if unknown:
        raise ConfigError(f"unknown trim parameter(s) {sorted(unknown)}; the family has {params}",
                          key=key)
    for m in family:
        if all(np.isclose(m.trim[p], v, rtol=1e-9, atol=1e-12) for p, v in point.items()):
            return m
    free = [p for p in point if len({m.trim[p] for m in family}) > 1]
    rest = {p: v for p, v in point.items() if p not in free[:1]}
    if not interpolate or len(free) != 1:
        lo_hi = {p: (min(m.trim[p] for m in family), max(m.trim[p] for m in family)) for p in params}
        raise ConfigError(f"trim point {point} is not in the family (ranges {lo_hi}); set "
                          "model.interpolate: true (with model.consistent_basis: true) to "
                          "interpolate along one parameter", key=key)
    p = free[0]
    line = [m for m in family if all(np.isclose(m.trim[q], v) for q, v in rest.items())]
    line.sort(key=lambda m: m.trim[p])
    xs = np.array([m.trim[p] for m in line])
    x = point[p]
    if line == [] or not (xs[0] <= x <= xs[-1]):
        raise ConfigError(f"{p} = {x} is outside the family's range "
                          f"[{xs[0] if line else 'none'}, {xs[-1] if line else 'none'}]", key=key)
    j = int(np.searchsorted(xs, x)) - 1
    j = min(max(j, 0), xs.size - 2)
    f = (x - xs[j]) / (xs[j + 1] - xs[j])
    a, b = line[j].model, line[j + 1].model
    if a.A.shape != b.A.shape:
        raise ConfigError("family members have different state counts; cannot interpolate", key=key)
    mix = LinearModel(*((1 - f) * getattr(a, m) + f * getattr(b, m) for m in _MATRICES))
    base = line[j]
    return NamedModel(model=mix, state_names=base.state_names, input_names=base.input_names,
                      output_names=base.output_names, groups=base.groups, trim=dict(point))


def resolve_groups(named: NamedModel, spec: dict, *, key: str = "model.groups") -> dict:
    """Resolve named partitions to index lists.

    Parameters
    ----------
    named : NamedModel
        The model whose channel names and sizes the members refer to.
    spec : dict
        ``{"states": {group: [names or indices]}, "inputs": {...}, "outputs": {...}}``;
        a member is a 0-based ``int`` index or a channel name (needs the model's names).
    key : str, optional
        Config key prefix of the errors (default ``"model.groups"``; an error names e.g.
        ``model.groups.states.rigid``).

    Returns
    -------
    dict
        ``{kind: {group: [indices]}}`` for the kinds present in ``spec``, indices in the
        order given.

    Raises
    ------
    ConfigError
        For an unknown channel kind, a name that is not a channel of the model, or an index
        out of range.

    Examples
    --------
    >>> import numpy as np
    >>> from ocmsweep.models.files import NamedModel, resolve_groups
    >>> from ocmsweep.models.linear_model import LinearModel
    >>> nm = NamedModel(model=LinearModel.from_matrices(-np.eye(3), np.ones((3, 1)),
    ...                                                 np.eye(3)[:2]),
    ...                 state_names=("alpha", "q", "theta"))
    >>> resolve_groups(nm, {"states": {"rigid": ["alpha", 2]}, "outputs": {"all": [0, 1]}})
    {'states': {'rigid': [0, 2]}, 'outputs': {'all': [0, 1]}}
    >>> resolve_groups(nm, {"outputs": {"x": [5]}})
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: model.groups.outputs.x: index 5 out of range 0..1
    """
    kinds = {"states": (named.state_names, named.model.n_states),
             "inputs": (named.input_names, named.model.n_inputs),
             "outputs": (named.output_names, named.model.n_outputs)}
    out = {}
    for kind, groups in spec.items():
        if kind not in kinds:
            raise ConfigError(f"unknown channel kind {kind!r}; use states, inputs or outputs",
                              key=f"{key}.{kind}")
        names, size = kinds[kind]
        out[kind] = {}
        for g, members in groups.items():
            idx = []
            for mbr in members:
                if isinstance(mbr, int) and not isinstance(mbr, bool):
                    if not 0 <= mbr < size:
                        raise ConfigError(f"index {mbr} out of range 0..{size - 1}",
                                          key=f"{key}.{kind}.{g}")
                    idx.append(mbr)
                elif names is not None and mbr in names:
                    idx.append(names.index(mbr))
                else:
                    known = "no names given" if names is None else f"known: {list(names)[:8]}..."
                    raise ConfigError(f"{mbr!r} is not a {kind[:-1]} of the model ({known})",
                                      key=f"{key}.{kind}.{g}")
            out[kind][g] = idx
    return out


def write_model(models: dict, path, *, fmt: str, extra: dict | None = None) -> Path:
    """Write resolved models (``{"model": NamedModel, "plant": ...}``) as mat/npz/h5.

    Variables are ``<prefix>_A`` … ``<prefix>_D`` (prefix ``model``/``plant``) plus channel
    names.  ``mat`` writes MATLAB v5 via scipy; ``h5`` one group per model.  ``extra``
    (``{"<prefix>_<name>": array}``, e.g. ``design_K_lqr``) is written beside them.

    The file is written in place at ``path`` (no temporary file): callers that must not
    leave half-written output write to a temporary path and rename it (as
    ``workflows.model_export`` does).  The output reads back with :func:`load_model`.

    Parameters
    ----------
    models : dict
        ``{prefix: NamedModel}``; the prefix names the variables (``model_A``) or, for
        ``h5``, the group (``model/A``).
    path : str or Path
        Output file; overwritten if it exists.
    fmt : {"mat", "npz", "h5"}
        File format.
    extra : dict, optional
        Further arrays ``{"<prefix>_<name>": array}`` written beside the models (in ``h5``
        the part before the first ``_`` is the group).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ConfigError
        Unknown ``fmt`` (key ``--format``); nothing is written then.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from ocmsweep.models.files import NamedModel, load_model, variable_names, write_model
    >>> from ocmsweep.models.linear_model import LinearModel
    >>> nm = NamedModel(model=LinearModel.from_matrices(-np.eye(2), np.ones((2, 1)),
    ...                                                 np.eye(2)),
    ...                 state_names=("alpha", "q"))
    >>> p = write_model({"model": nm}, os.path.join(tempfile.mkdtemp(), "m.npz"), fmt="npz",
    ...                 extra={"design_K": np.zeros((1, 2))})
    >>> variable_names(p)
    ['design_K', 'model_A', 'model_B', 'model_C', 'model_D', 'model_state_names']
    >>> back = load_model(p, variables={m: f"model_{m}" for m in "ABCD"},
    ...                   names={"state_names": "model_state_names"})
    >>> back[0].state_names, bool(np.array_equal(back[0].model.A, nm.model.A))
    (('alpha', 'q'), True)
    """
    path = Path(path)
    flat = dict(extra or {})
    for prefix, nm in models.items():
        for m in _MATRICES:
            flat[f"{prefix}_{m}"] = getattr(nm.model, m)
        for nk in _NAME_KEYS:
            v = getattr(nm, nk)
            if v is not None:
                flat[f"{prefix}_{nk}"] = np.array(v, dtype=object if fmt == "mat" else "U")
    if fmt == "mat":
        scipy.io.savemat(path, flat, do_compression=True)
    elif fmt == "npz":
        with open(path, "wb") as fh:
            np.savez(fh, **flat)
    elif fmt == "h5":
        with h5py.File(path, "w") as f:
            for name, arr in flat.items():
                prefix, var = name.split("_", 1)
                g = f.require_group(prefix)
                if arr.dtype.kind == "U":
                    g[var] = arr.astype(h5py.string_dtype())
                else:
                    g[var] = arr
    else:
        raise ConfigError(f"unknown format {fmt!r}; use mat, npz or h5", key="--format")
    return path


def _mat_value(v):
    if isinstance(v, np.ndarray) and v.dtype.kind in "US":
        return np.array([str(x).strip() for x in np.atleast_1d(v).ravel()])
    if isinstance(v, np.ndarray) and v.dtype == object:
        return np.array([str(np.squeeze(x)) for x in v.ravel()])
    return np.asarray(v)


def _is_hdf5(fh) -> bool:
    """HDF5 signature at offset 0, 512, 1024, ... (MATLAB v7.3 has a 512-byte user block)."""
    size = os.fstat(fh.fileno()).st_size
    offset = 0
    while offset + 8 <= size:
        fh.seek(offset)
        if fh.read(8) == _HDF5_SIGNATURE:
            fh.seek(0)
            return True
        offset = 512 if offset == 0 else 2 * offset
    fh.seek(0)
    return False


def _read_hdf5(fh, path, *, matlab: bool, wanted=None, max_bytes=MAX_VARIABLE_BYTES,
               key="model.file") -> dict:
    out = {}
    with h5py.File(fh, "r") as f:
        found = [n for n in check_hdf5(f, path=path, key=key, max_bytes=max_bytes,
                                       names=wanted, matlab_complex=True)
                 if not n.startswith("#refs#")]

        def visit(name, obj):
            if not isinstance(obj, h5py.Dataset) or name.startswith("#refs#"):
                return
            if wanted is not None and name not in wanted:
                return                       # never read what the config does not name
            if obj.dtype.names is not None and {"real", "imag"} <= set(obj.dtype.names):
                raise ConfigError(f"variable {name!r} in {path} is complex; state-space "
                                  "matrices must be real", key=key)
            data = obj[()]
            if obj.dtype.kind in "OSU" or h5py.check_string_dtype(obj.dtype):
                vals = np.atleast_1d(data).ravel()
                out[name] = np.array([v.decode() if isinstance(v, bytes) else str(v) for v in vals])
                return
            if matlab and obj.attrs.get("MATLAB_class", b"") in (b"char", "char"):
                chars = np.asarray(data, dtype=np.uint16).T
                out[name] = np.array(["".join(map(chr, row)).strip() for row in np.atleast_2d(chars)])
                return
            arr = np.asarray(data)
            if matlab and arr.ndim >= 2:
                arr = arr.transpose(tuple(range(arr.ndim))[::-1])   # column-major → row-major
            out[name] = arr
        f.visititems(visit)
    if wanted is not None and not wanted:
        out["__names__"] = found
    return out


def _read_npz(fh, path, wanted, max_bytes, key) -> dict:
    out = {}
    members = None if wanted is None else {n + ".npy" for n in wanted} | set(wanted)
    check_zip(zipfile.ZipFile(fh), path=path, key=key, max_bytes=max_bytes, names=members)
    fh.seek(0)
    with np.load(fh, allow_pickle=False) as z:
        members = set(z.zip.namelist())
        for name in z.files:
            if wanted is not None and name not in wanted:
                continue
            member = name + ".npy" if name + ".npy" in members else name
            with z.zip.open(member) as fh:
                version = np.lib.format.read_magic(fh)
                if version == (1, 0):
                    shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
                elif version == (2, 0):
                    shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
                else:
                    raise ValueError(f"unsupported .npy version {version} of {name!r}")
            _check_size(name, shape, dtype.itemsize, max_bytes, path, key)
            out[name] = z[name]
        if wanted is not None and not wanted:
            out["__names__"] = list(z.files)
    return out


def _read_mat5(fh, path, wanted, max_bytes, key) -> dict:
    info = scipy.io.whosmat(fh)
    fh.seek(0)
    names = [n for n, _, _ in info]
    if wanted is not None and not wanted:
        return {"__names__": names}
    check_mat5(fh, path=path, key=key, max_bytes=max_bytes, names=wanted)
    for name, shape, cls in info:
        if wanted is None or name in wanted:
            _check_size(name, shape, 16 if cls in ("cell", "struct", "object") else 8,
                        max_bytes, path, key)
    pick = names if wanted is None else [n for n in names if n in wanted]
    if not pick:
        return {}
    raw = scipy.io.loadmat(fh, squeeze_me=False, chars_as_strings=True, variable_names=pick)
    return {k: _mat_value(v) for k, v in raw.items() if not k.startswith("__")}


def _check_size(name, shape, itemsize, max_bytes, path, key) -> None:
    nbytes = math.prod(int(d) for d in shape) * int(itemsize)
    if nbytes > max_bytes:
        raise ConfigError(f"variable {name!r} in {path} declares shape {tuple(shape)} "
                          f"({nbytes:.3g} bytes), more than the {max_bytes:.3g} bytes read per "
                          "variable", key=key)


def _check_names(chan_names, model, path, key):
    sizes = {"state_names": model.n_states, "input_names": model.n_inputs,
             "output_names": model.n_outputs}
    for nk, names in chan_names.items():
        if len(names) != sizes[nk]:
            raise ConfigError(f"{nk} in {path} has {len(names)} entries for {sizes[nk]} channels",
                              key=key)
