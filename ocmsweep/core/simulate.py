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
from typing import Sequence

import numpy as np

from ..errors import DesignError
from ..models.linear_model import LinearModel
from .integrator import LoopSystem, default_scheme, integrate_adaptive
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

#: Default local error tolerances of the adaptive engine (``simulate(method="adaptive")``);
#: on the Fig. 5 run they give a final state within 3e-7 relative (``docs/simulation.md``).
DEFAULT_RTOL = 3e-6
DEFAULT_ATOL = 1e-9


@dataclass(frozen=True)
class RelativeChain:
    """A chain of neighbouring control surfaces with limited relative deflection.

    Attributes
    ----------
    channels : tuple of int
        Input indices ``(i_0, i_1, ..., i_k)`` in chain order.
    max_step : tuple of float
        ``k`` limits ``r_1..r_k`` (same units as ``u``, > 0), one per link.
    mode : {"position", "difference"}
        ``"position"``: the channels are absolute positions; walking the chain,
        ``δ_{i_0} = v_{i_0}`` and ``δ_{i_j} = δ_{i_{j-1}} + sat_{r_j}(v_{i_j} - δ_{i_{j-1}})``
        (``v`` the input after the per-channel bounds), so ``|δ_{i_j} - δ_{i_{j-1}}| ≤ r_j``.
        ``"difference"`` (Eq. 33 as printed): channel ``i_j, j ≥ 1`` *is* the difference
        from its neighbour, ``δ_{i_j} = sat_{r_j}(v_{i_j})``; the surface positions are the
        running sums (:meth:`InputLimits.positions`).
    """

    channels: tuple
    max_step: tuple
    mode: str = "position"


