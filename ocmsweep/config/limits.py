"""Size limits: estimates of memory and work, checked before anything is allocated.

A small config can ask for an enormous computation (``num: 1e8`` on both ν axes is 10^16 grid
points; ``t_final: 1e12`` is 10^15 integration steps).  Every command estimates what it is
about to allocate and compute from the config alone — axis lengths are read from ``num`` or
the list length, never by building the axis — and refuses with one line naming the key, the
estimate and the limit::

    error: sweep.nu_x.num: 1e+16 grid points x 24 B ≈ 2.4e+17 B (213 PiB) exceeds
    resources.max_memory_bytes (4 GiB); ...

The limits are the ``resources:`` section of the config (:class:`Resources`; called
``limits:`` before, a name now left to the actuator limits of a simulation run); the
defaults fit a 2-core, 24 GiB machine with room to spare.  Resource limits do not change
any result, so they are not part of the resolved config that is stored and hashed.  YAML alias expansion is bounded
separately, while the file is parsed (:data:`MAX_CONFIG_NODES`).
"""

from __future__ import annotations

import math
import re
from typing import Optional

from pydantic import Field, field_validator

from ..errors import ConfigError
from .base import RangeAxis, Strict

__all__ = ["Resources", "MAX_CONFIG_NODES", "MAX_CONFIG_BYTES", "MAX_COMMAND_FILE_BYTES", "parse_bytes", "format_bytes",
           "axis_length", "check_config_size", "simulation_estimate", "check_simulation"]

#: Largest number of YAML nodes (aliases counted with multiplicity) a config may expand to.
MAX_CONFIG_NODES = 1_000_000
#: Largest config file [bytes].
MAX_CONFIG_BYTES = 16 * 2 ** 20
#: Largest command-samples file (``command: {kind: samples, file: ...}``) [bytes].
MAX_COMMAND_FILE_BYTES = 64 * 2 ** 20

_UNITS = {"": 1, "b": 1, "k": 10 ** 3, "kb": 10 ** 3, "m": 10 ** 6, "mb": 10 ** 6,
          "g": 10 ** 9, "gb": 10 ** 9, "t": 10 ** 12, "tb": 10 ** 12, "kib": 2 ** 10,
          "mib": 2 ** 20, "gib": 2 ** 30, "tib": 2 ** 40}


def parse_bytes(value) -> int:
    """A byte count from a number or a string with a unit (``"4GiB"``, ``"512 MB"``).

    Parameters
    ----------
    value : int, float or str

    Examples
    --------
    >>> parse_bytes("4 GiB"), parse_bytes(1e9), parse_bytes("512MB")
    (4294967296, 1000000000, 512000000)
    """
    if isinstance(value, bool):
        raise ValueError("must be a number of bytes or a size such as '4GiB'")
    if isinstance(value, (int, float)):
        number, unit = float(value), ""
    else:
        m = re.fullmatch(r"\s*([0-9.eE+-]+)\s*([A-Za-z]*)\s*", str(value))
        if not m or m.group(2).lower() not in _UNITS:
            raise ValueError(f"must be a number of bytes or a size such as '4GiB', got {value!r}")
        try:
            number = float(m.group(1))
        except ValueError:
            raise ValueError(f"not a size: {value!r}") from None
        unit = m.group(2).lower()
    size = number * _UNITS[unit]
    if not (math.isfinite(size) and size >= 1):
        raise ValueError(f"must be a finite size >= 1 byte, got {value!r}")
    return int(size)


def format_bytes(n: float) -> str:
    """``4 GiB``, ``1.5 MiB``, ``213 PiB`` (binary units).

    Parameters
    ----------
    n : float
        Bytes.

    Examples
    --------
    >>> format_bytes(4 * 2 ** 30), format_bytes(1536)
    ('4 GiB', '1.5 KiB')
    """
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"):
        if n < 1024 or unit == "EiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} EiB"        # pragma: no cover


class Resources(Strict):
    """``resources:`` — bounds checked before a command allocates or starts computing.

    Attributes
    ----------
    max_memory_bytes : int
        Estimated memory of the arrays a command allocates [bytes]; a number or a size such
        as ``"8GiB"`` (default 4 GiB).
    max_grid_points : int
        (ν_x, ν_y, scenario) points of a region or delay-margin sweep (default 2e8).
    max_scenarios : int
        Scenarios (one LQG/OCM design each) of a sweep (default 1e6).
    max_model_evaluations : int
        Models built and solved point by point: flutter Mach × altitude × mode counts, wing
        speeds, flutter-suppression ν_x points (default 1e6).
    max_simulation_steps : int
        Integration steps of one simulation, ``t_final / dt`` (default 1e7).
    max_delay_buffer : int
        Input-delay history entries, ``tau / dt`` × batch members (default 1e7).
    max_simulations : int
        Simulated grid points of a transient map (default 1e5).
    """

    max_memory_bytes: int = 4 * 2 ** 30
    max_grid_points: int = Field(default=200_000_000, ge=1)
    max_scenarios: int = Field(default=1_000_000, ge=1)
    max_model_evaluations: int = Field(default=1_000_000, ge=1)
    max_simulation_steps: int = Field(default=10_000_000, ge=1)
    max_delay_buffer: int = Field(default=10_000_000, ge=1)
    max_simulations: int = Field(default=100_000, ge=1)

    @field_validator("max_memory_bytes", mode="before")
    @classmethod
    def _bytes(cls, v):
        return parse_bytes(v)


