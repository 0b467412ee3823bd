"""Open-loop flutter boundaries of the built-in ASE models (Section IV.A, Fig. 11).

Aircraft (``model.builtin: gtm_like``): over a Mach × altitude grid the largest real part of
the *elastic* eigenvalues (rigid-body, integrator and aerodynamic-lag roots excluded, see
:func:`ocmsweep.models.ase.aircraft.gtm_structural_eigenvalues`) gives the stable/unstable map;
at every altitude the first crossing on the Mach grid is refined by Brent's method to the
exact flutter Mach and frequency, for one or several mode counts.

Wing (``model.builtin: wing``): at a fixed density the flutter speed, frequency and the
divergence speed (:func:`ocmsweep.models.ase.wing.flutter_speed`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
import scipy.optimize

from ..defaults import JOBS
from ..config.spec import Config, ResolvedAxis, config_to_yaml
from ..errors import ConfigError
from .engine import Backend, run_chunks

__all__ = ["AircraftFlutterTask", "AircraftFlutterResult", "WingFlutterResult", "run_flutter",
           "validate_flutter"]


@dataclass(frozen=True)
class AircraftFlutterTask:
    """Settings passed explicitly to workers."""

    mach: np.ndarray
    fuel_fraction: float
    n_modes: tuple


@dataclass(frozen=True)
class AircraftFlutterResult:
    """Flutter map and boundary of the aircraft model.

    Attributes
    ----------
    growth : ndarray, shape (n_mode_counts, n_mach, n_altitude)
        Largest real part of the elastic eigenvalues [1/s].
    flutter_mach, omega : ndarray, shape (n_mode_counts, n_altitude)
        Exact flutter Mach and frequency [rad/s] (NaN: no flutter in the Mach range).
    """

    name: str
    config_yaml: str
    mach: ResolvedAxis
    altitude: ResolvedAxis
    n_modes: ResolvedAxis
    fuel_fraction: float
    growth: np.ndarray
    flutter_mach: np.ndarray
    omega: np.ndarray


@dataclass(frozen=True)
class WingFlutterResult:
    """Flutter and divergence of a wing at fixed density (None: not in the speed range)."""

    name: str
    config_yaml: str
    density: float
    speed: ResolvedAxis
    growth: np.ndarray
    flutter_speed: Optional[float]
    flutter_omega: Optional[float]
    divergence_speed: Optional[float]


def run_flutter(cfg: Config, *, jobs: int = JOBS, backend: Optional[Backend] = None,
                chunk_size: Optional[int] = None, completed: Optional[dict] = None,
                on_chunk: Optional[Callable[[int, list], None]] = None,
                progress: Optional[Callable[[int, int], None]] = None):
    """Flutter boundary of the config's built-in model (aircraft map, or wing speed).

    The aircraft map runs one altitude per item on ``backend`` (``chunk_size``, ``completed``,
    ``on_chunk`` as :func:`ocmsweep.sweeps.engine.run_chunks`); the wing search runs
    in-process (the engine options are then unused).  Aircraft: at every altitude the
    largest real part of the elastic eigenvalues on the Mach grid (Fig. 11), for each mode
    count of ``flutter.n_modes`` (default: ``model.parameters.n_modes``, else 10); the first
    stable-to-unstable crossing on the grid is refined by Brent's method (``xtol`` 1e-10) to
    the flutter Mach and frequency.  Wing: flutter speed, frequency and divergence speed at
    ``flutter.density`` over the ``flutter.speed`` range
    (:func:`ocmsweep.models.ase.wing.flutter_speed`).

    Parameters
    ----------
    cfg : Config
        A validated config with ``model.builtin`` ``gtm_like`` or ``wing`` and a
        ``flutter`` section (checked by :func:`validate_flutter` first).
    jobs : int
        Local worker processes when ``backend`` is not given (aircraft map only).
    backend : Backend, optional
        Where the altitudes run (default: loky with ``jobs`` processes).
    chunk_size : int, optional
        Altitudes per chunk (default: see :func:`~ocmsweep.sweeps.engine.make_chunks`).
    completed : dict, optional
        ``{chunk_id: columns}`` already computed (resume).
    on_chunk : callable, optional
        ``on_chunk(chunk_id, columns)`` as each chunk arrives.
    progress : callable, optional
        ``progress(done, total)`` in altitudes.

    Returns
    -------
    AircraftFlutterResult or WingFlutterResult
        The aircraft map (``growth`` [1/s] over (mode count, Mach, altitude), flutter Mach and
        ω [rad/s] per mode count and altitude, NaN where the Mach range has no crossing), or
        the wing's speeds [m/s] (``None`` when not in the speed range) and growth [1/s] per
        speed.

    Raises
    ------
    ConfigError
        Anything :func:`validate_flutter` refuses; ``flutter``-keyed errors of the built-in
        model at a grid point.

    Examples
    --------
    The Goland wing at sea level (``configs/goland.yaml``; published flutter 137.2 m/s at
    70.7 rad/s, strip-theory codes 135-141 m/s, 69-71 rad/s, see docs/ase_model.md Sec. 5):

    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "goland", "model": {"builtin": "wing", "parameters": {
    ...     "wing": {"preset": "goland"}, "speed": 100.0, "density": 1.225, "n_modes": 6}},
    ...     "flutter": {"density": 1.225, "speed": {"linear": [50.0, 300.0], "num": 60}}})
    >>> r = run_flutter(cfg, jobs=1)
    >>> round(r.flutter_speed, 1), round(r.flutter_omega, 1), round(r.divergence_speed, 1)
    (137.7, 69.4, 252.7)

    The ``gtm_like`` aircraft at 25,000 ft, 80 % fuel, 10 elastic modes:

    >>> cfg = parse_config({"name": "gtm", "model": {"builtin": "gtm_like",
    ...     "parameters": {"fuel_fraction": 0.8, "n_modes": 10}},
    ...     "flutter": {"altitude_ft": [25000], "mach": {"linear": [0.7, 0.95], "num": 6}}})
    >>> r = run_flutter(cfg, jobs=1)
    >>> r.growth.shape, r.flutter_mach.round(4), r.omega.round(2)
    ((1, 6, 1), array([[0.7893]]), array([[39.15]]))
    """
    validate_flutter(cfg)
    fl = cfg.flutter
    if cfg.model.builtin == "wing":
        return _wing(cfg)
    params = dict(cfg.model.parameters)
    alt = _axis("altitude_ft", fl.altitude_ft, "ft", "pressure altitude (ISA)")
    mach = _axis("mach", fl.mach, "1", "flight Mach number")
    n_modes = tuple(fl.n_modes or [int(params.get("n_modes", 10))])
    task = AircraftFlutterTask(mach=mach.values, fuel_fraction=float(params.get("fuel_fraction", 0.8)),
                               n_modes=n_modes)
    alts = [{"altitude_ft": float(a)} for a in alt.values]
    _altitude_column(task, alts[0], probe=True)          # bad parameters fail here, fast
    cols = run_chunks(_altitude_column, task, alts, backend=backend or Backend("loky", jobs=jobs),
                      chunk_size=chunk_size, completed=completed, on_chunk=on_chunk,
                      progress=progress)
    growth = np.stack([c[0] for c in cols], axis=-1)          # (n_modes, n_mach, n_alt)
    fm = np.stack([c[1] for c in cols], axis=-1)
    om = np.stack([c[2] for c in cols], axis=-1)
    return AircraftFlutterResult(
        name=cfg.name, config_yaml=config_to_yaml(cfg), mach=mach, altitude=alt,
        n_modes=ResolvedAxis("n_modes", np.array(n_modes, dtype=float), "1", "elastic modes kept"),
        fuel_fraction=task.fuel_fraction, growth=growth, flutter_mach=fm, omega=om)


def validate_flutter(cfg: Config) -> None:
    """Check everything :func:`run_flutter` needs, cheaply, before any output is created.

    The model section is resolved exactly as ``ocmsweep model export`` resolves it, so a
    parameter the built-in model does not know or cannot use (``speed: fast``, ``mach: [0.5]``)
    is refused here too; then the ``flutter`` section's axes.

    Parameters
    ----------
    cfg : Config
        A validated config.

    Returns
    -------
    None

    Raises
    ------
    ConfigError
        Naming the key at fault: ``model.builtin`` (not ``gtm_like``/``wing``), ``flutter``
        (missing section or axes), ``model.parameters.*`` (refused by the built-in model),
        ``flutter.density`` (not > 0), ``flutter.speed`` (fewer than 2 speeds or one <= 0),
        ``flutter.mach`` (outside (0, 1) or fewer than 2 values), ``flutter.<axis>``
        (non-finite values).

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> validate_flutter(parse_config({"name": "gtm", "model": {"builtin": "gtm_like"},
    ...     "flutter": {"altitude_ft": [25000], "mach": [0.5, 0.9]}}))
    >>> validate_flutter(parse_config({"name": "gtm", "model": {"builtin": "gtm_like"},
    ...     "flutter": {"altitude_ft": [25000], "mach": [0.8, 1.2]}}))
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: flutter.mach: Mach values must lie in (0, 1) (Prandtl-Glauert)
    """
    from ..config.spec import resolve_named_models
    fl = cfg.flutter
    if cfg.model.builtin not in ("gtm_like", "wing"):
        raise ConfigError("flutter needs a built-in ASE model (model.builtin: gtm_like or wing)",
                          key="model.builtin")
    if fl is None:
        raise ConfigError("missing flutter section", key="flutter")
    resolve_named_models(cfg)
    if cfg.model.builtin == "wing":
        if fl.density is None or fl.speed is None:
            raise ConfigError("a wing flutter search needs flutter.density and flutter.speed",
                              key="flutter")
        if not (np.isfinite(fl.density) and fl.density > 0):
            raise ConfigError(f"must be > 0 [kg/m^3], got {fl.density}", key="flutter.density")
        speed = _axis("speed", fl.speed, "m/s", "true airspeed")
        if speed.values.size < 2 or speed.values.min() <= 0:
            raise ConfigError("needs at least 2 speeds, all > 0", key="flutter.speed")
        return
    if fl.altitude_ft is None or fl.mach is None:
        raise ConfigError("the aircraft map needs flutter.altitude_ft and flutter.mach axes",
                          key="flutter")
    _axis("altitude_ft", fl.altitude_ft, "ft", "pressure altitude (ISA)")
    mach = _axis("mach", fl.mach, "1", "flight Mach number")
    if not (mach.values.min() > 0 and mach.values.max() < 1):
        raise ConfigError("Mach values must lie in (0, 1) (Prandtl-Glauert)", key="flutter.mach")
    if mach.values.size < 2:
        raise ConfigError("needs at least 2 Mach values to bracket the boundary", key="flutter.mach")


def _altitude_column(task: AircraftFlutterTask, point: dict, probe: bool = False):
    """Growth on the Mach grid and the exact flutter Mach, at one altitude, per mode count."""
    from ..models.ase.aircraft import gtm_like, gtm_structural_eigenvalues
    h = point["altitude_ft"]
    growth = np.empty((len(task.n_modes), task.mach.size))
    fm = np.full(len(task.n_modes), np.nan)
    om = np.full(len(task.n_modes), np.nan)
    for k, n in enumerate(task.n_modes):
        def g(M, n=n):
            st = gtm_structural_eigenvalues(gtm_like(M, h, task.fuel_fraction, n_modes=n,
                                                     key="flutter"))
            i = int(np.argmax(st.real))
            return st[i].real, abs(st[i].imag)
        if probe:
            g(task.mach[0])
            return None
        growth[k] = [g(M)[0] for M in task.mach]
        up = np.nonzero((growth[k, :-1] < 0) & (growth[k, 1:] >= 0))[0]
        if up.size:
            i = up[0]
            fm[k] = scipy.optimize.brentq(lambda M: g(M)[0], task.mach[i], task.mach[i + 1],
                                          xtol=1e-10, rtol=1e-12)
            om[k] = g(fm[k])[1]
    return growth, fm, om


def _wing(cfg):
    from ..models.ase.wing import flutter_speed, structural_eigenvalues, wing_modal, wing_model
    from ..models.sources import build_wing
    fl = cfg.flutter
    p = dict(cfg.model.parameters)
    speed = _axis("speed", fl.speed, "m/s", "true airspeed")     # checked by validate_flutter
    wing = build_wing(dict(p.get("wing", {"preset": "goland"})))
    n_modes = int(p.get("n_modes", 4))
    res = flutter_speed(wing, fl.density, speed_range=(speed.values.min(), speed.values.max()),
                        n_speeds=speed.values.size, n_modes=n_modes, key="flutter")
    modal = wing_modal(wing, n_modes=n_modes)
    growth = np.array([structural_eigenvalues(wing_model(modal, U, fl.density).model.A, modal, U).real.max()
                       for U in speed.values])
    return WingFlutterResult(name=cfg.name, config_yaml=config_to_yaml(cfg), density=fl.density,
                             speed=speed, growth=growth, flutter_speed=res.speed,
                             flutter_omega=res.frequency, divergence_speed=res.divergence_speed)


def _axis(name, spec, units, long_name):
    from ..config.spec import RangeAxis
    vals = spec.values() if isinstance(spec, RangeAxis) else np.array(spec, dtype=float)
    if vals.size == 0 or not np.all(np.isfinite(vals)):
        raise ConfigError("values must be finite numbers", key=f"flutter.{name}")
    return ResolvedAxis(name, vals, units, long_name)