@dataclass(frozen=True)
class InputLimits:
    """Input limits applied to what reaches the plant (not seen by the controller).

    ``lim(u)``: first per-channel saturation ``v = clip(u, lower, upper)``, then each
    :class:`RelativeChain` in order.

    Attributes
    ----------
    lower, upper : ndarray, shape (m,)
        Per-channel bounds on the input (``-inf``/``inf`` for none).
    chains : tuple of RelativeChain
    """

    lower: np.ndarray
    upper: np.ndarray
    chains: tuple = ()

    @classmethod
    def build(cls, m: int, *, lower=None, upper=None, bound=None,
              chains: Sequence[RelativeChain] = ()) -> "InputLimits":
        """Validated limits for ``m`` inputs.

        Parameters
        ----------
        m : int
            Number of inputs.
        lower, upper : float or array_like, optional
            Per-channel bounds (default unbounded).
        bound : float or array_like, optional
            Symmetric bound: ``lower = -bound``, ``upper = bound``.
        chains : sequence of RelativeChain

        Raises
        ------
        DesignError
            On bad shapes, ``lower > upper``, bad channel indices or limits ≤ 0.
        """
        if bound is not None:
            if lower is not None or upper is not None:
                raise DesignError("give either bound or lower/upper", key="simulate.limits")
            b = np.broadcast_to(np.asarray(bound, dtype=float), (m,))
            lower, upper = -b, b
        lo = np.full(m, -np.inf) if lower is None else np.asarray(lower, dtype=float)
        hi = np.full(m, np.inf) if upper is None else np.asarray(upper, dtype=float)
        if lo.ndim > 1 or hi.ndim > 1 or lo.size not in (1, m) or hi.size not in (1, m):
            raise DesignError(f"bounds must be scalars or have {m} entries", key="simulate.limits")
        lo, hi = np.broadcast_to(lo, (m,)).copy(), np.broadcast_to(hi, (m,)).copy()
        if np.isnan(lo).any() or np.isnan(hi).any() or np.any(lo > hi):
            raise DesignError("input bounds must satisfy lower <= upper", key="simulate.limits")
        out = []
        for ch in chains:
            idx = tuple(int(i) for i in ch.channels)
            steps = tuple(float(r) for r in np.atleast_1d(ch.max_step))
            if len(steps) == 1 and len(idx) > 2:
                steps = steps * (len(idx) - 1)
            if ch.mode not in ("position", "difference"):
                raise DesignError(f"chain mode must be 'position' or 'difference', got {ch.mode!r}",
                                  key="simulate.limits")
            if len(idx) < 2 or len(steps) != len(idx) - 1 or len(set(idx)) != len(idx) \
                    or min(idx) < 0 or max(idx) >= m:
                raise DesignError(f"chain {idx} must list >= 2 distinct inputs in 0..{m - 1} and "
                                  "one max_step per link", key="simulate.limits")
            if not all(r > 0 for r in steps):
                raise DesignError("chain max_step must be > 0", key="simulate.limits")
            out.append(RelativeChain(idx, steps, ch.mode))
        return cls(lo, hi, tuple(out))

    def apply(self, u) -> np.ndarray:
        """Applied input ``lim(u)`` for ``u`` of shape ``(..., m)``.

        First the per-channel clip to ``[lower, upper]``, then every chain in order
        (Eq. 33 for :func:`eq33_limits`).  This is what the plant receives; the controller
        and, by default, the observer see the unlimited ``u`` (Section IV.A).

        Parameters
        ----------
        u : array_like, shape (..., m)
            Commanded input, last axis the ``m`` input channels [units of ``u``, e.g. deg
            for the flaps of Eq. (33)]; any leading (batch, time) axes.

        Returns
        -------
        ndarray, shape (..., m)
            Limited input in the same channel convention as ``u`` (for a
            ``"difference"`` chain its channels stay differences; see :meth:`positions`).

        Examples
        --------
        >>> lim = eq33_limits(4)                        # ±35° first flap, ±2° neighbours
        >>> lim.apply([40.0, 5.0, -1.0, 0.0])
        array([35.,  2., -1.,  0.])
        >>> InputLimits.build(2, bound=1.0).apply([[2.0, -0.5], [0.3, -3.0]])
        array([[ 1. , -0.5],
               [ 0.3, -1. ]])
        """
        v = np.clip(np.asarray(u, dtype=float), self.lower, self.upper)
        for ch in self.chains:
            idx = ch.channels
            if ch.mode == "difference":
                for i, r in zip(idx[1:], ch.max_step):
                    v[..., i] = np.clip(v[..., i], -r, r)
            else:
                for prev, i, r in zip(idx[:-1], idx[1:], ch.max_step):
                    v[..., i] = v[..., prev] + np.clip(v[..., i] - v[..., prev], -r, r)
        return v

    def positions(self, u_applied) -> np.ndarray:
        """Surface positions of an applied input (running sums along "difference" chains).

        Along each ``"difference"`` chain (Eq. 33: ``[u_1, δ_2, δ_3, δ_4]``) the position of
        surface ``j`` is ``u_1 + δ_2 + … + δ_j``; all other channels (including those of
        ``"position"`` chains) are returned unchanged.

        Parameters
        ----------
        u_applied : array_like, shape (..., m)
            Applied input, e.g. from :meth:`apply` or ``SimulationResult.u_applied``
            [units of ``u``, e.g. deg]; any leading axes.

        Returns
        -------
        ndarray, shape (..., m)
            A new array of absolute surface positions [units of ``u``].

        Examples
        --------
        >>> lim = eq33_limits(4)
        >>> lim.positions(lim.apply([40.0, 5.0, -1.0, 0.0]))
        array([35., 37., 36., 36.])
        """
        d = np.array(u_applied, dtype=float)
        for ch in self.chains:
            if ch.mode == "difference":
                idx = list(ch.channels)
                d[..., idx] = np.cumsum(d[..., idx], axis=-1)
        return d


def eq33_limits(m: int, channels=(0, 1, 2, 3), *, absolute: float = 35.0,
                relative: float = 2.0, mode: str = "difference") -> InputLimits:
    """The flap limits of Eq. (33): first flap ``±absolute``, neighbours ``±relative``.

    Parameters
    ----------
    m : int
        Number of plant inputs.
    channels : sequence of int
        Flap channels in chain order (default flaps 1-4 as inputs 0-3).
    absolute, relative : float
        Limits in the units of ``u`` (the paper: 35° and 2°).
    mode : {"difference", "position"}
        ``"difference"``: the paper's channels ``[u_1, δ_2, δ_3, δ_4]`` (differences);
        ``"position"``: all channels are absolute flap deflections (each also ``±absolute``).
    """
    ch = tuple(int(i) for i in channels)
    lo = np.full(m, -np.inf)
    hi = np.full(m, np.inf)
    if mode == "difference":
        lo[ch[0]], hi[ch[0]] = -absolute, absolute
    else:
        lo[list(ch)], hi[list(ch)] = -absolute, absolute
    return InputLimits.build(m, lower=lo, upper=hi,
                             chains=[RelativeChain(ch, (relative,) * (len(ch) - 1), mode)])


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
             divergence_threshold: float = 1e8, growth_fraction: float = 0.5,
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
        rec = _run_adaptive(design, st, lp, h, rec_idx, thr)
    else:
        rec = _run_fixed(design, st, lp, h, n_steps, rec_idx, thr)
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
    return _Loop(mats, N, ix, A0, Bp_z, Bo_z, Ce, Dp, Dc, has_D, BtP, BtPz, M, Phi, G_s, nu_s,
                 S, d, design.K_lqr @ Sx)