def axis_length(spec) -> int:
    """Length of an axis spec without building it (``num`` or the list length; 0 if None).

    Parameters
    ----------
    spec : RangeAxis, list or None

    Examples
    --------
    >>> axis_length(RangeAxis(log=(1e-3, 1e3), num=10 ** 8)), axis_length([1, 2])
    (100000000, 2)
    """
    if spec is None:
        return 0
    if isinstance(spec, RangeAxis):
        return int(spec.num)
    return len(spec)


def check_config_size(cfg, command: str, limits: Optional[Resources] = None) -> None:
    """Refuse a config whose ``command`` would exceed ``limits`` (default ``cfg.resources``).

    Parameters
    ----------
    cfg : Config
    command : {"region", "delay-margin", "lyapunov", "flutter", "flutter-suppression",
               "transient"}
        Other commands are checked per simulation (:func:`check_simulation`).
    limits : Resources, optional
        Default: ``cfg.resources``.

    Raises
    ------
    ConfigError
        Naming the key (``sweep.nu_x.num``), the estimate and the limit.

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "x", "model": {"A": [[1]], "B": [[1]], "C": [[1]]},
    ...                     "sweep": {"nu_x": {"log": [1e-3, 1e3], "num": 100000000}}})
    >>> check_config_size(cfg, "region")
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: sweep.nu_x.num: 1e+16 grid points exceeds resources.max_grid_points (2e+08)
    """
    lim = limits if limits is not None else getattr(cfg, "resources", None) or Resources()
    if command in ("region", "delay-margin", "lyapunov"):
        _check_sweep(cfg, command, lim)
    elif command == "flutter" and cfg.flutter is not None:
        fl = cfg.flutter
        if cfg.model.builtin == "wing":
            _count(axis_length(fl.speed), lim.max_model_evaluations, "max_model_evaluations",
                   "wing speeds", "flutter.speed" + _num_suffix(fl.speed))
        else:
            n = axis_length(fl.altitude_ft) * axis_length(fl.mach) * max(1, len(fl.n_modes))
            key = max((("flutter.altitude_ft", fl.altitude_ft), ("flutter.mach", fl.mach)),
                      key=lambda kv: axis_length(kv[1]))
            _count(n, lim.max_model_evaluations, "max_model_evaluations",
                   "altitude x Mach x mode-count models", key[0] + _num_suffix(key[1]))
            _memory(n * 8 * 3, lim, key[0] + _num_suffix(key[1]),
                    f"{n:.3g} points x 24 B")
    elif command == "flutter-suppression" and cfg.suppression is not None:
        nu = cfg.suppression.nu_x
        _count(axis_length(nu), lim.max_model_evaluations, "max_model_evaluations",
               "closed-loop evaluations", "suppression.nu_x" + _num_suffix(nu))
    elif command == "transient" and cfg.transient is not None:
        tr = cfg.transient
        axes = [("transient.tau", tr.tau), ("transient.gamma_scale", tr.gamma_scale),
                ("transient.nu", tr.nu)]
        n = math.prod(axis_length(s) for _, s in axes)
        key, spec = max(axes, key=lambda kv: axis_length(kv[1]))
        _count(n, lim.max_simulations, "max_simulations", "simulated grid points",
               key + _num_suffix(spec))


def simulation_estimate(*, t_final: float, step: float, tau: float = 0.0, batch: int = 1,
                        n_state: int = 2, n_gain: int = 2, n_inputs: int = 1,
                        record_every: int = 1, command_channels: int = 0) -> dict:
    """Steps, delay buffer and memory [bytes] of one (batched) adaptive simulation.

    Mirrors :func:`ocmsweep.core.simulate.simulate`: with a delay the step shrinks so that
    τ is a whole number of steps; the recorded history holds, per member and recorded step,
    the loop state (``n_state``), the gains (``n_gain`` entries) and the delayed input, and
    the result copies it once more (outputs, inputs, gains).

    Parameters
    ----------
    t_final, step, tau : float
        Run length [s], integration step before the delay adjustment [s], input delay [s].
    batch : int
        Members integrated together.
    n_state, n_gain, n_inputs : int
        Loop state size ``n_p + 2 n_c``, gain entries ``S·m·d``, inputs ``m``.
    record_every : int
        Recording stride of the history.
    command_channels : int
        Channels of a tracking command (its tabulated values are kept), 0 without one.

    Returns
    -------
    dict
        ``step`` [s], ``n_steps``, ``n_delay`` (buffer entries per member), ``bytes``.

    Examples
    --------
    >>> e = simulation_estimate(t_final=1e12, step=1e-3)
    >>> f"{e['n_steps']:.3g}"
    '1e+15'
    """
    h = float(step)
    n_delay = 0
    if not (h > 0 and math.isfinite(h)):
        h = 0.0 if not h > 0 else h
    if tau > 0:
        n_delay = max(1, _ceil(tau / h - 1e-9)) if h > 0 else math.inf
        h = tau / n_delay
    n_steps = max(1, _ceil(t_final / h - 1e-9)) if h > 0 else math.inf
    n_rec = n_steps / max(1, int(record_every)) + 2
    per_rec = n_state + n_gain + (n_inputs if n_delay else 0)
    words = (2 * batch * n_rec * per_rec + 4 * n_delay * batch * n_inputs
             + 2 * (n_steps + 1) * command_channels + (n_steps + 1) / 8)
    return {"step": h, "n_steps": n_steps, "n_delay": n_delay, "bytes": 8.0 * words}


