"""Unsteady strip theory: Theodorsen lift and moment with R. T. Jones lags, Prandtl-Glauert.

Per strip (semichord b [m], elastic axis at ``a b`` aft of mid-chord, plunge w up, pitch
theta nose up, flap deflection delta trailing edge down, hinge at ``c b`` aft of mid-chord):

    w34 = U theta - w' + b (1/2 - a) theta' + (U T10 / pi) delta       (3/4-chord downwash)
    L   = pi rho b^2 (-w'' + U theta' - b a theta'') + a0 rho U b C[w34]
    M   = pi rho b^2 (-b a w'' - U b (1/2 - a) theta' - b^2 (1/8 + a^2) theta'')
          + b (a + 1/2) a0 rho U b C[w34] - (a0/2pi) rho b^2 U^2 (T4 + T10) delta

(Theodorsen 1935; Bisplinghoff, Ashley & Halfman 1955, Sec. 5-6, with h = -w), where
``a0 = 2 pi / sqrt(1 - M^2)`` is the Prandtl-Glauert lift-curve slope and C[.] is
Theodorsen's function acting as an operator, approximated after R. T. Jones (1938) by

    C(p) = 1 - 0.165 p/(p + 0.0455) - 0.335 p/(p + 0.3)
         = 0.5 + sum_i A_i beta_i / (p + beta_i),   p = s b / U.

In the time domain ``C[x] = 0.5 x + sum_i A_i lambda_i z_i`` with lag states
``z_i' = -lambda_i z_i + x``, ``lambda_i = beta_i U / b``: two states per lagged channel.
Flap terms are quasi-steady (C = 1, flap-rate terms dropped: no actuator dynamics).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.special

from ...errors import ConfigError

__all__ = ["JONES_A", "JONES_B", "jones_c", "theodorsen_c", "prandtl_glauert",
           "lift_curve_slope", "flap_t_functions"]

JONES_A = np.array([0.165, 0.335])
"""R. T. Jones lag amplitudes A_i (Wagner function 1 - 0.165 e^-0.0455 s - 0.335 e^-0.3 s)."""
JONES_B = np.array([0.0455, 0.3])
"""R. T. Jones lag poles beta_i (reduced, per semichord travelled)."""


def jones_c(k):
    """Jones approximation of Theodorsen's function at reduced frequency ``k = omega b/U``.

    Evaluates R. T. Jones' two-lag rational approximation (module docstring)
    ``C(p) = 1 - 0.165 p/(p + 0.0455) - 0.335 p/(p + 0.3)`` on the imaginary axis
    ``p = i k``.  It is the frequency response of the lag states the wing model uses; compare
    with the exact :func:`theodorsen_c`.

    Parameters
    ----------
    k : float or array_like
        Reduced frequency ``k = omega b / U`` [-] (``omega`` [rad/s], semichord ``b`` [m],
        airspeed ``U`` [m/s]); any real value, ``k = 0`` is the steady limit.

    Returns
    -------
    complex or numpy.ndarray of complex
        ``C(i k)``, same shape as ``k``: 1 at ``k = 0``, tending to 0.5 as ``k -> inf``.

    Examples
    --------
    Steady limit, and ``k = 1`` against the exact value (0.5394 - 0.1003 i):

    >>> from ocmsweep.models.ase.aero import jones_c, theodorsen_c
    >>> complex(jones_c(0.0))
    (1+0j)
    >>> c = complex(jones_c(1.0))
    >>> print(f"{c.real:.4f} {c.imag:.4f}")
    0.5280 -0.0997
    >>> bool(abs(jones_c(1.0) - theodorsen_c(1.0)) < 0.015)
    True
    """
    p = 1j * np.asarray(k, dtype=float)
    return 1.0 - JONES_A[0] * p / (p + JONES_B[0]) - JONES_A[1] * p / (p + JONES_B[1])


def theodorsen_c(k):
    """Exact Theodorsen function ``C(k) = H1(k) / (H1(k) + i H0(k))`` (Hankel, 2nd kind), k > 0.

    ``H0``, ``H1`` are the Hankel functions of the second kind ``H_n^(2)`` (Theodorsen 1935;
    Bisplinghoff, Ashley & Halfman 1955, Sec. 5-6).  Used as the reference for the Jones
    approximation :func:`jones_c`; the state-space model itself uses the Jones lags.

    Parameters
    ----------
    k : float or array_like
        Reduced frequency ``k = omega b / U`` [-], strictly positive (the Hankel functions are
        singular at ``k = 0``, which gives ``nan``; the steady value is ``C = 1``).

    Returns
    -------
    complex or numpy.ndarray of complex
        ``C(k) = F(k) + i G(k)``, same shape as ``k``.

    Examples
    --------
    The classical tabulated value at ``k = 1`` is ``F = 0.5394``, ``G = -0.1003``
    (Theodorsen 1935; Bisplinghoff, Ashley & Halfman 1955, Ch. 5):

    >>> from ocmsweep.models.ase.aero import theodorsen_c
    >>> c = complex(theodorsen_c(1.0))
    >>> print(f"{c.real:.4f} {c.imag:.4f}")
    0.5394 -0.1003
    """
    k = np.asarray(k, dtype=float)
    h1 = scipy.special.hankel2(1, k)
    h0 = scipy.special.hankel2(0, k)
    return h1 / (h1 + 1j * h0)


def prandtl_glauert(mach: float, *, key: str = "mach") -> float:
    """Prandtl-Glauert factor ``1 / sqrt(1 - M^2)`` for subsonic ``0 <= M < 1``.

    Parameters
    ----------
    mach : float
        Free-stream Mach number [-], ``0 <= M < 1``.
    key : str, optional
        Config key named in the error (default ``"mach"``).

    Returns
    -------
    float
        ``1 / sqrt(1 - M^2)`` [-] (1 at ``M = 0``).

    Raises
    ------
    ConfigError
        ``M`` not a number, not finite, negative, or ``M >= 1`` (strip theory here is
        subsonic only); the error carries ``key``.

    Examples
    --------
    At ``M = 0.6``, ``sqrt(1 - 0.36) = 0.8``:

    >>> from ocmsweep.models.ase.aero import prandtl_glauert
    >>> prandtl_glauert(0.6)
    1.25
    >>> prandtl_glauert(1.2, key="flight.mach")
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: flight.mach: must be below 1 (Prandtl-Glauert subsonic strip theory), got 1.2
    """
    try:
        m = float(mach)
    except (TypeError, ValueError):
        raise ConfigError(f"must be a Mach number, got {mach!r}", key=key) from None
    if not math.isfinite(m) or m < 0.0:
        raise ConfigError(f"must be a non-negative Mach number, got {mach!r}", key=key)
    if m >= 1.0:
        raise ConfigError(f"must be below 1 (Prandtl-Glauert subsonic strip theory), got {m:g}",
                          key=key)
    return 1.0 / math.sqrt(1.0 - m * m)


def lift_curve_slope(mach: float, *, key: str = "mach") -> float:
    """Compressible 2-D lift-curve slope ``2 pi / sqrt(1 - M^2)`` [1/rad].

    The thin-airfoil slope ``2 pi`` times :func:`prandtl_glauert`; this is ``a0`` in the strip
    loads of the module docstring.

    Parameters
    ----------
    mach : float
        Free-stream Mach number [-], ``0 <= M < 1``.
    key : str, optional
        Config key named in the error (default ``"mach"``).

    Returns
    -------
    float
        ``a0`` [1/rad].

    Raises
    ------
    ConfigError
        As :func:`prandtl_glauert` (``M`` not a finite number in ``[0, 1)``), with ``key``.

    Examples
    --------
    >>> import math
    >>> from ocmsweep.models.ase.aero import lift_curve_slope
    >>> lift_curve_slope(0.0) == 2 * math.pi
    True
    >>> round(lift_curve_slope(0.6), 4)         # 2 pi * 1.25
    7.854
    """
    return 2.0 * math.pi * prandtl_glauert(mach, key=key)


def flap_t_functions(c) -> dict:
    """Theodorsen's flap geometry functions T1, T4, T10, T11 for hinge position ``c``.

    ``c`` is the hinge position aft of mid-chord in semichords (``c = 1 - 2 E`` for a flap of
    chord fraction E).  Only T4 and T10 enter the quasi-steady flap loads used here:
    steady ``dC_l/d delta = 2 T10`` and ``dC_m,c/4 / d delta = -(T4 + T10)/2``
    (Theodorsen 1935, with ``T4 = -arccos c + c sqrt(1 - c^2)``,
    ``T10 = sqrt(1 - c^2) + arccos c``).

    Parameters
    ----------
    c : float or array_like
        Hinge position aft of mid-chord [semichords], ``-1 <= c <= 1`` (``c = 1``: no flap,
        ``c = -1``: the whole chord is the flap).  Values outside are clipped into
        ``[-1, 1]`` inside the square root and arccos (not an error).

    Returns
    -------
    dict
        ``{"T1", "T4", "T10", "T11"}`` -> numpy arrays of the shape of ``c`` [-].

    Examples
    --------
    No flap gives no loads; an all-moving plate (``c = -1``) gives ``T10 = pi``, i.e. the
    flat-plate ``dC_l/d delta = 2 pi``:

    >>> from ocmsweep.models.ase.aero import flap_t_functions
    >>> T = flap_t_functions(1.0)
    >>> float(T["T4"]), float(T["T10"])
    (0.0, 0.0)
    >>> print(f"{float(flap_t_functions(-1.0)['T10']):.6f}")
    3.141593
    >>> T = flap_t_functions(0.6)              # a 20 % chord flap (E = 0.2)
    >>> print(f"{float(T['T4']):.4f} {float(T['T10']):.4f}")
    -0.4473 1.7273
    """
    c = np.asarray(c, dtype=float)
    s = np.sqrt(np.clip(1.0 - c * c, 0.0, None))
    ac = np.arccos(np.clip(c, -1.0, 1.0))
    return {"T1": -(2.0 + c * c) * s / 3.0 + c * ac,
            "T4": -ac + c * s,
            "T10": s + ac,
            "T11": ac * (1.0 - 2.0 * c) + s * (2.0 - c)}
