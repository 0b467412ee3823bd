"""Time simulation of the full OCM adaptive loop with finite learning rates.

The simulated system is the true plant (Eq. 1), the Kalman observer built on the
controller's model (Eq. 2), the reference model (Eq. 4) and the control law of Eq. (5)
with the gains adapted by the OCM laws (Eqs. 6-7), all with ``K_x(0) = K_y(0) = 0``:

    x'     = A_p x + B_p u_a + B_plant r                      y  = C_p x + D_p u_a
    x̂'     = A_c x̂ + B_c u_o + L (y - ŷ) + B_obs r            ŷ  = C_c x̂ + D_c u_o
    x_ref' = A_ref x_ref + B_ref r                            e  = x_ref - x̂
    u      = K_lqr x̂ + K_ff r + K_x x̂ + K_y ε,               ε  = y - ŷ
    K_x'   = B_c^T (P e + nu_x A_ref^-T P B_c K_x x̂) x̂^T Γ_x            (Eq. 6)
    K_y'   = B_c^T (P e + nu_y A_ref^-T P B_c K_y ε) ε^T Γ_y              (Eq. 7)

``u`` is the commanded input.  The plant receives ``u_a(t) = lim(u(t - τ))`` (input
delay τ, input limits); the observer receives ``u_o(t) = u(t - τ)`` (the commanded,
unlimited input: the paper's controller does not know the limits, Section IV.A), or
``lim(u(t - τ))`` with ``observer_input="applied"``.  ``u(t) = 0`` for ``t < 0``.
For the regulator problems ``r = 0`` and ``x_ref(0) = 0``, so ``e = -x̂``.

Integrator
----------
With ``M = B_c^T A_ref^-T P B_c`` (``sym(M) = -½ B_c^T A_ref^-T Q A_ref^-1 B_c < 0``),
the nu-terms make the gain equations stiff: for frozen states they relax ``K φ``
(``φ = x̂`` or ``ε``) at the rate ``nu σ |μ(M)|``, ``σ = φ^T Γ φ``, which is ~1e6 s^-1 for
the paper's cases.  That sub-system is linear in ``K`` and has the exact solution

    K(t + h) = K(t) + h φ1(h nu σ M) (B_c^T P e + nu M K(t) φ) (Γ φ)^T,
    φ1(X) = (e^X - I) X^-1,

so the simulator uses Strang splitting: a half step of this exact gain flow, a full
step of the state flow with the gains frozen (classical RK4; for a loop without delay,
limits or command this is the degree-4 Taylor polynomial of ``A_z(K) h``, identical to
RK4 on a linear system), then another exact half gain step.  Both sub-flows are stable
for any ``nu σ h``, so the step is set by the non-stiff time scales only (see
:func:`default_step`); the scheme is second order.  With a delay the step is shortened
to divide τ exactly, and the history buffer stores ``u`` at each RK4 stage, so the
stage ``j`` of step ``n`` reads the stage ``j`` of step ``n - τ/h`` (the method of steps,
no interpolation).  See ``docs/simulation.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from ..defaults import ATOL, DIVERGENCE_THRESHOLD, GROWTH_FRACTION, RTOL
from ..errors import DesignError
from ..models.linear_model import LinearModel
from .inputs import InputLimits, RelativeChain, eq33_limits
from .convergence import Convergence
from .fixed_step import integrate_fixed
from .integrator import default_scheme, integrate_adaptive
from .loop import LoopSystem
from .ocm import OcmDesign

__all__ = [
    "RelativeChain",
    "InputLimits",
    "eq33_limits",
    "Command",
    "SimulationResult",
    "simulate",
    "default_step",
    "growth_rate",
    "frozen_gain_closed_loop",
    "learning_rate_matrix",
    "DEFAULT_RTOL",
    "DEFAULT_ATOL",
]

#: Default local error tolerances of the adaptive engine (``simulate(method="adaptive")``),
#: :data:`ocmsweep.defaults.RTOL` and :data:`ocmsweep.defaults.ATOL`.
DEFAULT_RTOL = RTOL
DEFAULT_ATOL = ATOL


@dataclass(frozen=True)
class Command:
    """A tracking command ``r(t)`` (q channels) and where it enters the loop.

    ``x_ref' = A_ref x_ref + B_ref r``; optionally also the plant (``B_plant r``, e.g. the
    ``B_r γ_c`` of the servo integrator, Eq. 36), the observer (``B_obs r``) and the
    baseline feed-forward ``u_nom = K_lqr x̂ + K_ff r`` (Eq. 41).  Use the constructors.

    Attributes
    ----------
    kind : {"step", "doublet", "samples"}
    amplitude : ndarray, shape (q,)
    t_start, width : float
        Step time / doublet start and half-length [s].
    t_samples : ndarray, shape (k,)
    values : ndarray, shape (k, q)
        Sampled command, linearly interpolated, held constant outside the samples.
    B_ref, B_plant, B_obs, K_ff : ndarray or None
        Shapes (n_c, q), (n_p, q), (n_c, q), (m, q); ``None`` means zero.
    """

    kind: str
    B_ref: np.ndarray
    amplitude: np.ndarray | None = None
    t_start: float = 0.0
    width: float = 0.0
    t_samples: np.ndarray | None = None
    values: np.ndarray | None = None
    B_plant: np.ndarray | None = None
    B_obs: np.ndarray | None = None
    K_ff: np.ndarray | None = None

    @classmethod
    def step(cls, amplitude, B_ref, *, t_start: float = 0.0, **inject) -> "Command":
        """Step command: ``r(t) = amplitude`` for ``t ≥ t_start``, else 0.

        Parameters
        ----------
        amplitude : float or array_like, shape (q,)
            Step height of each of the ``q`` command channels [units of ``r``, e.g. rad
            for the flight-path-angle command ``γ_c`` of Eq. (36)].
        B_ref : array_like, shape (n_c, q)
            Command input of the reference model, ``x_ref' = A_ref x_ref + B_ref r``
            (1-D: one column).
        t_start : float
            Step time [s].
        **inject : array_like, optional
            ``B_plant`` (n_p, q): ``B_plant r`` added to the plant (e.g. ``B_r γ_c`` of
            Eq. 36); ``B_obs`` (n_c, q): added to the observer; ``K_ff`` (m, q): the
            feed-forward ``K_ff r`` of the baseline control (the ``K_r γ_c`` of Eq. 41).
            ``None`` or omitted means zero.

        Returns
        -------
        Command

        Raises
        ------
        DesignError
            On an unknown keyword in ``inject`` (shapes are checked by :func:`simulate`).

        Examples
        --------
        >>> c = Command.step(2.0, [1.0, 0.0], t_start=1.0)
        >>> c.evaluate([0.5, 1.0, 2.0])
        array([[0.],
               [2.],
               [2.]])
        """
        return cls("step", _mat(B_ref), amplitude=np.atleast_1d(np.asarray(amplitude, float)),
                   t_start=float(t_start), **_inject(inject))

    @classmethod
    def doublet(cls, amplitude, width: float, B_ref, *, t_start: float = 0.0,
                **inject) -> "Command":
        """Doublet command: ``+amplitude`` on ``[t_start, t_start + width)``, ``-amplitude``
        on the next ``width`` seconds, 0 otherwise.

        Parameters
        ----------
        amplitude : float or array_like, shape (q,)
            Height of each half of the doublet, per command channel [units of ``r``].
        width : float
            Length of each half [s]; must be > 0 (the doublet lasts ``2 width``).
        B_ref : array_like, shape (n_c, q)
            Command input of the reference model, ``x_ref' = A_ref x_ref + B_ref r``
            (1-D: one column).
        t_start : float
            Start of the first half [s].
        **inject : array_like, optional
            ``B_plant`` (n_p, q), ``B_obs`` (n_c, q), ``K_ff`` (m, q): where else ``r``
            enters (plant, observer, baseline feed-forward), as in :meth:`step`.

        Returns
        -------
        Command

        Raises
        ------
        DesignError
            When ``width`` is not > 0, or on an unknown keyword in ``inject``.

        Examples
        --------
        >>> c = Command.doublet(1.0, 0.5, [1.0, 0.0])
        >>> c.evaluate([0.0, 0.25, 0.5, 0.75, 1.0])[:, 0]
        array([ 1.,  1., -1., -1.,  0.])
        """
        if not width > 0:
            raise DesignError("doublet width must be > 0", key="simulate.command")
        return cls("doublet", _mat(B_ref), amplitude=np.atleast_1d(np.asarray(amplitude, float)),
                   t_start=float(t_start), width=float(width), **_inject(inject))

    @classmethod
    def samples(cls, t, values, B_ref, **inject) -> "Command":
        """Sampled command, linear interpolation between samples, held outside.

        Parameters
        ----------
        t : array_like, shape (k,)
            Sample times [s], strictly increasing (at least one).
        values : array_like, shape (k, q) or (k,)
            Command at the sample times [units of ``r``]; 1-D for one channel.  Before
            ``t[0]`` and after ``t[-1]`` the end values are held.
        B_ref : array_like, shape (n_c, q)
            Command input of the reference model, ``x_ref' = A_ref x_ref + B_ref r``
            (1-D: one column).
        **inject : array_like, optional
            ``B_plant`` (n_p, q), ``B_obs`` (n_c, q), ``K_ff`` (m, q): where else ``r``
            enters (plant, observer, baseline feed-forward), as in :meth:`step`.

        Returns
        -------
        Command

        Raises
        ------
        DesignError
            When the sample times are not strictly increasing, or on an unknown keyword in
            ``inject``.

        Examples
        --------
        >>> c = Command.samples([0.0, 1.0], [0.0, 2.0], [1.0, 0.0])
        >>> c.evaluate([-1.0, 0.5, 3.0])[:, 0]
        array([0., 1., 2.])
        """
        t = np.asarray(t, dtype=float)
        v = np.asarray(values, dtype=float)
        v = v.reshape(len(t), -1)
        if t.ndim != 1 or len(t) < 1 or np.any(np.diff(t) <= 0):
            raise DesignError("sample times must be strictly increasing", key="simulate.command")
        return cls("samples", _mat(B_ref), t_samples=t, values=v, **_inject(inject))

    @property
    def n_channels(self) -> int:
        """Number of command channels q."""
        return self.B_ref.shape[1]

    def evaluate(self, t) -> np.ndarray:
        """``r(t)`` for times ``t`` of shape (k,), returned with shape (k, q).

        Parameters
        ----------
        t : array_like, shape (k,)
            Times [s] (a 1-D sequence; a single time is ``[t]``).

        Returns
        -------
        ndarray, shape (k, q)
            Command ``r`` at each time [units of ``r``].  Steps and doublets switch at their
            edges with the left end included (``r(t_start) = amplitude``).

        Examples
        --------
        >>> Command.step([1.0, -2.0], [[1.0, 0.0], [0.0, 1.0]]).evaluate([-0.1, 0.0])
        array([[ 0., -0.],
               [ 1., -2.]])
        """
        t = np.asarray(t, dtype=float)[:, None]
        if self.kind == "step":
            return (t >= self.t_start) * self.amplitude
        if self.kind == "doublet":
            s = ((t >= self.t_start) & (t < self.t_start + self.width)).astype(float)
            s -= (t >= self.t_start + self.width) & (t < self.t_start + 2 * self.width)
            return s * self.amplitude
        return np.stack([np.interp(t[:, 0], self.t_samples, self.values[:, j])
                         for j in range(self.values.shape[1])], axis=1)


@dataclass(frozen=True)
class SimulationResult:
    """Histories and summary metrics of a (batched) OCM simulation.

    Every history has the batch index first and time second; ``b`` is the batch size
    (1 for a single run), ``k`` the number of stored samples.  Samples after a
    divergence are ``nan``.

    Attributes
    ----------
    t : ndarray, shape (k,)
        Stored times [s].
    x : ndarray, shape (b, k, n_p)
        Plant state.
    x_hat : ndarray, shape (b, k, n_c)
        Observer state.
    x_ref : ndarray, shape (b, k, n_c)
        Reference-model state.
    e : ndarray, shape (b, k, n_c)
        Tracking error ``x_ref - x̂``.
    y : ndarray, shape (b, k, p)
        Plant output ``C_p x + D_p u_applied``.
    u : ndarray, shape (b, k, m)
        Commanded input (Eq. 5) at ``t``.
    u_applied : ndarray, shape (b, k, m)
        Input the plant receives at ``t`` (``lim(u(t - τ))``).
    K_x : ndarray, shape (b, k, m, n_c)
    K_y : ndarray, shape (b, k, m, p)
        Adaptive gains (zeros when ``adapt_y`` is off).
    dt : float
        Sample step [s]: the integration step of the fixed engine; the adaptive engine
        stores samples at multiples of ``dt`` (its own steps are in ``stats``).
    n_steps : int
        Sample steps ``dt`` covered (fewer than planned when every run diverged).
    time_scale : float
        Fastest non-stiff rate used to choose the step [rad/s] (:func:`default_step`).
    nu_x, nu_y, gamma_scale : ndarray, shape (b,)
        Batch parameters.
    delay : float
        Input delay τ [s].
    growth_rate : ndarray, shape (b,)
        Envelope growth rate of ``‖[x; x̂]‖`` over the last part of the run [1/s]
        (:func:`growth_rate`); > 0 grows, < 0 decays.
    max_abs_output : ndarray, shape (b,)
        ``max |y|`` over time and outputs.
    final_gain_norm : ndarray, shape (b,)
        ``sqrt(‖K_x‖_F² + ‖K_y‖_F²)`` at the last finite sample.
    diverged : ndarray of bool, shape (b,)
    diverged_time : ndarray, shape (b,)
        Time [s] at which the state norm first exceeded the threshold or became
        non-finite (``nan`` if not diverged).
    diverged_norm : ndarray, shape (b,)
        ``‖[x; x̂; x_ref]‖`` at that time (may be ``inf``/``nan``).
    frozen_eigenvalues : ndarray, shape (b, n_p + n_c)
        Eigenvalues of the plant/observer loop with the final gains held fixed (no delay,
        no limits; the reference model adds the eigenvalues of ``A_ref``).
    frozen_abscissa : ndarray, shape (b,)
        Largest real part of ``frozen_eigenvalues`` [1/s].
    method : {"fixed", "adaptive"}
        Engine that produced the run.
    convergence : Convergence or None
        Set by :func:`ocmsweep.sweeps.simulation.run_cases`: the same run at half the step
        compared with this one (single-member results).
    stats : dict
        Engine counters (adaptive: ``n_accepted``, ``n_rejected``, ``n_stages``, ``h_min``,
        ``h_max`` [s]).
    """

    t: np.ndarray
    x: np.ndarray
    x_hat: np.ndarray
    x_ref: np.ndarray
    e: np.ndarray
    y: np.ndarray
    u: np.ndarray
    u_applied: np.ndarray
    K_x: np.ndarray
    K_y: np.ndarray
    dt: float
    n_steps: int
    time_scale: float
    nu_x: np.ndarray
    nu_y: np.ndarray
    gamma_scale: np.ndarray
    delay: float
    growth_rate: np.ndarray
    max_abs_output: np.ndarray
    final_gain_norm: np.ndarray
    diverged: np.ndarray
    diverged_time: np.ndarray
    diverged_norm: np.ndarray
    frozen_eigenvalues: np.ndarray
    frozen_abscissa: np.ndarray
    method: str = "fixed"
    stats: dict = field(default_factory=dict)
    convergence: Optional[Convergence] = None

    @property
    def state_norm(self) -> np.ndarray:
        """``‖[x; x̂]‖`` at the stored samples, shape (b, k)."""
        return np.sqrt((self.x ** 2).sum(-1) + (self.x_hat ** 2).sum(-1))


def simulate(design: OcmDesign, plant, *, t_final: float, x0, gamma_x, gamma_y=None,
             nu_x=0.0, nu_y=None, gamma_scale=1.0, adapt_y: bool = True,
             x_hat0=None, x_ref0=None, delay: float = 0.0,
             limits: InputLimits | None = None, command: Command | None = None,
             observer_input: str = "commanded", dt: float | None = None,
             step_safety: float = 1.0, record_every: int = 1,
             divergence_threshold: float = DIVERGENCE_THRESHOLD,
             growth_fraction: float = GROWTH_FRACTION,
             growth_windows: int = 200, method: str | None = None,
             rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL) -> SimulationResult:
    """Simulate plant, observer, reference model and OCM adaptive laws (Eqs. 1-7).

    Parameters
    ----------
    design : OcmDesign
        Controller quantities (``K_lqr``, ``L``, ``A_ref``, ``P``) on the model (n_c states).
    plant : LinearModel or sequence of LinearModel
        True plant (Eq. 1), n_p states; a sequence (same shapes) is a batch of plants.
    t_final : float
        Simulated time [s] (rounded up to a whole number of sample steps ``dt``).
    x0 : array_like, shape (n_p,) or (b, n_p)
        Initial plant state.
    gamma_x : float or array_like, shape (n_c,) or (n_c, n_c)
        Learning rate Γ_x (scalar · I, diagonal, or full); symmetric positive
        semi-definite; zeros switch adaptation of the matching columns off.
    gamma_y : float or array_like, shape (p,) or (p, p), optional
        Learning rate Γ_y; default zero (no ``K_y`` adaptation).
    nu_x, nu_y : float or array_like, shape (b,)
        OCM parameters ≥ 0 (0 is plain MRAC); ``nu_y`` defaults to ``nu_x``.
    gamma_scale : float or array_like, shape (b,)
        Factor ≥ 0 multiplying both Γ_x and Γ_y (a batch of learning rates).
    adapt_y : bool
        ``False`` switches the ``K_y`` term off (Eq. 49).
    x_hat0, x_ref0 : array_like, shape (n_c,) or (b, n_c), optional
        Initial observer and reference states (default 0).
    delay : float
        Input delay τ ≥ 0 [s] at the plant and observer inputs (u = 0 for t < 0).
    limits : InputLimits, optional
        Limits on the input reaching the plant.
    command : Command, optional
        Tracking command; default none (regulator).
    observer_input : {"commanded", "applied"}
        Whether the observer sees the commanded (default) or the limited input.
    dt : float, optional
        Fixed engine: the integration step [s]; adaptive engine: the sample step (samples
        every ``record_every · dt``).  Default :func:`default_step`; with a delay it is
        reduced so that τ is a whole number of steps.
    step_safety : float
        Step factor used by :func:`default_step` when ``dt`` is not given.
    record_every : int
        Store every this many steps ``dt`` (and the last one).
    divergence_threshold : float
        A run stops when ``‖[x; x̂; x_ref]‖`` exceeds this or is not finite.
    growth_fraction, growth_windows : float, int
        :func:`growth_rate` settings (last fraction of the run, running-max windows).
    method : {"adaptive", "fixed", "linear", "rk4", "auto"}, optional
        Integrator.  "adaptive": ARK4(3)6L[2]SA with error control
        (:mod:`ocmsweep.core.integrator`); "fixed" (= "auto"): the fixed-step Strang
        splitting engine with the Taylor state flow when allowed (no delay, limits or
        command), else RK4; "linear"/"rk4": the fixed-step engine with that state flow.
        Default "fixed" (faster on the paper's cases, see ``docs/simulation.md``).
    rtol, atol : float
        Local error tolerances of the adaptive engine (relative; absolute in the units of
        the states and gains).

    Returns
    -------
    SimulationResult

    Raises
    ------
    DesignError
        For bad learning rates (negative, non-symmetric, indefinite, wrong shape), ν < 0,
        τ < 0, non-matching shapes or options.

    Examples
    --------
    >>> import numpy as np
    >>> from ocmsweep.models.linear_model import LinearModel, perturb
    >>> from ocmsweep.core.ocm import design_ocm
    >>> m = LinearModel.from_matrices([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]])
    >>> d = design_ocm(m, Q_lqr=np.eye(2), R_lqr=np.eye(1), Q_est=np.eye(2),
    ...                R_est=np.eye(1), Q_lyap=np.eye(2))
    >>> p = perturb(m, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
    >>> r = simulate(d, p, t_final=10.0, x0=[10.0, -1.0], gamma_x=1e4, gamma_y=1e4, nu_x=0.1)
    >>> bool(r.growth_rate[0] < 0)
    True
    """
    st = _setup(design, plant, t_final=t_final, x0=x0, gamma_x=gamma_x, gamma_y=gamma_y,
                nu_x=nu_x, nu_y=nu_y, gamma_scale=gamma_scale, adapt_y=adapt_y,
                x_hat0=x_hat0, x_ref0=x_ref0, delay=delay, limits=limits, command=command,
                observer_input=observer_input, dt=dt, step_safety=step_safety,
                record_every=record_every, method=method, rtol=rtol, atol=atol)
    lp = _loop_matrices(design, st)
    h, n_steps, ts = _sample_step(design, st, lp, dt, step_safety, t_final)
    rec_idx = list(range(0, n_steps, int(record_every))) + [n_steps]
    thr = float(divergence_threshold)
    if st.engine == "adaptive":
        rec = _run_adaptive(st, lp, h, rec_idx, thr)
    else:
        rec = _run_fixed(st, lp, h, n_steps, rec_idx, thr)
    return _assemble(design, st, lp, rec, h, ts, growth_fraction, growth_windows)


def default_step(time_scale: float, *, safety: float = 1.0) -> float:
    """Integration step ``h = safety / ω_max`` [s] from the fastest non-stiff rate.

    ``ω_max`` [rad/s] (``SimulationResult.time_scale``) is the larger of (i) ten times the
    spectral radius ``ρ_0`` of the baseline loop (plant, observer and reference model with
    ``K_x = K_y = 0``), so that RK4 resolves the linear dynamics with ``ρ_0 h ≤ 0.1``
    (local error ~1e-7), and (ii) the frequency of the MRAC exchange between the gains and
    the observer state, ``ω_ad² = ρ(B_c^T P B_c) γ_max (‖Γ_x‖ + ‖Γ_y‖ ‖[C_p, -C_c]‖²) X²``,
    with ``X`` the largest of the initial state norms and of ``‖A_ref^-1 B_ref‖ max|r|``.
    The stiff nu-relaxation (rate ``nu σ |μ(M)|``) is integrated exactly and does not
    enter.  ``safety = 1`` gives relative state errors ~1e-5 (OCM) to ~2e-3 (MRAC, nu = 0)
    on the Fig. 5 case (checked by halving in ``tests/test_simulate.py``).  The estimate
    uses the initial size of the states: a run that grows far beyond it is resolved
    less accurately (the divergence threshold stops it).

    Parameters
    ----------
    time_scale : float
        ``ω_max`` [rad/s].
    safety : float
        Step factor (smaller is more accurate).
    """
    return safety / time_scale


def growth_rate(t, norm, *, fraction: float = 0.5, n_windows: int = 200) -> float:
    """Envelope growth rate [1/s] of a signal norm over the last part of a run.

    Over the last ``fraction`` of ``[t_0, t_end]`` the envelope of ``log(norm)`` is its
    upper convex hull (computed on the maxima of ``n_windows`` equal windows, i.e. on the
    running maximum per window); the growth rate is the slope of the hull edge above the
    middle of that interval, the tightest line bounding ``log(norm)`` from above there.
    For ``norm = c e^{σt} f(t)`` with ``f`` periodic (an oscillating mode) the hull runs
    through the peaks and the slope is ``σ`` exactly, whatever the period; for a settled
    linear loop it is the spectral abscissa.  Norms below ``1e-280`` are floored.

    Parameters
    ----------
    t : array_like, shape (k,)
        Increasing times [s].
    norm : array_like, shape (k,)
        Signal norm (non-finite samples are ignored).
    fraction : float
        Part of the run used (0 < fraction ≤ 1).
    n_windows : int
        Windows for the running maximum (bounds the hull cost).

    Returns
    -------
    float
        Growth rate [1/s]; ``nan`` with fewer than two usable samples.
    """
    t = np.asarray(t, dtype=float)
    v = np.asarray(norm, dtype=float)
    ok = np.isfinite(v)
    t, v = t[ok], v[ok]
    if len(t) < 2:
        return float("nan")
    t0 = t[-1] - fraction * (t[-1] - t[0])
    sel = np.flatnonzero(t >= t0)
    if len(sel) < 2:
        return float("nan")
    t, lv = t[sel], np.log(np.maximum(v[sel], 1e-280))
    # the first maximum of each of the windows np.array_split would make, vectorised
    n = len(t)
    k = min(n_windows, n)
    q, r = divmod(n, k)
    sizes = np.full(k, q)
    sizes[:r] += 1
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    top = np.maximum.reduceat(lv, starts)
    idx = np.arange(n)
    pick = np.minimum.reduceat(np.where(lv == np.repeat(top, sizes), idx, n), starts)
    pick = np.unique(np.concatenate([[0], pick, [n - 1]]))
    hull = []                                      # upper hull, monotone chain
    for k in pick:
        while len(hull) >= 2:
            i, j = hull[-2], hull[-1]
            if (lv[j] - lv[i]) * (t[k] - t[i]) <= (lv[k] - lv[i]) * (t[j] - t[i]):
                hull.pop()
            else:
                break
        hull.append(k)
    mid = 0.5 * (t[0] + t[-1])
    for i, j in zip(hull[:-1], hull[1:]):
        if t[j] >= mid:
            return float((lv[j] - lv[i]) / (t[j] - t[i]))
    return float("nan")


def frozen_gain_closed_loop(design: OcmDesign, plant, K_x, K_y=None) -> np.ndarray:
    """Plant/observer loop matrix with the adaptive gains held fixed.

    With ``u = (K_lqr + K_x) x̂ + K_y (y - ŷ)`` (Eq. 5), no delay and no limits, the
    states ``[x; x̂]`` obey a linear system (the reference model is decoupled); this
    returns its matrix (cf. the upper-left block of Eq. 18 at ``K = K_ad∞``).

    Parameters
    ----------
    design : OcmDesign
    plant : LinearModel or sequence of LinearModel
    K_x : ndarray, shape (m, n_c) or (b, m, n_c)
    K_y : ndarray, shape (m, p) or (b, m, p), optional

    Returns
    -------
    ndarray, shape (b, n_p + n_c, n_p + n_c)
    """
    mdl = design.model
    n, m, p = mdl.n_states, mdl.n_inputs, mdl.n_outputs
    K_x = np.asarray(K_x, dtype=float).reshape(-1, m, n)
    K_y = np.zeros((1, m, p)) if K_y is None else np.asarray(K_y, dtype=float).reshape(-1, m, p)
    plants = [plant] if isinstance(plant, LinearModel) else list(plant)
    b = max(len(plants), len(K_x), len(K_y))
    pl = _stack_plants(plants, b)
    n_p = plants[0].n_states
    Ce = np.concatenate([pl["C"], -np.broadcast_to(mdl.C, (b, p, n))], axis=2)
    G = K_y @ Ce                                   # u = G [x; x̂] + K_y ΔD u
    G[:, :, n_p:] += design.K_lqr + K_x
    dD = pl["D"] - mdl.D
    G = np.linalg.solve(np.eye(m) - K_y @ dD, G)
    top = np.concatenate([pl["A"], np.zeros((b, n_p, n))], axis=2) + pl["B"] @ G
    bot = np.concatenate([design.L @ pl["C"], np.broadcast_to(mdl.A - design.L @ mdl.C, (b, n, n))],
                         axis=2) + (mdl.B + design.L @ dD) @ G
    return np.concatenate([top, bot], axis=1)


# ---- private helpers ----------------------------------------------------------------------


# ---- simulate: set-up, engines, assembly ----------------------------------------------------


@dataclass(frozen=True)
class _Setup:
    """Validated arguments of :func:`simulate` (batch arrays, engine choice)."""

    plants: list
    b: int
    n: int
    m: int
    p: int
    n_p: int
    Gx: np.ndarray
    Gy: np.ndarray
    nu_x: np.ndarray
    nu_y: np.ndarray
    scale: np.ndarray
    x0: np.ndarray
    xh0: np.ndarray
    xr0: np.ndarray
    delay: float
    limits: InputLimits | None
    command: Command | None
    obs_applied: bool
    adapt_y: bool
    engine: str
    use_rk4: bool
    rtol: float
    atol: float


@dataclass(frozen=True)
class _Loop:
    """Batched matrices of the loop, state ``z = [x; x̂; x_ref]`` (shared by both engines)."""

    mats: dict
    N: int
    ix: slice
    A0: np.ndarray
    Bp_z: np.ndarray
    Bo_z: np.ndarray
    Ce: np.ndarray
    Dp: np.ndarray
    Dc: np.ndarray
    has_D: bool
    BtP: np.ndarray
    BtPz: np.ndarray
    M: np.ndarray
    Phi: np.ndarray
    G_s: np.ndarray
    nu_s: np.ndarray
    S: int
    d: int
    Klqr_z: np.ndarray
    system: LoopSystem


@dataclass(frozen=True)
class _Records:
    """Stored samples of either engine."""

    t: np.ndarray
    z: np.ndarray                  # (b, k, N)
    K: np.ndarray                  # (S, b, k, m, d)
    u_del: np.ndarray | None       # (b, k, m)
    alive: np.ndarray
    div_t: np.ndarray
    div_norm: np.ndarray
    last: np.ndarray
    n_steps: int
    inputs: object                 # (z (k,b,N,1), K (S,k,b,m,d), u_del, r) -> u, uo, ua, eps
    stats: dict


def _setup(design, plant, *, t_final, x0, gamma_x, gamma_y, nu_x, nu_y, gamma_scale, adapt_y,
           x_hat0, x_ref0, delay, limits, command, observer_input, dt, step_safety,
           record_every, method, rtol, atol) -> _Setup:
    mdl = design.model
    n, m, p = mdl.n_states, mdl.n_inputs, mdl.n_outputs
    plants = [plant] if isinstance(plant, LinearModel) else list(plant)
    if not plants:
        raise DesignError("at least one plant is needed", key="simulate.plant")
    n_p = plants[0].n_states
    for pl in plants:
        if pl.n_states != n_p or pl.n_inputs != m or pl.n_outputs != p:
            raise DesignError(f"plants must have {n_p} states, {m} inputs and {p} outputs "
                              "(inputs/outputs as the controller model)", key="simulate.plant")
    if not (np.isfinite(t_final) and t_final > 0):
        raise DesignError(f"t_final must be > 0, got {t_final}", key="simulate.t_final")
    delay = float(delay)
    if not (np.isfinite(delay) and delay >= 0):
        raise DesignError(f"delay must be a finite number >= 0, got {delay}", key="simulate.delay")
    if observer_input not in ("commanded", "applied"):
        raise DesignError("observer_input must be 'commanded' or 'applied'",
                          key="simulate.observer_input")
    if method is None:
        method = "fixed"
    if method not in ("adaptive", "fixed", "auto", "linear", "rk4"):
        raise DesignError("method must be 'adaptive', 'fixed', 'auto', 'linear' or 'rk4'",
                          key="simulate.method")
    for name, v in (("rtol", rtol), ("atol", atol)):
        if not (np.isfinite(v) and v > 0):
            raise DesignError(f"{name} must be a finite number > 0, got {v}",
                              key=f"simulate.{name}")
    if not (np.isfinite(step_safety) and step_safety > 0):
        raise DesignError("step_safety must be > 0", key="simulate.step_safety")
    if int(record_every) < 1:
        raise DesignError("record_every must be >= 1", key="simulate.record_every")
    Gx = learning_rate_matrix(gamma_x, n, "simulate.gamma_x")
    Gy = learning_rate_matrix(0.0 if gamma_y is None else gamma_y, p, "simulate.gamma_y")
    nu_x_a = _nonneg(nu_x, "simulate.nu_x")
    nu_y_a = _nonneg(nu_x if nu_y is None else nu_y, "simulate.nu_y")
    scale_a = _nonneg(gamma_scale, "simulate.gamma_scale")
    x0_a = _rows(x0, n_p, "simulate.x0")
    xh0_a = _rows(np.zeros(n) if x_hat0 is None else x_hat0, n, "simulate.x_hat0")
    xr0_a = _rows(np.zeros(n) if x_ref0 is None else x_ref0, n, "simulate.x_ref0")
    sizes = {len(plants), nu_x_a.size, nu_y_a.size, scale_a.size, len(x0_a), len(xh0_a),
             len(xr0_a)} - {1}
    if len(sizes) > 1:
        raise DesignError(f"batch sizes do not match: {sorted(sizes)}", key="simulate.batch")
    b = sizes.pop() if sizes else 1
    if limits is not None and limits.lower.shape != (m,):
        raise DesignError(f"limits are for {limits.lower.shape[0]} inputs, the model has {m}",
                          key="simulate.limits")
    if command is not None:
        _check_command(command, n, n_p, m)
    general = delay > 0 or limits is not None or command is not None
    if method == "linear" and general:
        raise DesignError("method 'linear' needs no delay, no limits and no command",
                          key="simulate.method")
    return _Setup(plants, b, n, m, p, n_p, Gx, Gy, nu_x_a, nu_y_a, scale_a, x0_a, xh0_a, xr0_a,
                  delay, limits, command, observer_input == "applied", bool(adapt_y),
                  "adaptive" if method == "adaptive" else "fixed",
                  general or method == "rk4", float(rtol), float(atol))


def _loop_matrices(design, st: _Setup) -> _Loop:
    mdl = design.model
    n, m, p, n_p, b = st.n, st.m, st.p, st.n_p, st.b
    mats = _stack_plants(st.plants, b)
    N = n_p + 2 * n
    ix = slice(n_p, n_p + n)
    A0 = np.zeros((b, N, N))
    A0[:, :n_p, :n_p] = mats["A"]
    A0[:, ix, :n_p] = design.L @ mats["C"]
    A0[:, ix, ix] = mdl.A - design.L @ mdl.C
    A0[:, n_p + n:, n_p + n:] = design.A_ref
    Bp_z = np.zeros((b, N, m))                     # input reaching the plant (u_a)
    Bp_z[:, :n_p] = mats["B"]
    Bp_z[:, ix] = design.L @ mats["D"]
    Bo_z = np.zeros((b, N, m))                     # input reaching the observer (u_o)
    Bo_z[:, ix] = mdl.B - design.L @ mdl.D
    Ce = np.zeros((b, p, N))                       # ε = Ce z + D_p u_a - D_c u_o
    Ce[:, :, :n_p] = mats["C"]
    Ce[:, :, ix] = -mdl.C
    Dp, Dc = mats["D"], np.broadcast_to(mdl.D, (b, p, m))
    has_D = bool(np.any(Dp != 0) or np.any(mdl.D != 0))
    BtP = mdl.B.T @ design.P
    BtPz = np.zeros((m, N))                        # B_c^T P e = BtPz z
    BtPz[:, ix] = -BtP
    BtPz[:, n_p + n:] = BtP
    M = mdl.B.T @ np.linalg.solve(design.A_ref.T, design.P @ mdl.B)
    Sx = np.zeros((n, N))
    Sx[:, ix] = np.eye(n)
    S = 2 if st.adapt_y else 1
    d = max(n, p) if st.adapt_y else n
    scale = st.scale
    Phi = np.zeros((S, b, d, N))                  # φ_s = Phi_s z  (+ D terms for ε)
    Phi[0, :, :n, ix] = np.eye(n)
    G_s = np.zeros((S, b, d, d))
    G_s[0, :, :n, :n] = st.Gx * scale.reshape(-1, 1, 1) if scale.size > 1 else st.Gx * scale[0]
    nu_s = np.zeros((S, b))
    nu_s[0] = st.nu_x
    if st.adapt_y:
        Phi[1, :, :p] = Ce
        G_s[1, :, :p, :p] = st.Gy * scale.reshape(-1, 1, 1) if scale.size > 1 else st.Gy * scale[0]
        nu_s[1] = st.nu_y
    weight = np.zeros((S, m, d))
    weight[0, :, :n] = 1.0
    if st.adapt_y:
        weight[1, :, :p] = 1.0
    cmd = st.command
    Ez = Kff = None
    if cmd is not None:
        Ez = np.zeros((N, cmd.n_channels))
        if cmd.B_plant is not None:
            Ez[:n_p] = cmd.B_plant
        if cmd.B_obs is not None:
            Ez[ix] = cmd.B_obs
        Ez[n_p + n:] = cmd.B_ref
        Kff = cmd.K_ff
    Klqr_z = design.K_lqr @ Sx
    system = LoopSystem(
        A0=A0, Bp=Bp_z, Bo=Bo_z, K0=Klqr_z, E=None, Phi=Phi, Gam=G_s, nu=nu_s, M=M, C_e=BtPz,
        limits=st.limits, obs_applied=st.obs_applied,
        Ce_eps=Ce if (st.adapt_y or has_D) else None, Dp=Dp, Dc=Dc, p=p, Ez=Ez, Kff=Kff,
        weight=weight)
    return _Loop(mats, N, ix, A0, Bp_z, Bo_z, Ce, Dp, Dc, has_D, BtP, BtPz, M, Phi, G_s, nu_s,
                 S, d, Klqr_z, system)


def _sample_step(design, st: _Setup, lp: _Loop, dt, step_safety, t_final):
    """Step ``h`` (fixed engine: integration step; adaptive: sample step), steps, time scale."""
    r_scale = 0.0
    if st.command is not None:
        r_scale = float(np.abs(st.command.evaluate(np.linspace(0.0, t_final, 201))).max())
    ts = _time_scale(design, lp.A0, lp.Bp_z + lp.Bo_z, lp.BtP, lp.Ce, st.Gx,
                     st.Gy if st.adapt_y else 0 * st.Gy, st.scale.max(), st.x0, st.xh0, st.xr0,
                     st.command, r_scale, st.n_p,
                     float(max(np.max(st.nu_x), np.max(st.nu_y) if st.adapt_y else 0.0)))
    if dt is None:
        h = min(default_step(ts, safety=step_safety), t_final / 100.0)
    else:
        h = float(dt)
        if not (np.isfinite(h) and h > 0):
            raise DesignError(f"dt must be > 0, got {dt}", key="simulate.dt")
    if st.delay > 0:
        h = st.delay / int(np.ceil(st.delay / h - 1e-9))
    return h, int(np.ceil(t_final / h - 1e-9)), ts


def _initial_state(st: _Setup, lp: _Loop) -> np.ndarray:
    z = np.zeros((st.b, lp.N))
    z[:, :st.n_p] = st.x0
    z[:, lp.ix] = st.xh0
    z[:, st.n_p + st.n:] = st.xr0
    return z


def _run_fixed(st: _Setup, lp: _Loop, h, n_steps, rec_idx, thr) -> _Records:
    """The fixed-step engine (:func:`~ocmsweep.core.fixed_step.integrate_fixed`)."""
    n_delay = int(round(st.delay / h)) if st.delay > 0 else 0
    sol = integrate_fixed(lp.system, _initial_state(st, lp), h=h, n_steps=n_steps,
                          rec_idx=rec_idx, divergence_threshold=thr, delay_steps=n_delay,
                          command=None if st.command is None else st.command.evaluate,
                          use_rk4=st.use_rk4)
    return _Records(sol.t, sol.z, sol.K, sol.u_del, sol.alive, sol.diverged_time,
                    sol.diverged_norm, sol.last_sample, sol.n_steps, lp.system.inputs,
                    {"method": "fixed"})


def _run_adaptive(st: _Setup, lp: _Loop, h, rec_idx, thr) -> _Records:
    """The error-controlled engine (:func:`integrate_adaptive`)."""
    b, m, N, S = st.b, st.m, lp.N, lp.S
    system = lp.system
    cmd = st.command
    t_out = np.asarray(rec_idx, dtype=float) * h
    scheme = default_scheme(system, N, (S, b, m, lp.d))
    sol = integrate_adaptive(
        system, _initial_state(st, lp)[..., None], np.zeros((S, b, m, lp.d)), t_out=t_out,
        rtol=st.rtol, atol=st.atol, delay=st.delay,
        command=None if cmd is None else (lambda t: cmd.evaluate([t])[0]),
        breakpoints=_command_breakpoints(cmd), divergence_threshold=thr,
        h_init=0.1 * h, scheme=scheme)
    n_steps = int(round(sol.t[-1] / h)) if sol.t.size else 0
    stats = {"method": "adaptive", "scheme": scheme, "n_accepted": sol.n_steps,
             "n_rejected": sol.n_rejected, "n_stages": sol.n_stages, "h_min": sol.h_min,
             "h_max": sol.h_max}
    return _Records(sol.t, sol.z, sol.K, sol.u_del, sol.alive, sol.diverged_time,
                    sol.diverged_norm, sol.last_sample, n_steps, system.inputs, stats)


def _command_breakpoints(cmd):
    if cmd is None:
        return ()
    if cmd.kind == "step":
        return (cmd.t_start,)
    if cmd.kind == "doublet":
        return (cmd.t_start, cmd.t_start + cmd.width, cmd.t_start + 2 * cmd.width)
    ts = cmd.t_samples
    return tuple(ts) if ts.size <= 10_000 else ()


def _assemble(design, st: _Setup, lp: _Loop, rec: _Records, h, ts, growth_fraction,
              growth_windows) -> SimulationResult:
    b, n, p, n_p = st.b, st.n, st.p, st.n_p
    t, rec_z, rec_K, last_rec = rec.t, rec.z, rec.K, rec.last
    n_keep = t.size
    for i in np.flatnonzero(~rec.alive):
        rec_z[i, last_rec[i] + 1:] = np.nan
        rec_K[:, i, last_rec[i] + 1:] = np.nan
    with np.errstate(all="ignore"):
        if rec.u_del is not None:                   # a stopped member's history is stale
            for i in np.flatnonzero(~rec.alive):
                rec.u_del[i, last_rec[i] + 1:] = np.nan
        u_del = rec.u_del.transpose(1, 0, 2)[..., None] if rec.u_del is not None else None
        r_rec = st.command.evaluate(t) if st.command is not None else None
        u, _, ua, _ = rec.inputs(rec_z.transpose(1, 0, 2)[..., None],
                                 rec_K.transpose(0, 2, 1, 3, 4), u_del, r_rec)
    rec_u = u[..., 0].transpose(1, 0, 2)
    rec_ua = ua[..., 0].transpose(1, 0, 2)
    x = rec_z[:, :, :n_p]
    x_hat = rec_z[:, :, lp.ix]
    x_ref = rec_z[:, :, n_p + n:]
    mats = lp.mats
    y = np.einsum("bpn,bkn->bkp", mats["C"], x) + np.einsum("bpm,bkm->bkp", mats["D"], rec_ua)
    K_x = rec_K[0, :, :, :, :n]
    K_y = rec_K[1, :, :, :, :p] if st.adapt_y else np.zeros((b, n_keep, st.m, p))
    norm = np.sqrt((x ** 2).sum(-1) + (x_hat ** 2).sum(-1))
    rate = np.array([growth_rate(t[:last_rec[i] + 1], norm[i, :last_rec[i] + 1],
                                 fraction=growth_fraction, n_windows=growth_windows)
                     for i in range(b)])
    idx_b = np.arange(b)
    Kx_f = K_x[idx_b, last_rec]
    Ky_f = K_y[idx_b, last_rec]
    gnorm = np.sqrt((Kx_f ** 2).sum((-2, -1)) + (Ky_f ** 2).sum((-2, -1)))
    plants = st.plants
    F = frozen_gain_closed_loop(design, plants if len(plants) > 1 else plants[0], Kx_f, Ky_f)
    ev = np.linalg.eigvals(F)
    return SimulationResult(
        t=t, x=x, x_hat=x_hat, x_ref=x_ref, e=x_ref - x_hat, y=y, u=rec_u, u_applied=rec_ua,
        K_x=K_x, K_y=K_y, dt=h, n_steps=rec.n_steps, time_scale=ts,
        nu_x=np.broadcast_to(st.nu_x, (b,)).copy(), nu_y=np.broadcast_to(st.nu_y, (b,)).copy(),
        gamma_scale=np.broadcast_to(st.scale, (b,)).copy(), delay=st.delay,
        growth_rate=rate, max_abs_output=np.nanmax(np.abs(y), axis=(1, 2)),
        final_gain_norm=gnorm, diverged=~rec.alive, diverged_time=rec.div_t,
        diverged_norm=rec.div_norm, frozen_eigenvalues=ev, frozen_abscissa=ev.real.max(axis=-1),
        method=rec.stats["method"], stats=rec.stats)



def _time_scale(design, A0, Bu, BtP, Ce, Gx, Gy, gmax, x0, xh0, xr0, command, r_scale, n_p,
                nu_max=0.0):
    mdl = design.model
    base = A0 + Bu @ (design.K_lqr @ np.eye(A0.shape[1])[n_p:n_p + mdl.n_states])
    rho_lin = float(np.abs(np.linalg.eigvals(base)).max())
    X = max(np.linalg.norm(x0, axis=1).max(), np.linalg.norm(xh0, axis=1).max(),
            np.linalg.norm(xr0, axis=1).max())
    if command is not None:
        X = max(X, r_scale * np.linalg.norm(np.linalg.solve(design.A_ref, command.B_ref), 2))
    c_norm = float(np.linalg.norm(Ce, 2, axis=(1, 2)).max()) if Ce.size else 0.0
    rb = float(np.abs(np.linalg.eigvals(mdl.B.T @ design.P @ mdl.B)).max())
    sigma = gmax * (np.linalg.norm(Gx, 2) + np.linalg.norm(Gy, 2) * c_norm ** 2) * X ** 2
    w2 = rb * sigma
    # the frozen-state gain flow turns at nu σ Im λ(M) (complex λ: several inputs)
    M = mdl.B.T @ np.linalg.solve(design.A_ref.T, design.P @ mdl.B)
    w_osc = nu_max * sigma * float(np.abs(np.linalg.eigvals(M).imag).max())
    return max(10.0 * rho_lin, float(np.sqrt(w2)), w_osc, 1e-9)


def learning_rate_matrix(G, k, key):
    """A learning rate Γ as a symmetric PSD ``k x k`` matrix (Eqs. 6-7).

    Parameters
    ----------
    G : float or array_like
        A scalar (times the identity), ``k`` diagonal entries or a ``k x k`` matrix.
    k : int
        Size (states for Γ_x, outputs for Γ_y).
    key : str
        Config key used in error messages.

    Returns
    -------
    ndarray, shape (k, k)

    Raises
    ------
    DesignError
        For a bad shape, non-finite, non-symmetric or indefinite Γ.

    Examples
    --------
    >>> learning_rate_matrix(2.0, 2, "gamma_x")
    array([[2., 0.],
           [0., 2.]])
    """
    G = np.asarray(G, dtype=float)
    if G.ndim == 0:
        G = G * np.eye(k)
    elif G.ndim == 1:
        if G.shape != (k,):
            raise DesignError(f"must have {k} diagonal entries, got {G.shape[0]}", key=key)
        G = np.diag(G)
    if G.shape != (k, k):
        raise DesignError(f"must be {k}x{k}, got shape {G.shape}", key=key)
    if not np.all(np.isfinite(G)):
        raise DesignError("must be finite", key=key)
    scale = max(np.abs(G).max(), 1e-300)
    if not np.allclose(G, G.T, rtol=0.0, atol=1e-12 * scale):
        raise DesignError("must be symmetric", key=key)
    G = 0.5 * (G + G.T)
    if np.linalg.eigvalsh(G).min() < -1e-12 * scale:
        raise DesignError("must be positive semi-definite (eigenvalue %.3g)"
                          % np.linalg.eigvalsh(G).min(), key=key)
    return G


def _nonneg(v, key):
    a = np.atleast_1d(np.asarray(v, dtype=float))
    if a.ndim != 1 or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise DesignError("must be finite and >= 0", key=key)
    return a


def _rows(v, k, key):
    a = np.asarray(v, dtype=float)
    a = a.reshape(1, -1) if a.ndim <= 1 else a
    if a.ndim != 2 or a.shape[1] != k or not np.all(np.isfinite(a)):
        raise DesignError(f"must have {k} finite entries per row, got shape {np.shape(v)}", key=key)
    return a


def _stack_plants(plants, b):
    out = {}
    for name in "ABCD":
        arr = np.stack([getattr(pl, name) for pl in plants])
        out[name] = np.broadcast_to(arr, (b,) + arr.shape[1:]) if len(plants) == 1 else arr
    return out


def _mat(v):
    a = np.asarray(v, dtype=float)
    return a.reshape(-1, 1) if a.ndim == 1 else a


def _inject(kw):
    bad = set(kw) - {"B_plant", "B_obs", "K_ff"}
    if bad:
        raise DesignError(f"unknown command option(s) {sorted(bad)}", key="simulate.command")
    return {k: _mat(v) for k, v in kw.items() if v is not None}


def _check_command(cmd, n, n_p, m):
    q = cmd.n_channels
    for name, shape in (("B_ref", (n, q)), ("B_plant", (n_p, q)), ("B_obs", (n, q)),
                        ("K_ff", (m, q))):
        v = getattr(cmd, name)
        if v is not None and v.shape != shape:
            raise DesignError(f"{name} must have shape {shape}, got {v.shape}",
                              key="simulate.command")
    if cmd.amplitude is not None and cmd.amplitude.shape != (q,):
        raise DesignError(f"amplitude must have {q} entries", key="simulate.command")
    if cmd.values is not None and cmd.values.shape[1] != q:
        raise DesignError(f"values must have {q} columns", key="simulate.command")
