"""International Standard Atmosphere (ISA, ICAO Doc 7488): troposphere and lower stratosphere.

Troposphere (0-11 km): T = T0 - L h, p = p0 (T/T0)^(g0/(R L)).  Lower stratosphere
(11-20 km): isothermal at 216.65 K, p = p11 exp(-g0 (h - 11 km)/(R T11)).  Density
rho = p/(R T), speed of sound a = sqrt(gamma R T).  Altitudes are geopotential.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ...errors import ConfigError

__all__ = ["Atmosphere", "isa", "isa_ft", "FT"]

FT = 0.3048
"""One foot [m]."""

_T0 = 288.15            # sea-level temperature [K]
_P0 = 101325.0          # sea-level pressure [Pa]
_LAPSE = 0.0065         # tropospheric lapse rate [K/m]
_R = 287.05287          # specific gas constant of air [J/(kg K)]
_G0 = 9.80665           # standard gravity [m/s^2]
_GAMMA = 1.4
_H_TROPO = 11000.0      # tropopause [m]
_H_MAX = 20000.0        # top of the lower stratosphere [m]


@dataclass(frozen=True)
class Atmosphere:
    """ISA state at one altitude.

    Attributes
    ----------
    altitude : float
        Geopotential altitude [m].
    temperature : float
        [K].
    pressure : float
        [Pa].
    density : float
        [kg/m^3].
    speed_of_sound : float
        [m/s].
    """

    altitude: float
    temperature: float
    pressure: float
    density: float
    speed_of_sound: float


def isa(altitude_m: float, *, key: str = "altitude") -> Atmosphere:
    """ISA properties at ``altitude_m`` [m], 0 <= h <= 20 km.

    Troposphere (linear lapse 6.5 K/km) up to 11 km, isothermal lower stratosphere
    (216.65 K) up to 20 km; see the module docstring for the formulas.

    Parameters
    ----------
    altitude_m : float
        Geopotential altitude [m], ``0 <= h <= 20000``.
    key : str, optional
        Config key named in the error (default ``"altitude"``).

    Returns
    -------
    Atmosphere
        Temperature [K], pressure [Pa], density [kg/m^3] and speed of sound [m/s] at ``h``.

    Raises
    ------
    ConfigError
        Altitude not finite or outside [0, 20000] m (the error carries ``key``).

    Examples
    --------
    Sea level and the tropopause (ICAO Doc 7488: 1.225 kg/m^3, 340.29 m/s; 216.65 K,
    22632 Pa):

    >>> from ocmsweep.models.ase.atmosphere import isa
    >>> a = isa(0.0)
    >>> print(f"{a.density:.4f} {a.speed_of_sound:.2f}")
    1.2250 340.29
    >>> t = isa(11000.0)
    >>> print(f"{t.temperature:.2f} {t.pressure:.0f} {t.density:.4f}")
    216.65 22632 0.3639
    >>> isa(25000.0)
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: altitude: must be between 0 and 20000 m (ISA troposphere and lower stratosphere), got 25000.0
    """
    try:
        h = float(altitude_m)
    except (TypeError, ValueError):
        raise ConfigError(f"must be a number of metres, got {altitude_m!r}", key=key) from None
    if not math.isfinite(h) or h < 0.0 or h > _H_MAX:
        raise ConfigError(f"must be between 0 and {_H_MAX:g} m (ISA troposphere and lower "
                          f"stratosphere), got {altitude_m!r}", key=key)
    if h <= _H_TROPO:
        t = _T0 - _LAPSE * h
        p = _P0 * (t / _T0) ** (_G0 / (_R * _LAPSE))
    else:
        t = _T0 - _LAPSE * _H_TROPO
        p11 = _P0 * (t / _T0) ** (_G0 / (_R * _LAPSE))
        p = p11 * math.exp(-_G0 * (h - _H_TROPO) / (_R * t))
    return Atmosphere(altitude=h, temperature=t, pressure=p, density=p / (_R * t),
                      speed_of_sound=math.sqrt(_GAMMA * _R * t))


def isa_ft(altitude_ft: float, *, key: str = "altitude_ft") -> Atmosphere:
    """ISA properties at ``altitude_ft`` [ft] (converted with 1 ft = 0.3048 m).

    Parameters
    ----------
    altitude_ft : float
        Geopotential altitude [ft], ``0 <= h <= 65617`` (20 km).
    key : str, optional
        Config key named in the error (default ``"altitude_ft"``).

    Returns
    -------
    Atmosphere
        As :func:`isa`; ``altitude`` is stored in [m].

    Raises
    ------
    ConfigError
        Altitude not a number, not finite, or outside [0, 65617] ft (with ``key``).

    Examples
    --------
    30,000 ft = 9144 m:

    >>> from ocmsweep.models.ase.atmosphere import isa_ft
    >>> a = isa_ft(30000)
    >>> print(f"{a.altitude:.1f} {a.temperature:.3f} {a.density:.4f}")
    9144.0 228.714 0.4583
    >>> isa_ft(70000, key="flight.altitude_ft")
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: flight.altitude_ft: must be between 0 and 65617 ft, got 70000
    """
    try:
        h = float(altitude_ft) * FT
    except (TypeError, ValueError):
        raise ConfigError(f"must be a number of feet, got {altitude_ft!r}", key=key) from None
    if not math.isfinite(h) or h < 0.0 or h > _H_MAX:
        raise ConfigError(f"must be between 0 and {_H_MAX / FT:.0f} ft, got {altitude_ft!r}",
                          key=key)
    return isa(h, key=key)
