"""``gtm_like``: longitudinal transport aircraft with an elastic wing (the paper's 63-state shape).

A stand-in for the paper's GTM ASE model (Section IV.A; the real model is not public):
rigid short-period and pitch attitude (alpha, q, theta; speed held constant, so no phugoid)
coupled to the symmetric cantilever modes of a tapered transport wing, clamped at the side
of body, with strip theory and R. T. Jones lags on two lag panels (4 lag states per mode).

State vector (n = number of modes, default 10, giving 3 + 6 n = 63 states)::

    [alpha, q, theta,  eta_1..n,  eta'_1..n,  z (4 n: panel 1 pole 1, panel 1 pole 2,
                                                   panel 2 pole 1, panel 2 pole 2)]

Inputs ``[elevator, flap_1 .. flap_N]`` [rad] (flaps numbered inboard to outboard, both
wings deflected symmetrically).  Outputs ``[gamma, a_fwd, a_aft]``: flight path angle
gamma = theta - alpha [rad] and the vertical accelerations [m/s^2, up] of two
accelerometers 5 ft inboard of the tip, 2 ft forward and aft of the elastic axis.

Rigid-body equations (dimensional stability derivatives from the coefficients below,
scaled by Prandtl-Glauert):

    alpha' = Z_a alpha + (1 + Z_q) q + Z_de de - L_el / (m U)
    q'     = M_a alpha + M_q q + M_ad alpha' + M_de de + M_el / I_yy
    theta' = q

L_el and M_el are the lift and pitching moment (about the aircraft c.g.) of both wings due
to elastic motion and flaps.  The rigid motion forces the modes through the strip loads of
the wing at angle of attack alpha and pitch rate q (quasi-steady circulation, C = 1; their
apparent-mass terms in alpha', q' are neglected).  Inertial rigid/elastic coupling is
neglected (mean-axes approximation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from ...errors import ConfigError
from ..linear_model import LinearModel
from .aero import prandtl_glauert
from .atmosphere import FT, isa_ft
from .beam import BeamProperties, PointMass
from .wing import Flap, Wing, WingModal, elastic_equations, structural_mask, wing_modal

__all__ = ["GTMParams", "Trim", "AircraftModel", "FlutterMachResult", "CALIBRATIONS",
           "PAPER_CALIBRATION", "gtm_params", "gtm_wing", "gtm_like",
           "gtm_structural_eigenvalues", "flutter_mach"]

_G = 9.80665


@dataclass(frozen=True)
class GTMParams:
    """Parameters of :func:`gtm_like` (defaults: a Boeing 757-class transport, see
    ``docs/ase_model.md`` for sources; stiffness placed so that the 50 %-softened wing at
    80 % fuel flutters near Mach 0.79 at 25,000 ft).

    Attributes
    ----------
    semispan : float
        Exposed wing semispan, side of body to tip [m].
    root_chord, tip_chord : float
        Chords at side of body and tip [m] (linear taper).
    ea_fraction, cg_fraction, fuel_cg_fraction : float
        Elastic axis, structural c.g. and fuel c.g. as chord fractions from the LE.
    gyration_fraction : float
        Structural radius of gyration about the section c.g., fraction of chord.
    EI_root, GJ_root : float
        Unsoftened root bending and torsional stiffness [N m^2].
    stiffness_exponent : float
        EI, GJ ~ (chord / root_chord)^exponent.
    stiffness_factor : float
        Multiplies EI and GJ (0.5: the paper's 50 % softened wing).
    wing_mass : float
        Structural mass of one wing [kg], distributed ~ chord^2.
    wing_fuel_capacity : float
        Fuel of one wing's tank when full [kg], ~ chord^2 over ``fuel_span``.
    fuel_span : float
        Outboard end of the wing tank, fraction of semispan.
    engine_y, engine_mass, engine_x, engine_I : float
        Engine + pylon: span station [m], mass [kg], c.g. offset aft of EA [m] (negative:
        forward), pitch inertia about its c.g. [kg m^2].
    structural_damping : float
        Modal damping ratio [-].
    mass_zero_fuel : float
        Aircraft mass without fuel [kg].
    fuel_capacity : float
        Total fuel capacity [kg] (both wings + centre tank).
    Iyy_zero_fuel : float
        Pitch inertia without fuel [kg m^2]; fuel adds ``fuel * fuel_gyration^2``.
    fuel_gyration : float
        [m].
    S_ref, c_ref : float
        Reference area [m^2] and mean aerodynamic chord [m].
    x_ea_root : float
        Elastic axis at the side of body, forward of the aircraft c.g. [m].
    sweep_ea_deg : float
        Sweep of the elastic axis [deg]; used only for moment arms (aero and structure are
        treated as unswept strips).
    CL_alpha, CL_q, CL_de, Cm_alpha, Cm_q, Cm_alphadot, Cm_de, CL_0 : float
        Incompressible rigid-aircraft coefficients [1/rad] (scaled by Prandtl-Glauert).
    n_flaps : int
    flap_span : tuple of float
        (start, end) of the flap segments, fractions of semispan.
    flap_chord_fraction : float
    sensor_inboard, sensor_offset : float
        Accelerometers ``sensor_inboard`` [m] inboard of the tip, ``sensor_offset`` [m]
        forward and aft of the EA (5 ft, 2 ft).
    n_elements, n_strips, n_lag_panels : int
        Finite elements, aerodynamic strips and Jones lag panels.
    """

    semispan: float = 17.1
    root_chord: float = 7.2
    tip_chord: float = 1.95
    ea_fraction: float = 0.37
    cg_fraction: float = 0.43
    fuel_cg_fraction: float = 0.40
    gyration_fraction: float = 0.25
    EI_root: float = 3.0e9
    GJ_root: float = 1.9e8
    stiffness_exponent: float = 3.0
    stiffness_factor: float = 0.5
    wing_mass: float = 5500.0
    wing_fuel_capacity: float = 8400.0
    fuel_span: float = 0.75
    engine_y: float = 5.8
    engine_mass: float = 4500.0
    engine_x: float = -2.5
    engine_I: float = 1.0e4
    structural_damping: float = 0.0
    mass_zero_fuel: float = 73000.0
    fuel_capacity: float = 34000.0
    Iyy_zero_fuel: float = 7.5e6
    fuel_gyration: float = 3.0
    S_ref: float = 185.25
    c_ref: float = 5.64
    x_ea_root: float = 3.0
    sweep_ea_deg: float = 25.0
    CL_0: float = 0.2
    CL_alpha: float = 4.4
    CL_q: float = 4.0
    CL_de: float = 0.25
    Cm_alpha: float = -0.9
    Cm_q: float = -15.0
    Cm_alphadot: float = -4.0
    Cm_de: float = -0.9
    n_flaps: int = 4
    flap_span: tuple = (0.70, 0.98)
    flap_chord_fraction: float = 0.2
    sensor_inboard: float = 5 * FT
    sensor_offset: float = 2 * FT
    n_elements: int = 24
    n_strips: int = 40
    n_lag_panels: int = 2


#: ``calibration="paper"``: the seven parameters fitted by ``benchmarks/calibrate_gtm.py``
#: (``scipy.optimize`` differential evolution + Nelder-Mead, docs/ase_model.md §4) so that,
#: at 25,000 ft, 80 % fuel and 10 modes, the open-loop flutter Mach is 0.79 and the unstable
#: elastic pair at Mach 0.80 is the paper's 0.1848 ± 39.69j (Section V.A), with the rigid
#: short period stable at Mach 0.70-0.80; rounded to 4 significant digits.
PAPER_CALIBRATION = {
    "GJ_root": 2.092e8,
    "EI_root": 4.031e9,
    "cg_fraction": 0.4016,
    "gyration_fraction": 0.3238,
    "engine_y": 3.206,
    "engine_x": -1.44,
    "structural_damping": 0.0,
}

#: Named parameter presets of :func:`gtm_like` (``"default"``: :class:`GTMParams`).
CALIBRATIONS = {"default": GTMParams(), "paper": GTMParams(**PAPER_CALIBRATION)}


def gtm_params(calibration: str | None = None, params: GTMParams | None = None, *,
               key: str = "model.gtm") -> GTMParams:
    """Parameters of :func:`gtm_like` from a named preset or explicit ``params``.

    Parameters
    ----------
    calibration : {"default", "paper"} or None
        ``"paper"``: :data:`PAPER_CALIBRATION` (flutter Mach 0.790, unstable pair
        0.184 ± 39.71j at Mach 0.80; see docs/ase_model.md).  None: ``"default"``.
    params : GTMParams, optional
        Explicit parameters (not together with ``calibration``); returned as given (they
        are validated by the model builders, not here).
    key : str, optional
        Config key prefix of the errors (default ``"model.gtm"``).

    Returns
    -------
    GTMParams

    Raises
    ------
    ConfigError
        Unknown preset (key ``{key}.calibration``) or both arguments given (same key).

    Examples
    --------
    >>> from ocmsweep.models.ase.aircraft import gtm_params
    >>> gtm_params("paper").engine_y
    3.206
    >>> gtm_params().stiffness_factor            # the paper's 50 % softened wing
    0.5
    >>> gtm_params("stiff")
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: model.gtm.calibration: unknown calibration 'stiff'; known: ['default', 'paper']
    """
    if params is not None:
        if calibration is not None:
            raise ConfigError("give either calibration or params, not both",
                              key=f"{key}.calibration")
        return params
    name = "default" if calibration is None else calibration
    if name not in CALIBRATIONS:
        raise ConfigError(f"unknown calibration {calibration!r}; known: {sorted(CALIBRATIONS)}",
                          key=f"{key}.calibration")
    return CALIBRATIONS[name]


@dataclass(frozen=True)
class Trim:
    """Level-flight trim condition.

    Attributes
    ----------
    altitude_ft, mach, fuel_fraction : float
    speed : float
        True airspeed [m/s].
    density : float
        [kg/m^3].
    dynamic_pressure : float
        [Pa].
    mass : float
        [kg].
    Iyy : float
        [kg m^2].
    CL : float
        Trim lift coefficient m g / (q S).
    alpha : float
        Trim angle of attack [rad] (rigid, ``(CL - CL_0) / CL_alpha``; not used by the
        linear model).
    """

    altitude_ft: float
    mach: float
    fuel_fraction: float
    speed: float
    density: float
    dynamic_pressure: float
    mass: float
    Iyy: float
    CL: float
    alpha: float


@dataclass(frozen=True)
class AircraftModel:
    """The ``gtm_like`` model at one trim condition.

    Attributes
    ----------
    model : LinearModel
        63 states for 10 modes; inputs [elevator, flaps]; outputs [gamma, a_fwd, a_aft].
    state_names, input_names, output_names : tuple of str
    trim : Trim
    n_modes : int
    modal : WingModal
        The wing's (cached) modes and strip data.
    """

    model: LinearModel
    state_names: tuple
    input_names: tuple
    output_names: tuple
    trim: Trim
    n_modes: int
    modal: WingModal


@dataclass(frozen=True)
class FlutterMachResult:
    """Open-loop flutter boundary of ``gtm_like`` at one altitude.

    Attributes
    ----------
    mach : float or None
        Flutter Mach number (None if none in the searched range).
    speed : float or None
        [m/s].
    frequency : float or None
        [rad/s].
    altitude_ft : float
    """

    mach: float | None
    speed: float | None
    frequency: float | None
    altitude_ft: float


def gtm_wing(fuel_fraction: float = 0.8, params: GTMParams = GTMParams(), *,
             key: str = "model.gtm") -> Wing:
    """The elastic wing of :func:`gtm_like` at ``fuel_fraction`` of the wing-tank fuel.

    A linearly tapered wing on 61 span stations: EI, GJ ~ ``stiffness_factor *
    (chord/root_chord)^stiffness_exponent``; structural mass ``wing_mass`` and fuel
    ``fuel_fraction * wing_fuel_capacity`` [kg] each distributed ~ chord^2 (fuel only
    inboard of ``fuel_span``); the engine as a point mass; ``n_flaps`` equal flaps over
    ``flap_span`` (Section IV.A: the paper's wing with 80 % fuel).

    Parameters
    ----------
    fuel_fraction : float, optional
        Fraction of the wing tank filled [-], in [0, 1] (default 0.8, the paper's case).
    params : GTMParams, optional
        Geometry, stiffness, mass and flap parameters (default :class:`GTMParams`).
    key : str, optional
        Config key prefix of the errors (default ``"model.gtm"``).

    Returns
    -------
    Wing
        Clamped at the side of body.

    Raises
    ------
    ConfigError
        ``params`` not a :class:`GTMParams` or with an invalid value
        (``{key}.<field>``, e.g. ``model.gtm.EI_root``), or ``fuel_fraction`` outside
        [0, 1] (``{key}.fuel_fraction``).

    Examples
    --------
    The integrated mass of one wing is ``wing_mass`` plus the fuel, 5500 + 0.8 * 8400 kg:

    >>> import numpy as np
    >>> from ocmsweep.models.ase.aircraft import gtm_params, gtm_wing
    >>> w = gtm_wing(0.8, gtm_params("paper"))
    >>> print(round(float(np.trapezoid(w.beam.mass, w.beam.y)), 6), len(w.flaps))
    12220.0 4
    >>> gtm_wing(1.5)
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: model.gtm.fuel_fraction: must be in [0, 1], got 1.5
    """
    p = _check_params(params, key)
    f = _fraction(fuel_fraction, f"{key}.fuel_fraction")
    y = np.linspace(0.0, p.semispan, 61)
    eta = y / p.semispan
    chord = p.root_chord + (p.tip_chord - p.root_chord) * eta
    cr = chord / p.root_chord
    stiff = p.stiffness_factor * cr ** p.stiffness_exponent
    # structure ~ chord^2, normalised to wing_mass; fuel ~ chord^2 inboard of fuel_span
    area = np.trapezoid(cr ** 2, y)
    m_s = p.wing_mass * cr ** 2 / area
    in_tank = (eta <= p.fuel_span).astype(float)
    fuel_area = np.trapezoid(cr ** 2 * in_tank, y)
    m_f = f * p.wing_fuel_capacity * cr ** 2 * in_tank / fuel_area
    xs = (p.cg_fraction - p.ea_fraction) * chord
    xf = (p.fuel_cg_fraction - p.ea_fraction) * chord
    mass = m_s + m_f
    x_cg = (m_s * xs + m_f * xf) / mass
    I_alpha = (m_s * ((p.gyration_fraction * chord) ** 2 + xs ** 2)
               + m_f * ((0.15 * chord) ** 2 + xf ** 2))
    beam = BeamProperties.from_stations(y, p.EI_root * stiff, p.GJ_root * stiff, mass, I_alpha,
                                        x_cg, key=key)
    edges = np.linspace(p.flap_span[0], p.flap_span[1], p.n_flaps + 1) * p.semispan
    flaps = tuple(Flap(float(edges[i]), float(edges[i + 1]), p.flap_chord_fraction)
                  for i in range(p.n_flaps))
    engine = (PointMass(p.engine_y, p.engine_mass, p.engine_x, p.engine_I),) \
        if p.engine_mass > 0 else ()
    return Wing.from_stations(beam, chord, p.ea_fraction, flaps=flaps, point_masses=engine,
                              structural_damping=p.structural_damping, key=key)


def gtm_like(mach: float = 0.78, altitude_ft: float = 25000.0, fuel_fraction: float = 0.8, *,
             n_modes: int = 10, params: GTMParams | None = None, calibration: str | None = None,
             key: str = "model.gtm") -> AircraftModel:
    """The 63-state (for 10 modes) longitudinal ASE model at a trim condition.

    Parameters
    ----------
    mach : float
        Flight Mach number, 0 < M < 1.
    altitude_ft : float
        Pressure altitude [ft] (ISA).
    fuel_fraction : float
        Fuel load as a fraction of capacity, in [0, 1] (the paper uses 0.8).
    n_modes : int
        Elastic modes kept (states: 3 + 6 n_modes).
    params : GTMParams, optional
        Default :class:`GTMParams` (or the ``calibration`` preset).
    calibration : {"default", "paper"}, optional
        Named preset (:func:`gtm_params`); ``"paper"`` is fitted to the paper's flutter
        boundary and Mach 0.80 pair (docs/ase_model.md §4).
    key : str, optional
        Config key prefix of the errors (default ``"model.gtm"``).

    Returns
    -------
    AircraftModel
        The :class:`~ocmsweep.models.linear_model.LinearModel` with state/input/output names,
        the :class:`Trim` (speed ``M a`` [m/s], density [kg/m^3], mass [kg], I_yy [kg m^2])
        and the wing's modal data.

    Raises
    ------
    ConfigError
        Mach outside (0, 1), altitude outside the ISA range, fraction outside [0, 1], bad
        parameters (e.g. non-positive stiffness, key ``model.gtm.EI_root``), unknown
        calibration.

    Examples
    --------
    The paper's case (Section V.A): Mach 0.80, 25,000 ft, 80 % fuel; trim mass
    73000 + 0.8 * 34000 kg:

    >>> from ocmsweep.models.ase.aircraft import gtm_like
    >>> ac = gtm_like(0.80, calibration="paper")
    >>> ac.model.n_states
    63
    >>> ac.input_names, ac.output_names
    (('elevator', 'flap1', 'flap2', 'flap3', 'flap4'), ('gamma', 'accel_fwd', 'accel_aft'))
    >>> print(ac.trim.mass, round(ac.trim.speed, 2))
    100200.0 247.74
    """
    params = gtm_params(calibration, params, key=key)
    trim, modal = _trim_and_modal(mach, altitude_ft, fuel_fraction, n_modes, params, key)
    A, B, C, D = _assemble(modal, trim, params)
    n = modal.n_modes
    names = ["alpha", "q", "theta"] + [f"eta{k + 1}" for k in range(n)] \
        + [f"eta{k + 1}_dot" for k in range(n)]
    for p in range(modal.n_panels):
        for i in range(2):
            names += [f"lag_p{p + 1}_j{i + 1}_eta{k + 1}" for k in range(n)]
    return AircraftModel(model=LinearModel(A, B, C, D), state_names=tuple(names),
                         input_names=("elevator",) + tuple(f"flap{i + 1}"
                                                           for i in range(modal.n_flaps)),
                         output_names=("gamma", "accel_fwd", "accel_aft"), trim=trim,
                         n_modes=n, modal=modal)


def gtm_structural_eigenvalues(ac: AircraftModel) -> np.ndarray:
    """Eigenvalues [1/s] of the elastic (aeroelastic) modes of an :func:`gtm_like` model.

    Rigid-body energy ``m U^2 (|alpha|^2 + |theta|^2) + I_yy |q|^2`` competes with the
    elastic and lag energies; see :func:`.wing.structural_eigenvalues`.

    Parameters
    ----------
    ac : AircraftModel
        A model from :func:`gtm_like` (its trim sets ``m``, ``U``, ``I_yy``).

    Returns
    -------
    numpy.ndarray of complex, shape (2 n_modes,)
        The elastic eigenvalues [1/s] (rigid short period, pitch attitude and lag roots
        excluded), in the order of :func:`numpy.linalg.eig`.

    Examples
    --------
    At Mach 0.80, 25,000 ft the paper reports the unstable pair 0.1848 ± 39.69j
    (Section V.A, with rigid-body LQG tracking only); the ``"paper"`` calibration fits the
    open-loop elastic pair to it (docs/ase_model.md §4):

    >>> import numpy as np
    >>> from ocmsweep.models.ase.aircraft import gtm_like, gtm_structural_eigenvalues
    >>> s = gtm_structural_eigenvalues(gtm_like(0.80, calibration="paper"))
    >>> top = s[np.argmax(s.real)]
    >>> print(s.size, f"{top.real:.4f} {abs(top.imag):.2f}")
    20 0.1841 39.70
    """
    s, V = np.linalg.eig(ac.model.A)
    t = ac.trim
    w = np.array([t.mass * t.speed ** 2, t.Iyy, t.mass * t.speed ** 2])
    return s[structural_mask(s, V, ac.modal, t.speed, 3, w)]


def flutter_mach(altitude_ft: float = 25000.0, fuel_fraction: float = 0.8, *,
                 mach_range: tuple[float, float] = (0.3, 0.95), n_mach: int = 27,
                 n_modes: int = 10, params: GTMParams | None = None,
                 calibration: str | None = None, xtol: float = 1e-8,
                 key: str = "model.gtm") -> FlutterMachResult:
    """Open-loop flutter Mach of :func:`gtm_like` at ``altitude_ft``.

    Sweeps ``n_mach`` Mach numbers over ``mach_range``, tracks the largest real part of the
    elastic-mode eigenvalues (:func:`gtm_structural_eigenvalues`) and refines the first
    crossing into the right half plane with Brent's method.  ``params``/``calibration`` as
    in :func:`gtm_like`.

    Parameters
    ----------
    altitude_ft : float, optional
        Pressure altitude [ft] (ISA), default 25,000 ft (the paper's).
    fuel_fraction : float, optional
        Fuel load fraction [-] in [0, 1] (default 0.8).
    mach_range : tuple of float, optional
        ``(low, high)`` Mach numbers of the sweep, ``0 < low < high < 1`` (default
        ``(0.3, 0.95)``).
    n_mach : int, optional
        Number of grid Mach numbers of the coarse sweep (default 27); a crossing that
        re-stabilizes between two grid points is missed.
    n_modes : int, optional
        Elastic modes kept (default 10).
    params : GTMParams, optional
        Explicit parameters (not together with ``calibration``).
    calibration : {"default", "paper"}, optional
        Named preset (:func:`gtm_params`).
    xtol : float, optional
        Absolute Mach tolerance of the Brent refinement (default 1e-8; ``rtol`` 1e-12).
    key : str, optional
        Config key prefix of the errors (default ``"model.gtm"``).

    Returns
    -------
    FlutterMachResult
        Flutter Mach [-], true airspeed ``M a`` [m/s] and frequency [rad/s] of the first
        crossing (all None if the elastic modes stay stable over ``mach_range``).

    Raises
    ------
    ConfigError
        Bad ``mach_range`` (``{key}.mach_range``), and the errors of :func:`gtm_like`
        (altitude, fuel fraction, parameters, calibration).

    Examples
    --------
    The paper's flutter boundary at 25,000 ft, 80 % fuel lies between Mach 0.78 (stable)
    and 0.80 (unstable) (Fig. 11, Section V.A); the ``"paper"`` calibration places it at
    Mach 0.79 (docs/ase_model.md §4):

    >>> from ocmsweep.models.ase.aircraft import flutter_mach
    >>> r = flutter_mach(calibration="paper", mach_range=(0.75, 0.85), n_mach=5)
    >>> print(f"Mach {r.mach:.4f}, {r.speed:.1f} m/s, {r.frequency:.2f} rad/s")
    Mach 0.7901, 244.7 m/s, 40.03 rad/s
    """
    params = gtm_params(calibration, params, key=key)
    lo, hi = (float(v) for v in mach_range)
    if not (0 < lo < hi < 1):
        raise ConfigError("must be (low, high) with 0 < low < high < 1",
                          key=f"{key}.mach_range")

    def growth(M):
        st = gtm_structural_eigenvalues(gtm_like(M, altitude_ft, fuel_fraction,
                                                 n_modes=n_modes, params=params, key=key))
        i = int(np.argmax(st.real))
        return st[i].real, abs(st[i].imag)

    grid = np.linspace(lo, hi, int(n_mach))
    g = np.array([growth(M)[0] for M in grid])
    up = np.nonzero((g[:-1] < 0) & (g[1:] >= 0))[0]
    if not up.size:
        return FlutterMachResult(None, None, None, float(altitude_ft))
    i = up[0]
    M = float(scipy.optimize.brentq(lambda m: growth(m)[0], grid[i], grid[i + 1], xtol=xtol,
                                    rtol=1e-12))
    a = isa_ft(altitude_ft, key=f"{key}.altitude_ft").speed_of_sound
    return FlutterMachResult(mach=M, speed=M * a, frequency=float(growth(M)[1]),
                             altitude_ft=float(altitude_ft))


def _trim_and_modal(mach, altitude_ft, fuel_fraction, n_modes, params, key):
    p = _check_params(params, key)
    atm = isa_ft(altitude_ft, key=f"{key}.altitude_ft")
    pg = prandtl_glauert(mach, key=f"{key}.mach")
    if float(mach) <= 0:
        raise ConfigError("must be positive (the model is linearized about flight)",
                          key=f"{key}.mach")
    f = _fraction(fuel_fraction, f"{key}.fuel_fraction")
    U = float(mach) * atm.speed_of_sound
    qbar = 0.5 * atm.density * U * U
    m = p.mass_zero_fuel + f * p.fuel_capacity
    Iyy = p.Iyy_zero_fuel + f * p.fuel_capacity * p.fuel_gyration ** 2
    CL = m * _G / (qbar * p.S_ref)
    trim = Trim(altitude_ft=float(altitude_ft), mach=float(mach), fuel_fraction=f, speed=U,
                density=atm.density, dynamic_pressure=qbar, mass=m, Iyy=Iyy, CL=CL,
                alpha=(CL - p.CL_0 * pg) / (p.CL_alpha * pg))
    modal = wing_modal(gtm_wing(f, p, key=key), n_modes, p.n_elements, p.n_strips,
                       p.n_lag_panels, key=key)
    return trim, modal


def _assemble(modal: WingModal, t: Trim, p: GTMParams):
    U, rho, m, Iyy = t.speed, t.density, t.mass, t.Iyy
    pg = 1.0 / math.sqrt(1.0 - t.mach ** 2)
    b, a, dy, y = modal.b, modal.a, modal.dy, modal.y
    a0 = 2.0 * math.pi * pg
    tan_l = math.tan(math.radians(p.sweep_ea_deg))
    x_ea = p.x_ea_root - y * tan_l                        # EA forward of the c.g. [m]
    x34 = x_ea - b * (0.5 - a)                            # 3/4-chord point
    circ = a0 * rho * U * b
    pib2 = math.pi * rho * b * b
    L_rb = np.stack([circ * U, -circ * x34 + pib2 * U], axis=1)          # per [alpha, q]
    M_rb = (b * (a + 0.5))[:, None] * np.stack([circ * U, -circ * x34], axis=1)
    M_rb[:, 1] -= pib2 * U * b * (0.5 - a)
    el = elastic_equations(modal, U, rho, pg, L_rb, M_rb)
    n, n_el, nf = modal.n_modes, el.A.shape[0], modal.n_flaps
    N, nu = 3 + n_el, 1 + nf
    # total elastic lift and pitching moment of both wings, rows over [alpha, q, theta, x_el]
    two_dy = 2.0 * dy
    L_sum = np.concatenate([two_dy @ el.L_rbx, [0.0], two_dy @ el.L_x])
    L_sum_u = np.concatenate([[0.0], two_dy @ el.L_u])
    Mx = x_ea[:, None]
    M_sum = np.concatenate([two_dy @ (Mx * el.L_rbx + el.M_rbx), [0.0],
                            two_dy @ (Mx * el.L_x + el.M_x)])
    M_sum_u = np.concatenate([[0.0], two_dy @ (Mx * el.L_u + el.M_u)])
    qS = t.dynamic_pressure * p.S_ref
    Za = -qS * p.CL_alpha * pg / (m * U)
    Zq = -qS * p.c_ref * p.CL_q * pg / (2.0 * m * U * U)
    Zde = -qS * p.CL_de * pg / (m * U)
    Ma = qS * p.c_ref * p.Cm_alpha * pg / Iyy
    Mq = qS * p.c_ref ** 2 * p.Cm_q * pg / (2.0 * U * Iyy)
    Mad = qS * p.c_ref ** 2 * p.Cm_alphadot * pg / (2.0 * U * Iyy)
    Mde = qS * p.c_ref * p.Cm_de * pg / Iyy
    A = np.zeros((N, N))
    B = np.zeros((N, nu))
    A[0] = -L_sum / (m * U)
    A[0, 0] += Za
    A[0, 1] += 1.0 + Zq
    B[0] = -L_sum_u / (m * U)
    B[0, 0] += Zde
    A[1] = Mad * A[0] + M_sum / Iyy
    A[1, 0] += Ma
    A[1, 1] += Mq
    B[1] = Mad * B[0] + M_sum_u / Iyy
    B[1, 0] += Mde
    A[2, 1] = 1.0
    A[3:, :2] = el.Arb
    A[3:, 3:] = el.A
    B[3:, 1:] = el.B
    # outputs
    C = np.zeros((3, N))
    D = np.zeros((3, nu))
    C[0, 2], C[0, 0] = 1.0, -1.0
    y_s = modal.wing.beam.span - p.sensor_inboard
    w_s, th_s = modal.modes.at([y_s])
    x_ea_s = p.x_ea_root - y_s * tan_l
    acc = slice(3 + n, 3 + 2 * n)
    for row, xi in ((1, -p.sensor_offset), (2, p.sensor_offset)):    # xi aft of the EA
        shape = w_s[0] - xi * th_s[0]
        x_s = x_ea_s - xi
        C[row] = -U * A[0] + x_s * A[1] + shape @ A[acc]
        C[row, 1] += U
        D[row] = -U * B[0] + x_s * B[1] + shape @ B[acc]
    return A, B, C, D


def _check_params(params: GTMParams, key: str) -> GTMParams:
    if not isinstance(params, GTMParams):
        raise ConfigError(f"must be GTMParams, got {type(params).__name__}", key=key)
    positive = ("semispan", "root_chord", "tip_chord", "EI_root", "GJ_root", "stiffness_factor",
                "wing_mass", "mass_zero_fuel", "Iyy_zero_fuel", "S_ref", "c_ref",
                "gyration_fraction")
    for name in positive:
        v = getattr(params, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ConfigError(f"must be positive, got {v!r}", key=f"{key}.{name}")
    for name in ("wing_fuel_capacity", "fuel_capacity", "engine_mass", "engine_I"):
        v = getattr(params, name)
        if not (math.isfinite(v) and v >= 0):
            raise ConfigError(f"must be non-negative, got {v!r}", key=f"{key}.{name}")
    if params.wing_fuel_capacity * 2 > params.fuel_capacity:
        raise ConfigError("two wings' tanks exceed fuel_capacity",
                          key=f"{key}.wing_fuel_capacity")
    for name in ("ea_fraction", "cg_fraction", "fuel_cg_fraction", "fuel_span"):
        v = getattr(params, name)
        if not 0 < v < 1 + (name == "fuel_span"):
            raise ConfigError(f"must be a fraction in (0, 1), got {v!r}", key=f"{key}.{name}")
    f0, f1 = params.flap_span
    if not (0 <= f0 < f1 <= 1) or int(params.n_flaps) != params.n_flaps or params.n_flaps < 0:
        raise ConfigError("flap_span must be 0 <= start < end <= 1 and n_flaps an integer "
                          ">= 0", key=f"{key}.flap_span")
    if not (0 < params.sensor_inboard < params.semispan):
        raise ConfigError("must lie within the semispan [m]", key=f"{key}.sensor_inboard")
    return params


def _fraction(value, key) -> float:
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"must be a number in [0, 1], got {value!r}", key=key) from None
    if not (0.0 <= f <= 1.0):
        raise ConfigError(f"must be in [0, 1], got {value!r}", key=key)
    return f


