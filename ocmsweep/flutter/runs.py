"""The three flutter-suppression runs of Figs. 12-14 (Section V) and a transient map.

(a) ``tracking_only``: LQG tracking on the elevator, no flutter control (Fig. 12);
(b) ``nominal_flutter``: + the nominal flutter LQR on the flaps, LTR ρ = 0.5 (Fig. 13);
(c) ``adaptive``: + OCM adaptive flutter control, ``K_x`` only (Eqs. 47, 49; Fig. 14).

Each run tracks a flight-path-angle doublet on the true plant with the Eq. (33) limits applied
to what reaches the plant (the controller and observer see the commanded input).  All three
use :func:`ocmsweep.flutter.servo.simulate_adaptive` through its public signature: (a) with
``K_f = 0`` and ``Γ_x = 0``, (b) with ``Γ_x = 0``, (c) with the paper's ``Γ_x`` mapped to
``gtm_like``'s state units (:func:`ocmsweep.flutter.servo.paper_gamma_x`).

Metrics over the last ``window`` seconds (the paper's "last 15 seconds of level flight"):
RMS of both accelerometers [m/s^2], relative range of ``||K_x||_F``, and the growth rate of
the accelerometer envelope (one-second maxima, least-squares slope of their logarithm [1/s]);
a run *diverged* if its state became non-finite or that growth rate exceeds
``divergence_rate``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..core.simulate import eq33_limits
from ..errors import DesignError
from . import servo as S

__all__ = ["CASE_NAMES", "RunSettings", "CaseResult", "TransientMap", "case_gamma_x",
           "run_case", "run_cases", "transient_map", "envelope_growth_rate"]

#: Names of the three runs, in the order of Figs. 12, 13, 14.
CASE_NAMES = ("tracking_only", "nominal_flutter", "adaptive")


@dataclass(frozen=True)
class RunSettings:
    """Settings of the runs (defaults: a ±2° doublet, 30 s, the paper's ``Γ_x`` and ``nu_x``).

    Attributes
    ----------
    t_final, dt : float
        Duration and fixed step [s].
    amplitude_deg, width, t_start : float
        Doublet ``gamma_c``: ``+amplitude`` for ``width`` [s] from ``t_start`` [s], then
        ``-amplitude`` for ``width``.
    nu_x : float
        OCM modification parameter of run (c) (paper: 35).
    gamma_x_int, gamma_x_elastic : float
        The paper's ``Γ_x`` entries (0.00035, 0.0021).
    gamma_scale : float
        Multiplies the whole ``Γ_x`` (1: as printed).
    normalise : bool
        Map the elastic entries to physical deflection in ft (:func:`servo.paper_gamma_x`).
    limits : bool
        Apply the Eq. (33) limits (±35° on ``u_1``, ±2° on ``δ_2..δ_4``).
    window : float
        Final window of the metrics [s].
    divergence_rate : float
        Envelope growth rate above which a run counts as diverged [1/s].
    record_every : int
        Keep every k-th step.
    """

    t_final: float = 30.0
    dt: float = 1e-3
    amplitude_deg: float = 2.0
    width: float = 3.0
    t_start: float = 2.0
    nu_x: float = S.PAPER_NU_X
    gamma_x_int: float = S.PAPER_GAMMA_X_INT
    gamma_x_elastic: float = S.PAPER_GAMMA_X_ELASTIC
    gamma_scale: float = 1.0
    normalise: bool = True
    limits: bool = True
    window: float = 15.0
    divergence_rate: float = 0.02
    record_every: int = 10


@dataclass(frozen=True)
class CaseResult:
    """One run and its metrics.

    Attributes
    ----------
    name : str
        One of :data:`CASE_NAMES`.
    run : AdaptiveRun or None
        Time history (None if the integration became non-finite).
    diverged : bool
    accel_rms : float
        RMS of both accelerometers over the last ``window`` s [m/s^2] (inf if diverged
        before the end).
    max_flap_command_deg : float
        Largest commanded flap channel ``|u_1|, |δ_k|`` [deg] (before the limits).
    saturated_fraction : float
        Fraction of recorded samples with at least one flap channel limited.
    least_damped_elastic_pole : complex
        Least-damped elastic pole [1/s] of the linear loop without limits: (a), (b) the
        nominal loops; (c) the loop with the final ``K_x`` frozen.
    gain_drift : float or None
        ``(max - min) / max`` of ``||K_x||_F`` over the last ``window`` s (None for (a), (b)).
    growth_rate : float
        Accelerometer envelope growth rate over the last ``window`` s [1/s].
    """

    name: str
    run: S.AdaptiveRun | None
    diverged: bool
    accel_rms: float
    max_flap_command_deg: float
    saturated_fraction: float
    least_damped_elastic_pole: complex
    gain_drift: float | None
    growth_rate: float


@dataclass(frozen=True)
class TransientMap:
    """Run (c) over a grid of ``Γ_x`` scale × ``nu_x`` (limits as in the settings).

    Attributes
    ----------
    gamma_scale, nu_x : ndarray
        Axes.
    accel_rms : ndarray, shape (len(gamma_scale), len(nu_x))
        Accelerometer RMS over the last window [m/s^2] (inf where diverged).
    diverged : ndarray of bool, same shape
    reference_rms : float
        The same metric of run (b), the nominal loop.
    """

    gamma_scale: np.ndarray
    nu_x: np.ndarray
    accel_rms: np.ndarray
    diverged: np.ndarray
    reference_rms: float

    @property
    def best(self) -> tuple[float, float, float]:
        """``(gamma_scale, nu_x, accel_rms / reference_rms)`` of the lowest RMS."""
        i, j = np.unravel_index(int(np.argmin(self.accel_rms)), self.accel_rms.shape)
        return (float(self.gamma_scale[i]), float(self.nu_x[j]),
                float(self.accel_rms[i, j] / self.reference_rms))


def case_gamma_x(plant: S.AsePlant, settings: RunSettings) -> np.ndarray:
    """``Γ_x`` diagonal of run (c): :func:`servo.paper_gamma_x` times ``gamma_scale``.

    Non-zero only at ``x_int`` (index 0 of ``x̄``) and the elastic positions (Section V.B,
    Eq. 47): ``gamma_x_int`` [rad s] and ``gamma_x_elastic``, the latter mapped to the
    physical deflection in ft at the accelerometer station when ``settings.normalise``.

    Parameters
    ----------
    plant : AsePlant
        The controller's model (:func:`servo.ase_plant`; its modal deflections are used
        when ``settings.normalise``).
    settings : RunSettings
        Supplies ``gamma_x_int``, ``gamma_x_elastic``, ``gamma_scale`` and ``normalise``.

    Returns
    -------
    numpy.ndarray, shape (n + 1,)
        Diagonal of ``Γ_x`` over ``x̄ = [x_int; x]`` (n states of ``plant``).

    Raises
    ------
    DesignError
        ``settings.normalise`` with a plant that has no modal deflections (key
        ``simulate.gamma_x``, from :func:`servo.paper_gamma_x`).

    Examples
    --------
    ``gtm_like`` at Mach 0.78 (the paper's controller model): 63 states + ``x_int``;
    without the unit mapping the entries are the printed ones times ``gamma_scale``:

    >>> import numpy as np
    >>> plant = S.ase_plant(0.78, calibration="paper")
    >>> g = case_gamma_x(plant, RunSettings())
    >>> g.shape, float(g[0]), int(np.count_nonzero(g))
    ((64,), 0.00035, 11)
    >>> g = case_gamma_x(plant, RunSettings(gamma_scale=0.5, normalise=False))
    >>> float(g[0]), float(g[4])
    (0.000175, 0.00105)
    """
    return settings.gamma_scale * S.paper_gamma_x(plant, x_int=settings.gamma_x_int,
                                                  elastic=settings.gamma_x_elastic,
                                                  normalise=settings.normalise)


def run_case(name: str, design: S.FlutterDesign, reference: S.ReferenceModel,
             plant: S.AsePlant, settings: RunSettings = RunSettings()) -> CaseResult:
    """Run one of :data:`CASE_NAMES` and compute its metrics.

    Parameters
    ----------
    name : {"tracking_only", "nominal_flutter", "adaptive"}
    design : FlutterDesign
        Controller (paper: Mach 0.78).
    reference : ReferenceModel
        Reference model (paper: Mach 0.70).
    plant : AsePlant
        True plant (paper: Mach 0.80, δA = 0.005, δB = -0.005).
    settings : RunSettings

    Examples
    --------
    >>> res = run_case("nominal_flutter", design, ref, plant)     # doctest: +SKIP
    >>> res.diverged                                               # doctest: +SKIP
    False
    """
    if name not in CASE_NAMES:
        raise DesignError(f"unknown case {name!r}; known: {list(CASE_NAMES)}",
                          key="suppression.runs.case")
    n_c = design.plant.model.n_states
    d = design
    if name == "tracking_only":
        d = dataclasses.replace(design, K_f=np.zeros_like(design.K_f))
    gx = case_gamma_x(design.plant, settings) if name == "adaptive" else np.zeros(n_c + 1)
    m = plant.model.n_inputs
    lim = eq33_limits(m, channels=tuple(range(1, m)), absolute=np.radians(35.0),
                      relative=np.radians(2.0)) if settings.limits else None
    gamma_c = S.doublet(np.radians(settings.amplitude_deg), settings.width, settings.t_start)
    try:
        run = S.simulate_adaptive(d, reference, plant, nu_x=settings.nu_x, gamma_x=gx,
                                  gamma_c=gamma_c, t_final=settings.t_final, dt=settings.dt,
                                  limits=lim, record_every=settings.record_every)
    except DesignError as exc:
        if exc.key != "simulate":
            raise
        run = None
    loop = S.closed_loop(d, reference, plant)
    A = loop.matrix(np.inf)
    if name == "adaptive" and run is not None:
        N = loop.F_0.shape[0]
        A[:N, :N] += loop.U @ run.K_x @ loop.Phi
    poles = S.elastic_poles(A, plant)
    pole = complex(poles[0]) if poles.size else complex("nan")
    if run is None:
        return CaseResult(name=name, run=None, diverged=True, accel_rms=float("inf"),
                          max_flap_command_deg=float("inf"), saturated_fraction=float("nan"),
                          least_damped_elastic_pole=pole, gain_drift=None,
                          growth_rate=float("inf"))
    late = run.t >= run.t[-1] - settings.window
    acc = run.accel[late]
    rate = envelope_growth_rate(run.t[late], np.abs(acc).max(axis=1))
    finite = bool(np.all(np.isfinite(run.accel)))
    flap_cmd, flap_app = run.u_cmd[:, 1:], run.u_applied[:, 1:]
    drift = None
    if name == "adaptive":
        k = run.K_x_norm[late]
        drift = float((k.max() - k.min()) / k.max()) if k.max() > 0 else 0.0
    return CaseResult(
        name=name, run=run, diverged=(not finite) or rate > settings.divergence_rate,
        accel_rms=float(np.sqrt(np.mean(acc ** 2))),
        max_flap_command_deg=float(np.degrees(np.abs(flap_cmd).max())),
        saturated_fraction=float(np.mean(np.any(np.abs(flap_cmd - flap_app) > 1e-12, axis=1))),
        least_damped_elastic_pole=pole, gain_drift=drift, growth_rate=rate)


def run_cases(design: S.FlutterDesign, reference: S.ReferenceModel, plant: S.AsePlant,
              settings: RunSettings = RunSettings(), cases=CASE_NAMES) -> tuple:
    """:func:`run_case` for each of ``cases`` (default all three, Figs. 12-14).

    Parameters
    ----------
    design, reference, plant, settings
        As in :func:`run_case`.
    cases : sequence of str
        Names from :data:`CASE_NAMES`.

    Examples
    --------
    >>> a, b, c = run_cases(design, ref, plant)                 # doctest: +SKIP
    """
    return tuple(run_case(c, design, reference, plant, settings) for c in cases)


def transient_map(design: S.FlutterDesign, reference: S.ReferenceModel, plant: S.AsePlant,
                  gamma_scale, nu_x, settings: RunSettings = RunSettings(), *,
                  reference_rms: float | None = None) -> TransientMap:
    """Run (c) on a ``Γ_x`` scale × ``nu_x`` grid (the limits as in ``settings``).

    Parameters
    ----------
    design, reference, plant
        As in :func:`run_case`.
    gamma_scale, nu_x : array_like
        Axes: multipliers of the paper's ``Γ_x`` and OCM ``nu_x`` values.
    settings : RunSettings
        Everything else (its ``gamma_scale`` and ``nu_x`` are replaced per cell).
    reference_rms : float, optional
        Run (b)'s accelerometer RMS [m/s^2] (computed here if not given).

    Examples
    --------
    >>> tm = transient_map(design, ref, plant, [0.01, 1], [35, 350])  # doctest: +SKIP
    >>> tm.best                                                        # doctest: +SKIP
    """
    gs = np.asarray(gamma_scale, dtype=float)
    nus = np.asarray(nu_x, dtype=float)
    if reference_rms is None:
        reference_rms = run_case("nominal_flutter", design, reference, plant, settings).accel_rms
    rms = np.full((gs.size, nus.size), np.inf)
    div = np.ones((gs.size, nus.size), dtype=bool)
    for i, g in enumerate(gs):
        for j, nu in enumerate(nus):
            r = run_case("adaptive", design, reference, plant,
                         dataclasses.replace(settings, gamma_scale=float(g), nu_x=float(nu)))
            div[i, j] = r.diverged
            rms[i, j] = np.inf if r.diverged else r.accel_rms
    return TransientMap(gamma_scale=gs, nu_x=nus, accel_rms=rms, diverged=div,
                        reference_rms=float(reference_rms))


def envelope_growth_rate(t, amplitude, *, bin_width: float = 1.0) -> float:
    """Least-squares slope [1/s] of ``log`` of the per-bin maxima of ``amplitude``.

    Parameters
    ----------
    t : array_like
        Times [s], ascending.
    amplitude : array_like
        Non-negative signal (e.g. ``|accel|``); non-finite values give ``inf``.
    bin_width : float
        Width of the bins whose maxima form the envelope [s].

    Examples
    --------
    >>> t = np.linspace(0, 15, 1501)
    >>> round(envelope_growth_rate(t, np.exp(0.2 * t) * np.abs(np.sin(40 * t))), 2)
    0.2
    """
    t = np.asarray(t, dtype=float)
    a = np.asarray(amplitude, dtype=float)
    if not np.all(np.isfinite(a)):
        return float("inf")
    edges = np.arange(t[0], t[-1] + 1e-12, bin_width)
    idx = np.digitize(t, edges)
    tm, am = [], []
    for k in np.unique(idx):
        sel = idx == k
        if sel.sum() >= 2 and a[sel].max() > 0:
            tm.append(t[sel].mean())
            am.append(a[sel].max())
    if len(tm) < 3:
        return 0.0
    return float(np.polyfit(tm, np.log(am), 1)[0])