def _sample_step(design, st: _Setup, lp: _Loop, dt, step_safety, t_final):
    """Step ``h`` (fixed engine: integration step; adaptive: sample step), steps, time scale."""
    r_scale = 0.0
    if st.command is not None:
        r_scale = float(np.abs(st.command.evaluate(np.linspace(0.0, t_final, 201))).max())
    ts = _time_scale(design, lp.A0, lp.Bp_z + lp.Bo_z, lp.BtP, lp.Ce, st.Gx,
                     st.Gy if st.adapt_y else 0 * st.Gy, st.scale.max(), st.x0, st.xh0, st.xr0,
                     st.command, r_scale, st.n_p)
    if dt is None:
        h = min(default_step(ts, safety=step_safety), t_final / 100.0)
    else:
        h = float(dt)
        if not (np.isfinite(h) and h > 0):
            raise DesignError(f"dt must be > 0, got {dt}", key="simulate.dt")
    if st.delay > 0:
        h = st.delay / int(np.ceil(st.delay / h - 1e-9))
    return h, int(np.ceil(t_final / h - 1e-9)), ts


def _gain_eig(M):
    if M.shape[0] == 1:
        return float(M[0, 0]), None
    lam, V = np.linalg.eig(M)
    if np.linalg.cond(V) > 1e8:
        raise DesignError("B_c^T A_ref^-T P B_c is not diagonalizable (needed by the exact "
                          "gain flow)", key="model.B")
    return None, (lam, V, np.linalg.inv(V))