def check_simulation(est: dict, limits: Resources, *, key: str, batch: int = 1,
                     why: str = "", step_key: str = "t_final") -> None:
    """Refuse a simulation whose :func:`simulation_estimate` exceeds ``limits``.

    Parameters
    ----------
    est : dict
        :func:`simulation_estimate`.
    limits : Resources
    key : str
        Config path of the run.
    batch : int
        Members integrated together.
    why : str
        Where the step comes from (appended to the message).
    step_key : str
        Key named for too many steps (``t_final``, or ``dt`` when the step was given).

    ``key`` is the run's config path (``simulation.cases.0``); the error names
    ``<key>.t_final`` (or ``<key>.<step_key>``, e.g. ``dt``) or ``<key>.tau``.
    """
    h, n, nd = est["step"], est["n_steps"], est["n_delay"]
    if nd * batch > limits.max_delay_buffer:
        raise ConfigError(f"delay buffer of {nd:.3g} steps (tau / {h:.3g} s) x {batch} "
                          f"member(s) exceeds resources.max_delay_buffer "
                          f"({limits.max_delay_buffer:.3g})", key=f"{key}.tau")
    if n > limits.max_simulation_steps:
        raise ConfigError(f"t_final / step {h:.3g} s{why} ≈ {n:.3g} integration steps exceeds "
                          f"resources.max_simulation_steps ({limits.max_simulation_steps:.3g})",
                          key=f"{key}.{step_key}")
    if est["bytes"] > limits.max_memory_bytes:
        raise ConfigError(f"{n:.3g} steps x {batch} member(s) ≈ {est['bytes']:.3g} B "
                          f"({format_bytes(est['bytes'])}) of history exceeds "
                          f"resources.max_memory_bytes ({format_bytes(limits.max_memory_bytes)})",
                          key=f"{key}.t_final")


# ---- private helpers -------------------------------------------------------------------------


def _check_sweep(cfg, command, lim: Resources) -> None:
    sw = cfg.sweep
    extra = [(f"sweep.{name}", getattr(sw, name)) for name in
             ("delta_A", "delta_B", "delta_C", "delta_D", "rho") if getattr(sw, name) is not None]
    n_scen = math.prod(axis_length(s) for _, s in extra) if extra else 1
    two_d = cfg.design.adapt_y and not sw.diagonal
    nu = [("sweep.nu_x", sw.nu_x)]
    if two_d:
        nu.append(("sweep.nu_y" if sw.nu_y is not None else "sweep.nu_x",
                   sw.nu_y if sw.nu_y is not None else sw.nu_x))
    if command == "delay-margin" and cfg.delay.grid != "full":
        nu = nu[:1]
    if command == "lyapunov":
        nu = []
    n_nu = math.prod(axis_length(s) for _, s in nu) if nu else 1
    axes = nu + extra
    key, spec = max(axes, key=lambda kv: axis_length(kv[1])) if axes else ("sweep", None)
    key += _num_suffix(spec)
    scen_key = max(extra, key=lambda kv: axis_length(kv[1])) if extra else None
    if scen_key is not None:
        _count(n_scen, lim.max_scenarios, "max_scenarios", "scenarios",
               scen_key[0] + _num_suffix(scen_key[1]))
    points = n_nu * n_scen
    _count(points, lim.max_grid_points, "max_grid_points", "grid points", key)
    per_point = 24 if command == "region" else 160       # float64 maps x 3 / t_d, ω, status x 2
    _memory(points * per_point, lim, key, f"{points:.3g} grid points x {per_point} B")


def _ceil(x: float):
    return math.ceil(x) if math.isfinite(x) else math.inf


def _count(n, limit, name, what, key) -> None:
    if n > limit:
        raise ConfigError(f"{n:.3g} {what} exceeds resources.{name} ({limit:.3g})", key=key)


def _memory(nbytes, lim: Resources, key, how) -> None:
    if nbytes > lim.max_memory_bytes:
        raise ConfigError(f"{how} ≈ {nbytes:.3g} B ({format_bytes(nbytes)}) exceeds "
                          f"resources.max_memory_bytes ({format_bytes(lim.max_memory_bytes)})",
                          key=key)


def _num_suffix(spec) -> str:
    return ".num" if isinstance(spec, RangeAxis) else ""

