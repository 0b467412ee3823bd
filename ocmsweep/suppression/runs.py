"""The three flutter-suppression runs of Figs. 12-14 (Section V) and a transient map.

(a) ``tracking_only``: LQG tracking on the elevator, no flutter control (Fig. 12);
(b) ``nominal_flutter``: + the nominal flutter LQR on the flaps, LTR ρ = 0.5 (Fig. 13);
(c) ``adaptive``: + OCM adaptive flutter control, ``K_x`` only (Eqs. 47, 49; Fig. 14).

Each run tracks a flight-path-angle doublet on the true plant with the Eq. (33) limits applied
to what reaches the plant (the controller and observer see the commanded input).  All three
use :func:`ocmsweep.suppression.servo.simulate_adaptive` through its public signature: (a) with
``K_f = 0`` and ``Γ_x = 0``, (b) with ``Γ_x = 0``, (c) with the paper's ``Γ_x`` mapped to
``gtm_like``'s state units (:func:`ocmsweep.suppression.servo.paper_gamma_x`).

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

from ..core.convergence import Convergence, compare_metrics
from ..core.inputs import eq33_limits
from ..errors import DesignError
from . import servo as S

__all__ = ["CASE_NAMES", "RunSettings", "CaseResult", "TransientMap", "case_gamma_x",
           "case_design", "case_limits", "case_step", "nominal_sigma", "run_case",
           "with_convergence", "envelope_growth_rate", "GAMMA_READINGS", "gamma_x_reading"]

#: Names of the three runs, in the order of Figs. 12, 13, 14.
CASE_NAMES = ("tracking_only", "nominal_flutter", "adaptive")


@dataclass(frozen=True)
class RunSettings:
    """Settings of the runs (defaults: a ±2° doublet, 30 s, the paper's ``Γ_x`` and ``nu_x``).

    Attributes
    ----------
    t_final : float
        Duration [s].
    dt : float or None
        Fixed step [s]; ``None`` (default): :func:`case_step` (from the loop's fastest
        rate, including the adaptive gains' oscillation).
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
    sample_dt : float
        Sample interval of the stored time histories and metrics [s] (a whole number of
        steps; the automatic step is chosen to divide it).
    step_factor : float
        Automatic step ``dt = step_factor / ω_max`` [-] (:func:`case_step`).
    check : bool
        Make each run at its step and at half of it, report the half-step run and the
        change of its metrics (:attr:`CaseResult.convergence`).
    observer_input : {"commanded", "applied"}
        What the observer's model receives (the plant and its sensors always receive the
        limited input).
    reading : str
        How the paper's ``Γ_x`` units are read (a key of :data:`GAMMA_READINGS`).
    """

    t_final: float = 30.0
    dt: float | None = None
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
    sample_dt: float = 0.01
    step_factor: float = 0.5
    check: bool = True
    observer_input: str = "commanded"
    reading: str = "deflection_ft"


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
        Largest commanded flap channel ``|u_1|, |δ_k|`` [deg] (before the limits) over
        every integration step.
    saturated_fraction : float
        Fraction of recorded samples with at least one flap channel limited.
    least_damped_elastic_pole : complex
        Least-damped elastic pole [1/s] of the linear loop without limits: (a), (b) the
        nominal loops; (c) the loop with the final ``K_x`` frozen.
    gain_drift : float or None
        ``(max - min) / max`` of ``||K_x||_F`` over the last ``window`` s (None for (a), (b)).
    growth_rate : float
        Accelerometer envelope growth rate over the last ``window`` s [1/s].
    dt : float
        The fixed step of the run [s].
    convergence : Convergence or None
        This run compared with the same run at ``2 dt`` (:func:`with_convergence`);
        ``None`` when not checked.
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
    dt: float = float("nan")
    convergence: Convergence | None = None

    def metrics(self) -> dict:
        """The reported metrics compared under step refinement (:func:`with_convergence`).

        Returns
        -------
        dict
            ``diverged``, ``accel_rms``, ``max_flap_command_deg``, ``saturated_fraction``,
            ``elastic_pole_re`` [1/s] and ``gain_drift`` (``None`` for runs (a), (b)).

        Examples
        --------
        >>> c = CaseResult("adaptive", None, False, 1.0, 2.0, 0.1, complex(-0.5, 40.0),
        ...                0.01, 0.0)
        >>> sorted(c.metrics())[:3]
        ['accel_rms', 'diverged', 'elastic_pole_re']
        """
        return {"diverged": self.diverged, "accel_rms": self.accel_rms,
                "max_flap_command_deg": self.max_flap_command_deg,
                "saturated_fraction": self.saturated_fraction,
                "elastic_pole_re": self.least_damped_elastic_pole.real,
                "gain_drift": self.gain_drift}


@dataclass(frozen=True)
class TransientMap:
    """Run (c) over a grid of ``Γ_x`` scale × ``nu_x`` (limits as in the settings).

    Attributes
    ----------
    gamma_scale, nu_x : ndarray
        Axes.
    accel_rms : ndarray, shape (len(gamma_scale), len(nu_x))
        Accelerometer RMS over the last window [m/s^2] (inf where diverged, NaN where not
        run: a converged run would need more steps than the budget).
    diverged : ndarray of bool, same shape
    reference_rms : float
        The same metric of run (b), the nominal loop.
    converged : ndarray of bool, same shape, or None
        Each cell's metrics within 1 % at half the step (None: not checked).
    """

    gamma_scale: np.ndarray
    nu_x: np.ndarray
    accel_rms: np.ndarray
    diverged: np.ndarray
    reference_rms: float
    converged: np.ndarray | None = None

    @property
    def best(self) -> tuple[float, float, float]:
        """``(gamma_scale, nu_x, accel_rms / reference_rms)`` of the lowest RMS among the
        converged cells (all cells when none was checked); the ratio is NaN when the
        reference RMS is 0 (a run that ends before the doublet)."""
        rms = np.where(np.isnan(self.accel_rms), np.inf, self.accel_rms)
        if self.converged is not None and self.converged.any():
            rms = np.where(self.converged, rms, np.inf)      # only converged cells count
        i, j = np.unravel_index(int(np.argmin(rms)), rms.shape)
        ref = float(self.reference_rms)
        return (float(self.gamma_scale[i]), float(self.nu_x[j]),
                float(self.accel_rms[i, j]) / ref if ref > 0 else float("nan"))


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
    return gamma_x_reading(plant, settings, settings.reading)


def case_design(name: str, design: S.FlutterDesign) -> S.FlutterDesign:
    """The controller of a run: (a) without the flutter gain ``K_f``, else ``design``.

    Parameters
    ----------
    name : {"tracking_only", "nominal_flutter", "adaptive"}
    design : FlutterDesign

    Returns
    -------
    FlutterDesign

    Raises
    ------
    DesignError
        Unknown ``name`` (key ``suppression.runs.case``).

    Examples
    --------
    >>> case_design("bogus", None)
    Traceback (most recent call last):
    ...
    ocmsweep.errors.DesignError: suppression.runs.case: unknown case 'bogus'; known: ['tracking_only', 'nominal_flutter', 'adaptive']
    """
    if name not in CASE_NAMES:
        raise DesignError(f"unknown case {name!r}; known: {list(CASE_NAMES)}",
                          key="suppression.runs.case")
    if name == "tracking_only":
        return dataclasses.replace(design, K_f=np.zeros_like(design.K_f))
    return design


def case_limits(m: int, settings: RunSettings):
    """The Eq. (33) limits of the runs (±35° on ``u_1``, ±2° differences), or None.

    Parameters
    ----------
    m : int
        Plant inputs (elevator + 4 flap channels).
    settings : RunSettings

    Returns
    -------
    InputLimits or None

    Examples
    --------
    >>> lim = case_limits(5, RunSettings())
    >>> round(float(np.degrees(lim.upper[1])), 6), lim.chains[0].mode
    (35.0, 'difference')
    """
    if not settings.limits:
        return None
    return eq33_limits(m, channels=tuple(range(1, m)), absolute=np.radians(35.0),
                       relative=np.radians(2.0))


def nominal_sigma(run: S.AdaptiveRun, system, gamma_x) -> float:
    """``max_t x̄^T Γ_x x̄`` along a run (the nominal run (b) as the pilot of run (c)).

    Parameters
    ----------
    run : AdaptiveRun
        Samples (its ``z``).
    system : LoopSystem
        The loop it ran (:func:`servo.flutter_loop_system`; gives the regressor ``x̄``).
    gamma_x : array_like, shape (n_c + 1,)
        The learning rates to evaluate ``σ`` with.

    Returns
    -------
    float

    Examples
    --------
    >>> sigma = nominal_sigma(case_b.run, system, gamma_x)         # doctest: +SKIP
    """
    xb = run.z @ system.Phi[0, 0].T
    return float(((xb ** 2) @ np.asarray(gamma_x, dtype=float)).max())


def case_step(name: str, design: S.FlutterDesign, reference: S.ReferenceModel,
              plant: S.AsePlant, settings: RunSettings, *, sigma: float = 0.0) -> float:
    """The automatic fixed step of a run [s]: ``step_factor / ω_max``.

    ``ω_max = max(ρ(A_lin), nu_x σ |λ(M)|_max)`` [rad/s]: the spectral radius of the loop
    without adaptation and the rate of the adaptive gains' oscillation (the frozen-state
    flow of Eq. (47) turns at ``nu_x σ λ(M)``, ``M = B_wf^T A_ref^-T P B_wf``, ``σ =
    x̄^T Γ_x x̄``; ``sigma`` is its maximum along the nominal run, :func:`nominal_sigma`).
    Rounded down so that ``sample_dt`` is a whole number of steps.

    Parameters
    ----------
    name, design, reference, plant, settings
        As in :func:`run_case`.
    sigma : float
        ``max x̄^T Γ_x x̄`` [-] expected along the run (0: no adaptation).

    Returns
    -------
    float
        [s]

    Examples
    --------
    >>> dt = case_step("nominal_flutter", design, ref, plant, RunSettings())  # doctest: +SKIP
    """
    d = case_design(name, design)
    system = S.flutter_loop_system(d, reference, plant, nu_x=settings.nu_x,
                                   gamma_x=np.zeros(design.plant.model.n_states + 1))
    A_lin = system.A0[0] + (system.Bp[0] + system.Bo[0]) @ system.K0
    rate = float(np.abs(np.linalg.eigvals(A_lin)).max())
    if name == "adaptive":
        lam = float(np.abs(np.linalg.eigvals(system.M)).max())
        rate = max(rate, settings.nu_x * float(sigma) * lam)
    n = int(np.ceil(settings.sample_dt * rate / settings.step_factor - 1e-9))
    return settings.sample_dt / max(n, 1)


def run_case(name: str, design: S.FlutterDesign, reference: S.ReferenceModel,
             plant: S.AsePlant, settings: RunSettings = RunSettings(), *,
             dt: float | None = None) -> CaseResult:
    """Run one of :data:`CASE_NAMES` at the fixed step ``dt`` and compute its metrics.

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
    dt : float, optional
        Step [s]; default ``settings.dt``, else :func:`case_step` with ``sigma = 0``
        (for run (c) pass the step from the nominal run's ``σ``, as
        :func:`ocmsweep.sweeps.suppression.run_suppression_cases` does).

    Returns
    -------
    CaseResult
        Without :attr:`CaseResult.convergence` (see :func:`with_convergence`).

    Examples
    --------
    >>> res = run_case("nominal_flutter", design, ref, plant)     # doctest: +SKIP
    >>> res.diverged                                               # doctest: +SKIP
    False
    """
    d = case_design(name, design)
    if dt is None:
        dt = settings.dt if settings.dt is not None else case_step(name, design, reference,
                                                                   plant, settings)
    n_c = design.plant.model.n_states
    gx = case_gamma_x(design.plant, settings) if name == "adaptive" else np.zeros(n_c + 1)
    lim = case_limits(plant.model.n_inputs, settings)
    gamma_c = S.doublet(np.radians(settings.amplitude_deg), settings.width, settings.t_start)
    every = max(1, int(round(settings.sample_dt / dt)))
    try:
        run = S.simulate_adaptive(d, reference, plant, nu_x=settings.nu_x, gamma_x=gx,
                                  gamma_c=gamma_c, t_final=settings.t_final, dt=dt,
                                  limits=lim, record_every=every,
                                  observer_input=settings.observer_input)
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
                          growth_rate=float("inf"), dt=float(dt))
    late = run.t >= run.t[-1] - settings.window - 1e-9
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
        max_flap_command_deg=float(np.degrees(run.u_cmd_abs_max[1:].max())),
        saturated_fraction=float(np.mean(np.any(np.abs(flap_cmd - flap_app) > 1e-12, axis=1))),
        least_damped_elastic_pole=pole, gain_drift=drift, growth_rate=rate, dt=float(dt))


def with_convergence(case: CaseResult, check: CaseResult) -> CaseResult:
    """``case`` with :attr:`CaseResult.convergence`: its metrics against those of ``check``.

    The metrics of :meth:`CaseResult.metrics` are compared
    (:func:`ocmsweep.core.convergence.compare_metrics`); the gain drift, a small difference
    of two norms, relative to at least 0.01 (an absolute change of 1e-4 is 1 %).

    Parameters
    ----------
    case, check : CaseResult
        The reported run and the same run at another step (the runs of
        :func:`ocmsweep.sweeps.suppression.run_suppression_cases`: ``case`` at half the step
        of ``check``, so the reported run is the finer one).

    Returns
    -------
    CaseResult

    Examples
    --------
    >>> a = CaseResult("adaptive", None, False, 1.0, 2.0, 0.1, complex(-0.5, 40), 0.01, 0.0, dt=1e-3)
    >>> b = dataclasses.replace(a, accel_rms=1.02, dt=5e-4)
    >>> with_convergence(a, b).convergence.converged
    False
    """
    conv = compare_metrics(case.metrics(), check.metrics(), dt=case.dt, dt_check=check.dt,
                           floors={"gain_drift": 0.01})
    return dataclasses.replace(case, convergence=conv)


#: Readings of the paper's ``Γ_x`` units (Section V.B prints 0.00035 at ``x_int`` and 0.0021
#: at the elastic positions without units): name → (``x_int`` factor, elastic mapping).
GAMMA_READINGS = {
    "deflection_ft": "elastic entries on the physical deflection at the accelerometer "
                     "station in ft, x_int in rad s (the default)",
    "modal_si": "the printed values on gtm_like's mass-normalised modal coordinates "
                "[sqrt(kg) m]",
    "modal_slug_ft": "the printed values on modal coordinates mass-normalised in slug-ft "
                     "[sqrt(slug) ft]",
    "gamma_deg": "x_int in deg s (gamma in degrees), elastic entries as deflection_ft",
}


def gamma_x_reading(plant: S.AsePlant, settings: RunSettings, reading: str) -> np.ndarray:
    """``Γ_x`` diagonal of run (c) under one reading of the paper's units.

    A law with learning rate ``Γ'`` on ``q = c x`` is the law with ``Γ = c² Γ'`` on ``x``
    (:func:`servo.paper_gamma_x`): ``modal_slug_ft`` has ``c = sqrt(1/14.5939) / 0.3048``
    (1 slug = 14.5939 kg, 1 ft = 0.3048 m) on the elastic positions, ``gamma_deg``
    ``c = 180/π`` on ``x_int``.

    Parameters
    ----------
    plant : AsePlant
        The controller's model.
    settings : RunSettings
        The printed entries and ``gamma_scale``.
    reading : str
        A key of :data:`GAMMA_READINGS`.

    Returns
    -------
    numpy.ndarray, shape (n + 1,)

    Raises
    ------
    DesignError
        Unknown reading (key ``suppression.runs.reading``).

    Examples
    --------
    >>> p = S.ase_plant(0.78, calibration="paper")
    >>> g = gamma_x_reading(p, RunSettings(), "gamma_deg")
    >>> round(float(g[0]) / 0.00035, 1)   # (180/pi)^2
    3282.8
    >>> s = gamma_x_reading(p, RunSettings(), "modal_slug_ft")
    >>> round(float(s[4]) / 0.0021, 4)     # (sqrt(1/14.5939)/0.3048)^2
    0.7376
    """
    if reading not in GAMMA_READINGS:
        raise DesignError(f"unknown reading {reading!r}; known: {sorted(GAMMA_READINGS)}",
                          key="suppression.runs.reading")
    ft = reading in ("deflection_ft", "gamma_deg") and settings.normalise
    g = settings.gamma_scale * S.paper_gamma_x(plant, x_int=settings.gamma_x_int,
                                               elastic=settings.gamma_x_elastic, normalise=ft)
    if reading == "gamma_deg":
        g[0] *= (180.0 / np.pi) ** 2
    elif reading == "modal_slug_ft":
        g[1:] *= (np.sqrt(1.0 / 14.5939) / 0.3048) ** 2
    return g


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