def _run_fixed(design, st: _Setup, lp: _Loop, h, n_steps, rec_idx, thr) -> _Records:
    """The fixed-step Strang splitting engine (exact gain half steps around RK4/Taylor)."""
    b, m, N, S, d, n_p, n = st.b, st.m, lp.N, lp.S, lp.d, st.n_p, st.n
    n_delay = int(round(st.delay / h)) if st.delay > 0 else 0
    z = np.zeros((b, N, 1))
    z[:, :n_p, 0] = st.x0
    z[:, lp.ix, 0] = st.xh0
    z[:, n_p + n:, 0] = st.xr0
    K = np.zeros((S, b, m, lp.d))
    mu, eig = _gain_eig(lp.M)
    lim = st.limits.apply if st.limits is not None else None
    rk = _Rk4(lp.Klqr_z, lp.A0, lp.Bp_z, lp.Bo_z, lp.Ce, lp.Dp, lp.Dc, lp.has_D, lim,
              st.obs_applied, n, st.p, m, lp.ix, st.adapt_y, st.command, b)
    n_rec = len(rec_idx)
    rec_z = np.full((b, n_rec, N), np.nan)
    rec_K = np.full((S, b, n_rec, m, d), np.nan)
    rec_udel = np.zeros((b, n_rec, m)) if n_delay else None
    is_rec = np.zeros(n_steps + 1, dtype=bool)
    is_rec[rec_idx] = True
    r_tab = None
    if st.command is not None:
        t_grid = np.arange(n_steps + 1) * h
        r_tab = (st.command.evaluate(t_grid), st.command.evaluate(t_grid[:-1] + h / 2))
    hA0, hBu = h * lp.A0, h * (lp.Bp_z + lp.Bo_z)
    gain = _GainFlow(lp.Phi, lp.G_s, lp.nu_s, lp.M, mu, eig, lp.BtPz, h, m, S)
    alive = np.ones(b, dtype=bool)
    div_t = np.full(b, np.nan)
    div_norm = np.full(b, np.nan)
    last_rec = np.zeros(b, dtype=int)
    thr2 = thr ** 2
    has_D = lp.has_D

    def boundary_eps(step):
        """ε at a step boundary (for the gain flow; only needed with D terms)."""
        if not has_D:
            return None
        u_del = hist[step % n_delay, 0] if n_delay else None
        r = r_tab[0][step] if r_tab is not None else None
        return rk.inputs(z, K, u_del, r)[3]

    def record(j, step):
        rec_z[:, j] = z[:, :, 0]
        rec_K[:, :, j] = K
        if n_delay:
            rec_udel[:, j] = hist[step % n_delay, 0, :, :, 0]
        last_rec[alive] = j

    from .kernels import fixed_strang_steps, kernel_supports
    if kernel_supports(has_D=has_D):
        # the same steps compiled (ocmsweep.core.kernels); the loop below is the reference
        c = np.ascontiguousarray
        zc = c(z[:, :, 0])
        lo = st.limits.lower if st.limits is not None else np.full(m, -np.inf)
        hi = st.limits.upper if st.limits is not None else np.full(m, np.inf)
        if mu is not None:
            numu = lp.nu_s * mu
            nulam, V, Vi = np.zeros((S, b, m), complex), np.eye(m, dtype=complex), \
                np.eye(m, dtype=complex)
        else:
            numu = np.zeros_like(lp.nu_s)
            lam, V, Vi = eig
            nulam = lp.nu_s[:, :, None] * np.asarray(lam, dtype=complex)
        n_steps, j = fixed_strang_steps(
            z=zc, K=K, h=h, n_steps=n_steps, is_rec=is_rec, A0=c(lp.A0), Bp=c(lp.Bp_z),
            Bo=c(lp.Bo_z), Klqr_z=c(lp.Klqr_z), Ce=c(lp.Ce), Phi=c(lp.Phi), G_s=c(lp.G_s),
            numM=c(lp.nu_s[:, :, None, None] * lp.M), hnumu_half=c(0.5 * h * numu),
            hnumu_full=c(h * numu), use_mu=mu is not None, nulam=c(nulam),
            V=c(V, dtype=complex), Vi=c(Vi, dtype=complex), BtPz=c(lp.BtPz),
            any_nu=gain.any_nu, n_x=n, ix0=lp.ix.start, p=st.p, adapt_y=st.adapt_y,
            obs_applied=st.obs_applied, use_rk4=st.use_rk4, n_delay=n_delay,
            has_lim=st.limits is not None, lower=c(lo, dtype=float), upper=c(hi, dtype=float),
            thr2=thr2, rec_z=rec_z, rec_K=rec_K,
            rec_udel=rec_udel if n_delay else np.zeros((b, 1, m)), alive=alive, div_t=div_t,
            div_norm=div_norm, last_rec=last_rec,
            r_steps=None if r_tab is None else c(np.reshape(r_tab[0], (n_steps + 1, -1))),
            r_half=None if r_tab is None else c(np.reshape(r_tab[1], (n_steps, -1))),
            Ez=rk.Ez, Kff=rk.Kff, chains=st.limits.chains if st.limits is not None else ())
        n_keep = j + 1
        t = np.asarray(rec_idx[:n_keep], dtype=float) * h
        udel = rec_udel[:, :n_keep] if n_delay else None
        return _Records(t, rec_z[:, :n_keep], rec_K[:, :, :n_keep], udel, alive, div_t,
                        div_norm, last_rec, n_steps, rk.inputs, {"method": "fixed"})
    hist = np.zeros((max(n_delay, 1), 4, b, m, 1)) if n_delay else None
    with np.errstate(all="ignore"):
        j = 0
        record(0, 0)
        gain.advance(z, K, boundary_eps(0), 0.5)
        for step in range(n_steps):
            if st.use_rk4:
                rk.step(z, K, h, step, hist, n_delay, r_tab)
            else:
                rk.linear_step(z, K, lp.Phi, hA0, hBu)
            nrm = (z.mT @ z).ravel()
            if not nrm.max() <= thr2:
                bad = alive & ~(nrm <= thr2)
                div_t[bad] = (step + 1) * h
                div_norm[bad] = np.sqrt(nrm[bad])
                alive &= ~bad
                z[bad] = 0.0
                K[:, bad] = 0.0
                if not alive.any():
                    n_steps = step + 1
                    break
            last = step + 1 == n_steps
            if is_rec[step + 1]:
                gain.advance(z, K, boundary_eps(step + 1), 0.5)
                j += 1
                record(j, step + 1)
                if not last:
                    gain.advance(z, K, boundary_eps(step + 1), 0.5)
            else:
                gain.advance(z, K, boundary_eps(step + 1), 1.0)
    n_keep = j + 1
    t = np.asarray(rec_idx[:n_keep], dtype=float) * h
    udel = rec_udel[:, :n_keep] if n_delay else None
    return _Records(t, rec_z[:, :n_keep], rec_K[:, :, :n_keep], udel, alive, div_t, div_norm,
                    last_rec, n_steps, rk.inputs, {"method": "fixed"})


