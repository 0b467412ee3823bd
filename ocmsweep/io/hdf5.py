"""HDF5 result files: dimension scales, flat attributes, atomic writes.

Every grid axis is an h5py dimension scale with ``units`` and ``long_name``; ragged
per-scenario lists (stable intervals, boundaries) are NaN-padded along their own scaled
dimensions (``interval``, ``bound``, ``boundary``).  The resolved config is stored as a YAML
string attribute.  Files open with ``xarray.open_dataset(path, engine="h5netcdf")``.
Files are written to a temporary name in the target directory and renamed into place,
so an interrupted run never leaves a half-written file.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import json
import os
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Iterator

import h5py
import numpy as np

from ..errors import ConfigError
from ..sweeps.delay import STATUS_CODES, DelayResult
from ..sweeps.flutter import AircraftFlutterResult
from ..sweeps.region import RegionResult

__all__ = ["atomic_path", "config_hash", "ensure_out_dir", "package_versions", "write_region",
           "write_delay", "write_flutter", "write_suppression"]

_PACKAGES = ("ocmsweep", "numpy", "scipy", "control", "h5py", "joblib", "pydantic")


def ensure_out_dir(out_dir, key: str = "--out") -> Path:
    """Create ``out_dir`` (and parents) or raise a one-line :class:`ConfigError`."""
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


@contextlib.contextmanager
def atomic_path(path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def config_hash(config_yaml: str) -> str:
    """SHA-256 hex digest of the resolved config text (stored as ``config_sha256``)."""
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


def write_region(result: RegionResult, path, *, summary: dict | None = None) -> Path:
    """Write a region sweep to ``path`` (HDF5) atomically.

    Datasets: ``spectral_abscissa`` and ``stable`` over (extra axes…, nu_x, nu_y);
    per scenario ``s_stable``, ``nu_diagonal_stable`` (interval, bound), ``s_boundaries``,
    ``nu_critical`` (boundary), ``observer_gain_norm``, ``baseline_stable``.
    """
    path = Path(path)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            _write_region(f, result)
            if summary is not None:
                f.attrs["summary_json"] = json.dumps(summary, allow_nan=False)
    return path


def write_delay(result: DelayResult, path, *, summary: dict | None = None) -> Path:
    """Write a delay-margin sweep to ``path`` (HDF5) atomically.

    Datasets ``delay_margin`` [s], ``omega`` [rad/s] and ``status`` (0 finite, 1 unstable
    without delay, 2 stable for every delay) over (extra axes…, nu) or (…, nu_x, nu_y).
    """
    path = Path(path)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            _common_attrs(f, "delay_margin", result.name, result.config_yaml)
            f.attrs["delay_at"] = result.at
            f.attrs["methods"] = ",".join(sorted({sc.method for sc in result.scenarios}))
            f.attrs["status_codes"] = json.dumps(STATUS_CODES)
            if summary is not None:
                f.attrs["summary_json"] = json.dumps(summary, allow_nan=False)
            dims = []
            for a in list(result.extra_axes) + list(result.nu_axes):
                _scale(f, a.name, a.values, a.units, a.long_name)
                dims.append(a.name)
            _data(f, "delay_margin", result.stacked("tau"), dims, "s",
                  "time-delay margin t_d of A_cl_inf (Eq. 22); 0: unstable at tau = 0; inf: none")
            _data(f, "omega", result.stacked("omega"), dims, "rad/s", "crossing frequency")
            codes = np.vectorize(STATUS_CODES.__getitem__)(result.stacked("status"))
            _data(f, "status", codes.astype(np.int8), dims, "1",
                  "0 finite, 1 unstable without delay, 2 stable for every delay",
                  flag_values="0 1 2", flag_meanings="finite unstable_at_zero delay_independent")
    return path


def write_flutter(result, path, *, summary: dict | None = None) -> Path:
    """Write a flutter map (aircraft) or a wing speed sweep to ``path`` atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            _common_attrs(f, "flutter", result.name, result.config_yaml)
            if summary is not None:
                f.attrs["summary_json"] = json.dumps(summary, allow_nan=False)
            if isinstance(result, AircraftFlutterResult):
                f.attrs["fuel_fraction"] = result.fuel_fraction
                for a in (result.n_modes, result.mach, result.altitude):
                    _scale(f, a.name, a.values, a.units, a.long_name)
                dims = ["n_modes", "mach", "altitude_ft"]
                _data(f, "growth_rate", result.growth, dims, "1/s",
                      "largest real part of the elastic-mode eigenvalues")
                _data(f, "stable", (result.growth < 0).astype(np.int8), dims, "1",
                      "1 where every elastic mode is damped", flag_values="0 1",
                      flag_meanings="flutter stable")
                _data(f, "flutter_mach", result.flutter_mach, ["n_modes", "altitude_ft"], "1",
                      "exact flutter Mach (NaN: none in the Mach range)")
                _data(f, "flutter_omega", result.omega, ["n_modes", "altitude_ft"], "rad/s",
                      "flutter frequency")
            else:
                f.attrs["density"] = result.density
                for k in ("flutter_speed", "flutter_omega", "divergence_speed"):
                    v = getattr(result, k)
                    f.attrs[k] = np.nan if v is None else v
                _scale(f, "speed", result.speed.values, result.speed.units, result.speed.long_name)
                _data(f, "growth_rate", result.growth, ["speed"], "1/s",
                      "largest real part of the elastic-mode eigenvalues")
    return path


