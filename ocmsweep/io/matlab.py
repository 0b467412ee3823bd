"""MATLAB ``.mat`` files: any ocmsweep result file, and an OCM design.

* :func:`export_result_mat` converts an HDF5 result (region, delay, flutter, simulation,
  transient, suppression — any file ocmsweep writes) to MATLAB v5: one variable per dataset
  (``/cases/mrac/x`` → ``cases_mrac_x``), the file's attributes in the struct ``attrs``
  (``attrs.config_yaml``, ``attrs.summary_json``, …) and, per variable, its attributes,
  dimension names and HDF5 path in ``meta.<variable>`` (``units``, ``long_name``, ``dims``,
  ``h5_path``).
* :func:`design_variables` names the design's matrices as ``design_*`` variables (the same
  names in ``model export`` and ``export CONFIG``).
* :func:`write_mat` writes variables atomically (temporary file, then rename).

Nothing here unpickles anything: HDF5 is read with h5py, values are numbers and strings.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .hdf5 import atomic_path

__all__ = ["DESIGN_VARIABLES", "design_variables", "write_mat", "export_result_mat",
           "mat_name", "RESERVED_NAMES", "MAX_EXPORT_BYTES"]

#: ``design_*`` variable → meaning (also written into the file as ``design_description``).
DESIGN_VARIABLES = {
    "design_K_lqr": "LQR state-feedback gain K_lqr, paper's sign: u = K_lqr x_hat (Eq. 3)",
    "design_L": "observer (Kalman) gain L (Eq. 2), after LTR when rho is set",
    "design_P": "Lyapunov solution P of P A_ref + A_ref^T P + Q = 0 (Section II)",
    "design_A_ref": "reference model A_ref = A_c + B_c K_lqr (Eq. 4)",
    "design_K_ad_inf_unit": "asymptotic adaptive gain per unit s: K_ad_inf = s * this, "
                            "s = 1/nu_x + 1/nu_y [1/(1/nu)] (Eqs. 16-17)",
    "design_G_x": "0/1 mask of adapted states G_x (Eq. 50; identity by default)",
    "design_A_0": "A_cl_inf at s = 0 (Eq. 18), states [x; x_hat; x_ref], config's plant",
    "design_A_1": "dA_cl_inf/ds, so A_cl_inf = A_0 + s A_1 (Eq. 18)",
    "design_rho": "LTR parameter rho of the observer design (NaN: no LTR)",
}

#: Names :func:`export_result_mat` gives its own variables (datasets so named get a suffix).
RESERVED_NAMES = ("attrs", "meta", "source_file")
#: Largest sum of the datasets' declared sizes [bytes] :func:`export_result_mat` converts.
MAX_EXPORT_BYTES = 4 * 2 ** 30

_H5_INTERNAL = {"DIMENSION_LIST", "REFERENCE_LIST", "CLASS", "NAME", "_Netcdf4Dimid",
                "_Netcdf4Coordinates"}


def design_variables(design, closed_loop) -> dict:
    """``design_*`` arrays of an :class:`~ocmsweep.core.ocm.OcmDesign` and its A_cl∞.

    Parameters
    ----------
    design : OcmDesign
    closed_loop : AsymptoticClosedLoop
        ``asymptotic_closed_loop(design, plant)`` for the config's plant.

    Examples
    --------
    >>> v = design_variables(design, cl)                 # doctest: +SKIP
    >>> sorted(v)[:2]                                   # doctest: +SKIP
    ['design_A_0', 'design_A_1']
    """
    out = {
        "design_K_lqr": np.asarray(design.K_lqr, float),
        "design_L": np.asarray(design.L, float),
        "design_P": np.asarray(design.P, float),
        "design_A_ref": np.asarray(design.A_ref, float),
        "design_K_ad_inf_unit": np.asarray(design.K_unit, float),
        "design_G_x": np.asarray(design.G_x, float),
        "design_A_0": np.asarray(closed_loop.A_0, float),
        "design_A_1": np.asarray(closed_loop.A_1, float),
        "design_rho": np.array(np.nan if design.rho is None else float(design.rho)),
    }
    return out


def write_mat(path, variables: dict) -> Path:
    """Write ``variables`` to ``path`` as MATLAB v5 (compressed), atomically.

    Variable names must be MATLAB identifiers (see :func:`mat_name`).  The file is written
    with :func:`scipy.io.savemat` (``do_compression=True``, ``long_field_names=True``) to a
    temporary file beside ``path`` that is then renamed onto it
    (:func:`~ocmsweep.io.hdf5.atomic_path`), so an existing ``path`` is replaced only by a
    complete file.

    Parameters
    ----------
    path : str or Path
        Target ``.mat`` file; an existing regular file is replaced.
    variables : dict
        Variable name → value (arrays, numbers, strings, dicts as MATLAB structs), as
        :func:`scipy.io.savemat` accepts them.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        If a key is not a valid MATLAB variable name (``mat_name(k) != k``); nothing is
        written.
    ConfigError
        If ``path`` is a directory or cannot be written (key ``--out``).

    Examples
    --------
    >>> import pathlib, tempfile, scipy.io
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = write_mat(pathlib.Path(d) / "x.mat", {"A": np.eye(2), "name": "demo"})
    ...     m = scipy.io.loadmat(p)
    ...     p.name, m["A"].tolist(), str(m["name"][0])
    ('x.mat', [[1.0, 0.0], [0.0, 1.0]], 'demo')
    >>> write_mat("y.mat", {"1x": 1.0})
    Traceback (most recent call last):
    ...
    ValueError: not MATLAB variable names: ['1x']
    """
    import scipy.io

    path = Path(path)
    bad = [k for k in variables if mat_name(k) != k]
    if bad:
        raise ValueError(f"not MATLAB variable names: {bad}")
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            scipy.io.savemat(fh, variables, do_compression=True, long_field_names=True)
    return path


def export_result_mat(h5_path, mat_path) -> Path:
    """Convert an ocmsweep HDF5 result file to a MATLAB ``.mat`` file (see module doc).

    Every dataset becomes one variable named by its HDF5 path with ``/`` → ``_``
    (:func:`mat_name`, made unique with a ``_2``, ``_3``… suffix); string datasets become
    strings or cell arrays, booleans ``uint8``.  The file attributes go to the struct
    ``attrs``, each variable's attributes, dimension names (``dims``, comma separated),
    HDF5 path (``h5_path``) and its group's attributes (``group_<name>``) to
    ``meta.<variable>``; ``source_file`` is the HDF5 file's name.  The file is read with
    h5py only (nothing is unpickled) and written with :func:`write_mat`.

    Parameters
    ----------
    h5_path : str or Path
        An HDF5 file written by ocmsweep (any kind: region, delay, flutter, simulation,
        transient, suppression).
    mat_path : str or Path
        Target ``.mat`` file (replaced atomically).

    Returns
    -------
    Path
        ``mat_path``.

    Raises
    ------
    ConfigError
        When ``h5_path`` is not a readable HDF5 file (key ``RESULT``), or ``mat_path``
        cannot be written (key ``--out``).
        A dataset with external or virtual storage, a type that is not a number or a string,
        a null dataspace or a declared size above 1 GiB (4 GiB in all) is refused before
        anything is read (:func:`ocmsweep.models.reader.check_hdf5`).

    Examples
    --------
    >>> import pathlib, tempfile, scipy.io
    >>> from ocmsweep.io.suppression import write_suppression
    >>> from ocmsweep.suppression.result import SuppressionAnalysis, SuppressionResult
    >>> a = SuppressionAnalysis(np.array([0.1, 1.0, 10.0]), np.array([-0.5, -0.1, 0.2]),
    ...                         np.array([0.18 + 39.9j]), np.array([-2.2 + 160.5j]), -0.26,
    ...                         -0.32, np.array([[0.0, 5.0]]), np.array([5.0]))
    >>> with tempfile.TemporaryDirectory() as d:
    ...     h5 = write_suppression(SuppressionResult("demo", "name: demo", a),
    ...                            pathlib.Path(d) / "s.h5")
    ...     m = scipy.io.loadmat(export_result_mat(h5, pathlib.Path(d) / "s.mat"),
    ...                          simplify_cells=True)
    >>> {"attrs", "meta", "nu_x", "spectral_abscissa", "stable"} <= set(m)
    True
    >>> m["stable"].tolist(), m["meta"]["stable"]["dims"], m["attrs"]["kind"]
    ([1, 1, 0], 'nu_x', 'flutter_suppression')
    >>> export_result_mat("no_such_file.h5", "x.mat")     # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: RESULT: cannot read result file 'no_such_file.h5': No such file or directory
    """
    import h5py

    from ..errors import ConfigError
    from ..models.files import MAX_MODEL_FILE_BYTES, MAX_VARIABLE_BYTES
    from ..models.reader import check_hdf5, open_regular

    h5_path = Path(h5_path)
    variables, meta = {}, {}
    used = set(RESERVED_NAMES)             # a dataset named attrs/meta gets attrs_2, ...
    with open_regular(h5_path, key="RESULT", max_bytes=MAX_MODEL_FILE_BYTES,
                      what="result file") as fh:
        try:
            f = h5py.File(fh, "r")
        except (OSError, ValueError) as exc:
            raise ConfigError(f"cannot read {h5_path} as HDF5: {str(exc).splitlines()[0]}",
                              key="RESULT") from None
        with f:
            check_hdf5(f, path=h5_path, key="RESULT", max_bytes=MAX_VARIABLE_BYTES,
                       max_total=MAX_EXPORT_BYTES)
            try:
                attrs = _attrs(f, h5_path)

                def visit(name, obj):
                    if not isinstance(obj, h5py.Dataset):
                        return
                    var = _unique(mat_name(name.replace("/", "_")), used)
                    variables[var] = _dataset_value(obj)
                    info = _attrs(obj, h5_path)
                    dims = [d[0].name.rsplit("/", 1)[-1] if len(d) else "" for d in obj.dims]
                    info["dims"] = ",".join(dims)
                    info["h5_path"] = "/" + name
                    if obj.parent.name != "/":
                        for k, v in _attrs(obj.parent, h5_path).items():
                            info.setdefault(mat_name(f"group_{k}"), v)
                    meta[var] = info

                f.visititems(visit)
            except (OSError, ValueError, TypeError, KeyError, RuntimeError) as exc:
                why = (str(exc).splitlines() or [type(exc).__name__])[0]
                raise ConfigError(f"cannot read {h5_path}: {why}", key="RESULT") from None
    variables["attrs"] = attrs
    variables["meta"] = meta
    variables["source_file"] = str(h5_path.name)
    return write_mat(mat_path, variables)


def mat_name(name: str) -> str:
    """A valid MATLAB variable/field name for ``name`` (letters, digits, ``_``; ≤ 63 chars).

    Every other character becomes ``_``; a name that does not start with a letter gets the
    prefix ``v_``; the result is cut to MATLAB's 63 characters (so two long names can
    collide: :func:`export_result_mat` makes them unique).

    Parameters
    ----------
    name : str
        Any name (converted with ``str``), e.g. an HDF5 path or attribute name.

    Returns
    -------
    str
        The MATLAB identifier; ``name`` itself when it already is one.

    Examples
    --------
    >>> mat_name("cases/ocm_nu_1.175/x".replace("/", "_"))
    'cases_ocm_nu_1_175_x'
    >>> mat_name("2nd-run"), len(mat_name("a" * 70))
    ('v_2nd_run', 63)
    """
    s = re.sub(r"[^A-Za-z0-9_]", "_", str(name))
    if not s or not s[0].isalpha():
        s = "v_" + s
    return s[:63]


def _unique(name: str, used: set) -> str:
    base, k = name, 1
    while name in used:
        k += 1
        suffix = f"_{k}"
        name = base[: 63 - len(suffix)] + suffix
    used.add(name)
    return name


def _dataset_value(ds):
    import h5py

    if h5py.check_string_dtype(ds.dtype) is not None:
        data = ds[()]
        return (np.array([_text(x) for x in np.ravel(data)], dtype=object).reshape(np.shape(data))
                if np.ndim(data) else _text(data))
    arr = ds[()]
    if isinstance(arr, np.ndarray) and arr.dtype.kind == "b":
        return arr.astype(np.uint8)
    if isinstance(arr, np.ndarray) and arr.dtype.kind == "c":
        return arr
    return arr


def _attrs(obj, path) -> dict:
    """The attributes of an HDF5 object as MATLAB values (internal ones left out).

    Each attribute's declared size is checked before it is read (at most
    :data:`MAX_EXPORT_BYTES`); byte strings that are not UTF-8 keep their bytes as
    ``\\xNN`` escapes; a type that is not a number or a string is refused.
    """
    from ..errors import ConfigError

    out = {}
    for k in obj.attrs:
        if k in _H5_INTERNAL:
            continue
        aid = obj.attrs.get_id(k)
        shape = aid.shape or ()
        if int(np.prod(shape, dtype=float)) * aid.dtype.itemsize > MAX_EXPORT_BYTES:
            raise ConfigError(f"attribute {k!r} of {obj.name} in {path} is too large",
                              key="RESULT")
        try:
            v = obj.attrs[k]
        except UnicodeDecodeError:
            v = _raw_attr(aid)
        except (OSError, TypeError, ValueError) as exc:
            raise ConfigError(f"attribute {k!r} of {obj.name} in {path} cannot be read "
                              f"({(str(exc).splitlines() or [type(exc).__name__])[0]})",
                              key="RESULT") from None
        out[mat_name(k)] = _attr(v, f"attribute {k!r} of {obj.name} in {path}")
    return out


def _text(v) -> str:
    """UTF-8 text of a stored string; undecodable bytes kept as ``\\xNN`` escapes."""
    if isinstance(v, str):
        v = v.encode("utf-8", "surrogateescape")
    elif not isinstance(v, bytes):
        return str(v)
    return v.decode("utf-8", "backslashreplace")


def _raw_attr(aid):
    import h5py

    raw = np.empty(aid.shape or (), dtype=h5py.string_dtype(encoding="ascii"))
    aid.read(raw, mtype=h5py.h5t.py_create(raw.dtype))
    return raw[()] if raw.ndim == 0 else raw


def _attr(v, where=""):
    from ..errors import ConfigError

    if isinstance(v, (bytes, str)):
        return _text(v)
    if isinstance(v, np.ndarray) and v.dtype.kind in "SOU":
        return np.array([_text(x) for x in v.ravel()], dtype=object)
    if isinstance(v, np.ndarray) and v.dtype.kind not in "biufcU":
        raise ConfigError(f"{where} has a {v.dtype} type; only numbers and strings are read",
                          key="RESULT")
    if isinstance(v, np.generic):
        if v.dtype.kind not in "biufcUS":
            raise ConfigError(f"{where} has a {v.dtype} type; only numbers and strings are read",
                              key="RESULT")
        return v.item()
    if not isinstance(v, (str, int, float, complex, np.ndarray)):
        raise ConfigError(f"{where} has a {type(v).__name__} value; only numbers and strings "
                          "are read", key="RESULT")
    return v