def _run_adaptive(design, st: _Setup, lp: _Loop, h, rec_idx, thr) -> _Records:
    """The error-controlled ARK4(3)6L[2]SA engine (:func:`integrate_adaptive`)."""
    b, m, N, S, n_p, n, p = st.b, st.m, lp.N, lp.S, st.n_p, st.n, st.p
    z = np.zeros((b, N, 1))
    z[:, :n_p, 0] = st.x0
    z[:, lp.ix, 0] = st.xh0
    z[:, n_p + n:, 0] = st.xr0
    weight = np.zeros((S, m, lp.d))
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
            Ez[lp.ix] = cmd.B_obs
        Ez[n_p + n:] = cmd.B_ref
        Kff = cmd.K_ff
    system = LoopSystem(
        A0=lp.A0, Bp=lp.Bp_z, Bo=lp.Bo_z, K0=lp.Klqr_z, E=None, Phi=lp.Phi, Gam=lp.G_s,
        nu=lp.nu_s, M=lp.M, C_e=lp.BtPz, lim=st.limits.apply if st.limits is not None else None,
        obs_applied=st.obs_applied, Ce_eps=lp.Ce if (st.adapt_y or lp.has_D) else None,
        Dp=lp.Dp, Dc=lp.Dc, p=p, Ez=Ez, Kff=Kff, weight=weight)
    t_out = np.asarray(rec_idx, dtype=float) * h
    scheme = default_scheme(system, N, (S, b, m, lp.d))
    sol = integrate_adaptive(
        system, z, np.zeros((S, b, m, lp.d)), t_out=t_out, rtol=st.rtol, atol=st.atol,
        delay=st.delay, command=None if cmd is None else (lambda t: cmd.evaluate([t])[0]),
        breakpoints=_command_breakpoints(cmd), divergence_threshold=thr,
        h_init=0.1 * h, scheme=scheme)
    n_steps = int(round(sol.t[-1] / h)) if sol.t.size else 0

    def inputs(zk, Kk, u_del, r):
        return system.inputs(zk, Kk, u_del, r)

    stats = {"method": "adaptive", "scheme": scheme, "n_accepted": sol.n_steps, "n_rejected": sol.n_rejected,
             "n_stages": sol.n_stages, "h_min": sol.h_min, "h_max": sol.h_max}
    return _Records(sol.t, sol.z, sol.K, sol.u_del, sol.alive, sol.diverged_time,
                    sol.diverged_norm, sol.last_sample, n_steps, inputs, stats)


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



