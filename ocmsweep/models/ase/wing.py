"""Aeroelastic state-space model of a clamped wing in modal coordinates, and flutter search.

States (in this order): modal positions eta (n), modal rates eta' (n) and aerodynamic lag
states z (2 n P: for each lag panel p = 1..P and Jones pole i = 1, 2, the n-vector
``z_pi`` with ``z_pi' = -lambda_pi z_pi + eta``, ``lambda_pi = beta_i U / b_p``).  A lag
panel is a spanwise group of strips sharing the reference semichord b_p in its Jones poles
(exact for P = 1 on a uniform-chord wing; P = 2 on a tapered wing gives the paper's 4 lag
states per mode).  Because the strip downwash is linear in eta and eta', and the lag
filter of eta' equals ``eta - lambda z``, lagging eta alone is exact: no state for eta'.

Modal equations (mass-normalized modes, structural damping ratio zeta):

    eta'' + 2 zeta Omega eta' + Omega^2 eta = Q = Phi_w^T (dy L) + Phi_theta^T (dy M)

with the strip loads of :mod:`.aero`.  Inputs: trailing-edge flap deflections [rad].
Outputs: tip deflection [m], tip twist [rad], tip vertical acceleration at the EA
[m/s^2] (the latter with feed-through D from the flaps).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from ...errors import ConfigError
from ..linear_model import LinearModel
from .aero import JONES_A, JONES_B, flap_t_functions, prandtl_glauert
from .beam import BeamModes, BeamProperties, beam_modes, uniform_beam

__all__ = ["Flap", "Wing", "WingModal", "WingModel", "FlutterResult", "uniform_wing",
           "goland_wing", "wing_modal", "wing_model", "structural_eigenvalues",
           "flutter_speed", "ElasticEquations", "elastic_equations", "structural_mask"]


@dataclass(frozen=True)
class Flap:
    """A trailing-edge flap segment (deflection positive trailing edge down).

    Attributes
    ----------
    y_start, y_end : float
        Spanwise extent [m].
    chord_fraction : float
        Flap chord / local chord [-].
    """

    y_start: float
    y_end: float
    chord_fraction: float = 0.25


@dataclass(frozen=True)
class Wing:
    """A clamped straight wing: beam properties plus chordwise geometry at the same stations.

    Attributes
    ----------
    beam : BeamProperties
    chord : ndarray, shape (s,)
        Local chord [m] at ``beam.y``.
    ea_fraction : ndarray, shape (s,)
        Elastic-axis position, fraction of chord aft of the leading edge [-].
    flaps : tuple of Flap
    point_masses : tuple of PointMass
    structural_damping : float
        Modal structural damping ratio zeta [-] (same for all modes).
    """

    beam: BeamProperties
    chord: np.ndarray
    ea_fraction: np.ndarray
    flaps: tuple = ()
    point_masses: tuple = ()
    structural_damping: float = 0.0

    @classmethod
    def from_stations(cls, beam: BeamProperties, chord, ea_fraction, *, flaps=(),
                      point_masses=(), structural_damping: float = 0.0,
                      key: str = "model.wing") -> "Wing":
        """Validated wing (scalars broadcast to the beam stations).

        Parameters
        ----------
        beam : BeamProperties
            Spanwise structural properties; its stations ``beam.y`` [m] are also the
            stations of ``chord`` and ``ea_fraction``.
        chord : float or array_like, shape (s,)
            Local chord [m], positive (linearly interpolated between stations).
        ea_fraction : float or array_like, shape (s,)
            Elastic-axis position as a fraction of the local chord aft of the leading edge
            [-], strictly between 0 and 1.
        flaps : sequence of Flap, optional
            Trailing-edge flaps, each with ``0 <= y_start < y_end <= span`` [m] and
            ``0 < chord_fraction < 1`` (default none: the model gets a dummy zero input).
        point_masses : sequence of PointMass, optional
            Concentrated masses (engines, stores), checked when the matrices are built by
            :func:`~ocmsweep.models.ase.beam.beam_matrices` (default none).
        structural_damping : float, optional
            Modal structural damping ratio zeta [-] of every mode, ``0 <= zeta < 1``
            (default 0).
        key : str, optional
            Config key prefix of the errors (default ``"model.wing"``).

        Returns
        -------
        Wing

        Raises
        ------
        ConfigError
            Non-positive or non-finite chord (``{key}.chord``), EA outside the chord
            (``{key}.ea_fraction``), bad flap extents (``{key}.flaps[i]``) or damping
            (``{key}.structural_damping``).

        Examples
        --------
        A tapered wing (chord 2 m to 1 m over 5 m) with an outboard flap and an engine
        0.5 m ahead of the elastic axis:

        >>> from ocmsweep.models.ase.beam import BeamProperties, PointMass
        >>> from ocmsweep.models.ase.wing import Flap, Wing
        >>> beam = BeamProperties.from_stations([0.0, 5.0], EI=[2e6, 5e5], GJ=[4e5, 1e5],
        ...                                     mass=[30.0, 15.0], I_alpha=[6.0, 2.0],
        ...                                     x_cg=0.1)
        >>> w = Wing.from_stations(beam, chord=[2.0, 1.0], ea_fraction=0.35,
        ...                        flaps=(Flap(3.0, 4.5, 0.25),),
        ...                        point_masses=(PointMass(y=2.0, mass=100.0, x_cg=-0.5),),
        ...                        structural_damping=0.02)
        >>> w.ea_fraction.tolist(), len(w.flaps)
        ([0.35, 0.35], 1)
        >>> Wing.from_stations(beam, 1.0, 0.3, flaps=(Flap(4.0, 6.0),))
        Traceback (most recent call last):
        ...
        ocmsweep.errors.ConfigError: model.wing.flaps[0]: needs 0 <= y_start < y_end <= span and 0 < chord_fraction < 1
        """
        shape = beam.y.shape
        chord = _station_array(chord, shape, f"{key}.chord")
        if np.any(chord <= 0):
            raise ConfigError("must be positive [m]", key=f"{key}.chord")
        ea = _station_array(ea_fraction, shape, f"{key}.ea_fraction")
        if np.any((ea <= 0) | (ea >= 1)):
            raise ConfigError("must be strictly between 0 and 1 (fraction of chord)",
                              key=f"{key}.ea_fraction")
        flaps = tuple(flaps)
        for i, f in enumerate(flaps):
            if not (0 <= f.y_start < f.y_end <= beam.span and 0 < f.chord_fraction < 1):
                raise ConfigError("needs 0 <= y_start < y_end <= span and 0 < chord_fraction"
                                  " < 1", key=f"{key}.flaps[{i}]")
        zeta = float(structural_damping)
        if not (math.isfinite(zeta) and 0 <= zeta < 1):
            raise ConfigError(f"must be in [0, 1), got {structural_damping!r}",
                              key=f"{key}.structural_damping")
        return cls(beam=beam, chord=chord, ea_fraction=ea, flaps=flaps,
                   point_masses=tuple(point_masses), structural_damping=zeta)


@dataclass(frozen=True)
class WingModal:
    """Speed-independent modal and strip data of a wing (cached by :func:`wing_modal`).

    Attributes
    ----------
    wing : Wing
    modes : BeamModes
    y, dy, b, a : ndarray, shape (S,)
        Strip centres [m], widths [m], semichords [m] and EA positions aft of mid-chord in
        semichords [-].
    Wm, Tm : ndarray, shape (S, n)
        Mode shapes (w [m], theta [rad]) at the strip centres.
    panel : ndarray of int, shape (S,)
        Lag panel of each strip.
    b_panel : ndarray, shape (P,)
        Reference semichord of each lag panel [m] (strip-width-weighted mean).
    flap_frac : ndarray, shape (S, nf)
        Fraction of each strip's width covered by each flap.
    T10, T4T10 : ndarray, shape (S, nf)
        Theodorsen T10 and T4 + T10 of each flap's hinge, per strip.
    tip_w, tip_theta : ndarray, shape (n,)
        Mode shapes at the tip.
    """

    wing: Wing
    modes: BeamModes
    y: np.ndarray
    dy: np.ndarray
    b: np.ndarray
    a: np.ndarray
    Wm: np.ndarray
    Tm: np.ndarray
    panel: np.ndarray
    b_panel: np.ndarray
    flap_frac: np.ndarray
    T10: np.ndarray
    T4T10: np.ndarray
    tip_w: np.ndarray
    tip_theta: np.ndarray

    @property
    def n_modes(self) -> int:
        return self.modes.n_modes

    @property
    def n_panels(self) -> int:
        return self.b_panel.size

    @property
    def n_lag(self) -> int:
        """Number of aerodynamic lag states (2 per panel per mode)."""
        return 2 * self.n_panels * self.n_modes

    @property
    def n_flaps(self) -> int:
        return self.flap_frac.shape[1]

    def lag_poles(self, speed: float) -> np.ndarray:
        """Jones lag rates lambda [1/s] of the lag blocks, shape (P, 2), at ``speed`` [m/s].

        ``lambda_pi = beta_i U / b_p`` with the Jones poles ``beta = (0.0455, 0.3)``
        (:data:`~ocmsweep.models.ase.aero.JONES_B`) and the panel semichords ``b_panel``.

        Parameters
        ----------
        speed : float
            Airspeed ``U`` [m/s].

        Returns
        -------
        numpy.ndarray, shape (n_panels, 2)
            Lag rates [1/s]; the wing model's lag eigenvalues are ``-lambda``.

        Examples
        --------
        Goland wing (semichord 0.9144 m) at 100 m/s: ``0.0455 * 100 / 0.9144 = 4.976`` and
        ``0.3 * 100 / 0.9144 = 32.808``:

        >>> from ocmsweep.models.ase.wing import goland_wing, wing_modal
        >>> print(wing_modal(goland_wing(), n_modes=2).lag_poles(100.0).round(3))
        [[ 4.976 32.808]]
        """
        return JONES_B[None, :] * speed / self.b_panel[:, None]


@dataclass(frozen=True)
class WingModel:
    """A wing state-space model at one flight condition.

    Attributes
    ----------
    model : LinearModel
        ``x' = A x + B u, y = C x + D u``.
    state_names, input_names, output_names : tuple of str
    speed : float
        [m/s].
    density : float
        [kg/m^3].
    mach : float
        Mach number used for Prandtl-Glauert [-].
    n_modes : int
    """

    model: LinearModel
    state_names: tuple
    input_names: tuple
    output_names: tuple
    speed: float
    density: float
    mach: float
    n_modes: int


@dataclass(frozen=True)
class FlutterResult:
    """Flutter and divergence of a wing at fixed density.

    Attributes
    ----------
    speed : float or None
        Flutter speed [m/s] (first crossing of an elastic mode into the right half plane
        within the searched range), None if none.
    frequency : float or None
        Flutter frequency [rad/s].
    divergence_speed : float or None
        Speed [m/s] where a real aeroelastic eigenvalue crosses zero (static divergence)
        within the searched range, None if none.
    mach : float or None
        Mach number at the flutter speed (None if incompressible or no flutter).
    """

    speed: float | None
    frequency: float | None
    divergence_speed: float | None
    mach: float | None = None


def uniform_wing(span: float, chord: float, ea_fraction: float, cg_fraction: float,
                 EI: float, GJ: float, mass: float, I_alpha: float, *, flaps=(),
                 structural_damping: float = 0.0, key: str = "model.wing") -> Wing:
    """Uniform wing: span [m], chord [m], EA and c.g. as chord fractions from the LE.

    ``I_alpha`` [kg m] is about the elastic axis.  The section c.g. offset of the beam is
    ``x_cg = (cg_fraction - ea_fraction) chord`` [m] (positive: c.g. aft of the EA).

    Parameters
    ----------
    span : float
        Semispan of the clamped wing [m], positive.
    chord : float
        Chord [m], positive.
    ea_fraction : float
        Elastic-axis position, fraction of chord aft of the leading edge [-], in (0, 1).
    cg_fraction : float
        Section c.g. position, fraction of chord aft of the leading edge [-].
    EI : float
        Bending stiffness [N m^2], positive.
    GJ : float
        Torsional stiffness [N m^2], positive.
    mass : float
        Mass per unit span [kg/m], positive.
    I_alpha : float
        Mass moment of inertia per unit span about the elastic axis [kg m], at least
        ``mass * x_cg**2``.
    flaps : sequence of Flap, optional
        Trailing-edge flaps (default none).
    structural_damping : float, optional
        Modal structural damping ratio [-], ``0 <= zeta < 1`` (default 0).
    key : str, optional
        Config key prefix of the errors (default ``"model.wing"``).

    Returns
    -------
    Wing

    Raises
    ------
    ConfigError
        As :func:`~ocmsweep.models.ase.beam.uniform_beam` and :meth:`Wing.from_stations`.

    Examples
    --------
    The Goland data (docs/ase_model.md Sec. 5): c.g. 10 % chord aft of the EA, ``x_cg = 0.18288`` m:

    >>> from ocmsweep.models.ase.wing import uniform_wing
    >>> w = uniform_wing(6.096, 1.8288, 0.33, 0.43, EI=9.77e6, GJ=0.99e6, mass=35.71,
    ...                  I_alpha=8.64)
    >>> print(w.beam.x_cg.round(5), w.beam.span)
    [0.18288 0.18288] 6.096
    """
    beam = uniform_beam(span, EI, GJ, mass, I_alpha,
                        (float(cg_fraction) - float(ea_fraction)) * float(chord), key=key)
    return Wing.from_stations(beam, chord, ea_fraction, flaps=flaps,
                              structural_damping=structural_damping, key=key)


def goland_wing(**overrides) -> Wing:
    """The Goland (1945) wing, SI data (docs/ase_model.md Sec. 5): 6.096 m x 1.8288 m, EA 33 %,
    c.g. 43 % chord, EI 9.77e6 N m^2, GJ 0.99e6 N m^2, m 35.71 kg/m, I_alpha 8.64 kg m.

    Keyword arguments override any argument of :func:`uniform_wing`.

    Parameters
    ----------
    **overrides
        Any keyword argument of :func:`uniform_wing` (``span``, ``chord``, ``ea_fraction``,
        ``cg_fraction``, ``EI``, ``GJ``, ``mass``, ``I_alpha``, ``flaps``,
        ``structural_damping``, ``key``), replacing the Goland value.

    Returns
    -------
    Wing

    Raises
    ------
    ConfigError
        An override rejected by :func:`uniform_wing` (e.g. ``GJ=0``:
        ``model.wing.GJ``).

    Examples
    --------
    Goland (1945) flutter at sea level is 137.2 m/s at 70.7 rad/s (Goland & Luke 1948); see
    :func:`flutter_speed`.  With a flap and structural damping:

    >>> from ocmsweep.models.ase.wing import Flap, goland_wing
    >>> w = goland_wing(flaps=(Flap(4.0, 5.5, 0.2),), structural_damping=0.02)
    >>> w.beam.span, w.chord.tolist(), w.structural_damping
    (6.096, [1.8288, 1.8288], 0.02)
    >>> goland_wing(GJ=0.0)
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: model.wing.GJ: must be positive, got min 0
    """
    args = dict(span=6.096, chord=1.8288, ea_fraction=0.33, cg_fraction=0.43, EI=9.77e6,
                GJ=0.99e6, mass=35.71, I_alpha=8.64)
    args.update(overrides)
    return uniform_wing(**args)


def wing_modal(wing: Wing, n_modes: int = 4, n_elements: int = 20, n_strips: int = 40,
               n_lag_panels: int = 1, *, key: str = "model.wing") -> WingModal:
    """Modes and strip data of ``wing`` (cached: repeated calls with equal data are free).

    Computes the mass-normalized modes (:func:`~ocmsweep.models.ase.beam.beam_modes`), splits
    the span into ``n_strips`` equal strips (mode shapes, semichord ``b`` and EA position
    ``a`` at the strip centres, flap coverage and Theodorsen T4, T10 per strip) and groups the
    strips into ``n_lag_panels`` spanwise lag panels whose width-weighted mean semichord sets
    the Jones lag poles (module docstring).  The cache holds the last 64 results, keyed by a
    hash of the wing data and the sizes.

    Parameters
    ----------
    wing : Wing
        The clamped wing.
    n_modes : int, optional
        Number of structural modes kept (default 4).
    n_elements : int, optional
        Number of beam finite elements (default 20).
    n_strips : int, optional
        Number of aerodynamic strips, a positive integer (default 40).
    n_lag_panels : int, optional
        Number of lag panels P, ``1 <= P <= n_strips`` (default 1; 2 on a tapered wing gives
        the paper's 4 lag states per mode).
    key : str, optional
        Config key prefix of the errors (default ``"model.wing"``).

    Returns
    -------
    WingModal
        Speed-independent data; ``n_lag = 2 P n_modes`` lag states.

    Raises
    ------
    ConfigError
        Non-positive or non-integer ``n_strips``/``n_lag_panels``, more panels than strips
        (``{key}.n_lag_panels``), bad ``n_modes`` or ``n_elements``.

    Examples
    --------
    Goland wing: coupled bending/torsion frequencies (uncoupled closed forms 49.49 and
    87.22 rad/s, Blevins Tables 8-1 and 8-19; the c.g. offset couples them and the exact
    coupled beam solution is 48.16 and 95.84 rad/s), and the cache:

    >>> from ocmsweep.models.ase.wing import goland_wing, wing_modal
    >>> m = wing_modal(goland_wing(), n_modes=2)
    >>> print(m.modes.frequencies.round(2), m.n_lag, m.y.size)
    [48.16 95.86] 4 40
    >>> wing_modal(goland_wing(), n_modes=2) is m
    True

    Two lag panels on a wing tapered from 2 m to 1 m chord: the panel semichords are the
    mean semichords of the inner and outer half, 0.875 m and 0.625 m:

    >>> from ocmsweep.models.ase.beam import uniform_beam
    >>> from ocmsweep.models.ase.wing import Wing
    >>> w = Wing.from_stations(uniform_beam(5.0, 1e6, 1e5, 20.0, 4.0), [2.0, 1.0], 0.35)
    >>> wing_modal(w, n_modes=3, n_lag_panels=2).b_panel.tolist()
    [0.875, 0.625]
    """
    for name, v in (("n_strips", n_strips), ("n_lag_panels", n_lag_panels)):
        if int(v) != v or v < 1:
            raise ConfigError(f"must be a positive integer, got {v!r}", key=f"{key}.{name}")
    if n_lag_panels > n_strips:
        raise ConfigError("must not exceed n_strips", key=f"{key}.n_lag_panels")
    ck = _cache_key(wing, n_modes, n_elements, n_strips, n_lag_panels)
    hit = _MODAL_CACHE.get(ck)
    if hit is not None:
        return hit
    modes = beam_modes(wing.beam, n_modes, n_elements, wing.point_masses, key=key)
    span = wing.beam.span
    edges = np.linspace(0.0, span, int(n_strips) + 1)
    y = 0.5 * (edges[1:] + edges[:-1])
    dy = np.diff(edges)
    chord = np.interp(y, wing.beam.y, wing.chord)
    ea = np.interp(y, wing.beam.y, wing.ea_fraction)
    b = 0.5 * chord
    a = 2.0 * ea - 1.0
    Wm, Tm = modes.at(y)
    panel = np.minimum((np.arange(int(n_strips)) * int(n_lag_panels)) // int(n_strips),
                       int(n_lag_panels) - 1)
    b_panel = np.array([np.sum(b[panel == p] * dy[panel == p]) / np.sum(dy[panel == p])
                        for p in range(int(n_lag_panels))])
    nf = len(wing.flaps)
    frac = np.zeros((y.size, nf))
    t10 = np.zeros((y.size, nf))
    t4t10 = np.zeros((y.size, nf))
    for f, flap in enumerate(wing.flaps):
        overlap = np.clip(np.minimum(edges[1:], flap.y_end) - np.maximum(edges[:-1],
                                                                         flap.y_start), 0, None)
        frac[:, f] = overlap / dy
        t = flap_t_functions(1.0 - 2.0 * flap.chord_fraction)
        t10[:, f] = t["T10"]
        t4t10[:, f] = t["T4"] + t["T10"]
    tip_w, tip_th = modes.at([span])
    out = WingModal(wing=wing, modes=modes, y=y, dy=dy, b=b, a=a, Wm=Wm, Tm=Tm, panel=panel,
                    b_panel=b_panel, flap_frac=frac, T10=t10, T4T10=t4t10, tip_w=tip_w[0],
                    tip_theta=tip_th[0])
    if len(_MODAL_CACHE) >= _MODAL_CACHE_SIZE:
        _MODAL_CACHE.pop(next(iter(_MODAL_CACHE)))
    _MODAL_CACHE[ck] = out
    return out


def wing_model(wing: Wing | WingModal, speed: float, density: float, mach: float = 0.0, *,
               n_modes: int = 4, n_elements: int = 20, n_strips: int = 40,
               n_lag_panels: int = 1, key: str = "model.wing") -> WingModel:
    """State-space model of the clamped wing at airspeed ``speed`` [m/s], air density
    ``density`` [kg/m^3] and Mach ``mach`` (Prandtl-Glauert; 0 = incompressible).

    ``wing`` may be a precomputed :class:`WingModal` (then the size arguments are ignored).

    States ``[eta (n), eta' (n), lags (2 P n)]``, inputs the flap deflections [rad] (a
    single dummy zero input ``"none"`` when the wing has no flaps), outputs tip deflection
    [m], tip twist [rad] and tip vertical acceleration at the EA [m/s^2] (module docstring).

    Parameters
    ----------
    wing : Wing or WingModal
        The wing, or its precomputed modal data (:func:`wing_modal`).
    speed : float
        Airspeed ``U`` [m/s], positive.
    density : float
        Air density ``rho`` [kg/m^3], positive.
    mach : float, optional
        Mach number for Prandtl-Glauert [-], ``0 <= M < 1`` (default 0: incompressible).
        Not tied to ``speed``: the caller chooses a consistent pair.
    n_modes : int, optional
        Number of structural modes (default 4); ignored for a ``WingModal``.
    n_elements : int, optional
        Number of beam finite elements (default 20); ignored for a ``WingModal``.
    n_strips : int, optional
        Number of aerodynamic strips (default 40); ignored for a ``WingModal``.
    n_lag_panels : int, optional
        Number of lag panels (default 1); ignored for a ``WingModal``.
    key : str, optional
        Config key prefix of the errors (default ``"model.wing"``).

    Returns
    -------
    WingModel
        The :class:`~ocmsweep.models.linear_model.LinearModel` with state, input and output
        names and the flight condition.

    Raises
    ------
    ConfigError
        ``wing`` neither a Wing nor a WingModal (``{key}``), non-positive speed or density
        (``{key}.speed``, ``{key}.density``), Mach outside [0, 1) (``{key}.mach``), or a
        size argument rejected by :func:`wing_modal`.

    Examples
    --------
    Goland wing, 2 modes, 100 m/s at sea level (below flutter): 2 + 2 + 4 states; the two
    real roots near ``-4.98`` and ``-32.8`` 1/s sit close to the Jones lag poles
    (:meth:`WingModal.lag_poles`):

    >>> import numpy as np
    >>> from ocmsweep.models.ase.wing import goland_wing, wing_model
    >>> wm = wing_model(goland_wing(), 100.0, 1.225, n_modes=2)
    >>> wm.model.A.shape, wm.input_names, wm.output_names
    ((8, 8), ('none',), ('tip_deflection', 'tip_twist', 'tip_acceleration'))
    >>> s = np.linalg.eigvals(wm.model.A)
    >>> bool(np.all(s.real < 0))
    True
    >>> wing_model(goland_wing(), 100.0, 1.225, mach=1.0)
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: model.wing.mach: must be below 1 (Prandtl-Glauert subsonic strip theory), got 1
    """
    modal = _as_modal(wing, n_modes, n_elements, n_strips, n_lag_panels, key)
    U, rho = _check_flow(speed, density, key)
    pg = prandtl_glauert(mach, key=f"{key}.mach")
    el = elastic_equations(modal, U, rho, pg)
    n, nx = modal.n_modes, el.A.shape[0]
    C = np.zeros((3, nx))
    C[0, :n] = modal.tip_w
    C[1, :n] = modal.tip_theta
    C[2] = modal.tip_w @ el.A[n:2 * n]
    D = np.zeros((3, modal.n_flaps))
    D[2] = modal.tip_w @ el.B[n:2 * n]
    B = el.B if modal.n_flaps else np.zeros((nx, 1))
    if not modal.n_flaps:
        D = np.zeros((3, 1))
    return WingModel(model=LinearModel(el.A, B, C, D), state_names=_state_names(modal),
                     input_names=tuple(f"flap{i + 1}" for i in range(modal.n_flaps))
                     or ("none",),
                     output_names=("tip_deflection", "tip_twist", "tip_acceleration"),
                     speed=U, density=rho, mach=float(mach), n_modes=n)


def structural_eigenvalues(A: np.ndarray, modal: WingModal, speed: float, *, n_rigid: int = 0,
                           rigid_weights=None) -> np.ndarray:
    """Eigenvalues of ``A`` [1/s] that belong to the elastic (aeroelastic) modes.

    The state layout must be ``[rigid (n_rigid), eta, eta', lags]`` as built here.  Each
    eigenvector is split into energies: elastic ``sum_k (|eta_k'|^2 + Omega_k^2 |eta_k|^2)``,
    lag ``sum (Omega_k^2 + |s|^2) |lambda z|^2`` (lambda z has the units of eta; it exceeds
    eta only near a lag pole) and rigid ``sum_j rigid_weights_j |x_j|^2``.  The ``2 n``
    eigenvalues with the largest elastic share of the total are returned (conjugates have
    equal shares, so oscillatory modes stay paired).  See :func:`structural_mask`.

    Parameters
    ----------
    A : numpy.ndarray, shape (N, N)
        State matrix [1/s] with the layout ``[rigid (n_rigid), eta, eta', lags]``, e.g.
        ``wing_model(...).model.A`` (``n_rigid = 0``) or an aircraft model's.
    modal : WingModal
        The modal data ``A`` was built from (mode frequencies, lag panels).
    speed : float
        Airspeed [m/s] of ``A`` (sets the lag poles in the energy weights).
    n_rigid : int, optional
        Number of rigid-body states ahead of the elastic ones (default 0, clamped wing).
    rigid_weights : array_like, shape (n_rigid,), optional
        Energy weights of the rigid-body states (needed when ``n_rigid > 0``).

    Returns
    -------
    numpy.ndarray of complex, shape (2 n_modes,)
        The elastic eigenvalues [1/s], in the order of :func:`numpy.linalg.eig`.

    Examples
    --------
    Goland wing at 100 m/s, sea level, 2 modes: the lag roots (real, near -4.98 and
    -32.8 1/s) are excluded, the two damped elastic pairs remain:

    >>> import numpy as np
    >>> from ocmsweep.models.ase.wing import (goland_wing, structural_eigenvalues,
    ...                                       wing_modal, wing_model)
    >>> m = wing_modal(goland_wing(), n_modes=2)
    >>> A = wing_model(m, 100.0, 1.225).model.A
    >>> s = np.sort_complex(structural_eigenvalues(A, m, 100.0))
    >>> print(np.round(s, 2))
    [-8.54-51.48j -8.54+51.48j -6.  -82.66j -6.  +82.66j]
    """
    s, V = np.linalg.eig(A)
    mask = structural_mask(s, V, modal, speed, n_rigid, rigid_weights)
    return s[mask]


def flutter_speed(wing: Wing | WingModal, density: float, *, speed_of_sound: float | None = None,
                  speed_range: tuple[float, float] = (1.0, 300.0), n_speeds: int = 60,
                  n_modes: int = 4, n_elements: int = 20, n_strips: int = 40,
                  n_lag_panels: int = 1, xtol: float = 1e-8,
                  key: str = "model.wing") -> FlutterResult:
    """Flutter speed and frequency, and divergence speed, of a clamped wing at fixed density.

    Sweeps U over ``n_speeds`` points of ``speed_range`` [m/s], tracks the largest real part
    of the elastic-mode eigenvalues (:func:`structural_eigenvalues`; lag and rigid roots
    excluded) and refines the first sign change with Brent's method.  Divergence: the first
    sign change of ``det(I - Omega^-1 K_a(U) Omega^-1)`` (static aeroelastic stiffness, i.e.
    a real eigenvalue through zero), also refined with Brent's method.  With
    ``speed_of_sound`` [m/s] the Mach number U/a enters Prandtl-Glauert and the range is
    capped at Mach 0.99; without it the flow is incompressible.  Only the first crossing in
    the range is reported; a crossing between two grid points that re-stabilizes before the
    next one is missed (refine ``n_speeds``).

    Parameters
    ----------
    wing : Wing or WingModal
        The wing, or its precomputed modal data (then the size arguments are ignored).
    density : float
        Air density [kg/m^3], positive, fixed over the sweep.
    speed_of_sound : float, optional
        Speed of sound [m/s], positive; when given, ``M = U / a`` enters Prandtl-Glauert
        at each speed (default None: incompressible).
    speed_range : tuple of float, optional
        ``(low, high)`` airspeeds of the sweep [m/s], ``0 < low < high`` (default
        ``(1, 300)``).
    n_speeds : int, optional
        Number of grid speeds of the coarse sweep (default 60).
    n_modes : int, optional
        Number of structural modes (default 4).
    n_elements : int, optional
        Number of beam finite elements (default 20).
    n_strips : int, optional
        Number of aerodynamic strips (default 40).
    n_lag_panels : int, optional
        Number of lag panels (default 1).
    xtol : float, optional
        Absolute tolerance [m/s] of the Brent refinements (default 1e-8; ``rtol`` 1e-12).
    key : str, optional
        Config key prefix of the errors (default ``"model.wing"``).

    Returns
    -------
    FlutterResult
        Flutter speed [m/s] and frequency [rad/s] (None if no crossing), divergence speed
        [m/s] (None if none) and the flutter Mach number (None if incompressible).

    Raises
    ------
    ConfigError
        Non-positive density (``{key}.density``), a bad ``speed_range``
        (``{key}.speed_range``, also when the whole range lies above Mach 0.99), a
        non-positive ``speed_of_sound`` (``{key}.speed_of_sound``), or a size argument
        rejected by :func:`wing_modal`.

    Examples
    --------
    Goland wing at sea level (1.225 kg/m^3): published 137.2 m/s at 70.7 rad/s, strip
    theory 135-141 m/s and 69-71 rad/s (docs/ase_model.md Sec. 5); the torsional divergence speed is
    about 253 m/s:

    >>> from ocmsweep.models.ase.wing import flutter_speed, goland_wing
    >>> r = flutter_speed(goland_wing(), 1.225, n_modes=6, speed_range=(5.0, 300.0))
    >>> print(f"{r.speed:.1f} m/s, {r.frequency:.1f} rad/s, div. {r.divergence_speed:.0f} m/s")
    137.7 m/s, 69.4 rad/s, div. 253 m/s
    >>> r.mach is None
    True

    With compressibility at the sea-level speed of sound the flutter speed drops:

    >>> r = flutter_speed(goland_wing(), 1.225, speed_of_sound=340.29, speed_range=(100.0, 200.0),
    ...                   n_speeds=11)
    >>> print(f"{r.speed:.1f} m/s at Mach {r.mach:.3f}")
    131.3 m/s at Mach 0.386
    """
    modal = _as_modal(wing, n_modes, n_elements, n_strips, n_lag_panels, key)
    rho = _check_flow(1.0, density, key)[1]
    lo, hi = (float(v) for v in speed_range)
    if not (0 < lo < hi and math.isfinite(hi)):
        raise ConfigError("must be (low, high) with 0 < low < high [m/s]",
                          key=f"{key}.speed_range")
    if speed_of_sound is not None:
        a_inf = float(speed_of_sound)
        if not (math.isfinite(a_inf) and a_inf > 0):
            raise ConfigError("must be positive [m/s]", key=f"{key}.speed_of_sound")
        hi = min(hi, 0.99 * a_inf)
        if hi <= lo:
            raise ConfigError("lies entirely above Mach 0.99", key=f"{key}.speed_range")

    def pg_of(U):
        return 1.0 if speed_of_sound is None else 1.0 / math.sqrt(1.0 - (U / a_inf) ** 2)

    def growth(U):
        el = elastic_equations(modal, U, rho, pg_of(U))
        s, V = np.linalg.eig(el.A)
        st = s[structural_mask(s, V, modal, U, 0, None)]
        i = int(np.argmax(st.real))
        return st[i].real, abs(st[i].imag)

    def static(U):
        return _static_det(modal, U, rho, pg_of(U))

    grid = np.linspace(lo, hi, int(n_speeds))
    g = np.array([growth(U)[0] for U in grid])
    d = np.array([static(U) for U in grid])
    speed = freq = mach = None
    up = np.nonzero((g[:-1] < 0) & (g[1:] >= 0))[0]
    if up.size:
        i = up[0]
        speed = float(scipy.optimize.brentq(lambda U: growth(U)[0], grid[i], grid[i + 1],
                                            xtol=xtol, rtol=1e-12))
        freq = float(growth(speed)[1])
        mach = None if speed_of_sound is None else speed / a_inf
    div = None
    flips = np.nonzero(np.sign(d[:-1]) != np.sign(d[1:]))[0]
    if flips.size:
        i = flips[0]
        div = float(scipy.optimize.brentq(static, grid[i], grid[i + 1], xtol=xtol, rtol=1e-12))
    return FlutterResult(speed=speed, frequency=freq, divergence_speed=div, mach=mach)


_MODAL_CACHE: dict = {}
_MODAL_CACHE_SIZE = 64


@dataclass(frozen=True)
class ElasticEquations:
    """Elastic block: ``x_el' = A x_el + B u (+ Arb x_rb)`` and strip loads for coupling."""

    A: np.ndarray
    B: np.ndarray
    Arb: np.ndarray | None
    L_x: np.ndarray        # strip lift per elastic state, incl. eta'' substituted (S, n_el)
    L_u: np.ndarray        # strip lift per flap input (S, nf), eta'' substituted
    L_rbx: np.ndarray | None   # strip lift per rigid state via eta'' (S, n_rb)
    M_x: np.ndarray
    M_u: np.ndarray
    M_rbx: np.ndarray | None


def elastic_equations(modal: WingModal, U: float, rho: float, pg: float,
                      L_rb=None, M_rb=None) -> ElasticEquations:
    """Assemble the elastic/lag equations at (U, rho, Prandtl-Glauert factor pg).

    Parameters
    ----------
    modal : WingModal
        The wing's modes and strips.
    U : float
        Airspeed [m/s].
    rho : float
        Air density [kg/m^3].
    pg : float
        Prandtl-Glauert factor ``1/sqrt(1 - M^2)``.
    L_rb, M_rb : ndarray, shape (S, n_rb), optional
        Strip lift and moment per rigid-body state, which force the modes (used by the
        aircraft model).  The returned strip loads exclude those.

    Returns
    -------
    ElasticEquations

    Examples
    --------
    >>> el = elastic_equations(wing_modal(goland_wing(), n_modes=2), 100.0, 1.225, 1.0)
    >>> el.A.shape[0] == el.B.shape[0]
    True
    """
    n, S, P = modal.n_modes, modal.y.size, modal.n_panels
    b, a, dy, Wm, Tm = modal.b, modal.a, modal.dy, modal.Wm, modal.Tm
    a0 = 2.0 * math.pi * pg
    lam = modal.lag_poles(U)                                   # (P, 2)
    lam_s = lam[modal.panel]                                   # (S, 2)
    Dm = -Wm + (b * (0.5 - a))[:, None] * Tm                   # rate part of downwash
    # Effective (Jones-lagged) downwash Q_eff per elastic state [eta, eta', z]
    q_eta = 0.5 * U * Tm + (lam_s @ JONES_A)[:, None] * Dm
    q_etad = 0.5 * Dm
    nz = 2 * P * n
    q_z = np.zeros((S, nz))
    for p in range(P):
        rows = modal.panel == p
        for i in range(2):
            blk = JONES_A[i] * lam[p, i] * (U * Tm[rows] - lam[p, i] * Dm[rows])
            q_z[np.ix_(rows, np.arange((2 * p + i) * n, (2 * p + i + 1) * n))] = blk
    q_eff = np.hstack([q_eta, q_etad, q_z])                    # (S, n_el)
    circ = (a0 * rho * U * b)[:, None]
    pib2 = (math.pi * rho * b * b)[:, None]
    L_x = circ * q_eff
    L_x[:, n:2 * n] += pib2 * U * Tm
    M_x = (b * (a + 0.5))[:, None] * circ * q_eff
    M_x[:, n:2 * n] -= pib2 * U * (b * (0.5 - a))[:, None] * Tm
    L_acc = pib2 * (-Wm - (b * a)[:, None] * Tm)
    M_acc = pib2 * (-(b * a)[:, None] * Wm - (b * b * (0.125 + a * a))[:, None] * Tm)
    ff = modal.flap_frac
    L_u = circ * (U * modal.T10 / math.pi) * ff
    rb2 = (rho * b * b)[:, None]
    M_u = (b * (a + 0.5))[:, None] * L_u - pg * rb2 * U * U * modal.T4T10 * ff
    # generalized forces Q = Wm^T dy L + Tm^T dy M
    WmT, TmT = (Wm * dy[:, None]).T, (Tm * dy[:, None]).T
    Q_x = WmT @ L_x + TmT @ M_x
    Q_acc = WmT @ L_acc + TmT @ M_acc
    Q_u = WmT @ L_u + TmT @ M_u
    om = modal.modes.frequencies
    zeta = modal.wing.structural_damping
    F = Q_x.copy()
    F[:, :n] -= np.diag(om * om)
    F[:, n:2 * n] -= np.diag(2.0 * zeta * om)
    H = np.linalg.inv(np.eye(n) - Q_acc)
    acc_x, acc_u = H @ F, H @ Q_u                              # eta'' rows
    n_el = 2 * n + nz
    A = np.zeros((n_el, n_el))
    A[:n, n:2 * n] = np.eye(n)
    A[n:2 * n] = acc_x
    lam_flat = np.repeat(lam.ravel(), n)                       # (nz,)
    A[2 * n:, 2 * n:] = -np.diag(lam_flat)
    A[2 * n:, :n] = np.tile(np.eye(n), (2 * P, 1))
    B = np.zeros((n_el, ff.shape[1]))
    B[n:2 * n] = acc_u
    Arb = L_rbx = M_rbx = None
    if L_rb is not None:
        Q_rb = WmT @ L_rb + TmT @ M_rb
        acc_rb = H @ Q_rb
        Arb = np.zeros((n_el, L_rb.shape[1]))
        Arb[n:2 * n] = acc_rb
        L_rbx, M_rbx = L_acc @ acc_rb, M_acc @ acc_rb
    return ElasticEquations(A=A, B=B, Arb=Arb, L_x=L_x + L_acc @ A[n:2 * n],
                    L_u=L_u + L_acc @ acc_u, L_rbx=L_rbx,
                    M_x=M_x + M_acc @ A[n:2 * n], M_u=M_u + M_acc @ acc_u, M_rbx=M_rbx)


def _static_det(modal: WingModal, U: float, rho: float, pg: float) -> float:
    """``det(I - Omega^-1 K_a Omega^-1)``: zero at static divergence (C(0) = 1)."""
    b, a, dy, Wm, Tm = modal.b, modal.a, modal.dy, modal.Wm, modal.Tm
    lift = (2.0 * math.pi * pg * rho * U * U * b)[:, None] * Tm
    Ka = (Wm * dy[:, None]).T @ lift + (Tm * dy[:, None]).T @ ((b * (a + 0.5))[:, None] * lift)
    om = modal.modes.frequencies
    return float(np.linalg.det(np.eye(om.size) - Ka / np.outer(om, om)))


def structural_mask(s, V, modal: WingModal, speed: float, n_rigid: int, rigid_weights):
    """Which eigenvalues are the structural ones: the ``2 n_modes`` with the largest share
    of modal (not lag, not rigid-body) energy in their eigenvectors.

    Parameters
    ----------
    s : ndarray, shape (N,)
        Eigenvalues of the state matrix [1/s].
    V : ndarray, shape (N, N)
        Eigenvectors (columns).
    modal : WingModal
        The wing's modes and strips.
    speed : float
        Airspeed [m/s] (sets the lag poles).
    n_rigid : int
        Rigid-body states ahead of the elastic ones (0 for a clamped wing).
    rigid_weights : array_like or None
        Energy weights of the rigid-body states (``n_rigid`` entries).

    Returns
    -------
    ndarray of bool, shape (N,)

    Examples
    --------
    >>> m = wing_modal(goland_wing(), n_modes=2)
    >>> s, V = np.linalg.eig(wing_model(m, 100.0, 1.225).model.A)
    >>> int(structural_mask(s, V, m, 100.0, 0, None).sum())
    4
    """
    n = modal.n_modes
    P2 = 2 * modal.n_panels
    p2 = np.abs(V) ** 2
    om2 = modal.modes.frequencies ** 2
    e_st = om2 @ p2[n_rigid:n_rigid + n] + p2[n_rigid + n:n_rigid + 2 * n].sum(0)
    lam2 = np.repeat(modal.lag_poles(speed).ravel() ** 2, n)
    wz = np.tile(om2, P2)[:, None] + np.abs(s)[None, :] ** 2
    e_lag = np.sum(lam2[:, None] * wz * p2[n_rigid + 2 * n:], axis=0)
    e_rb = np.asarray(rigid_weights, dtype=float) @ p2[:n_rigid] if n_rigid else 0.0
    share = e_st / (e_st + e_lag + e_rb + 1e-300)
    mask = np.zeros(s.size, dtype=bool)
    mask[np.argsort(-share, kind="stable")[:2 * n]] = True
    return mask


def _as_modal(wing, n_modes, n_elements, n_strips, n_lag_panels, key) -> WingModal:
    if isinstance(wing, WingModal):
        return wing
    if not isinstance(wing, Wing):
        raise ConfigError(f"must be a Wing or WingModal, got {type(wing).__name__}", key=key)
    return wing_modal(wing, n_modes, n_elements, n_strips, n_lag_panels, key=key)


def _check_flow(speed, density, key):
    try:
        U, rho = float(speed), float(density)
    except (TypeError, ValueError):
        raise ConfigError("speed and density must be numbers", key=key) from None
    if not (math.isfinite(U) and U > 0):
        raise ConfigError(f"must be positive [m/s], got {speed!r}", key=f"{key}.speed")
    if not (math.isfinite(rho) and rho > 0):
        raise ConfigError(f"must be positive [kg/m^3], got {density!r}", key=f"{key}.density")
    return U, rho


def _state_names(modal: WingModal) -> tuple:
    n = modal.n_modes
    names = [f"eta{k + 1}" for k in range(n)] + [f"eta{k + 1}_dot" for k in range(n)]
    for p in range(modal.n_panels):
        for i in range(2):
            names += [f"lag_p{p + 1}_j{i + 1}_eta{k + 1}" for k in range(n)]
    return tuple(names)


def _station_array(value, shape, key):
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), shape).copy()
    except (TypeError, ValueError):
        raise ConfigError(f"must be a number or {shape[0]} numbers (one per station)",
                          key=key) from None
    if not np.all(np.isfinite(arr)):
        raise ConfigError("must be finite", key=key)
    arr.flags.writeable = False
    return arr


def _cache_key(wing: Wing, *sizes) -> str:
    h = hashlib.sha1()
    for arr in (wing.beam.y, wing.beam.EI, wing.beam.GJ, wing.beam.mass, wing.beam.I_alpha,
                wing.beam.x_cg, wing.chord, wing.ea_fraction):
        h.update(np.ascontiguousarray(arr, dtype=float).tobytes())
        h.update(b"|")
    h.update(repr((wing.flaps, wing.point_masses, wing.structural_damping, sizes)).encode())
    return h.hexdigest()
