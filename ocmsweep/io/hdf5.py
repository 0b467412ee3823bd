"""HDF5 result files: dimension scales, flat attributes, atomic writes.

Every grid axis is an h5py dimension scale with ``units`` and ``long_name``; ragged
per-scenario lists (stable intervals, boundaries) are NaN-padded along their own scaled
dimensions (``interval``, ``bound`` = ``"lower"``/``"upper"``, ``boundary``).  ``long_name`` is
a short label (xarray's automatic axis labels read "<long_name> [<units>]"); the explanation
is in ``description``.  Integer axes are stored as integers; flag variables carry numeric
``flag_values`` with ``flag_meanings``.  The resolved config is stored as a YAML string
attribute.  Files open with ``xarray.open_dataset(path, engine="h5netcdf")``.
Files are written to a temporary name in the target directory and renamed into place,
so an interrupted run never leaves a half-written file.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import glob
import hashlib
import json
import os
import re
import secrets
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Iterator

import h5py
import numpy as np

from ..errors import ConfigError
from ..sweeps.delay import DelayResult
from ..sweeps.region import RegionResult
from .declarations import (AXIS_LABELS, BOUND_LABELS, common_attrs, delay_data, flutter_data,
                           region_data)

__all__ = ["atomic_path", "check_targets", "config_hash", "ensure_out_dir", "package_versions",
           "remove_stale_temps", "write_region", "write_delay", "write_flutter",
           "write_common_attrs", "write_scale", "write_variable",
           "write_result_data", "write_declared", "BOUND_LABELS"]

_TEMP_NAME = re.compile(r"\.(?P<stem>.*)\.tmp-(?P<pid>[0-9]{1,10})-[0-9a-f]{8}(?P<suffix>.*)")
_PACKAGES = ("ocmsweep", "numpy", "scipy", "control", "h5py", "joblib", "pydantic")

def ensure_out_dir(out_dir, key: str = "--out") -> Path:
    """Create ``out_dir`` (and parents) or raise a one-line :class:`ConfigError`.

    Call it only after the config is validated, so bad input never leaves a new empty
    directory behind.  Directories are created with the process umask.  Writability is
    probed by creating and removing a temporary file in the directory.

    Parameters
    ----------
    out_dir : str or Path
        Output directory; it may exist already.
    key : str, optional
        Key of the error message (default ``--out``, the CLI option that named the folder).

    Returns
    -------
    Path
        ``out_dir`` as a :class:`~pathlib.Path`, existing and writable.

    Raises
    ------
    ConfigError
        With key ``key``, if the directory cannot be created (e.g. a parent is a file) or
        is not writable.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as tmp:     # doctest: +ELLIPSIS
    ...     d = pathlib.Path(tmp)
    ...     print(ensure_out_dir(d / "results" / "run1").is_dir())
    ...     _ = (d / "file").write_text("x")
    ...     try:
    ...         ensure_out_dir(d / "file" / "sub")
    ...     except ConfigError as exc:
    ...         print(exc)
    True
    --out: cannot create output directory '.../file/sub': Not a directory
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create output directory {str(out)!r}: {exc.strerror}",
                          key=key) from None
    try:
        fd, probe = tempfile.mkstemp(prefix=".ocmsweep-probe-", dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigError(f"output directory {str(out)!r} is not writable: {exc.strerror}",
                          key=key) from None
    return out


def check_targets(paths=(), *, partial_dirs=(), key: str = "--out") -> None:
    """Refuse, before any work, output paths that could not be written at the end.

    Parameters
    ----------
    paths : iterable of path
        Every result and plot file the command writes (``<name>.h5``,
        ``<name>_region.png``), named up front: each must not exist, or be a regular file
        (it is then replaced), and no two may be the same file.
    partial_dirs : iterable of path
        ``<name>.h5.partial`` folders of resumable runs: each must not exist, or be a directory.
    key : str
        Error key (``--out``).

    Raises
    ------
    ConfigError
        Naming the first offending path.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     d = pathlib.Path(tmp)
    ...     check_targets([d / "x.h5"], partial_dirs=[d / "x.h5.partial"])   # all free: None
    ...     check_targets([d])                      # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: --out: '...' is a directory; remove it or choose another ...
    """
    seen = set()
    for p in map(Path, paths):
        if os.path.abspath(p) in seen:
            raise ConfigError(f"{str(p)!r} would be written twice by this command (two of its "
                              "outputs have the same name: rename a case or the config)",
                              key=key)
        seen.add(os.path.abspath(p))
        if p.exists() and not p.is_file():
            what = "a directory" if p.is_dir() else "not a regular file"
            raise ConfigError(f"{str(p)!r} is {what}; remove it or choose another name or "
                              "output directory", key=key)
    for p in map(Path, partial_dirs):
        if p.exists() and not p.is_dir():
            raise ConfigError(f"{str(p)!r} should be the partial-results folder of an "
                              "interrupted run but is a file; remove it", key=key)


@contextlib.contextmanager
def atomic_path(path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    The temporary file is ``.<stem>.tmp-<pid>-<8 hex><suffix>`` in the target's directory
    (same file system, so the rename is atomic; same suffix, so writers that choose a format
    by extension work).  It is created with mode ``0o666`` and the process umask applies, so
    results get the same permissions as any file the user creates (not ``tempfile``'s 0600).
    Temporary files of the same target left by a process that no longer runs (a ``kill -9``
    during the final write) are removed first.  On an error the temporary file is removed and
    ``path`` is untouched.

    Parameters
    ----------
    path : str or Path
        The final file.  It must not exist or be a regular file (replaced on success); its
        directory must exist.

    Yields
    ------
    Path
        The temporary file (already created, empty) to write to; it is renamed onto
        ``path`` when the ``with`` block ends without an exception.

    Raises
    ------
    ConfigError
        If ``path`` is a directory or cannot be replaced, no temporary file can be created
        in its directory, or writing it fails with an operating-system error (disk full,
        file too large: ``cannot write 'PATH': File too large``; key ``--out``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     d = pathlib.Path(tmp)
    ...     with atomic_path(d / "a.txt") as t:
    ...         _ = t.write_text("done")
    ...     print((d / "a.txt").read_text(), [p.name for p in d.iterdir()])
    ...     try:
    ...         with atomic_path(d / "a.txt") as t:
    ...             _ = t.write_text("half")
    ...             raise RuntimeError("interrupted")
    ...     except RuntimeError:
    ...         pass
    ...     print((d / "a.txt").read_text(), [p.name for p in d.iterdir()])
    done ['a.txt']
    done ['a.txt']
    """
    path = Path(path)
    check_targets([path])
    remove_stale_temps(path)
    tmp = _create_temp(path)
    try:
        try:
            yield tmp
        except (OSError, RuntimeError) as exc:   # disk full, file too large: name the file
            if isinstance(exc, RuntimeError) and "errno =" not in str(exc):
                raise                  # not an I/O error (h5py reports those as RuntimeError)
            raise ConfigError(f"cannot write {str(path)!r}: {_why(exc)}", key="--out") from None
        try:
            os.replace(tmp, path)
        except OSError as exc:
            raise ConfigError(f"cannot write {str(path)!r}: {exc.strerror}", key="--out") from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def _why(exc: Exception) -> str:
    """The reason of an OS error in a few words (h5py's messages are long and nested)."""
    if getattr(exc, "strerror", None):
        return exc.strerror
    text = str(exc)
    for marker in ("errno = 27", "File too large"):
        if marker in text:
            return "File too large"
    for marker in ("errno = 28", "No space left"):
        if marker in text:
            return "No space left on device"
    return (text.splitlines() or [type(exc).__name__])[0][:200]


def remove_stale_temps(path) -> list:
    """Remove temporary files of ``path`` (see :func:`atomic_path`) whose process is gone.

    A temporary file is stale when the pid in its name is not a running process on this
    machine; files of running processes (including this one) are left alone, and so are
    files whose pid cannot be checked (another user's process).  Files that cannot be
    removed are skipped silently.

    Parameters
    ----------
    path : str or Path
        The target file whose temporaries (``.<stem>.tmp-<pid>-<8 hex><suffix>`` in the
        same directory) are looked for; it need not exist.

    Returns
    -------
    list of Path
        The files removed.

    Examples
    --------
    A pid above Linux's largest possible pid (2**22) cannot be running; this process's
    own temporary file stays:

    >>> import os, tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     d = pathlib.Path(tmp)
    ...     _ = (d / ".r.tmp-4999999-0123abcd.h5").write_text("left by kill -9")
    ...     mine = d / f".r.tmp-{os.getpid()}-0123abcd.h5"
    ...     _ = mine.write_text("being written")
    ...     print([p.name for p in remove_stale_temps(d / "r.h5")], mine.exists())
    ['.r.tmp-4999999-0123abcd.h5'] True
    """
    path = Path(path)
    removed = []
    pattern = f".{glob.escape(path.stem)}.tmp-*-*{glob.escape(path.suffix)}"
    for p in path.parent.glob(pattern):
        m = _TEMP_NAME.fullmatch(p.name)
        if m is None or m["stem"] != path.stem or m["suffix"] != path.suffix:
            continue
        if _pid_alive(int(m["pid"])):
            continue
        try:
            p.unlink()
            removed.append(p)
        except OSError:
            pass
    return removed


def config_hash(config_yaml: str) -> str:
    """SHA-256 hex digest of the resolved config text (stored as ``config_sha256``).

    Parameters
    ----------
    config_yaml : str
        The resolved config as YAML text, hashed as UTF-8 bytes.

    Returns
    -------
    str
        64 lower-case hexadecimal digits.

    Examples
    --------
    >>> import hashlib
    >>> h = config_hash("name: demo")
    >>> h[:12], h == hashlib.sha256(b"name: demo").hexdigest()
    ('88aeeaeef801', True)
    """
    return hashlib.sha256(config_yaml.encode()).hexdigest()


def package_versions() -> dict:
    """Installed versions of the packages that produced a result."""
    out = {}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "unknown"
    return out


def write_region(result: RegionResult, path, *, summary: dict | None = None,
                 extra=None) -> Path:
    """Write a region sweep to ``path`` (HDF5) atomically.

    The variables of :func:`~ocmsweep.io.declarations.region_data`: ``spectral_abscissa``
    [1/s] of A_cl∞ (Eq. 18) and ``stable`` over (extra axes…, nu_y, nu_x); per scenario
    ``s_stable``, ``nu_diagonal_stable`` (interval, bound), ``s_boundaries``, ``nu_critical``
    (boundary), ``max_stable_nu`` with its flag ``max_stable_nu_status``, ``boundary_nu_y``
    (2-D sweeps), ``observer_gain_norm``, ``L`` and ``K_lqr`` (when every scenario has the
    same gain shapes), ``baseline_stable``, ``model_difference_norm`` (Eq. 30, at the
    attribute ``sigma``), ``n_intervals``, ``n_boundaries`` and, when computed, the Lyapunov
    bounds ``lyapunov_*`` (Eqs. 8-14); the coordinate ``ltr`` over a ``rho`` axis.  File attributes: see :func:`write_common_attrs`, plus ``adapt_y``,
    ``conventions``, ``sigma`` and ``summary_json``.

    Parameters
    ----------
    result : RegionResult
        A region sweep with its grid abscissa (:func:`~ocmsweep.sweeps.region.run_region`
        with the default ``grid_abscissa=True``).
    path : str or Path
        Target ``.h5`` file (replaced atomically, see :func:`atomic_path`).
    summary : dict, optional
        The command's JSON summary, stored as the attribute ``summary_json``.
    extra : callable, optional
        ``extra(f)`` adds datasets to the open file before it is renamed into place (the
        ``delta_boundary`` curves, :func:`ocmsweep.io.delta_boundary.write_delta_boundary`).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ConfigError
        If ``path`` cannot be written (key ``--out``).
    ValueError
        If ``summary`` holds NaN or ±∞ (strict JSON); nothing is written.

    Examples
    --------
    The two-state system of Eq. (29) with the Fig. 6(b) perturbation, on a 7 × 7 grid;
    the stable set is ``s = 1/nu_x + 1/nu_y > 1.6996``, i.e. ``nu < 2/1.6996 = 1.17674``
    on the diagonal (the paper's 1.175):

    >>> import pathlib, tempfile, h5py
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.region import run_region
    >>> cfg = parse_config({"name": "two_state",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "plant": {"perturbation": {"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05}},
    ...     "sweep": {"nu_x": {"log": [1e-3, 1e3], "num": 7},
    ...               "nu_y": {"log": [1e-3, 1e3], "num": 7}}})
    >>> result = run_region(cfg, jobs=1)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = write_region(result, pathlib.Path(d) / "two_state.h5", summary={"n": 1})
    ...     with h5py.File(p) as f:
    ...         print(f["stable"].shape, [dim[0].name for dim in f["stable"].dims])
    ...         print(f["s_stable"][()].round(4).tolist(), f["nu_critical"][()].round(5))
    ...         print(str(f.attrs["kind"]), str(f.attrs["summary_json"]))
    (7, 7) ['/nu_y', '/nu_x']
    [[1.6996, inf]] [1.17674]
    region {"n": 1}
    """
    return write_declared(region_data(result), path, summary=summary, extra=extra)


def write_delay(result: DelayResult, path, *, summary: dict | None = None) -> Path:
    """Write a delay-margin sweep to ``path`` (HDF5) atomically.

    Datasets ``delay_margin`` [s] (t_d of A_cl∞, Eq. 22), ``omega`` [rad/s] and
    ``status`` (0 finite, 1 unstable without delay, 2 stable for every delay) over (extra
    axes…, nu) or (…, nu_x, nu_y).  File attributes: see :func:`write_common_attrs`, plus
    ``delay_at``, ``methods``, ``status_codes`` (JSON) and ``summary_json``.

    Parameters
    ----------
    result : DelayResult
        A delay-margin sweep (:func:`~ocmsweep.sweeps.delay.run_delay`).
    path : str or Path
        Target ``.h5`` file (replaced atomically, see :func:`atomic_path`).
    summary : dict, optional
        The command's JSON summary, stored as the attribute ``summary_json``.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ConfigError
        If ``path`` cannot be written (key ``--out``).
    ValueError
        If ``summary`` holds NaN or ±∞ (strict JSON); nothing is written.

    Examples
    --------
    The system of :func:`write_region` on the diagonal: finite margins below the critical
    ``nu = 1.17674``, status 1 (unstable without delay, t_d = 0) above it:

    >>> import pathlib, tempfile, h5py
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.delay import run_delay
    >>> cfg = parse_config({"name": "two_state",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "plant": {"perturbation": {"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05}},
    ...     "sweep": {"nu_x": {"log": [1e-3, 1e3], "num": 7}}})
    >>> result = run_delay(cfg, jobs=1)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     with h5py.File(write_delay(result, pathlib.Path(d) / "d.h5")) as f:
    ...         print(f["nu"][()].tolist())
    ...         print(f["status"][()].tolist(), str(f["status"].attrs["flag_meanings"]))
    ...         print((f["delay_margin"][()] > 0).tolist())
    [0.001, 0.01, 0.1, 1.0, 10.0, 100.0, 1000.0]
    [0, 0, 0, 0, 1, 1, 1] finite unstable_at_zero delay_independent
    [True, True, True, True, False, False, False]
    """
    return write_declared(delay_data(result), path, summary=summary)


def write_flutter(result, path, *, summary: dict | None = None) -> Path:
    """Write a flutter map (aircraft) or a wing speed sweep to ``path`` atomically.

    Aircraft (:class:`~ocmsweep.sweeps.flutter.AircraftFlutterResult`): ``growth_rate``
    [1/s] and ``stable`` over (``n_modes``, ``mach``, ``altitude_ft``), ``flutter_mach`` and
    ``flutter_omega`` [rad/s] over (``n_modes``, ``altitude_ft``) (Fig. 11), attribute
    ``fuel_fraction``.  Wing (:class:`~ocmsweep.sweeps.flutter.WingFlutterResult`):
    ``growth_rate`` [1/s] over ``speed`` [m/s], attributes ``density`` [kg/m^3],
    ``flutter_speed`` [m/s], ``flutter_omega`` [rad/s] and ``divergence_speed`` [m/s]
    (NaN where the result has ``None``: not in the speed range).

    Parameters
    ----------
    result : AircraftFlutterResult or WingFlutterResult
        The flutter sweep (:func:`~ocmsweep.sweeps.flutter.run_flutter`); anything that
        is not an aircraft result is written as a wing result.
    path : str or Path
        Target ``.h5`` file (replaced atomically, see :func:`atomic_path`).
    summary : dict, optional
        The command's JSON summary, stored as the attribute ``summary_json``.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ConfigError
        If ``path`` cannot be written (key ``--out``).
    ValueError
        If ``summary`` holds NaN or ±∞ (strict JSON); nothing is written.

    Examples
    --------
    A hand-made wing result (growth rate ``U - 137`` [1/s], so flutter at 137 m/s, no
    divergence in the range):

    >>> import pathlib, tempfile, h5py
    >>> from ocmsweep.config.spec import ResolvedAxis
    >>> from ocmsweep.sweeps.flutter import WingFlutterResult
    >>> U = np.linspace(50.0, 200.0, 4)
    >>> wing = WingFlutterResult("w", "name: w", 1.225,
    ...                          ResolvedAxis("speed", U, "m/s", "speed"), U - 137.0,
    ...                          137.0, 70.0, None)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     with h5py.File(write_flutter(wing, pathlib.Path(d) / "w.h5")) as f:
    ...         print(sorted(f), f["growth_rate"][()].tolist(), str(f["speed"].attrs["units"]))
    ...         print(f["flutter_speed"][()], f["divergence_speed"][()])
    ['density', 'divergence_found', 'divergence_speed', 'flutter_found', 'flutter_omega', 'flutter_speed', 'growth_rate', 'speed'] [-87.0, -37.0, 13.0, 63.0] m/s
    137.0 nan
    """
    return write_declared(flutter_data(result), path, summary=summary)


def write_common_attrs(f, kind: str, name: str, config_yaml: str) -> None:
    """Flat file attributes: title, name, kind, resolved config (YAML) and its SHA-256,
    creation time (UTC) and ``version_<package>``.

    Writes ``title`` (``"ocmsweep <kind>: <name>"``), ``name``, ``kind``, ``config_yaml``,
    ``config_sha256`` (:func:`config_hash`), ``created_utc`` (ISO 8601, seconds) and one
    ``version_<package>`` per package of :func:`package_versions`.

    Parameters
    ----------
    f : h5py.File or h5py.Group
        Open, writable file (or group) that receives the attributes.
    kind : str
        Result kind (``region``, ``delay_margin``, ``flutter``, ``simulation``, …).
    name : str
        Config name.
    config_yaml : str
        Resolved config as YAML text.

    Returns
    -------
    None

    Examples
    --------
    >>> import h5py, tempfile, os
    >>> with tempfile.TemporaryDirectory() as d:
    ...     with h5py.File(os.path.join(d, "a.h5"), "w") as f:
    ...         write_common_attrs(f, "region", "demo", "name: demo")
    ...         print(str(f.attrs["title"]), str(f.attrs["config_sha256"])[:12])
    ocmsweep region: demo 88aeeaeef801
    """
    for k, v in common_attrs(kind, name, config_yaml).items():
        f.attrs[k] = v
    f.attrs["config_sha256"] = config_hash(config_yaml)
    f.attrs["created_utc"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    for k, v in package_versions().items():
        f.attrs[f"version_{k}"] = v


def write_result_data(f, data) -> None:
    """Write a declared result (:class:`~ocmsweep.io.variables.ResultData`) and the common
    attributes of :func:`write_common_attrs` to the open file or group ``f``.

    Parameters
    ----------
    f : h5py.File or h5py.Group
        Open, writable file or group.
    data : ResultData
        The declared result (:mod:`ocmsweep.io.declarations`).
    """
    write_common_attrs(f, data.kind, data.attrs["name"], data.attrs["config_yaml"])
    data.write(f)


def write_declared(data, path, *, summary: dict | None = None, extra=None) -> Path:
    """Write one declared result to ``path`` atomically (a temporary file renamed into place).

    Parameters
    ----------
    data : ResultData
        The declared result (:mod:`ocmsweep.io.declarations`), written by
        :func:`write_result_data`.
    path : str or Path
        Target ``.h5`` file (see :func:`atomic_path`).
    summary : dict, optional
        The command's JSON summary, stored as the attribute ``summary_json`` (strict JSON:
        NaN or ±∞ raise ``ValueError`` and nothing is written).
    extra : callable, optional
        ``extra(f)`` adds to the open file before it is renamed into place.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            write_result_data(f, data)
            if summary is not None:
                f.attrs["summary_json"] = json.dumps(summary, allow_nan=False)
            if extra is not None:
                extra(f)
    return path


def write_scale(f, name: str, values, units: str, long_name: str, *,
                description: str | None = None):
    """Create a dimension-scale dataset ``name`` with ``units``, ``long_name``, ``description``.

    Integer values stay integers, strings are stored as variable-length UTF-8 (xarray reads
    them as string coordinates), everything else as float64.  A long ``long_name`` of a
    known config axis is replaced by its short label and kept as ``description``.

    Parameters
    ----------
    f : h5py.File or h5py.Group
        Open, writable file or group; ``name`` must not exist in it yet.
    name : str
        Dataset and dimension-scale name (``nu_x``, ``tau``, ``interval``, …).
    values : array_like
        Axis values: integers/booleans are stored as int64, strings as UTF-8, anything
        else as float64.
    units : str
        ``units`` attribute (``"1"`` for dimensionless, ``"s"``, ``"rad/s"``, ``"ft"``, …).
    long_name : str
        ``long_name`` attribute: a short label (xarray labels axes "<long_name> [<units>]").
        For a known config axis (``nu_x``, ``rho``, ``delta_B``, ``mach``, ``tau``, …) a
        different ``long_name`` is replaced by the short label when ``description`` is not
        given, and becomes the ``description``.
    description : str, optional
        ``description`` attribute (the longer explanation); omitted when empty.

    Returns
    -------
    h5py.Dataset
        The new dimension scale.

    Raises
    ------
    ValueError
        If ``name`` already exists in ``f`` (from h5py).

    Examples
    --------
    >>> import h5py, tempfile, os
    >>> with tempfile.TemporaryDirectory() as d:
    ...     with h5py.File(os.path.join(d, "a.h5"), "w") as f:
    ...         print(write_scale(f, "input_channel", np.arange(2), "1", "input").dtype.kind)
    ...         nu = write_scale(f, "nu_x", [0.1, 1.0], "1", "OCM parameter nu_x")
    ...         print(str(nu.attrs["long_name"]), "/", str(nu.attrs["description"]))
    ...         print(write_scale(f, "bound", np.array(["lower", "upper"]), "1",
    ...                           "interval bound").asstr()[()].tolist())
    i
    nu_x / OCM parameter nu_x
    ['lower', 'upper']
    """
    v = np.asarray(values)
    if v.dtype.kind in "USO":
        data = np.array([str(x) for x in v.ravel()], dtype=h5py.string_dtype()).reshape(v.shape)
    elif v.dtype.kind in "iub":
        data = v.astype(np.int64)
    else:
        data = v.astype(float)
    if description is None and name in AXIS_LABELS and long_name != AXIS_LABELS[name]:
        long_name, description = AXIS_LABELS[name], long_name
    ds = f.create_dataset(name, data=data)
    ds.attrs["units"] = units
    ds.attrs["long_name"] = long_name
    if description:
        ds.attrs["description"] = description
    ds.make_scale(name)
    return ds


def write_variable(f, name: str, values, dims, units: str, long_name: str, *,
                   description: str | None = None, **attrs):
    """Create dataset ``name`` over the scales ``dims`` with ``units``, a short ``long_name``
    and an optional ``description``; further ``attrs`` (e.g. ``flag_values`` as numbers,
    ``flag_meanings``) are stored as given.

    Parameters
    ----------
    f : h5py.File or h5py.Group
        Open, writable file or group holding the dimension scales ``dims``.
    name : str
        Dataset name; must not exist in ``f`` yet.
    values : array_like
        The data, stored with its own dtype (``np.asarray(values)``).
    dims : sequence of str
        One existing dimension scale of ``f`` per axis of ``values`` (see
        :func:`write_scale`), attached in order.
    units : str
        ``units`` attribute (``"1"``, ``"s"``, ``"1/s"``, ``"rad/s"``, …).
    long_name : str
        ``long_name`` attribute (a short label).
    description : str, optional
        ``description`` attribute; omitted when empty.
    **attrs
        Further attributes, stored as given, except ``flag_values`` given as a string
        such as ``"0 1"``, which is stored as numbers of the dtype of ``values``.

    Returns
    -------
    h5py.Dataset
        The new dataset.

    Raises
    ------
    AssertionError
        If ``len(dims)`` differs from ``values.ndim`` (a programming error; checked before
        the dataset is created).
    KeyError
        If a name in ``dims`` is not a dataset of ``f``.

    Examples
    --------
    >>> import h5py, tempfile, os
    >>> with tempfile.TemporaryDirectory() as d:
    ...     with h5py.File(os.path.join(d, "a.h5"), "w") as f:
    ...         _ = write_scale(f, "x", [1.0, 2.0], "1", "x")
    ...         ds = write_variable(f, "y", [3.0, 4.0], ["x"], "s", "y", description="demo")
    ...         print(str(ds.attrs["description"]), ds.dims[0][0].name)
    ...         flag = write_variable(f, "stable", np.array([0, 1], dtype=np.int8), ["x"],
    ...                               "1", "stable", flag_values="0 1",
    ...                               flag_meanings="unstable stable")
    ...         print(flag.attrs["flag_values"].tolist(), flag.attrs["flag_values"].dtype)
    demo /x
    [0, 1] int8
    """
    values = np.asarray(values)
    if len(dims) != values.ndim:                  # checked before anything is written
        raise AssertionError(f"{name}: {len(dims)} dims for a {values.ndim}-D array")
    ds = f.create_dataset(name, data=values)
    ds.attrs["units"] = units
    ds.attrs["long_name"] = long_name
    if description:
        ds.attrs["description"] = description
    for k, v in attrs.items():
        if k == "flag_values" and isinstance(v, str):      # "0 1" -> numbers
            v = np.array([int(x) for x in v.split()], dtype=values.dtype)
        ds.attrs[k] = v
    for i, d in enumerate(dims):
        ds.dims[i].attach_scale(f[d])
    return ds


# the names used inside this package before they were public
_scale = write_scale
_data = write_variable
_common_attrs = write_common_attrs


def _create_temp(path: Path) -> Path:
    for _ in range(100):
        tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}-{secrets.token_hex(4)}{path.suffix}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)   # umask applies
        except FileExistsError:
            continue
        except OSError as exc:
            raise ConfigError(f"cannot write in {str(path.parent)!r}: {exc.strerror}",
                              key="--out") from None
        os.close(fd)
        return tmp
    raise ConfigError(f"cannot create a temporary file beside {str(path)!r}", key="--out")


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError, OSError):
        return True           # exists (another user's) or cannot tell: leave the file alone
    return True