class _GainFlow:
    """Exact flow of the OCM gain equations (Eqs. 6-7) with the states frozen.

    For each stacked gain ``K_s`` (s = 0: ``K_x`` with ``φ = x̂``; s = 1: ``K_y`` with
    ``φ = ε``): ``K += h φ1(h nu σ M) (c + nu M K φ) (Γ φ)^T``, ``c = B_c^T P e``.
    """

    def __init__(self, Phi, G_s, nu_s, M, mu, eig, BtPz, h, m, S):
        self.Phi = Phi                                   # (S, b, d, N)
        self.G = G_s                                     # (S, b, d, d)
        self.BtPz = BtPz
        self.h = h
        self.mu = mu
        self.eig = eig
        self.numM = nu_s[:, :, None, None] * M           # (S, b, m, m)
        self.any_nu = bool(np.any(nu_s > 0))
        if mu is not None:
            numu = nu_s[:, :, None, None] * mu            # (S, b, 1, 1), ≤ 0
            self.hnumu = {0.5: 0.5 * h * numu, 1.0: h * numu}
        else:
            self.nulam = nu_s[:, :, None, None] * eig[0][:, None]   # (S, b, m, 1)

    def advance(self, z, K, eps, frac):
        """``K ← K(t + frac·h)`` in place, states ``z`` frozen (ε given when D ≠ 0)."""
        phi = self.Phi @ z                                # (S, b, d, 1)
        if eps is not None and phi.shape[0] > 1:
            phi[1, :, :eps.shape[1]] = eps
        g = self.G @ phi
        hh = frac * self.h
        if self.any_nu:
            X = phi.mT @ g                                # σ = φ^T Γ φ, (S, b, 1, 1)
            r0 = self.numM @ (K @ phi)
            r0 += self.BtPz @ z
            if self.mu is not None:
                X *= self.hnumu[frac]
                X -= 1e-300
                ph = np.expm1(X)
                ph /= X
                ph *= hh
                r0 *= ph
            else:
                lam, V, Vi = self.eig
                X = X * (hh * self.nulam) - 1e-300
                q = (Vi @ r0) * (np.expm1(X) / X)
                r0 = (V @ q).real
                r0 *= hh
        else:
            r0 = hh * (self.BtPz @ z)
        K += r0 @ g.mT