def write_suppression(path, *, name: str, config_yaml: str, nu_x, spectral_abscissa,
                      summary: dict) -> Path:
    """Write a flutter-suppression analysis (spectral abscissa over ``nu_x``) atomically."""
    path = Path(path)
    alpha = np.asarray(spectral_abscissa, dtype=float)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            _common_attrs(f, "flutter_suppression", name, config_yaml)
            f.attrs["summary_json"] = json.dumps(summary, allow_nan=False)
            _scale(f, "nu_x", nu_x, "1", "OCM parameter nu_x (only K_x adapted, Eq. 49)")
            _data(f, "spectral_abscissa", alpha, ["nu_x"], "1/s",
                  "spectral abscissa of the closed loop with K_ad_inf (Eq. 50)")
            _data(f, "stable", (alpha < 0).astype(np.int8), ["nu_x"], "1", "1 where stable")
    return path


def _common_attrs(f, kind, name, config_yaml):
    f.attrs["title"] = f"ocmsweep {kind}: {name}"
    f.attrs["name"] = name
    f.attrs["kind"] = kind
    f.attrs["config_yaml"] = config_yaml
    f.attrs["config_sha256"] = config_hash(config_yaml)
    f.attrs["created_utc"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    for k, v in package_versions().items():
        f.attrs[f"version_{k}"] = v


def _write_region(f: h5py.File, r: RegionResult) -> None:
    _common_attrs(f, "region", r.name, r.config_yaml)
    f.attrs["adapt_y"] = int(r.adapt_y)
    f.attrs["conventions"] = ("u = K x (K = -R^-1 B^T P); s = 1/nu_x + 1/nu_y; "
                              "rho = inf means no LTR; nu bounds 0 and inf mean unbounded")

    extra_dims = [a.name for a in r.extra_axes]
    for a in r.extra_axes:
        _scale(f, a.name, a.values, a.units, a.long_name)
    grid_dims = ["nu_x"] + (["nu_y"] if r.nu_y is not None else [])
    _scale(f, "nu_x", r.nu_x.values, r.nu_x.units, r.nu_x.long_name)
    if r.nu_y is not None:
        _scale(f, "nu_y", r.nu_y.values, r.nu_y.units, r.nu_y.long_name)

    alpha = r.spectral_abscissa
    _data(f, "spectral_abscissa", alpha, extra_dims + grid_dims, "1/s",
          "spectral abscissa of A_cl_inf (Eq. 18)")
    _data(f, "stable", (alpha < 0).astype(np.int8), extra_dims + grid_dims, "1",
          "1 where A_cl_inf is Hurwitz", flag_values="0 1", flag_meanings="unstable stable")

    k_int = max(1, max(s.s_stable.shape[0] for s in r.scenarios))
    k_bnd = max(1, max(s.s_boundaries.size for s in r.scenarios))
    _scale(f, "interval", np.arange(k_int), "1", "index of a stable interval")
    _scale(f, "bound", np.arange(2), "1", "0: lower bound, 1: upper bound")
    _scale(f, "boundary", np.arange(k_bnd), "1", "index of a stability boundary")
    shape = r.shape
    s_iv = np.full(shape + (k_int, 2), np.nan)
    nu_iv = np.full(shape + (k_int, 2), np.nan)
    s_b = np.full(shape + (k_bnd,), np.nan)
    nu_c = np.full(shape + (k_bnd,), np.nan)
    for i, sc in enumerate(r.scenarios):
        idx = np.unravel_index(i, shape) if shape else ()
        s_iv[idx][: sc.s_stable.shape[0]] = sc.s_stable
        nu_iv[idx][: sc.nu_diagonal_stable.shape[0]] = sc.nu_diagonal_stable
        s_b[idx][: sc.s_boundaries.size] = sc.s_boundaries
        nu_c[idx][: sc.nu_critical.size] = sc.nu_critical
    _data(f, "s_stable", s_iv, extra_dims + ["interval", "bound"], "1",
          "exact stable intervals of s = 1/nu_x + 1/nu_y (NaN padded)")
    _data(f, "nu_diagonal_stable", nu_iv, extra_dims + ["interval", "bound"], "1",
          "exact stable intervals of nu on nu_x = nu_y (NaN padded)")
    _data(f, "s_boundaries", s_b, extra_dims + ["boundary"], "1",
          "s at which stability changes (NaN padded)")
    _data(f, "nu_critical", nu_c, extra_dims + ["boundary"], "1",
          "diagonal nu at which stability changes (NaN padded)")
    if r.nu_y is not None:
        curves = np.full(shape + (k_bnd, r.nu_x.values.size), np.nan)
        for i, sc in enumerate(r.scenarios):
            idx = np.unravel_index(i, shape) if shape else ()
            curves[idx][: sc.boundary_nu_y.shape[0]] = sc.boundary_nu_y
        _data(f, "boundary_nu_y", curves, extra_dims + ["boundary", "nu_x"], "1",
              "exact boundary curves: nu_y with 1/nu_x + 1/nu_y = s_boundary (NaN: none)")
    _data(f, "observer_gain_norm", r.stacked("observer_gain_norm"), extra_dims, "1",
          "2-norm of the Kalman gain L")
    _data(f, "baseline_stable", r.stacked("baseline_stable").astype(np.int8), extra_dims, "1",
          "1 where the non-adaptive LQG loop is stable")
    f.attrs["sigma"] = float(r.sigma)
    _data(f, "model_difference_norm", r.stacked("model_difference_norm"), extra_dims, "1",
          "H_sigma-2 norm of G_p - G_c (Eq. 30) at the file's sigma (inf: D_p != D_c)")
    _write_lyapunov(f, r, extra_dims)
    _data(f, "n_intervals", np.array([s.s_stable.shape[0] for s in r.scenarios]).reshape(shape),
          extra_dims, "1", "number of stable s-intervals")


def _write_lyapunov(f, r: RegionResult, extra_dims):
    """Lyapunov bounds (Eqs. 8-14): c1..c12 and, per reading, feasibility and nu ranges."""
    summaries = [sc.lyapunov for sc in r.scenarios]
    if all(s is None for s in summaries):
        return
    shape = r.shape
    names = next(s for s in summaries if s is not None)["c"].keys()
    for name in names:
        vals = np.array([np.nan if s is None else s["c"][name] for s in summaries]).reshape(shape)
        _data(f, f"lyapunov_{name}", vals, extra_dims, "1", f"Lyapunov constant {name} (Eq. 11)")
    for reading in ("corrected", "literal"):
        feas = np.array([-1 if s is None else int(s[reading]["feasible"]) for s in summaries])
        _data(f, f"lyapunov_{reading}_feasible", feas.reshape(shape).astype(np.int8), extra_dims,
              "1", f"1 where the {reading} reading of Eq. (14) is feasible (-1: not computed)")
        for axis in ("nu_x", "nu_y"):
            rng = np.full(shape + (2,), np.nan)
            for i, s in enumerate(summaries):
                if s is not None and s[reading][f"{axis}_range"] is not None:
                    idx = np.unravel_index(i, shape) if shape else ()
                    rng[idx] = s[reading][f"{axis}_range"]
            _data(f, f"lyapunov_{reading}_{axis}_range", rng, extra_dims + ["bound"], "1",
                  f"{axis} range certified by the {reading} reading of Eq. (14) (NaN: none)")


def _scale(f, name, values, units, long_name):
    ds = f.create_dataset(name, data=np.asarray(values, dtype=float if name not in
                                                 ("interval", "bound", "boundary") else np.int64))
    ds.attrs["units"] = units
    ds.attrs["long_name"] = long_name
    ds.make_scale(name)
    return ds


def _data(f, name, values, dims, units, long_name, **attrs):
    values = np.asarray(values)
    ds = f.create_dataset(name, data=values)
    ds.attrs["units"] = units
    ds.attrs["long_name"] = long_name
    for k, v in attrs.items():
        ds.attrs[k] = v
    if len(dims) != values.ndim:
        raise AssertionError(f"{name}: {len(dims)} dims for a {values.ndim}-D array")
    for i, d in enumerate(dims):
        ds.dims[i].attach_scale(f[d])
    return ds
