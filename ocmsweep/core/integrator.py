"""Adaptive, error-controlled integrator of the OCM adaptive loop (batched).

The loop (plant, observer, reference model, Eq. 5 control law, Eqs. 6-7 gain laws) is

    z' = A_0 z + B_p u_a + B_o u_o + E_z r(t)                      (states)
    u  = K_0 z + K_ff r + E Σ_s K_s φ_s,   φ_0 = S_x z,  φ_1 = ε     (commanded input)
    K_s' = (c + nu_s M K_s φ_s) (Γ_s φ_s)^T,   c = B^T P e = C_e z   (Eqs. 6-7)

with ``u_a = lim(u(t - τ))`` and ``u_o = u(t - τ)`` (or ``u_a``).  The term
``nu_s M K_s φ_s (Γ_s φ_s)^T`` is stiff (rate ``nu σ |μ(M)|``, ``σ = φ^T Γ φ``, ~1e6 s^-1 in
the paper's cases) but *linear in K for given states*, of rank one in its right factor.

Methods
-------
Two schemes (:func:`default_scheme` chooses; ``docs/simulation.md`` has the measurements).

**RODAS5P** (Steinebach 2023; RODAS4 of Hairer & Wanner also available), for loops
without direct feed-through: a Rosenbrock (linearly implicit) method on the flattened
unknowns ``y = [z; K]`` with the exact analytic Jacobian of the whole loop, so the stiff
gain relaxation *and* its coupling to the states through ``u = K φ`` are implicit (no
order reduction); its stiffly accurate dense output gives the samples and the delay
history.  Small loops use the dense Jacobian; loops of more than
:data:`STRUCTURED_MIN_UNKNOWNS` unknowns solve with ``W = I/(hγ) - J`` by block
elimination of the gains, whose Jacobian block ``X ↦ nu M X φ (Γφ)^T`` has a closed-form
inverse, leaving an ``N × N`` Schur complement.

**ARK4(3)6L[2]SA** otherwise (loops with ``D ≠ 0``, without adaptive gains or of more than
:data:`ROSENBROCK_MAX_UNKNOWNS` unknowns): the additive (IMEX) Runge-Kutta pair of Kennedy
& Carpenter (2003): the stiff gain term is treated by the L-stable ESDIRK tableau,
everything else by the explicit one; both share the weights ``b`` (order 4) and the
embedded ``b̂`` (order 3) that estimate the local error.  Each implicit stage equation ``K_i = R + hγ nu M K_i φ (Γφ)^T`` is solved *exactly*:
right-multiplying by ``φ`` gives the m×m system ``(I - hγ nu σ M) K_i φ = R φ`` — the exact
gain sub-step of the fixed-step engine, here inside an error-controlled 4th-order scheme.
Steps are chosen by the standard controller on the RMS norm of the error estimate weighted
by ``atol + rtol |y|`` (the maximum over the batch members still running); the gain part
of the estimate is filtered by ``(I - hγ J_K)^-2`` (``J_K`` the stiff gain term), which
damps its stiff component as RADAU5's filtered estimate does.

For ARK, dense output is the cubic Hermite interpolant of ``(z, K)`` between accepted
steps (the derivative at the new point is the first stage of the next step).  Stored
samples are read from the dense output at the requested times.  With an input delay τ the commanded input of each accepted
step is stored as a cubic in time (through ``u`` at 0, 1/3, 2/3, 1 of the step, the interior
values computed from the interpolant), and the stages read ``u(t - τ)`` from these segments
(``u = 0`` for ``t < 0``); steps are at most τ long, so every stage reads already-accepted
history (the method of steps, as MATLAB's ``dde23``).  The jump of ``u(t - τ)`` at ``t = τ``
(and the kinks at 2τ, 3τ) and the command discontinuities are step end points.  The input
limits make the right-hand side continuous with kinks at saturation switches; a step
across a switch has a larger error estimate and is rejected and shortened until the local
error meets the tolerance (step rejection at switches).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, NamedTuple, Optional, Sequence

import numpy as np
from scipy.linalg import lu_factor, lu_solve
from threadpoolctl import threadpool_limits

from ..defaults import DIVERGENCE_THRESHOLD
from .loop import LoopSamples, LoopSystem

__all__ = ["ARK436L2SA", "RODAS4", "RODAS5P", "ButcherPair", "RosenbrockMethod", "LoopSystem",
           "AdaptiveSolution", "integrate_adaptive", "default_scheme", "rosenbrock_dense_output",
           "SCHEMES", "JACOBIANS", "STRUCTURED_MIN_UNKNOWNS", "ROSENBROCK_MAX_UNKNOWNS",
           "ROSENBROCK_MAX_JACOBIAN_BYTES"]


@dataclass(frozen=True)
class ButcherPair:
    """An additive Runge-Kutta pair: explicit ``A_E``, implicit ``A_I``, shared ``c, b, b_hat``."""

    A_E: np.ndarray
    A_I: np.ndarray
    c: np.ndarray
    b: np.ndarray
    b_hat: np.ndarray
    gamma: float
    order: int
    embedded_order: int


def _ark436():
    AE = np.zeros((6, 6))
    AE[1, 0] = 1 / 2
    AE[2, :2] = [13861 / 62500, 6889 / 62500]
    AE[3, :3] = [-116923316275 / 2393684061468, -2731218467317 / 15368042101831,
                 9408046702089 / 11113171139209]
    AE[4, :4] = [-451086348788 / 2902428689909, -2682348792572 / 7519795681897,
                 12662868775082 / 11960479115383, 3355817975965 / 11060851509271]
    AE[5, :5] = [647845179188 / 3216320057751, 73281519250 / 8382639484533,
                 552539513391 / 3454668386233, 3354512671639 / 8306763924573, 4040 / 17871]
    b = np.array([82889 / 524892, 0, 15625 / 83664, 69875 / 102672, -2260 / 8211, 1 / 4])
    AI = np.zeros((6, 6))
    AI[1, :2] = [1 / 4, 1 / 4]
    AI[2, :3] = [8611 / 62500, -1743 / 31250, 1 / 4]
    AI[3, :4] = [5012029 / 34652500, -654441 / 2922500, 174375 / 388108, 1 / 4]
    AI[4, :5] = [15267082809 / 155376265600, -71443401 / 120774400, 730878875 / 902184768,
                 2285395 / 8070912, 1 / 4]
    AI[5] = b
    b_hat = np.array([4586570599 / 29645900160, 0, 178811875 / 945068544,
                      814220225 / 1159782912, -3700637 / 11593932, 61727 / 225920])
    c = np.array([0, 1 / 2, 83 / 250, 31 / 50, 17 / 20, 1])
    return ButcherPair(AE, AI, c, b, b_hat, 0.25, 4, 3)


#: Kennedy & Carpenter's ARK4(3)6L[2]SA (Appl. Numer. Math. 44, 2003, Table 5 / SUNDIALS
#: ARKODE ``ARK436L2SA``); the order conditions are checked in ``tests/test_integrator.py``.
ARK436L2SA = _ark436()


@dataclass(frozen=True)
class RosenbrockMethod:
    """A Rosenbrock method in the form of Hairer & Wanner (1996, Sec. IV.7), ``k_i`` stages:

    ``(I/(hγ) - J) k_i = f(t + α_i h, y + Σ_j A_ij k_j) + Σ_j (C_ij / h) k_j + h γ_i f_t``,
    ``y_1 = y + Σ m_i k_i``, error estimate ``Σ e_i k_i``; with ``H`` the dense output
    ``y(t + θh) = (1-θ) y + θ (y_1 + (1-θ)(q_1 + θ (q_2 + θ q_3)))``, ``q_j = Σ_i H_ji k_i``.
    """

    A: np.ndarray
    C: np.ndarray
    m: np.ndarray
    e: np.ndarray
    alpha: np.ndarray
    gamma_i: np.ndarray
    gamma: float
    order: int
    embedded_order: int
    new_f: tuple = ()
    H: Optional[np.ndarray] = None


def _rodas4():
    a = [1.544, 0.9466785280815826, 0.2557011698983284, 3.314825187068521, 2.896124015972201,
         0.9986419139977817, 1.221224509226641, 6.019134481288629, 12.53708332932087,
         -0.6878860361058950, 1.221224509226641, 6.019134481288629, 12.53708332932087,
         -0.6878860361058950, 1.0]
    c = [-5.6688, -2.430093356833875, -0.2063599157091915, -0.1073529058151375,
         -9.594562251023355, -20.47028614809616, 7.496443313967647, -10.24680431464352,
         -33.99990352819905, 11.70890893206160, 8.083246795921522, -7.981132988064893,
         -31.52159432874371, 16.31930543123136, -6.058818238834054]
    A, C = np.zeros((6, 6)), np.zeros((6, 6))
    k = 0
    for i in range(1, 6):
        for j in range(i):
            A[i, j], C[i, j] = a[k], c[k]
            k += 1
    m = np.array([a[6], a[7], a[8], a[9], 1.0, 1.0])
    e = np.array([0.0, 0, 0, 0, 0, 1.0])
    alpha = np.array([0.0, 0.386, 0.21, 0.63, 1.0, 1.0])
    gamma_i = np.array([0.25, -0.1043, 0.1035, -0.0362, 0.0, 0.0])
    return RosenbrockMethod(A, C, m, e, alpha, gamma_i, 0.25, 4, 3, (True,) * 6)


def _rodas5p():
    A = np.zeros((8, 8))
    A[1, :1] = [3.0]
    A[2, :2] = [2.849394379747939, 0.45842242204463923]
    A[3, :3] = [-6.954028509809101, 2.489845061869568, -10.358996098473584]
    A[4, :4] = [2.8029986275628964, 0.5072464736228206, -0.3988312541770524,
                -0.04721187230404641]
    A[5, :5] = [-7.502846399306121, 2.561846144803919, -11.627539656261098,
                -0.18268767659942256, 0.030198172008377946]
    A[6, :6] = list(A[5, :5]) + [1.0]
    A[7, :7] = list(A[5, :5]) + [1.0, 1.0]
    C = np.zeros((8, 8))
    C[1, :1] = [-14.155112264123755]
    C[2, :2] = [-17.97296035885952, -2.859693295451294]
    C[3, :3] = [147.12150275711716, -1.41221402718213, 71.68940251302358]
    C[4, :4] = [165.43517024871676, -0.4592823456491126, 42.90938336958603, -5.961986721573306]
    C[5, :5] = [24.854864614690072, -3.0009227002832186, 47.4931110020768, 5.5814197821558125,
                -0.6610691825249471]
    C[6, :6] = [30.91273214028599, -3.1208243349937974, 77.79954646070892, 34.28646028294783,
                -19.097331116725623, -28.087943162872662]
    C[7, :7] = [37.80277123390563, -3.2571969029072276, 112.26918849496327, 66.9347231244047,
                -40.06618937091002, -54.66780262877968, -9.48861652309627]
    m = np.concatenate([A[7, :7], [1.0]])
    e = np.zeros(8)
    e[7] = 1.0
    alpha = np.array([0, 0.6358126895828704, 0.4095798393397535, 0.9769306725060716,
                      0.4288403609558664, 1, 1, 1])
    gamma_i = np.array([0.21193756319429014, -0.42387512638858027, -0.3384627126235924,
                        1.8046452872882734, 2.325825639765069, 0, 0, 0])
    H = np.array([
        [25.948786856663858, -2.5579724845846235, 10.433815404888879, -2.3679251022685204,
         0.524948541321073, 1.1241088310450404, 0.4272876194431874, -0.17202221070155493],
        [-9.91568850695171, -0.9689944594115154, 3.0438037242978453, -24.495224566215796,
         20.176138334709044, 15.98066361424651, -6.789040303419874, -6.710236069923372],
        [11.419903575922262, 2.8879645146136994, 72.92137995996029, 80.12511834622643,
         -52.072871366152654, -59.78993625266729, -0.15582684282751913, 4.883087185713722]])
    return RosenbrockMethod(A, C, m, e, alpha, gamma_i, 0.21193756319429014, 5, 4,
                            (True,) * 8, H)


#: RODAS4 of Hairer & Wanner (Solving ODEs II, 2nd ed., 1996, Sec. VI.4; the coefficients of
#: their code RODAS): 6 stages, order 4 with an embedded order-3 solution, L-stable and
#: stiffly accurate; its order conditions are checked in ``tests/test_integrator.py``.
RODAS4 = _rodas4()

#: RODAS5P of Steinebach (BIT Numer. Math. 63, 27, 2023): 8 stages, order 5 with an
#: embedded order-4 solution, L-stable and stiffly accurate (coefficients as published, also
#: those of Julia's OrdinaryDiffEq ``Rodas5P``); order conditions checked in the tests.
RODAS5P = _rodas5p()

#: Names of the schemes of :func:`integrate_adaptive`.
SCHEMES = ("rodas5p", "rodas4", "ark436")

#: How the Rosenbrock schemes solve with ``W = I/(hγ) - J``: ``"dense"`` (the whole
#: Jacobian and its inverse, ``O(ny^3)``), ``"structured"`` (block elimination of the gains,
#: ``O(N^3)``) or ``"auto"`` (structured above :data:`STRUCTURED_MIN_UNKNOWNS`).
JACOBIANS = ("auto", "dense", "structured")

#: Number of unknowns (states + gain entries) above which ``jacobian="auto"`` uses the
#: structured solve (measured crossover: equal cost at ~100 unknowns on random loops,
#: docs/simulation.md).
STRUCTURED_MIN_UNKNOWNS = 96

#: Largest number of unknowns (states + gain entries) for which :func:`default_scheme`
#: picks a Rosenbrock scheme; above it the IMEX pair (no linear solves with the states)
#: was faster on every loop measured, the 447-unknown flutter loop included.
ROSENBROCK_MAX_UNKNOWNS = 160

#: Largest Rosenbrock workspace of a whole batch (``8 b n²`` bytes, ``n`` the unknowns for
#: the dense solve, the states for the structured one) for which :func:`default_scheme`
#: picks a Rosenbrock scheme; a step holds about six arrays of that size (J or its state
#: block, W, W⁻¹ and the assembly temporaries), so the working memory stays below ~200 MiB
#: for any batch.
ROSENBROCK_MAX_JACOBIAN_BYTES = 32 * 2 ** 20


@dataclass(frozen=True)
class AdaptiveSolution(LoopSamples):
    """Samples of an adaptive run at the requested output times (:class:`LoopSamples`) and
    its step statistics.

    Attributes
    ----------
    n_rejected, n_stages : int
        Rejected steps, stage evaluations (``n_steps``: accepted steps).
    h_min, h_max : float
        Smallest and largest accepted step [s].
    """

    n_rejected: int
    n_stages: int
    h_min: float
    h_max: float


def default_scheme(system: LoopSystem, n_states: int, gain_shape) -> str:
    """The scheme :func:`integrate_adaptive` should use for a loop.

    ``"rodas5p"`` (the fastest on the paper's small loops, see ``docs/simulation.md``)
    unless the loop has direct feed-through (``D ≠ 0``: an algebraic loop in ``u``), no
    adaptive gains, more than :data:`ROSENBROCK_MAX_UNKNOWNS` unknowns, or a batch whose
    Rosenbrock workspace (``8 b n²`` bytes: ``n`` the unknowns with
    the dense solve, the states with the structured one, see :data:`JACOBIANS`) would
    exceed :data:`ROSENBROCK_MAX_JACOBIAN_BYTES`; then ``"ark436"`` (no Jacobian, memory
    linear in the batch) is used.

    Parameters
    ----------
    system : LoopSystem
    n_states : int
        ``N``, the length of ``z``.
    gain_shape : tuple
        Shape ``(S, b, m_K, d)`` of the stacked gains.

    Returns
    -------
    str

    Examples
    --------
    See :func:`ocmsweep.core.simulate.simulate` (``method="adaptive"``).
    """
    S, b, m_K, d = gain_shape
    ny = n_states + S * m_K * d
    n = n_states if ny > STRUCTURED_MIN_UNKNOWNS else ny
    if system.has_D or not S or ny > ROSENBROCK_MAX_UNKNOWNS \
            or 8 * b * n * n > ROSENBROCK_MAX_JACOBIAN_BYTES:
        return "ark436"
    return "rodas5p"


def integrate_adaptive(system: LoopSystem, z0, K0, *, t_out, rtol: float = 1e-7,
                       atol: float = 1e-10, delay: float = 0.0,
                       command: Optional[Callable] = None, breakpoints: Sequence[float] = (),
                       divergence_threshold: float = DIVERGENCE_THRESHOLD,
                       h_init: Optional[float] = None,
                       h_max: float = np.inf, max_steps: int = 10_000_000,
                       scheme: str = "ark436", jacobian: str = "auto") -> AdaptiveSolution:
    """Integrate a batch of adaptive loops with error control (RODAS4 or ARK4(3)6L[2]SA).

    Parameters
    ----------
    system : LoopSystem
    z0 : ndarray, shape (b, N, 1)
    K0 : ndarray, shape (S, b, m_K, d)
    t_out : array_like, shape (k,)
        Increasing output times [s], ``t_out[0] = 0``; the run ends at ``t_out[-1]``.
    rtol, atol : float
        Relative and absolute local error tolerances (per component, weights
        ``atol + rtol max(|y_n|, |y_n+1|)``, RMS over the components of a member).
    delay : float
        Input delay τ ≥ 0 [s]; steps are at most τ long.
    command : callable, optional
        ``r(t)`` for a scalar time, returning shape (q,).
    breakpoints : sequence of float
        Times [s] where the command is discontinuous (steps end there).
    divergence_threshold : float
        A member stops when ``‖z‖`` exceeds this (its samples after that are ``nan``).
    h_init, h_max : float
        First trial step and largest step [s].
    max_steps : int
        Bound on accepted plus rejected steps.
    scheme : {"ark436", "rodas5p", "rodas4"}
        ``"ark436"``: the IMEX pair (stiff gain term implicit, exact stage solves);
        ``"rodas5p"``/``"rodas4"``: linearly implicit Rosenbrock methods with the exact
        Jacobian of the whole loop (states and gains; need ``D = 0``).
        :func:`default_scheme` chooses.  See the module docstring.
    jacobian : {"auto", "dense", "structured"}
        How a Rosenbrock step solves with ``W = I/(hγ) - J`` (:data:`JACOBIANS`; same
        results to rounding): the dense Jacobian, or block elimination of the gains
        (an ``N × N`` Schur complement); ``"auto"`` takes the structured solve above
        :data:`STRUCTURED_MIN_UNKNOWNS` unknowns.  Ignored by ``"ark436"``.

    Returns
    -------
    AdaptiveSolution

    Examples
    --------
    See :func:`ocmsweep.core.simulate.simulate` (``method="adaptive"``), which builds the
    :class:`LoopSystem` of Eqs. (1)-(7) and calls this.
    """
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
    if jacobian not in JACOBIANS:
        raise ValueError(f"jacobian must be one of {JACOBIANS}, got {jacobian!r}")
    if scheme != "ark436" and system.has_D:
        raise ValueError(f"scheme {scheme!r} needs a loop without direct feed-through (D = 0)")
    args = (system, np.array(z0, dtype=float), np.array(K0, dtype=float),
            np.asarray(t_out, dtype=float), float(rtol), float(atol), float(delay), command,
            breakpoints, float(divergence_threshold), h_init, float(h_max), int(max_steps))
    run = _Run(*args) if scheme == "ark436" else _RodasRun(scheme, jacobian, *args)
    with threadpool_limits(limits=1):   # small dense algebra: BLAS threads only contend
        return run.solve()


def rosenbrock_dense_output(y0, y1, q, th):
    """Dense output of one Rosenbrock step (the formula of :class:`RosenbrockMethod`).

    Parameters
    ----------
    y0, y1 : ndarray, shape (b, n)
        Values at the start and the end of the step.
    q : ndarray, shape (3, b, n)
        ``q_j = Σ_i H_ji k_i`` from the stages ``k_i``.
    th : ndarray, shape (k,)
        Fractions θ of the step.

    Returns
    -------
    ndarray, shape (b, k, n)

    Examples
    --------
    >>> import numpy as np
    >>> y0, y1 = np.zeros((1, 2)), np.ones((1, 2))
    >>> rosenbrock_dense_output(y0, y1, np.zeros((3, 1, 2)), np.array([0.25]))[0, 0]
    array([0.25, 0.25])
    """
    th = th[:, None]
    t1 = 1 - th
    inner = q[0][:, None] + th * (q[1][:, None] + th * q[2][:, None])
    return t1 * y0[:, None] + th * (y1[:, None] + t1 * inner)


# ---- private helpers ----------------------------------------------------------------------

_EPS_T = 1e-9                      # stage times are pulled this fraction of h into the step
_V_INV = np.linalg.inv(np.vander([0, 1 / 3, 2 / 3, 1], 4, increasing=True))


class _History:
    """Commanded input as cubic segments per accepted step (``u = 0`` for ``t < 0``)."""

    def __init__(self, shape):
        self.t0 = np.empty(1024)
        self.h = np.empty(1024)
        self.coef = np.empty((1024, 4) + shape)
        self.n = 0
        self.zero = np.zeros(shape)

    def add(self, t0, h, samples):
        if self.n == self.t0.size:
            self.t0 = np.concatenate([self.t0, np.empty_like(self.t0)])
            self.h = np.concatenate([self.h, np.empty_like(self.h)])
            self.coef = np.concatenate([self.coef, np.empty_like(self.coef)])
        self.t0[self.n], self.h[self.n] = t0, h
        self.coef[self.n] = np.tensordot(_V_INV, samples, axes=1)
        self.n += 1

    def __call__(self, s):
        if s < 0 or self.n == 0:
            return self.zero
        i = int(np.searchsorted(self.t0[:self.n], s, side="right")) - 1
        th = (s - self.t0[i]) / self.h[i]
        c = self.coef[i]
        return c[0] + th * (c[1] + th * (c[2] + th * c[3]))

    def many(self, s):
        """Values at an array of times, shape (k, ...)."""
        out = np.zeros((len(s),) + self.zero.shape)
        ok = s >= 0
        if self.n == 0 or not ok.any():
            return out
        i = np.searchsorted(self.t0[:self.n], s[ok], side="right") - 1
        th = ((s[ok] - self.t0[i]) / self.h[i]).reshape((-1,) + (1,) * self.zero.ndim)
        c = self.coef[i]
        out[ok] = c[:, 0] + th * (c[:, 1] + th * (c[:, 2] + th * c[:, 3]))
        return out


class _Run:
    """State of one adaptive integration (kept in one object to keep ``solve`` readable)."""

    def __init__(self, sys_, z0, K0, t_out, rtol, atol, delay, command, breakpoints, thr,
                 h_init, h_max, max_steps):
        self.s, self.tab = sys_, ARK436L2SA
        self.z, self.K = z0, K0
        self.t_out, self.rtol, self.atol, self.delay = t_out, rtol, atol, delay
        self.command, self.thr2 = command, thr * thr
        self.t_end = float(t_out[-1])
        self.h_max = min(h_max, delay) if delay > 0 else h_max
        bp = [float(v) for v in breakpoints if 0 < v < self.t_end]
        if delay > 0:
            bp += [k * delay for k in (1, 2, 3) if k * delay < self.t_end]
        self.stops = sorted(set(bp)) + [self.t_end]
        self.h = h_init if h_init else self.t_end * 1e-4
        self.max_steps = max_steps
        b = z0.shape[0]
        self.b = b
        self.hist = _History((b,) + (sys_.K0.shape[0], 1)) if delay > 0 else None
        self.nu_M = sys_.nu[:, :, None, None] * sys_.M if sys_.nu.size else None
        self.eye = np.eye(sys_.M.shape[0])
        self.m_K = sys_.M.shape[0]
        self.n_filter = 2
        self.Fz = np.empty((6,) + z0.shape)
        self.FE = np.empty((6,) + K0.shape)
        self.FI = np.empty((6,) + K0.shape)
        self.Fz2, self.FE2, self.FI2 = (a.reshape(6, -1) for a in (self.Fz, self.FE, self.FI))
        self.wK = sys_.weight[:, None]                       # (S, 1, m_K, d)
        self.n_comp = z0.shape[1] + sys_.weight.sum()
        self.alive = np.ones(b, dtype=bool)
        self.div_t = np.full(b, np.nan)
        self.div_norm = np.full(b, np.nan)

    # -- right-hand side ------------------------------------------------------------------
    def _r(self, t):
        return None if self.command is None else np.asarray(self.command(t), dtype=float)

    def _u_del(self, t):
        return None if self.hist is None else self.hist(t - self.delay)

    def stage0(self, t, z, K):
        """All stage quantities at ``(t, z, K)`` (time taken as the right limit)."""
        return self._explicit(z, K, self._u_del(t), self._r(t))

    def _explicit(self, z, K, u_del, r):
        s = self.s
        u, uo, ua, eps = s.inputs(z, K, u_del, r)
        dz = s.A0 @ z
        dz += s.Bp @ ua
        dz += s.Bo @ uo
        if s.Ez is not None and r is not None:
            dz += (s.Ez @ r)[:, None]
        if self.nu_M is None:
            return dz, np.zeros_like(K), np.zeros_like(K), u
        ph = s.phi(z, eps)
        g = s.Gam @ ph
        fE = (s.C_e @ z) @ g.mT
        fI = (self.nu_M @ (K @ ph)) @ g.mT
        return dz, fE, fI, u

    def _stage(self, t_i, Zi, R, hg):
        """Stage ``i``: solve ``K = R + hγ nu M K φ (Γφ)^T`` exactly, then the rest."""
        s = self.s
        u_del, r = self._u_del(t_i), self._r(t_i)
        if self.nu_M is None:
            dz, fE, fI, u = self._explicit(Zi, R, u_del, r)
            return dz, fE, fI, R
        if s.has_D and s.Phi.shape[0] > 1:               # ε with D terms: from the predictor
            eps = s.inputs(Zi, R, u_del, r)[3]
        else:
            eps = None
        ph = s.phi(Zi, eps)
        g = s.Gam @ ph
        sig = ph.mT @ g                                  # (S, b, 1, 1)
        Kphi = self._solve(hg * sig, R @ ph)
        fI = (self.nu_M @ Kphi) @ g.mT
        Ki = R + hg * fI
        uu, uo, ua, _ = s.inputs(Zi, Ki, u_del, r)
        dz = s.A0 @ Zi
        dz += s.Bp @ ua
        dz += s.Bo @ uo
        if s.Ez is not None and r is not None:
            dz += (s.Ez @ r)[:, None]
        fE = (s.C_e @ Zi) @ g.mT
        return dz, fE, fI, Ki

    def _solve(self, a, v):
        """``(I - a nu M)^-1 v`` for the stacked gains (a: (S, b, 1, 1))."""
        if self.m_K == 1:
            return v / (1.0 - a * self.nu_M)
        return np.linalg.solve(self.eye - a * self.nu_M, v)

    # -- one step -------------------------------------------------------------------------
    def step(self, t, h, F0):
        tab = self.tab
        AE, AI, c = tab.A_E, tab.A_I, tab.c
        Fz, FE, FI = self.Fz, self.FE, self.FI
        Fz[0], FE[0], FI[0] = F0[0], F0[1], F0[2]
        hg = h * tab.gamma
        z, K = self.z, self.K
        fz, fe, fi = self.Fz2, self.FE2, self.FI2            # (6, ·) views
        zs, Ks = z.shape, K.shape
        for i in range(1, 6):
            Zi = z + (h * AE[i, :i] @ fz[:i]).reshape(zs)
            R = K + (h * AE[i, :i] @ fe[:i] + h * AI[i, :i] @ fi[:i]).reshape(Ks)
            Fz[i], FE[i], FI[i], _ = self._stage(t + c[i] * h * (1 - _EPS_T), Zi, R, hg)
        fk = fe + fi
        z1 = z + (h * tab.b @ fz).reshape(zs)
        K1 = K + (h * tab.b @ fk).reshape(Ks)
        db = tab.b - tab.b_hat
        ez = (h * db @ fz).reshape(zs)
        eK = (h * db @ fk).reshape(Ks)
        if self.nu_M is not None:
            eK = self._filter(eK, z1, K1, hg)
        return z1, K1, ez, eK

    def _filter(self, eK, z1, K1, hg):
        """Filtered gain error ``(I - hγ J_K)^-2 eK`` (stiff components damped, as in
        Hairer & Wanner's RADAU5 estimate, applied twice: the raw estimate of the relaxing
        gain component is pessimistic by ~``hγ nu σ |μ|``); ``J_K X = nu M X φ (Γφ)^T``."""
        ph = self.s.phi(z1, None)
        g = self.s.Gam @ ph
        a = hg * (ph.mT @ g)
        for _ in range(self.n_filter):
            eK = eK + hg * (self.nu_M @ self._solve(a, eK @ ph)) @ g.mT
        return eK

    def error_norm(self, z1, K1, ez, eK):
        """Weighted RMS error per member; ``inf`` where non-finite."""
        sz = self.atol + self.rtol * np.maximum(np.abs(self.z), np.abs(z1))
        sK = self.atol + self.rtol * np.maximum(np.abs(self.K), np.abs(K1))
        q = ((ez / sz) ** 2).sum(axis=(1, 2)) + ((eK / sK) ** 2 * self.wK).sum(axis=(0, 2, 3))
        q = np.sqrt(q / self.n_comp)
        q[~np.isfinite(q)] = np.inf
        return q

    # -- the loop -------------------------------------------------------------------------
    def _clamp(self, t, h, stop_i):
        """Step ``h`` limited by ``h_max`` and ending on the next stop (breakpoint, kτ or
        the end) if it reaches it; returns ``h, t_stop, at_stop, stop_i``."""
        while self.stops[stop_i] <= t:
            stop_i += 1
        t_stop = self.stops[stop_i]
        h = min(h, self.h_max)
        at_stop = t + h >= t_stop * (1 - 1e-14) or t + 1.0001 * h >= t_stop
        return (t_stop - t if at_stop else h), t_stop, at_stop, stop_i

    def solve(self) -> AdaptiveSolution:
        s, t_out = self.s, self.t_out
        S, b = self.K.shape[0], self.b
        n_out = t_out.size
        rec_z = np.full((b, n_out, self.z.shape[1]), np.nan)
        rec_K = np.full((S, b, n_out) + self.K.shape[2:], np.nan)
        rec_z[:, 0] = self.z[:, :, 0]
        rec_K[:, :, 0] = self.K
        last = np.zeros(b, dtype=int)
        j = 1
        t, h = 0.0, min(self.h, self.h_max)
        F0 = self.stage0(t, self.z, self.K)
        n_acc = n_rej = 0
        n_stage = 1
        h_lo, h_hi = np.inf, 0.0
        facmax = 5.0
        stop_i = 0
        with np.errstate(all="ignore"):
            while t < self.t_end and n_acc + n_rej < self.max_steps:
                h, t_stop, at_stop, stop_i = self._clamp(t, h, stop_i)
                z1, K1, ez, eK = self.step(t, h, F0)
                n_stage += 5
                err_b = self.error_norm(z1, K1, ez, eK)
                err = float(err_b[self.alive].max())
                if not err <= 1.0 and h > 1e-13 * max(self.t_end, 1.0):
                    n_rej += 1
                    fac = 0.2 if not np.isfinite(err) else max(0.2, 0.9 * err ** -0.25)
                    h *= fac
                    facmax = 1.0
                    continue
                # accept
                t_new = t_stop if at_stop else t + h
                nrm = (z1.mT @ z1).ravel()
                bad = self.alive & ~(nrm <= self.thr2)
                if bad.any():
                    self.div_t[bad] = t_new
                    self.div_norm[bad] = np.sqrt(nrm[bad])
                    self.alive &= ~bad
                    z1[~self.alive] = 0.0
                    K1[:, ~self.alive] = 0.0
                F1 = self.stage0(t_new, z1, K1)
                n_stage += 1
                F1_left = F1
                if at_stop and stop_i < len(self.stops) - 1:
                    F1_left = self._explicit(z1, K1, self._u_del(t_new - _EPS_T * h),
                                             self._r(t_new - _EPS_T * h))
                    n_stage += 1
                dK0 = F0[1] + F0[2]
                dK1 = F1_left[1] + F1_left[2]
                if self.hist is not None:
                    self._add_segment(t, h, F0, z1, K1, F1_left, dK0, dK1)
                k_hi = int(np.searchsorted(t_out, t_new * (1 + 1e-13), side="right"))
                if k_hi > j:
                    th = (t_out[j:k_hi] - t) / h
                    rec_z[:, j:k_hi] = _hermite(self.z, F0[0], z1, F1_left[0], h, th)[..., 0]
                    rec_K[:, :, j:k_hi] = _hermite_K(self.K, dK0, K1, dK1, h, th)
                    last[self.alive] = k_hi - 1
                    j = k_hi
                self.z, self.K, F0, t = z1, K1, F1, t_new
                n_acc += 1
                h_lo, h_hi = min(h_lo, h), max(h_hi, h)
                if not self.alive.any():
                    break
                fac = 5.0 if err == 0 else min(facmax, max(0.2, 0.9 * err ** -0.25))
                h *= fac
                facmax = 5.0
        n_keep = j
        u_del = None
        if self.hist is not None:
            u_del = self.hist.many(t_out[:n_keep] - self.delay)[..., 0].transpose(1, 0, 2)
        for i in np.flatnonzero(~self.alive):
            rec_z[i, last[i] + 1:] = np.nan
            rec_K[:, i, last[i] + 1:] = np.nan
        return AdaptiveSolution(t=t_out[:n_keep], z=rec_z[:, :n_keep], K=rec_K[:, :, :n_keep],
                                u_del=u_del, alive=self.alive, diverged_time=self.div_t,
                                diverged_norm=self.div_norm, last_sample=last, n_steps=n_acc,
                                n_rejected=n_rej, n_stages=n_stage,
                                h_min=float(h_lo), h_max=float(h_hi))

    def _add_segment(self, t, h, F0, z1, K1, F1, dK0, dK1):
        """Store ``u`` on ``[t, t + h]`` as a cubic through θ = 0, 1/3, 2/3, 1."""
        vals = [F0[3]]
        for th in (1 / 3, 2 / 3):
            zt = _hermite(self.z, F0[0], z1, F1[0], h, np.array([th]))[:, 0]
            Kt = _hermite_K(self.K, dK0, K1, dK1, h, np.array([th]))[:, :, 0]
            tt = t + th * h
            vals.append(self.s.inputs(zt, Kt, self._u_del(tt), self._r(tt))[0])
        vals.append(F1[3])
        self.hist.add(t, h, np.stack(vals))


class _RodasRun(_Run):
    """RODAS4 steps on the flattened unknowns ``y = [z; K_0; K_1]`` (b, ny), each member's
    gains stored row by row; the set-up, stops, history and output rules of :class:`_Run`."""

    def __init__(self, scheme, jacobian, *args):
        super().__init__(*args)
        s = self.s
        self.tab_r = RODAS5P if scheme == "rodas5p" else RODAS4
        self.N = self.z.shape[1]
        self.Kshape = self.K.shape                          # (S, b, m_K, d)
        S, b, mK, d = self.Kshape
        self.ny = self.N + S * mK * d
        self.diag = np.arange(self.ny)
        tab = self.tab_r
        n_s = len(tab.m)
        self.ks = np.empty((n_s + 1, b, self.ny))
        self.A1 = [np.concatenate([[1.0], tab.A[i, :i]]) for i in range(n_s)]  # y0 + Σ A k
        self.C1 = [tab.C[i, :i].copy() for i in range(n_s)]
        self.m1 = np.concatenate([[1.0], tab.m])
        self.timed = self.hist is not None or self.command is not None
        w = np.ones(self.ny)
        w[self.N:] = np.broadcast_to(s.weight, (S, mK, d)).reshape(-1) if S else 1.0
        self.w = w
        Bu = s.Bp + s.Bo
        self.Bu = Bu
        self.Abar = s.A0 + Bu @ s.K0                              # plain loops: u = K0 z + ...
        self.BuE = Bu if s.E is None else Bu @ s.E
        self.Phi_b = np.ascontiguousarray(s.Phi.transpose(1, 0, 2, 3))     # (b, S, d, N)
        self.Gam_b = np.ascontiguousarray(s.Gam.transpose(1, 0, 2, 3))
        self.nuM_b = np.ascontiguousarray(self.nu_M.transpose(1, 0, 2, 3)) if S else None
        self.GPhi_b = self.Gam_b @ self.Phi_b
        self.Phi_st = self.Phi_b.reshape(b, S * d, self.N)            # stacked φ = Phi_st z
        self.Mz = np.concatenate([np.broadcast_to(self.Abar, (b,) + self.Abar.shape[1:]),
                                  np.broadcast_to(s.C_e, (b,) + s.C_e.shape), self.Phi_st],
                                 axis=1)
        self.o_phi = self.N + s.C_e.shape[0]
        self.BuE_S = np.concatenate([np.broadcast_to(self.BuE, (b,) + self.BuE.shape[1:])] * S,
                                    axis=2) if S else None
        gd = np.diagonal(self.Gam_b, axis1=2, axis2=3)                 # (b, S, d)
        self.gam_diag = gd[..., None] if np.array_equal(
            self.Gam_b, gd[..., None] * np.eye(d)) else None           # diagonal Γ: g = γ ⊙ φ
        # "plain" loop (no delay, command or limits): fast right-hand side and Jacobian
        self.plain = bool(S) and not self.timed and s.lim is None and not s.has_D
        sz = mK * d
        blk = np.arange(sz)
        rows = [self.N + k * sz + np.repeat(blk, sz) for k in range(S)]
        cols = [self.N + k * sz + np.tile(blk, sz) for k in range(S)]
        self.kk_idx = (np.concatenate(rows), np.concatenate(cols)) if S else None
        self.structured = jacobian == "structured" or (
            jacobian == "auto" and self.ny > STRUCTURED_MIN_UNKNOWNS)
        self._jac = self._jacobian_parts if self.structured else self._jacobian

    # -- flat <-> structured ----------------------------------------------------------------
    def _flat(self, z, K):
        b = z.shape[0]
        return np.concatenate([z[:, :, 0], K.transpose(1, 0, 2, 3).reshape(b, -1)], axis=1)

    def _unflat(self, y):
        """Views ``z`` (b, N, 1) and ``K`` (S, b, m_K, d) of ``y`` (b, ny)."""
        S, b, mK, d = self.Kshape
        return y[:, :self.N, None], y[:, self.N:].reshape(b, S, mK, d).transpose(1, 0, 2, 3)

    # -- right-hand side and Jacobian --------------------------------------------------------
    def _f(self, y, t):
        """Right-hand side on flattened unknowns ``y`` (b, ny) at time ``t``."""
        S, b, mK, d = self.Kshape
        N, s = self.N, self.s
        out = np.empty_like(y)
        z = y[:, :N, None]
        Kb = y[:, N:].reshape(b, S, mK, d)                       # a view: (b, S, m_K, d)
        zz = self.Mz @ z                                         # [Abar z; C_e z; φ]
        phi = zz[:, self.o_phi:].reshape(b, S, d, 1)
        Kphi = Kb @ phi                                          # (b, S, m_K, 1)
        if self.plain:
            np.add(zz[:, :N], self.BuE_S @ Kphi.reshape(b, S * mK, 1), out=out[:, :N, None])
        else:
            if self.hist is not None:                            # the states see u(t - τ)
                u = self.hist(t - self.delay)
            else:
                u = self._u_now(z, Kphi, t)
            uo, ua = s.route(u)
            dz = s.A0 @ z
            if ua is uo:
                dz += self.Bu @ ua
            else:
                dz += s.Bp @ ua
                dz += s.Bo @ uo
            if s.Ez is not None and self.command is not None:
                dz += (s.Ez @ self._r(t))[:, None]
            out[:, :N] = dz[..., 0]
        r = self.nuM_b @ Kphi
        r += zz[:, None, N:self.o_phi]
        g = self.gam_diag * phi if self.gam_diag is not None else self.Gam_b @ phi
        np.matmul(r, g.mT, out=out[:, N:].reshape(b, S, mK, d))
        return out

    def _u_now(self, z, Kphi, t):
        """Commanded ``u = K0 z + E Σ K_s φ_s + K_ff r`` (b, m, 1) (no D terms)."""
        S = self.Kshape[0]
        v = Kphi[:, 0] + Kphi[:, 1] if S == 2 else Kphi.sum(axis=1)
        u = self.s.K0 @ z
        u += v if self.s.E is None else self.s.E @ v
        if self.s.Kff is not None and self.command is not None:
            u += (self.s.Kff @ self._r(t))[:, None]
        return u

    def _inputs_u(self, y, t):
        """Commanded input ``u`` (b, m, 1) at ``(t, y)``."""
        S, b, mK, d = self.Kshape
        z = y[:, :self.N, None]
        phi = (self.Phi_st @ z).reshape(b, S, d, 1)
        return self._u_now(z, y[:, self.N:].reshape(b, S, mK, d) @ phi, t)

    def _jacobian(self, t, y):
        """Exact Jacobian of the right-hand side at ``(t, y)``, shape (b, ny, ny).

        ``u = K0 z + E Σ K_s φ_s`` (+ command terms) with ``u_a = lim(u)``: ``∂lim/∂u`` by
        one-sided differences of the piecewise-linear limits (exact between switches); with
        a delay the states see ``u(t - τ)``, a known function of time, so ``ż`` depends on
        ``z`` through ``A_0`` only.  The gains: ``K_s' = r_s g_s^T``, ``r_s = C_e z +
        nu_s M K_s φ_s``, ``g_s = Γ_s φ_s``.  Assembled from :meth:`_jacobian_parts`.
        """
        S, b, mK, d = self.Kshape
        N = self.N
        P = self._jacobian_parts(t, y)
        J = np.empty((b, self.ny, self.ny))
        J[:, :N, :N] = P.Jzz
        if not S:
            return J
        if P.Beff is not None:
            J[:, :N, N:] = (P.Beff[:, :, None, :, None] * P.phi[:, None, :, None, :, 0]
                            ).reshape(b, N, -1)
        else:
            J[:, :N, N:] = 0.0
        JKz = P.drdz[:, :, :, None, :] * P.g[:, :, None, :, :]
        JKz += P.rr[:, :, :, :, None] * self.GPhi_b[:, :, None]
        J[:, N:, :N] = JKz.reshape(b, -1, N)
        J[:, N:, N:] = 0.0
        blocks = (self.nuM_b[:, :, :, None, :, None] * P.g[:, :, None, :, :, None]
                  * P.phi[:, :, None, None, None, :, 0])           # (b, S, m_K, d, m_K, d)
        J[:, self.kk_idx[0], self.kk_idx[1]] = blocks.reshape(b, -1)
        return J

    def _jacobian_parts(self, t, y):
        """The blocks of the Jacobian without forming it (:class:`_JacobianParts`):
        ``∂ż/∂z = Jzz``, ``∂ż/∂K_s X = Beff X φ_s``, ``∂K̇_s/∂z ζ = (drdz_s ζ) g_s^T + rr_s
        (Γ_s Φ_s ζ)^T``, ``∂K̇_s/∂K_s X = nu_s M X φ_s g_s^T``."""
        S, b, mK, d = self.Kshape
        N, s = self.N, self.s
        z, K = self._unflat(y)
        Kb = y[:, N:].reshape(b, S, mK, d)
        if self.hist is None:
            if s.lim is None:
                Beff = self.BuE
                Abar = self.Abar
            else:
                u = s.inputs(z, K, None, self._r(t))[0]
                Lam = self._lim_jac(u)
                Bl = s.Bp @ Lam + (s.Bo @ Lam if s.obs_applied else s.Bo)
                Abar = s.A0 + Bl @ s.K0
                Beff = Bl if s.E is None else Bl @ s.E
        else:
            Beff, Abar = None, s.A0
        if not S:
            return _JacobianParts(np.broadcast_to(Abar, (b, N, N)), None, None, None, None,
                                  None)
        phi = (self.Phi_st @ z).reshape(b, S, d, 1)
        g = self.gam_diag * phi if self.gam_diag is not None else self.Gam_b @ phi
        KPhi = Kb @ self.Phi_b                                    # (b, S, m_K, N)
        if Beff is not None:
            Jzz = Abar + Beff @ (KPhi[:, 0] + KPhi[:, 1] if S == 2 else KPhi.sum(axis=1))
            Beff = np.broadcast_to(Beff, (b,) + Beff.shape[-2:])
        else:
            Jzz = np.broadcast_to(Abar, (b, N, N))
        rr = self.nuM_b @ (Kb @ phi)
        rr += (s.C_e @ z)[:, None]                                 # (b, S, m_K, 1)
        drdz = self.nuM_b @ KPhi
        drdz += s.C_e                                              # (b, S, m_K, N)
        return _JacobianParts(Jzz, Beff, drdz, rr, g, phi)

    def _lim_jac(self, u):
        """``∂lim/∂u`` (b, m, m) at ``u`` (b, m, 1), by one-sided differences."""
        u = u[..., 0]
        m = u.shape[-1]
        du = 1e-7 * np.maximum(1.0, np.abs(u))                   # (b, m)
        up = u[:, None, :] + du[:, :, None] * np.eye(m)          # row i: u + du_i e_i
        L = (self.s.lim(up) - self.s.lim(u)[:, None, :]) / du[:, :, None]
        return L.transpose(0, 2, 1)

    # -- one step ---------------------------------------------------------------------------
    def rodas_step(self, t, h, y0, f0, J):
        """One Rosenbrock step: ``y1`` and the error estimate, both (b, ny)."""
        tab = self.tab_r
        solve = self._factor(J, h, t, y0)
        b, ny = y0.shape
        ft = None
        if self.timed:
            dt = 1e-6 * h
            ft = self._f(y0, t + dt)
            ft -= f0
            ft /= dt
        kx = self.ks                                      # row 0: y0, rows 1..s: k_i
        kx[0] = y0
        kx2 = kx.reshape(kx.shape[0], b * ny)
        A1, C1 = self.A1, self.C1
        f_prev = f0
        for i in range(kx.shape[0] - 1):
            if i == 0:
                if ft is None:
                    solve(f0, kx[1])
                    continue
                rhs = f0.copy()
            else:
                if tab.new_f[i]:
                    Yi = (A1[i] @ kx2[:i + 1]).reshape(b, ny)
                    f_prev = self._f(Yi, t + tab.alpha[i] * h * (1 - _EPS_T))
                rhs = ((C1[i] / h) @ kx2[1:i + 1]).reshape(b, ny)
                rhs += f_prev
            if ft is not None and tab.gamma_i[i]:
                rhs += (h * tab.gamma_i[i]) * ft
            solve(rhs, kx[i + 1])
        q = (tab.H @ kx2[1:]).reshape(-1, b, ny) if tab.H is not None else None
        return (self.m1 @ kx2).reshape(b, ny), (tab.e @ kx2[1:]).reshape(b, ny), q

    def _factor(self, J, h, t, y0):
        """``solve(v, out)``: ``out = W^-1 v`` for ``W = I/(hγ) - J`` (v, out: (b, ny)).

        Dense ``J`` (an array): ``W^-1`` per member.  Structured ``J``
        (:class:`_JacobianParts`): block elimination of the gains, whose block is ``c X -
        nu M X φ g^T`` (``c = 1/(hγ)``, inverse in closed form through ``(c I - a nu M)^-1``,
        ``a = g^T φ``), leaving the ``N × N`` Schur complement ``c I - J_zz - Σ_s B_eff
        (c I - a_s nu_s M)^-1 (a_s drdz_s + rr_s φ_s^T Γ_s Φ_s)``: ``O(N^3 + N m_K d)`` per
        step instead of ``O(ny^3)``.
        """
        c = 1.0 / (h * self.tab_r.gamma)
        if not isinstance(J, _JacobianParts):
            W = -J
            W[:, self.diag, self.diag] += c
            Winv = self._inverse(W, t, y0)

            def solve(v, out):
                np.matmul(Winv, v[..., None], out=out[..., None])
            return solve
        S, b, mK, d = self.Kshape
        N = self.N
        P = J
        Sch = c * np.eye(N) - P.Jzz                                      # (b, N, N), new
        if not S:
            sch = self._schur_solver(Sch, t, y0)

            def solve(v, out):
                out[:] = sch(v[..., None])[..., 0]
            return solve
        a = P.g.mT @ P.phi                                               # (b, S, 1, 1)
        Minv = self._inverse(c * np.eye(mK) - a * self.nuM_b, t, y0)  # (b, S, mK, mK)
        BM = None
        if P.Beff is not None:
            BM = P.Beff[:, None] @ Minv                                    # (b, S, N, mK)
            T = a * P.drdz
            T += P.rr * (P.phi.mT @ self.GPhi_b)                           # (b, S, mK, N)
            Sch -= (BM @ T).sum(axis=1)
        sch = self._schur_solver(Sch, t, y0)
        gT = P.g.mT
        GPhi, drdz, rr, phi, nuM = self.GPhi_b, P.drdz, P.rr, P.phi, self.nuM_b
        ic = 1.0 / c

        def solve(v, out):
            R = v[:, N:].reshape(b, S, mK, d)
            rz = v[:, :N, None]
            if BM is not None:
                rz = rz + (BM @ (R @ phi)).sum(axis=1)
            zeta = sch(rz)                                                 # (b, N, 1)
            out[:, :N] = zeta[..., 0]
            zq = zeta[:, None]
            Q = R + (drdz @ zq) @ gT
            Q += rr @ (GPhi @ zq).mT
            X = out[:, N:].reshape(b, S, mK, d)
            np.matmul(nuM @ (Minv @ (Q @ phi)), gT, out=X)
            X += Q
            X *= ic
        return solve

    def _schur_solver(self, Sch, t, y0):
        """``v ↦ Sch^-1 v`` for (b, N, 1) vectors: an LU factorisation for one member (a
        third of the cost of the inverse), the batched inverse otherwise."""
        if Sch.shape[0] > 1:
            inv = self._inverse(Sch, t, y0)
            return lambda v: inv @ v
        ok = bool(np.all(np.isfinite(Sch)))
        if ok:
            lu = lu_factor(Sch[0], check_finite=False)
            ok = bool(np.all(np.diagonal(lu[0]) != 0))
        if not ok:                                  # singular or not finite: diverged
            self._inverse(np.full_like(Sch, np.nan), t, y0)
            return lambda v: np.zeros_like(v)
        return lambda v: lu_solve(lu, v[0], check_finite=False)[None]

    def _inverse(self, W, t, y0):
        """``W^-1`` per member (axis 0; trailing axes (…, n, n)); a member whose ``W`` is not
        finite or singular (its states and gains have blown up) is stopped as diverged at
        ``t``."""
        try:
            return np.linalg.inv(W)
        except np.linalg.LinAlgError:
            pass
        out = np.empty_like(W)
        for i in range(W.shape[0]):
            try:
                out[i] = np.linalg.inv(W[i])
                if np.all(np.isfinite(out[i])):
                    continue
            except np.linalg.LinAlgError:
                pass
            out[i] = np.eye(W.shape[-1])
            if self.alive[i]:
                self.alive[i] = False
                self.div_t[i] = t
                self.div_norm[i] = float(np.linalg.norm(y0[i, :self.N]))
            y0[i] = 0.0
        return out

    def _err(self, y0, y1, e):
        sc = np.maximum(np.abs(y0), np.abs(y1))
        sc *= self.rtol
        sc += self.atol
        q = e / sc
        q *= q
        q = np.sqrt((q @ self.w) / self.n_comp)
        q[~np.isfinite(q)] = np.inf
        return q

    # -- the loop ---------------------------------------------------------------------------
    def solve(self) -> AdaptiveSolution:
        t_out = self.t_out
        S, b, mK, d = self.Kshape
        N, ny = self.N, self.ny
        n_out = t_out.size
        rec = np.full((b, n_out, ny), np.nan)
        y = self._flat(self.z, self.K)
        rec[:, 0] = y
        last = np.zeros(b, dtype=int)
        j = 1
        t, h = 0.0, min(self.h, self.h_max)
        f0 = self._f(y, t)
        J = self._jac(t, y)
        u0 = self._inputs_u(y, t) if self.hist is not None else None
        n_acc = n_rej = 0
        n_stage = 1
        h_lo, h_hi = np.inf, 0.0
        facmax = 5.0
        stop_i = 0
        ex = -1.0 / (self.tab_r.embedded_order + 1)
        with np.errstate(all="ignore"):
            while t < self.t_end and n_acc + n_rej < self.max_steps:
                h, t_stop, at_stop, stop_i = self._clamp(t, h, stop_i)
                y1, e, q = self.rodas_step(t, h, y, f0, J)
                n_stage += sum(self.tab_r.new_f[1:]) + self.timed
                if not self.alive.any():
                    break
                err_b = self._err(y, y1, e)
                err = float(err_b[self.alive].max())
                if not err <= 1.0 and h > 1e-13 * max(self.t_end, 1.0):
                    n_rej += 1
                    h *= 0.2 if not np.isfinite(err) else max(0.2, 0.9 * err ** ex)
                    facmax = 1.0
                    continue
                t_new = t_stop if at_stop else t + h
                z1 = y1[:, :N]
                nrm = (z1 * z1).sum(axis=1)
                bad = self.alive & ~(nrm <= self.thr2)
                if bad.any():
                    self.div_t[bad] = t_new
                    self.div_norm[bad] = np.sqrt(nrm[bad])
                    self.alive &= ~bad
                    y1[~self.alive] = 0.0
                f1 = self._f(y1, t_new)
                n_stage += 1
                f1_left = f1
                if self.timed and at_stop and stop_i < len(self.stops) - 1:
                    f1_left = self._f(y1, t_new - _EPS_T * h)
                    n_stage += 1
                dense = (lambda th: rosenbrock_dense_output(y, y1, q, th)) if q is not None else \
                    (lambda th: _hermite_flat(y, f0, y1, f1_left, h, th))
                if self.hist is not None:
                    u0 = self._add_history(t, h, y1, dense, u0)
                k_hi = int(np.searchsorted(t_out, t_new * (1 + 1e-13), side="right"))
                if k_hi > j:
                    th = (t_out[j:k_hi] - t) / h
                    rec[:, j:k_hi] = dense(th)
                    last[self.alive] = k_hi - 1
                    j = k_hi
                y, f0, t = y1, f1, t_new
                n_acc += 1
                h_lo, h_hi = min(h_lo, h), max(h_hi, h)
                if not self.alive.any():
                    break
                J = self._jac(t, y)
                h *= 5.0 if err == 0 else min(facmax, max(0.2, 0.9 * err ** ex))
                facmax = 5.0
        n_keep = j
        u_del = None
        if self.hist is not None:
            u_del = self.hist.many(t_out[:n_keep] - self.delay)[..., 0].transpose(1, 0, 2)
        rec = rec[:, :n_keep]
        for i in np.flatnonzero(~self.alive):
            rec[i, last[i] + 1:] = np.nan
        rec_z = rec[:, :, :N]
        rec_K = rec[:, :, N:].reshape(b, n_keep, S, mK, d).transpose(2, 0, 1, 3, 4)
        return AdaptiveSolution(t=t_out[:n_keep], z=np.ascontiguousarray(rec_z),
                                K=np.ascontiguousarray(rec_K), u_del=u_del, alive=self.alive,
                                diverged_time=self.div_t, diverged_norm=self.div_norm,
                                last_sample=last, n_steps=n_acc, n_rejected=n_rej,
                                n_stages=n_stage, h_min=float(h_lo), h_max=float(h_hi))

    def _add_history(self, t, h, y1, dense, u0):
        """Store ``u`` on ``[t, t + h]`` as a cubic through θ = 0, 1/3, 2/3, 1 (interior
        values from the dense output ``dense(θ)``); returns ``u(t + h)``."""
        vals = [u0]
        Y = dense(np.array([1 / 3, 2 / 3]))
        for k, th in enumerate((1 / 3, 2 / 3)):
            vals.append(self._inputs_u(np.ascontiguousarray(Y[:, k]), t + th * h))
        u1 = self._inputs_u(y1, t + h * (1 - _EPS_T))
        vals.append(u1)
        self.hist.add(t, h, np.stack(vals))
        # the next step starts from the right limit (differs only at a command switch)
        return u1 if self.command is None else self._inputs_u(y1, t + h)


class _JacobianParts(NamedTuple):
    """Blocks of the loop's Jacobian (see :meth:`_RodasRun._jacobian_parts`); ``Beff`` is
    ``None`` when ``ż`` does not depend on the gains (a delay), the gain parts ``None``
    without gains."""

    Jzz: np.ndarray            # (b, N, N)
    Beff: Optional[np.ndarray]  # (b, N, m_K)
    drdz: Optional[np.ndarray]  # (b, S, m_K, N)
    rr: Optional[np.ndarray]    # (b, S, m_K, 1)
    g: Optional[np.ndarray]     # (b, S, d, 1)
    phi: Optional[np.ndarray]   # (b, S, d, 1)


def _hermite(y0, f0, y1, f1, h, th):
    """Cubic Hermite of (b, N, 1) arrays at θ (k,), shape (b, k, N, 1)."""
    th = th[:, None, None]
    h00 = (1 + 2 * th) * (1 - th) ** 2
    h10 = th * (1 - th) ** 2
    h01 = th * th * (3 - 2 * th)
    h11 = th * th * (th - 1)
    return (h00 * y0[:, None] + (h * h10) * f0[:, None] + h01 * y1[:, None]
            + (h * h11) * f1[:, None])


def _hermite_flat(y0, f0, y1, f1, h, th):
    """Cubic Hermite of (b, n) arrays at θ (k,), shape (b, k, n)."""
    th = th[:, None]
    t2 = th * th
    d = y1 - y0
    # y0 + θ h f0 + θ²(3 d - h(2 f0 + f1)) + θ³(h(f0 + f1) - 2 d)
    c2 = 3 * d - h * (2 * f0 + f1)
    c3 = h * (f0 + f1) - 2 * d
    return y0[:, None] + (th * h) * f0[:, None] + t2 * c2[:, None] + (t2 * th) * c3[:, None]


def _hermite_K(K0, f0, K1, f1, h, th):
    """Cubic Hermite of (S, b, m, d) gains at θ (k,), shape (S, b, k, m, d)."""
    th = th[:, None, None]
    h00 = (1 + 2 * th) * (1 - th) ** 2
    h10 = th * (1 - th) ** 2
    h01 = th * th * (3 - 2 * th)
    h11 = th * th * (th - 1)
    return (h00 * K0[:, :, None] + (h * h10) * f0[:, :, None] + h01 * K1[:, :, None]
            + (h * h11) * f1[:, :, None])