class _Rk4:
    """State sub-flow with frozen gains: input evaluation and one step."""

    def __init__(self, Klqr_z, A0, Bp_z, Bo_z, Ce, Dp, Dc, has_D, lim, obs_applied,
                 n, p, m, ix, adapt_y, command, b):
        self.Klqr_z, self.A0, self.Bp, self.Bo, self.Ce = Klqr_z, A0, Bp_z, Bo_z, Ce
        self.Bu = Bp_z + Bo_z
        self.Dp, self.Dc, self.dD = Dp, Dc, Dp - Dc
        self.has_D, self.lim, self.obs_applied = has_D, lim, obs_applied
        self.n, self.p, self.m, self.ix, self.adapt_y = n, p, m, ix, adapt_y
        self.eye = np.eye(m)
        self.Kff = self.Ez = None
        if command is not None:
            q = command.n_channels
            N = A0.shape[1]
            n_p = N - 2 * n
            Ez = np.zeros((N, q))
            if command.B_plant is not None:
                Ez[:n_p] = command.B_plant
            if command.B_obs is not None:
                Ez[ix] = command.B_obs
            Ez[n_p + n:] = command.B_ref
            self.Ez = Ez
            if command.K_ff is not None:
                self.Kff = command.K_ff

    def _gains(self, K):
        Kt = K[0, ..., :self.n]
        Ky = K[1, ..., :self.p] if self.adapt_y else None
        return Kt, Ky

    def _limit(self, u):
        return self.lim(u[..., 0])[..., None]

    def inputs(self, z, K, u_del, r, gains=None):
        """Commanded u, observer input u_o, applied u_a and ε = y - ŷ (all (b, ·, 1))."""
        Kt, Ky = gains if gains is not None else self._gains(K)
        xh = z[..., self.ix, :]
        base = self.Klqr_z @ z
        base += Kt @ xh
        if self.Kff is not None:
            base += (r @ self.Kff.T)[..., None, :, None]
        eps0 = self.Ce @ z
        lim = self.lim
        if u_del is not None:
            ua = self._limit(u_del) if lim else u_del
            uo = ua if self.obs_applied else u_del
            eps = eps0 + self.Dp @ ua - self.Dc @ uo if self.has_D else eps0
            u = base + Ky @ eps if Ky is not None else base
            return u, uo, ua, eps
        if not self.has_D or Ky is None:
            u = base + Ky @ eps0 if Ky is not None else base
            ua = self._limit(u) if lim else u
            uo = ua if self.obs_applied else u
            eps = eps0 + self.Dp @ ua - self.Dc @ uo if self.has_D else eps0
            return u, uo, ua, eps
        # direct feed-through with K_y and no delay: algebraic loop in u
        u = np.linalg.solve(self.eye - Ky @ self.dD, base + Ky @ eps0)
        if not lim:
            return u, u, u, eps0 + self.dD @ u
        for _ in range(50):                        # fixed point through the limits
            ua = self._limit(u)
            uo = ua if self.obs_applied else u
            eps = eps0 + self.Dp @ ua - self.Dc @ uo
            u_new = base + Ky @ eps
            done = np.allclose(u_new, u, rtol=1e-13, atol=1e-300)
            u = u_new
            if done:
                break
        ua = self._limit(u)
        uo = ua if self.obs_applied else u
        return u, uo, ua, eps0 + self.Dp @ ua - self.Dc @ uo

    def _deriv(self, z, gains, u_del, r):
        u, uo, ua, _ = self.inputs(z, None, u_del, r, gains)
        if ua is uo:
            dz = self.A0 @ z + self.Bu @ ua
        else:
            dz = self.A0 @ z + self.Bp @ ua + self.Bo @ uo
        if self.Ez is not None:
            dz += (r @ self.Ez.T)[..., None, :, None]
        return dz, u

    def step(self, z, K, h, step, hist, n_delay, r_tab):
        """One classical RK4 step of the state flow (frozen gains), in place."""
        gains = self._gains(K)
        if r_tab is not None:
            r0, rm, r1 = r_tab[0][step], r_tab[1][step], r_tab[0][step + 1]
        else:
            r0 = rm = r1 = None
        if n_delay:
            buf = hist[step % n_delay]
            d0, d1, d2, d3 = buf[0], buf[1], buf[2], buf[3]
        else:
            buf = None
            d0 = d1 = d2 = d3 = None
        k1, u1 = self._deriv(z, gains, d0, r0)
        k2, u2 = self._deriv(z + (0.5 * h) * k1, gains, d1, rm)
        k3, u3 = self._deriv(z + (0.5 * h) * k2, gains, d2, rm)
        k4, u4 = self._deriv(z + h * k3, gains, d3, r1)
        if buf is not None:
            buf[0], buf[1], buf[2], buf[3] = u1, u2, u3, u4
        k2 += k3
        k2 *= 2.0
        k1 += k4
        k1 += k2
        k1 *= h / 6.0
        z += k1

    def linear_step(self, z, K, Phi, hA0, hBu):
        """Same step for the linear loop: ``z ← Σ_{k≤4} (A_z h)^k / k! z`` (Horner).

        ``u = G z`` with ``G = K_lqr S_x + Σ_s K_s Φ_s`` (Φ_s picks x̂ and ε = C_p x - C_c x̂).
        """
        G = (K @ Phi).sum(axis=0) if K.shape[0] > 1 else K[0] @ Phi[0]
        G += self.Klqr_z
        if self.adapt_y and self.has_D:
            Ky = K[1, :, :, :self.p]
            G = np.linalg.solve(self.eye - Ky @ self.dD, G)
        T = hBu @ G
        T += hA0
        v = T @ z
        v *= 0.25
        v += z
        v = T @ v
        v *= 1.0 / 3.0
        v += z
        v = T @ v
        v *= 0.5
        v += z
        v = T @ v
        z += v


def _time_scale(design, A0, Bu, BtP, Ce, Gx, Gy, gmax, x0, xh0, xr0, command, r_scale, n_p):
    mdl = design.model
    base = A0 + Bu @ (design.K_lqr @ np.eye(A0.shape[1])[n_p:n_p + mdl.n_states])
    rho_lin = float(np.abs(np.linalg.eigvals(base)).max())
    X = max(np.linalg.norm(x0, axis=1).max(), np.linalg.norm(xh0, axis=1).max(),
            np.linalg.norm(xr0, axis=1).max())
    if command is not None:
        X = max(X, r_scale * np.linalg.norm(np.linalg.solve(design.A_ref, command.B_ref), 2))
    c_norm = float(np.linalg.norm(Ce, 2, axis=(1, 2)).max()) if Ce.size else 0.0
    rb = float(np.abs(np.linalg.eigvals(mdl.B.T @ design.P @ mdl.B)).max())
    w2 = rb * gmax * (np.linalg.norm(Gx, 2) + np.linalg.norm(Gy, 2) * c_norm ** 2) * X ** 2
    return max(10.0 * rho_lin, float(np.sqrt(w2)), 1e-9)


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
