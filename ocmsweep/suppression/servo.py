"""Aeroservoelastic flutter suppression with OCM (Sections IV.B-E and V, Eqs. 32-50).

The workflow on the built-in :func:`ocmsweep.models.ase.aircraft.gtm_like` model:

1. Servomechanism augmentation (Eq. 36) ``x_w = [x_int; x]`` with the integral of the
   tracking error ``x_int' = gamma - gamma_c`` (Eq. 34) and the tracking LQR of
   Eqs. (37)-(40): ``u^rb = K^rb x_w + K_r^rb gamma_c`` (paper sign, ``u = K x``).
2. Nominal flutter LQR (Eqs. 44-45) on ``A_w^f = A_w^rb + B_w^rb K^rb`` with the flap
   channels ``B_w^f = [0; B_c^f]`` and ``Q_f`` non-zero on the elastic states only.
3. Kalman observer on the controller's model with all three outputs (gamma and the two
   accelerometers, Eqs. 42-43) and LTR (Eq. 31).  ``alpha, q, theta`` and ``x_int`` are
   known (Eq. 41); the controllers use ``x̄ = [x_int; x_rb; x̂_e]``.
4. Reference model ``A_ref = A_w^f + B_w^f K_nom^f`` from a separate design at another trim
   (Section V.B), ``P`` from ``P A_ref + A_ref^T P + Q = 0``.
5. The closed loop of the true plant, integrator, observer, reference model, tracking,
   nominal flutter control and the asymptotic OCM term ``K_ad∞ = s K_unit`` (Eq. 50,
   ``s = 1/nu_x``), written as ``F(s) = F_0 - s U Vt`` plus the decoupled ``A_ref`` block,
   so that :func:`ocmsweep.core.stability.stable_s_intervals` gives the exact stable ``nu_x``.
6. A time-domain run of the finite learning-rate loop (Eqs. 47, 49) with the Eq. (33)
   flap limits applied to what reaches the plant.

The flap inputs are the paper's Eq. (33) channels ``u^f = [u_1, δ_2, δ_3, δ_4]`` [rad]:
flap 1 absolute, flaps 2-4 relative to their inboard neighbour (positions are running
sums, :func:`flap_channel_map`).  All angles are in radians,
accelerations in m/s^2, time in s.  The derivation is in ``docs/flutter_suppression.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DesignError
from ..models.linear_model import LinearModel
from ..core.lqg import kalman, lqr, ltr_process_noise
from ..models.ase.aircraft import GTMParams, gtm_like
from ..core.ocm import asymptotic_gain, lyapunov_P
from ..core.fixed_step import integrate_fixed
from ..core.inputs import InputLimits
from ..core.integrator import default_scheme, integrate_adaptive
from ..core.loop import LoopSystem
from ..core.stability import StableIntervals, stable_s_intervals

__all__ = [
    "N_RIGID",
    "FlutterWeights",
    "AsePlant",
    "ServoAugmentation",
    "TrackingLqr",
    "FlutterDesign",
    "ReferenceModel",
    "FlutterClosedLoop",
    "NuStableSet",
    "AdaptiveRun",
    "PAPER_GAMMA_X_INT",
    "PAPER_GAMMA_X_ELASTIC",
    "PAPER_NU_X",
    "flap_channel_map",
    "ase_plant",
    "servo_augmentation",
    "tracking_lqr",
    "elastic_weight",
    "design_flutter_suppression",
    "reference_model_at",
    "adaptation_mask",
    "paper_gamma_x",
    "closed_loop",
    "stable_nu_x",
    "elastic_poles",
    "flutter_loop_system",
    "simulate_adaptive",
    "doublet",
]

#: Rigid-body states ``alpha, q, theta`` lead the ``gtm_like`` state vector.
N_RIGID = 3

#: The paper's learning rates and modification parameter (Section V.B): ``Γ_x`` at ``x_int``
#: and at each elastic position state, ``nu_x``.
PAPER_GAMMA_X_INT = 0.00035
PAPER_GAMMA_X_ELASTIC = 0.0021
PAPER_NU_X = 35.0


@dataclass(frozen=True)
class FlutterWeights:
    """Design weights of the tracking, flutter and observer designs.

    Attributes
    ----------
    q_p : float
        Proportional tracking-error weight [1/rad^2] (Eq. 37).
    q_int : float
        Integral tracking-error weight [1/(rad^2 s^2)] (Eq. 37).
    r_rb : float
        Elevator weight [1/rad^2] (Eq. 37).
    q_eta : float
        Weight on ``Omega_k^2 eta_k^2`` (modal potential energy) in ``Q_f`` (Eq. 45).
    q_eta_dot : float
        Weight on ``eta_dot_k^2`` (modal kinetic energy) in ``Q_f``.
    r_f : float
        Weight on each Eq. (33) flap channel [1/rad^2].
    rho : float or None
        LTR parameter of Eq. (31) (paper: 0.5); ``None`` for none.
    q0 : float
        ``Q_0 = q0 I`` of the Kalman design.
    r_gamma, r_accel : float
        Measurement-noise weights of gamma [rad^2] and of each accelerometer [(m/s^2)^2].
    q_lyap : float
        ``Q = q_lyap I`` of the Lyapunov equation for ``P``.
    """

    q_p: float = 100.0
    q_int: float = 10.0
    r_rb: float = 100.0
    q_eta: float = 1e-6
    q_eta_dot: float = 1e-6
    r_f: float = 1.0
    rho: float | None = 0.5
    q0: float = 1.0
    r_gamma: float = 1.0
    r_accel: float = 1e4
    q_lyap: float = 1.0


@dataclass(frozen=True)
class AsePlant:
    """An ASE model split as in Eq. (32), flap inputs in Eq. (33) channels.

    Attributes
    ----------
    model : LinearModel
        ``x' = A x + B u``, ``y = C x + D u``; ``u = [elevator, u_1, δ_2, δ_3, δ_4]`` [rad],
        ``y = [gamma [rad], a_fwd, a_aft [m/s^2]]``.
    n_modes : int
    mach, altitude_ft, fuel_fraction : float
        Trim condition.
    delta_A, delta_B : float
        Multiplicative perturbations applied (``A = (1 + δA) A_0``, ``B = (1 + δB) B_0``).
    rigid_energy : tuple of float
        ``(m U^2, I_yy, m U^2)`` [kg m^2/s^2, kg m^2]: energy weights of ``alpha, q, theta``
        used to tell elastic from rigid eigenvectors (:func:`elastic_poles`).
    modal_deflection : tuple of float
        ``|W_k(y_s)|`` [m per unit modal coordinate]: vertical deflection on the elastic
        axis at the accelerometer station ``y_s`` (5 ft inboard of the tip) of each
        mass-normalised mode; converts ``eta_k`` to a physical deflection
        (:func:`paper_gamma_x`).  Empty if unknown.
    calibration : str or None
        ``gtm_like`` preset the model was built with.
    """

    model: LinearModel
    n_modes: int
    mach: float
    altitude_ft: float
    fuel_fraction: float
    delta_A: float = 0.0
    delta_B: float = 0.0
    rigid_energy: tuple = (1.0, 1.0, 1.0)
    modal_deflection: tuple = ()
    calibration: str | None = None

    @property
    def B_rb(self) -> np.ndarray:
        """Elevator column ``B^rb`` (n, 1)."""
        return self.model.B[:, :1]

    @property
    def B_f(self) -> np.ndarray:
        """Flap-channel columns ``B^f`` (n, 4)."""
        return self.model.B[:, 1:]

    @property
    def C_t(self) -> np.ndarray:
        """Tracking output row ``C^t`` (gamma) (1, n) (Eq. 35)."""
        return self.model.C[:1]

    @property
    def elastic_positions(self) -> np.ndarray:
        """Indices of ``eta_1..n`` in the state vector."""
        return np.arange(N_RIGID, N_RIGID + self.n_modes)

    @property
    def elastic_rates(self) -> np.ndarray:
        """Indices of ``eta_dot_1..n`` in the state vector."""
        return np.arange(N_RIGID + self.n_modes, N_RIGID + 2 * self.n_modes)


@dataclass(frozen=True)
class ServoAugmentation:
    """Servomechanism system of Eq. (36), ``x_w = [x_int; x]``.

    Attributes
    ----------
    A_w : ndarray, shape (n + 1, n + 1)
        ``[[0, C^t], [0, A]]``.
    B_w : ndarray, shape (n + 1, 1)
        ``[0; B^rb]``.
    B_r : ndarray, shape (n + 1, 1)
        ``[-1; 0]`` (command input).
    C_w : ndarray, shape (1, n + 1)
        ``[0, C^t]`` (gamma from ``x_w``).
    """

    A_w: np.ndarray
    B_w: np.ndarray
    B_r: np.ndarray
    C_w: np.ndarray


@dataclass(frozen=True)
class TrackingLqr:
    """Tracking LQR of Eqs. (37)-(40): ``u^rb = K x_w + K_r gamma_c``.

    Attributes
    ----------
    K : ndarray, shape (1, n + 1)
        ``K^rb = -R^-1 B_w^T P^rb`` [rad of elevator per unit state].
    K_r : ndarray, shape (1, 1)
        ``K_r^rb = -R^-1 B_w^T V`` [rad/rad].
    P : ndarray
        Stabilizing solution of Eq. (39).
    V : ndarray, shape (n + 1, 1)
        Eq. (40).
    poles : ndarray
        Eigenvalues of ``A_w + B_w K`` [1/s].
    """

    K: np.ndarray
    K_r: np.ndarray
    P: np.ndarray
    V: np.ndarray
    poles: np.ndarray


@dataclass(frozen=True)
class FlutterDesign:
    """Everything the controller computes on its model at one trim (Sections IV.B-D).

    Attributes
    ----------
    plant : AsePlant
        Controller's model (A_c, B_c, C_c, D_c).
    weights : FlutterWeights
    servo : ServoAugmentation
    tracking : TrackingLqr
    A_wf : ndarray, shape (n + 1, n + 1)
        ``A_w^rb + B_w^rb K^rb`` (Eq. 44).
    B_wf : ndarray, shape (n + 1, 4)
        ``[0; B_c^f]`` (Eq. 44).
    K_f : ndarray, shape (4, n + 1)
        Nominal flutter gain ``K_nom^f`` (Eq. 45).
    flutter_poles : ndarray
        Eigenvalues of ``A_wf + B_wf K_f`` [1/s].
    L : ndarray, shape (n, 3)
        Kalman gain (Eq. 42) with LTR (Eq. 31).
    """

    plant: AsePlant
    weights: FlutterWeights
    servo: ServoAugmentation
    tracking: TrackingLqr
    A_wf: np.ndarray
    B_wf: np.ndarray
    K_f: np.ndarray
    flutter_poles: np.ndarray
    L: np.ndarray

    @property
    def observer_gain_norm(self) -> float:
        """``||L||_2``."""
        return float(np.linalg.norm(self.L, 2))


@dataclass(frozen=True)
class ReferenceModel:
    """OCM reference model ``x_ref' = A_ref x_ref + B_ref gamma_c`` (Sections IV.E, V.B).

    Attributes
    ----------
    A_ref : ndarray, shape (n + 1, n + 1)
        ``A_w^f + B_w^f K_nom^f`` of the reference design (Hurwitz).
    B_ref : ndarray, shape (n + 1, 1)
        ``B_r + B_w^rb K_r^rb`` of the reference design: the reference model tracks
        ``gamma_c`` as the nominal closed loop would.
    P : ndarray, shape (n + 1, n + 1)
        ``P A_ref + A_ref^T P + Q = 0``, ``Q = q_lyap I``.
    design : FlutterDesign
        The design the reference model comes from.
    """

    A_ref: np.ndarray
    B_ref: np.ndarray
    P: np.ndarray
    design: FlutterDesign


@dataclass(frozen=True)
class FlutterClosedLoop:
    """Linear closed loop with the asymptotic OCM term (Eqs. 18, 49, 50).

    State ``z = [x (n_p), x_int, x̂ (n_c), x_ref (n_c + 1)]``; input ``gamma_c``::

        z' = A_cl(s) z + E gamma_c,   A_cl(s) = [[F(s), s U K_unit], [0, A_ref]],
        F(s) = F_0 - s U Vt,          s = 1 / nu_x.

    Attributes
    ----------
    F_0 : ndarray, shape (N, N), N = n_p + 1 + n_c
        Plant/integrator/observer block at ``s = 0`` (nominal LQG tracking + flutter).
    U : ndarray, shape (N, 4)
        How the flap channels enter ``[x; x_int; x̂]``.
    Vt : ndarray, shape (4, N)
        ``K_unit Φ`` with ``x̄ = Φ [x; x_int; x̂]``.
    K_unit : ndarray, shape (4, n_c + 1)
        ``K_ad∞`` per unit ``s`` (Eq. 50).
    A_ref, E : ndarray
        Reference-model block and command input of the full loop.
    Phi : ndarray, shape (n_c + 1, N)
        Selection ``x̄ = [x_int; x_rb; x̂_e] = Φ w``.
    G_u : ndarray, shape (5, N)
        Nominal input ``u = G_u w + g_r gamma_c`` (without the OCM term).
    g_r : ndarray, shape (5, 1)
    n_p, n_c : int
    K_fixed : ndarray, shape (4, n_c + 1), or None
        Fixed part of ``K_ad∞`` on ``e`` from ``K_y`` adaptation (``closed_loop(nu_y=…)``),
        already included in ``F_0``.
    """

    F_0: np.ndarray
    U: np.ndarray
    Vt: np.ndarray
    K_unit: np.ndarray
    A_ref: np.ndarray
    E: np.ndarray
    Phi: np.ndarray
    G_u: np.ndarray
    g_r: np.ndarray
    n_p: int
    n_c: int
    K_fixed: np.ndarray | None = None

    def reduced(self, s: float) -> np.ndarray:
        """``F(s) = F_0 - s U Vt``.

        The plant/integrator/observer block of ``A_cl∞`` (Eq. 18) with the asymptotic OCM
        gain ``s K_unit`` (Eq. 50) on ``x̄``.

        Parameters
        ----------
        s : float
            ``1 / nu_x`` [-], ``s >= 0`` (0: no adaptation).

        Returns
        -------
        numpy.ndarray, shape (N, N)
            ``F(s)`` [1/s].

        Examples
        --------
        A scalar toy loop, ``F(s) = -1 + 32 s``:

        >>> import numpy as np
        >>> from ocmsweep.suppression.servo import FlutterClosedLoop
        >>> z = np.zeros((1, 1))
        >>> loop = FlutterClosedLoop(F_0=np.array([[-1.0]]), U=np.array([[32.0]]),
        ...                          Vt=np.array([[-1.0]]), K_unit=np.array([[0.5]]),
        ...                          A_ref=np.array([[-2.0]]), E=np.zeros((2, 1)),
        ...                          Phi=np.eye(1), G_u=z, g_r=z, n_p=1, n_c=0)
        >>> loop.reduced(1 / 16).tolist()
        [[1.0]]
        """
        return self.F_0 - s * (self.U @ self.Vt)

    def matrix(self, nu_x: float) -> np.ndarray:
        """Full ``A_cl∞`` at ``nu_x`` (``inf``: no adaptation).

        ``[[F(s), s U K_unit (+ U K_fixed)], [0, A_ref]]`` with ``s = 1/nu_x`` (Eqs. 18, 50),
        over ``z = [x; x_int; x̂; x_ref]``.

        Parameters
        ----------
        nu_x : float
            OCM modification parameter ``nu_x`` [-], positive, or ``inf`` (``s = 0``).

        Returns
        -------
        numpy.ndarray, shape (N + n_c + 1, N + n_c + 1)
            ``A_cl∞`` [1/s].

        Examples
        --------
        The scalar toy loop of :meth:`reduced` at ``nu_x = 16`` (``s U K_unit =
        32 * 0.5 / 16 = 1``) and without adaptation:

        >>> import numpy as np
        >>> from ocmsweep.suppression.servo import FlutterClosedLoop
        >>> z = np.zeros((1, 1))
        >>> loop = FlutterClosedLoop(F_0=np.array([[-1.0]]), U=np.array([[32.0]]),
        ...                          Vt=np.array([[-1.0]]), K_unit=np.array([[0.5]]),
        ...                          A_ref=np.array([[-2.0]]), E=np.zeros((2, 1)),
        ...                          Phi=np.eye(1), G_u=z, g_r=z, n_p=1, n_c=0)
        >>> loop.matrix(16.0).tolist()
        [[1.0, 1.0], [0.0, -2.0]]
        >>> loop.matrix(np.inf).tolist()
        [[-1.0, 0.0], [0.0, -2.0]]
        """
        s = 0.0 if np.isinf(nu_x) else 1.0 / float(nu_x)
        N, r = self.F_0.shape[0], self.A_ref.shape[0]
        A = np.zeros((N + r, N + r))
        A[:N, :N] = self.reduced(s)
        A[:N, N:] = s * (self.U @ self.K_unit)
        if self.K_fixed is not None:
            A[:N, N:] += self.U @ self.K_fixed
        A[N:, N:] = self.A_ref
        return A


@dataclass(frozen=True)
class NuStableSet:
    """Exact stable set of ``nu_x`` for :class:`FlutterClosedLoop`.

    Attributes
    ----------
    s : StableIntervals
        Stable intervals of ``s = 1/nu_x`` (from :func:`ocmsweep.core.stability.stable_s_intervals`).
    nu_intervals : ndarray, shape (k, 2)
        Stable open intervals of ``nu_x`` (ascending; ``inf`` upper bound for ``s → 0``).
    nu_boundaries : ndarray
        ``nu_x`` where stability changes, ascending.
    """

    s: StableIntervals
    nu_intervals: np.ndarray
    nu_boundaries: np.ndarray

    def contains(self, nu_x: float) -> bool:
        """Whether ``nu_x`` lies in the stable set.

        The intervals are open: a boundary value itself is not contained.

        Parameters
        ----------
        nu_x : float
            OCM modification parameter [-].

        Returns
        -------
        bool

        Examples
        --------
        The toy loop ``F(s) = -1 + 32 s`` of :func:`stable_nu_x`, stable for ``nu_x > 32``
        (the paper sets ``nu_x = 35``, Section V.B):

        >>> import numpy as np
        >>> from ocmsweep.suppression.servo import FlutterClosedLoop, stable_nu_x
        >>> z = np.zeros((1, 1))
        >>> loop = FlutterClosedLoop(F_0=np.array([[-1.0]]), U=np.array([[32.0]]),
        ...                          Vt=np.array([[-1.0]]), K_unit=np.array([[0.5]]),
        ...                          A_ref=np.array([[-2.0]]), E=np.zeros((2, 1)),
        ...                          Phi=np.eye(1), G_u=z, g_r=z, n_p=1, n_c=0)
        >>> ns = stable_nu_x(loop)
        >>> ns.contains(35.0), ns.contains(20.0), ns.contains(32.0)
        (True, False, False)
        """
        return bool(any(lo < nu_x < hi for lo, hi in self.nu_intervals))


@dataclass(frozen=True)
class AdaptiveRun:
    """Time history of :func:`simulate_adaptive`.

    Attributes
    ----------
    t : ndarray, shape (k,)
        [s].
    gamma, gamma_c, gamma_ref : ndarray, shape (k,)
        Plant flight path angle, command and reference-model gamma [rad].
    accel : ndarray, shape (k, 2)
        Plant accelerometers [m/s^2].
    u_cmd, u_applied : ndarray, shape (k, 5)
        Commanded and applied (after the Eq. 33 limits) inputs [rad].
    K_x_norm : ndarray, shape (k,)
        Frobenius norm of the adaptive gain ``K_x``.
    K_x : ndarray, shape (4, n_c + 1)
        Final adaptive gain.
    state_norm : ndarray, shape (k,)
        ``||[x; x_int; x̂; x_ref]||_2``.
    z : ndarray, shape (k, N)
        The loop state ``[x; x_int; x̂; x_ref]`` of :func:`flutter_loop_system` at the samples.
    dt : float
        Fixed step (``method="fixed"``) or sample step [s].
    stats : dict
        Engine statistics (``method``; fixed: ``n_steps``, ``compiled``; adaptive:
        ``n_accepted``, ``n_rejected``).
    u_cmd_abs_max : ndarray, shape (5,)
        Largest ``|u_cmd|`` per input over every step of the fixed engine (over the
        samples with the adaptive one) [rad].
    """

    t: np.ndarray
    gamma: np.ndarray
    gamma_c: np.ndarray
    gamma_ref: np.ndarray
    accel: np.ndarray
    u_cmd: np.ndarray
    u_applied: np.ndarray
    K_x_norm: np.ndarray
    K_x: np.ndarray
    state_norm: np.ndarray
    z: np.ndarray
    dt: float
    stats: dict
    u_cmd_abs_max: np.ndarray


def flap_channel_map(n_flaps: int = 4) -> np.ndarray:
    """Positions from Eq. (33) channels: ``δ_pos = T [u_1, δ_2, ...]``, ``T`` lower-triangular ones.

    Flap 1 is commanded absolutely (``u_1``), flap ``k`` relative to flap ``k - 1``
    (``δ_k``), so flap ``k``'s deflection is the running sum ``u_1 + δ_2 + ... + δ_k``.
    :func:`ase_plant` right-multiplies the flap columns of ``B`` and ``D`` by ``T``.

    Parameters
    ----------
    n_flaps : int, optional
        Number of flaps (default 4, the paper's flaps 1-4).

    Returns
    -------
    numpy.ndarray, shape (n_flaps, n_flaps)
        ``T`` [rad of deflection per rad of channel].

    Examples
    --------
    >>> import numpy as np
    >>> from ocmsweep.suppression.servo import flap_channel_map
    >>> flap_channel_map(3)
    array([[1., 0., 0.],
           [1., 1., 0.],
           [1., 1., 1.]])
    >>> np.degrees(flap_channel_map(4) @ np.radians([1.0, 2.0, -2.0, 0.5])).round(6)
    array([1. , 3. , 1. , 1.5])
    """
    return np.tril(np.ones((n_flaps, n_flaps)))


def ase_plant(mach: float, altitude_ft: float = 25000.0, fuel_fraction: float = 0.8, *,
              delta_A: float = 0.0, delta_B: float = 0.0, n_modes: int = 10,
              calibration: str | None = None) -> AsePlant:
    """:func:`gtm_like` at a trim, perturbed, with the flaps in Eq. (33) channels.

    Parameters
    ----------
    mach, altitude_ft, fuel_fraction : float
        Trim condition (Mach, [ft], fraction of fuel capacity).
    delta_A, delta_B : float
        ``A = (1 + δA) A_0``, ``B = (1 + δB) B_0`` (Section V.A: 0.005, -0.005); C, D as built.
    n_modes : int
        Elastic modes (3 + 6 n_modes states).
    calibration : {"default", "paper"}, optional
        ``gtm_like`` preset (``"paper"``: fitted to the paper's flutter boundary,
        docs/ase_model.md §4).

    Examples
    --------
    >>> ase_plant(0.80, delta_A=0.005, delta_B=-0.005, calibration="paper").model.n_states
    63
    """
    ac = gtm_like(mach, altitude_ft, fuel_fraction, n_modes=n_modes, calibration=calibration)
    y_s = ac.modal.wing.beam.span - GTMParams().sensor_inboard
    w_s, _ = ac.modal.modes.at([y_s])
    m = ac.model
    nf = m.B.shape[1] - 1
    T = np.eye(nf + 1)
    T[1:, 1:] = flap_channel_map(nf)
    model = LinearModel((1.0 + delta_A) * m.A, (1.0 + delta_B) * m.B @ T, m.C.copy(), m.D @ T)
    return AsePlant(model=model, n_modes=ac.n_modes, mach=float(mach),
                    altitude_ft=float(altitude_ft), fuel_fraction=float(fuel_fraction),
                    delta_A=float(delta_A), delta_B=float(delta_B),
                    rigid_energy=(ac.trim.mass * ac.trim.speed ** 2, ac.trim.Iyy,
                                  ac.trim.mass * ac.trim.speed ** 2),
                    modal_deflection=tuple(float(v) for v in np.abs(w_s[0])),
                    calibration=calibration)


def servo_augmentation(A, B_rb, C_t) -> ServoAugmentation:
    """Eq. (36): ``x_w' = A_w x_w + B_w u^rb + B_r gamma_c``, ``x_w = [x_int; x]``.

    ``A_w = [[0, C^t], [0, A]]``, ``B_w = [0; B^rb]``, ``B_r = [-1; 0]``, ``C_w = [0, C^t]``,
    i.e. ``x_int' = gamma - gamma_c`` (Eqs. 34-35).

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix of the controller's model ``A_c`` [1/s].
    B_rb : array_like, shape (n, m_rb)
        Tracking-input columns ``B_c^rb`` (the elevator [rad]).
    C_t : array_like, shape (1, n)
        Tracking output row ``C_c^t`` (gamma [rad], Eq. 35); only the first row is used.

    Returns
    -------
    ServoAugmentation
        ``A_w``, ``B_w``, ``B_r``, ``C_w`` of size ``n + 1``.

    Examples
    --------
    An integrator plant ``x' = u``, ``gamma = x``:

    >>> from ocmsweep.suppression.servo import servo_augmentation
    >>> sv = servo_augmentation([[0.0]], [[1.0]], [[1.0]])
    >>> sv.A_w.tolist(), sv.B_w.tolist(), sv.B_r.tolist(), sv.C_w.tolist()
    ([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[-1.0], [0.0]], [[0.0, 1.0]])
    """
    A, B_rb, C_t = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (A, B_rb, C_t))
    n = A.shape[0]
    A_w = np.zeros((n + 1, n + 1))
    A_w[0, 1:] = C_t[0]
    A_w[1:, 1:] = A
    B_w = np.vstack([np.zeros((1, B_rb.shape[1])), B_rb])
    B_r = np.zeros((n + 1, 1))
    B_r[0, 0] = -1.0
    C_w = np.hstack([np.zeros((1, 1)), C_t[:1]])
    return ServoAugmentation(A_w=A_w, B_w=B_w, B_r=B_r, C_w=C_w)


def tracking_lqr(servo: ServoAugmentation, q_p: float, q_int: float, R: float) -> TrackingLqr:
    """Tracking LQR (Eqs. 37-40) in the paper's sign.

    ``Q̄ = C_w^T q_p C_w + diag(q_int, 0, ...)``, ``T = C_w^T q_p``; the costate
    ``λ = P x_w + V gamma_c`` of the Hamiltonian of Eq. (37) for constant ``gamma_c``
    gives Eq. (39) for ``P`` and ``(A_w^T - P B_w R^-1 B_w^T) V = T - P B_r`` (Eq. 40), so
    ``u = -R^-1 B_w^T (P x_w + V gamma_c)``.

    Parameters
    ----------
    servo : ServoAugmentation
        The servomechanism system of Eq. (36) (:func:`servo_augmentation`).
    q_p : float
        Proportional tracking-error weight ``q_p`` [1/rad^2] (Eq. 37).
    q_int : float
        Integral tracking-error weight ``q_int`` [1/(rad^2 s^2)] (Eq. 37).
    R : float
        Elevator weight ``R`` [1/rad^2] (Eq. 37), positive; a scalar (one tracking input).

    Returns
    -------
    TrackingLqr
        ``K^rb``, ``K_r^rb`` (Eq. 38), ``P^rb`` (Eq. 39), ``V`` (Eq. 40) and the poles of
        ``A_w + B_w K^rb`` [1/s].

    Raises
    ------
    DesignError
        No stabilizing Riccati solution (key ``design.tracking``).

    Examples
    --------
    Integrator plant ``x' = u``, ``gamma = x``: ``x_w = [x_int; x]`` is a double integrator
    with ``Q̄ = diag(q_int, q_p)``, whose LQR gain is
    ``K = -[sqrt(q_int/R), sqrt(q_p/R + 2 sqrt(q_int/R))] = -[1, sqrt(3)]`` for unit
    weights; Eq. (40) gives ``K_r = sqrt(3)``, so ``u = -x_int - sqrt(3) (gamma - gamma_c)``,
    and the integrator makes the DC gain from ``gamma_c`` to ``gamma`` exactly 1:

    >>> import numpy as np
    >>> from ocmsweep.suppression.servo import servo_augmentation, tracking_lqr
    >>> sv = servo_augmentation([[0.0]], [[1.0]], [[1.0]])
    >>> trk = tracking_lqr(sv, q_p=1.0, q_int=1.0, R=1.0)
    >>> print(trk.K.round(6), trk.K_r.round(6))
    [[-1.       -1.732051]] [[1.732051]]
    >>> A_cl = sv.A_w + sv.B_w @ trk.K
    >>> dc = -sv.C_w @ np.linalg.solve(A_cl, sv.B_r + sv.B_w @ trk.K_r)
    >>> round(float(dc[0, 0]), 12)
    1.0
    """
    A_w, B_w, B_r, C_w = servo.A_w, servo.B_w, servo.B_r, servo.C_w
    n = A_w.shape[0]
    Qbar = q_p * C_w.T @ C_w
    Qbar[0, 0] += q_int
    Rm = np.atleast_2d(float(R))
    try:
        res = lqr(A_w, B_w, Qbar, Rm)
    except DesignError as exc:
        raise exc.with_key("design.tracking") from None
    P = res.P
    T = q_p * C_w.T
    Acl_T = A_w.T - P @ B_w @ np.linalg.solve(Rm, B_w.T)          # = (A_w + B_w K)^T
    V = np.linalg.solve(Acl_T, T - P @ B_r)
    K_r = -np.linalg.solve(Rm, B_w.T @ V)
    assert V.shape == (n, 1)
    return TrackingLqr(K=res.K, K_r=K_r, P=P, V=V, poles=res.poles)


def elastic_weight(plant: AsePlant, q_eta: float, q_eta_dot: float) -> np.ndarray:
    """``Q_f`` on ``x_w`` (Eq. 45): ``q_eta Ω_k^2`` at ``eta_k``, ``q_eta_dot`` at ``eta_dot_k``.

    ``Ω_k`` [rad/s] are the in-vacuo modal frequencies read from ``A`` (mass-normalised
    modes: ``A[eta_dot_k, eta_k] = -Ω_k^2`` plus aerodynamic stiffness; the diagonal is used),
    so the weight is the modal energy ``½(Ω² η² + η̇²)``; zero on ``x_int``, rigid and lag states.

    Parameters
    ----------
    plant : AsePlant
        The controller's model (state layout ``[alpha, q, theta, eta, eta_dot, lags]``).
    q_eta : float
        Weight on ``Ω_k^2 eta_k^2`` (modal potential energy; :class:`FlutterWeights`).
    q_eta_dot : float
        Weight on ``eta_dot_k^2`` (modal kinetic energy).

    Returns
    -------
    numpy.ndarray, shape (n + 1, n + 1)
        Diagonal ``Q_f`` over ``x_w = [x_int; x]``.

    Examples
    --------
    A 5-state toy plant with one mode of ``Ω = 10`` rad/s (``A[eta_dot, eta] = -100``):

    >>> import numpy as np
    >>> from ocmsweep.suppression.servo import AsePlant, elastic_weight
    >>> from ocmsweep.models.linear_model import LinearModel
    >>> A = np.zeros((5, 5))
    >>> A[:2, :2] = [[-1.0, 1.0], [-4.0, -1.0]]; A[2, 1] = 1.0          # alpha, q, theta
    >>> A[3, 4] = 1.0; A[4, 3:] = [-100.0, -1.0]                        # eta, eta_dot
    >>> toy = AsePlant(model=LinearModel.from_matrices(A, np.ones((5, 5)), np.eye(3, 5)),
    ...                n_modes=1, mach=0.8, altitude_ft=25000.0, fuel_fraction=0.8)
    >>> elastic_weight(toy, q_eta=0.5, q_eta_dot=2.0).diagonal().tolist()  # x_int first
    [0.0, 0.0, 0.0, 0.0, 50.0, 2.0]
    """
    A = plant.model.A
    ip, ir = plant.elastic_positions, plant.elastic_rates
    omega2 = np.abs(A[ir, ip])
    n = A.shape[0] + 1
    Q = np.zeros((n, n))
    Q[1 + ip, 1 + ip] = q_eta * omega2
    Q[1 + ir, 1 + ir] = q_eta_dot
    return Q


def design_flutter_suppression(plant: AsePlant,
                               weights: FlutterWeights = FlutterWeights()) -> FlutterDesign:
    """Tracking LQR, nominal flutter LQR and Kalman/LTR observer on the controller's model.

    Parameters
    ----------
    plant : AsePlant
        The controller's model (paper: Mach 0.78, 25,000 ft, 80 % fuel).
    weights : FlutterWeights

    Raises
    ------
    DesignError
        A Riccati equation has no stabilizing solution (key ``design.tracking``,
        ``design.flutter`` or ``design.kalman``).
    """
    w = weights
    mdl = plant.model
    servo = servo_augmentation(mdl.A, plant.B_rb, plant.C_t)
    trk = tracking_lqr(servo, w.q_p, w.q_int, w.r_rb)
    A_wf = servo.A_w + servo.B_w @ trk.K
    B_wf = np.vstack([np.zeros((1, plant.B_f.shape[1])), plant.B_f])
    Q_f = elastic_weight(plant, w.q_eta, w.q_eta_dot)
    try:
        fl = lqr(A_wf, B_wf, Q_f, w.r_f * np.eye(B_wf.shape[1]))
    except DesignError as exc:
        raise exc.with_key("design.flutter") from None
    n, p = mdl.n_states, mdl.n_outputs
    R_est = np.diag([w.r_gamma] + [w.r_accel] * (p - 1))
    try:
        L = kalman(mdl.A, mdl.C, ltr_process_noise(w.q0 * np.eye(n), mdl.B, w.rho), R_est).L
    except DesignError as exc:
        raise exc.with_key("design.kalman") from None
    return FlutterDesign(plant=plant, weights=w, servo=servo, tracking=trk, A_wf=A_wf,
                         B_wf=B_wf, K_f=fl.K, flutter_poles=fl.poles, L=L)


def reference_model_at(design: FlutterDesign) -> ReferenceModel:
    """Reference model of Section V.B from a design at the reference trim (paper: Mach 0.70).

    ``A_ref = A_w^f + B_w^f K_nom^f`` (Section IV.E, after Eq. 48), ``B_ref = B_r +
    B_w^rb K_r^rb`` (so ``x_ref`` tracks ``gamma_c`` as the nominal closed loop would) and
    ``P`` from ``P A_ref + A_ref^T P + Q = 0`` with ``Q = q_lyap I`` of the design's weights.

    Parameters
    ----------
    design : FlutterDesign
        A :func:`design_flutter_suppression` result at the reference trim.

    Returns
    -------
    ReferenceModel

    Raises
    ------
    DesignError
        ``A_ref`` not Hurwitz (key ``design.reference``).

    Examples
    --------
    The paper's reference trim, 25,000 ft and Mach 0.70 (about 1.5 s, hence skipped):

    >>> ref = reference_model_at(design_flutter_suppression(
    ...     ase_plant(0.70, calibration="paper")))                     # doctest: +SKIP
    >>> ref.A_ref.shape, round(float(np.linalg.eigvals(ref.A_ref).real.max()), 4)  # doctest: +SKIP
    ((64, 64), -0.3188)
    """
    A_ref = design.A_wf + design.B_wf @ design.K_f
    ev = np.linalg.eigvals(A_ref)
    if not np.all(ev.real < 0):
        raise DesignError(f"A_ref is not Hurwitz (max Re {ev.real.max():.4g})",
                          key="design.reference")
    B_ref = design.servo.B_r + design.servo.B_w @ design.tracking.K_r
    n = A_ref.shape[0]
    P = lyapunov_P(A_ref, design.weights.q_lyap * np.eye(n))
    return ReferenceModel(A_ref=A_ref, B_ref=B_ref, P=P, design=design)


def adaptation_mask(plant: AsePlant, *, x_int: bool = True,
                    elastic_positions: bool = True) -> np.ndarray:
    """0/1 diagonal (length n + 1) of ``G_x`` (Eq. 50): where ``Γ_x`` is non-zero.

    The paper adapts at ``x_int`` and the elastic position states ``eta_1..n``.

    Parameters
    ----------
    plant : AsePlant
        The controller's model (``n`` states; its :attr:`AsePlant.elastic_positions`).
    x_int : bool, optional
        Adapt at the integrated tracking error ``x_int`` (entry 0; default True).
    elastic_positions : bool, optional
        Adapt at the elastic position states ``eta_k`` (entries ``1 + index``; default
        True).

    Returns
    -------
    numpy.ndarray, shape (n + 1,)
        1.0 where ``Γ_x`` is non-zero, over ``x̄ = [x_int; x]``.

    Examples
    --------
    ``gtm_like`` with 10 modes: ``x_int`` and ``eta_1..10`` (states 3-12) adapt, 11 entries
    (Section V.B):

    >>> import numpy as np
    >>> from ocmsweep.suppression.servo import adaptation_mask, ase_plant
    >>> g = adaptation_mask(ase_plant(0.78, calibration="paper"))
    >>> g.size, np.flatnonzero(g).tolist()
    (64, [0, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13])
    """
    g = np.zeros(plant.model.n_states + 1)
    if x_int:
        g[0] = 1.0
    if elastic_positions:
        g[1 + plant.elastic_positions] = 1.0
    return g


def paper_gamma_x(plant: AsePlant, *, x_int: float = PAPER_GAMMA_X_INT,
                  elastic: float = PAPER_GAMMA_X_ELASTIC, length_unit: float = 0.3048,
                  normalise: bool = True) -> np.ndarray:
    """Diagonal of ``Γ_x`` (length n + 1, over ``x̄``) from the paper's printed values.

    The paper's ``Γ_x`` (0.00035 at ``x_int``, 0.0021 at each elastic position, Section V.B)
    was tuned for its model's state units; ``gtm_like``'s ``eta_k`` are mass-normalised modal
    coordinates [sqrt(kg) m].  With ``normalise`` the elastic entries are expressed for the
    physical deflection ``q_k = eta_k |W_k(y_s)| / length_unit`` at the accelerometer station
    (in feet by default, the paper's length unit): a law ``K' q`` with learning rate
    ``Γ'`` on ``q = S eta`` is ``K = K' S`` on ``eta`` with ``K' = K S^-1``, and
    ``K' ∝ (…) q^T Γ'`` gives ``K ∝ (…) eta^T S Γ' S``, i.e.

        Γ_x[eta_k] = elastic * (|W_k(y_s)| / length_unit)^2.

    (``P``, ``A_ref`` stay those of the model's coordinates; only the learning rate is mapped.)
    ``x_int`` [rad s] needs no conversion.

    Parameters
    ----------
    plant : AsePlant
        The controller's model (its :attr:`AsePlant.modal_deflection`).
    x_int, elastic : float
        The paper's entries (defaults: Section V.B).
    length_unit : float
        [m] per unit of the paper's deflection (0.3048: ft).
    normalise : bool
        ``False``: the printed values on the modal coordinates as they are.

    Examples
    --------
    >>> p = ase_plant(0.78, calibration="paper")
    >>> g = paper_gamma_x(p)
    >>> float(g[0]), bool(0 < g[4] < 0.0021)
    (0.00035, True)
    """
    n = plant.model.n_states
    g = np.zeros(n + 1)
    g[0] = x_int
    if normalise:
        c = np.asarray(plant.modal_deflection, dtype=float)
        if c.shape != (plant.n_modes,):
            raise DesignError("the plant has no modal deflections (build it with ase_plant)",
                              key="simulate.gamma_x")
        g[1 + plant.elastic_positions] = elastic * (c / length_unit) ** 2
    else:
        g[1 + plant.elastic_positions] = elastic
    return g


def closed_loop(design: FlutterDesign, reference: ReferenceModel, plant: AsePlant, *,
                flutter_control: bool = True, G_x=None,
                nu_y: float | None = None) -> FlutterClosedLoop:
    """Linear closed loop of Section V with the asymptotic OCM gain (Eqs. 18, 41-50).

    With ``w = [x; x_int; x̂]``, ``x̄ = Φ w = [x_int; x_p,rb; x̂_e]`` and
    ``e = x_ref - x̄``::

        u     = [K^rb; K_f] x̄ + [K_r^rb; 0] gamma_c + E_f s K_unit (x_ref - x̄)
        x'    = A_p x + B_p u
        x_int' = C_p^t x - gamma_c                        (the plant's true gamma)
        x̂'    = (A_c - L C_c) x̂ + (B_c + L (D_p - D_c)) u + L C_p x
        x_ref' = A_ref x_ref + B_ref gamma_c

    ``K_unit = -(B_wf^T A_ref^-T P B_wf)^-1 B_wf^T P G_x`` (Eq. 50 per unit ``s = 1/nu_x``,
    ``B_wf`` the controller's), ``E_f`` puts the 4 flap channels into ``u``.

    Parameters
    ----------
    design : FlutterDesign
        Controller (its model is ``A_c, B_c, C_c, D_c``).
    reference : ReferenceModel
    plant : AsePlant
        True plant (same inputs/outputs; first three states rigid).
    flutter_control : bool
        ``False``: ``u^f = 0`` (nominal LQG tracking only, Fig. 12); the OCM term is then
        still described by ``U, Vt`` but ``F_0`` has no ``K_f``.
    G_x : array_like, optional
        Diagonal of the mask; default :func:`adaptation_mask` of the controller's model.
        ``np.ones(n_c + 1)``: the unmasked limit (every ``x̄`` entry adapting).
    nu_y : float, optional
        Also adapt ``K_y`` on the innovation ``y - ŷ`` (Eq. 48, with ``Γ_y`` in place of the
        printed ``Γ_x``).  Its infinite-learning-rate limit (Eq. 16) adds the unmasked
        ``-(1/nu_y) (B^T A_ref^-T P B)^-1 B^T P e`` to the flap channels, so
        ``K_ad∞ = s K_unit + K_y_unit / nu_y`` (Eq. 17 with the mask on the ``K_x`` part);
        that fixed part is folded into ``F_0`` and :attr:`FlutterClosedLoop.K_fixed`, and the
        stable set is then over ``nu_x`` at this ``nu_y``.

    Examples
    --------
    >>> loop = closed_loop(design, reference, plant, nu_y=100.0)   # doctest: +SKIP
    """
    ctl, p = design.plant.model, plant.model
    if p.n_inputs != ctl.n_inputs or p.n_outputs != ctl.n_outputs:
        raise DesignError("plant and controller model must have the same inputs and outputs",
                          key="plant")
    n_p, n_c, m = p.n_states, ctl.n_states, ctl.n_inputs
    N = n_p + 1 + n_c
    g = adaptation_mask(design.plant) if G_x is None else np.asarray(G_x, dtype=float)
    if g.shape != (n_c + 1,):
        raise DesignError(f"G_x must have {n_c + 1} diagonal entries", key="design.adapt_mask")
    Phi = np.zeros((n_c + 1, N))
    Phi[0, n_p] = 1.0                                              # x_int
    Phi[1:1 + N_RIGID, :N_RIGID] = np.eye(N_RIGID)                 # known rigid states
    Phi[1 + N_RIGID:, n_p + 1 + N_RIGID:] = np.eye(n_c - N_RIGID)  # estimated x̂_e
    K_nom = np.vstack([design.tracking.K,
                       design.K_f if flutter_control else np.zeros_like(design.K_f)])
    g_r = np.vstack([design.tracking.K_r, np.zeros((m - 1, 1))])
    B_t = ctl.B + design.L @ (p.D - ctl.D)
    Fw = np.zeros((N, N))
    Fw[:n_p, :n_p] = p.A
    Fw[n_p, :n_p] = p.C[0]
    Fw[n_p + 1:, :n_p] = design.L @ p.C
    Fw[n_p + 1:, n_p + 1:] = ctl.A - design.L @ ctl.C
    B_u = np.vstack([p.B, np.zeros((1, m)), B_t])
    G_u = K_nom @ Phi
    F_0 = Fw + B_u @ G_u
    K_unit = asymptotic_gain(design.B_wf, reference.A_ref, reference.P, np.diag(g))
    U = B_u[:, 1:]
    K_fixed = None
    if nu_y is not None:
        if not (np.isfinite(nu_y) and nu_y > 0):
            raise DesignError(f"nu_y must be a positive number, got {nu_y!r}", key="design.nu_y")
        K_fixed = asymptotic_gain(design.B_wf, reference.A_ref, reference.P,
                                  np.eye(n_c + 1)) / float(nu_y)
        F_0 = F_0 - U @ K_fixed @ Phi
    Vt = K_unit @ Phi
    E = np.zeros((N + n_c + 1, 1))
    E[:N] = B_u @ g_r
    E[n_p, 0] -= 1.0
    E[N:] = reference.B_ref
    return FlutterClosedLoop(F_0=F_0, U=U, Vt=Vt, K_unit=K_unit, A_ref=reference.A_ref, E=E,
                             Phi=Phi, G_u=G_u, g_r=g_r, n_p=n_p, n_c=n_c, K_fixed=K_fixed)


def stable_nu_x(loop: FlutterClosedLoop, **kw) -> NuStableSet:
    """Exact stable ``nu_x`` set of ``A_cl∞`` (``A_ref`` Hurwitz, so that of ``F(1/nu_x)``).

    Keyword arguments go to :func:`ocmsweep.core.stability.stable_s_intervals`.  The stable
    ``s = 1/nu_x`` intervals of ``F(s) = F_0 - s U Vt`` (Eqs. 18, 50) are mapped to
    ``nu_x``: an interval ``(s_lo, s_hi)`` becomes ``(1/s_hi, 1/s_lo)``, ``s_lo = 0`` giving
    an unbounded ``nu_x`` interval.  It does not check that ``A_ref`` is Hurwitz
    (:func:`reference_model_at` does).

    Parameters
    ----------
    loop : FlutterClosedLoop
        The linear loop of :func:`closed_loop` (its ``F_0``, ``U``, ``Vt``).
    **kw
        Options of :func:`~ocmsweep.core.stability.stable_s_intervals` (``method``,
        ``scan_per_decade``, ``scan_range``, ``abscissa_method``, ``abscissa_at``).

    Returns
    -------
    NuStableSet
        The ``s`` intervals and the stable ``nu_x`` intervals and boundaries.

    Examples
    --------
    A scalar toy loop ``F(s) = -1 + 32 s`` is stable exactly for ``s < 1/32``, i.e.
    ``nu_x > 32`` (the paper's GTM bound, Section V.B, on a hand-checkable case):

    >>> import numpy as np
    >>> from ocmsweep.suppression.servo import FlutterClosedLoop, stable_nu_x
    >>> z = np.zeros((1, 1))
    >>> loop = FlutterClosedLoop(F_0=np.array([[-1.0]]), U=np.array([[32.0]]),
    ...                          Vt=np.array([[-1.0]]), K_unit=np.array([[0.5]]),
    ...                          A_ref=np.array([[-2.0]]), E=np.zeros((2, 1)), Phi=np.eye(1),
    ...                          G_u=z, g_r=z, n_p=1, n_c=0)
    >>> ns = stable_nu_x(loop)
    >>> ns.nu_intervals, ns.nu_boundaries
    (array([[32., inf]]), array([32.]))

    On the paper's case (controller Mach 0.78, reference 0.70, plant 0.80 with
    ``δA = 0.005``, ``δB = -0.005``) this takes a few seconds; ``gtm_like``'s ``"paper"``
    calibration gives ``nu_x > 5.73`` (the paper's own model: ``nu_x > 32``):

    >>> loop = closed_loop(design_flutter_suppression(ase_plant(0.78, calibration="paper")),
    ...                    reference_model_at(design_flutter_suppression(
    ...                        ase_plant(0.70, calibration="paper"))),
    ...                    ase_plant(0.80, delta_A=0.005, delta_B=-0.005,
    ...                              calibration="paper"))            # doctest: +SKIP
    >>> stable_nu_x(loop).nu_intervals.round(4)                        # doctest: +SKIP
    array([[5.7337,    inf]])
    """
    si = stable_s_intervals(loop.F_0, loop.U, loop.Vt, **kw)
    iv = si.intervals.reshape(-1, 2)
    with np.errstate(divide="ignore"):
        nu = np.column_stack([1.0 / iv[:, 1], 1.0 / iv[:, 0]])[::-1].copy()
        nb = np.sort(1.0 / si.boundaries) if si.boundaries.size else np.empty(0)
    return NuStableSet(s=si, nu_intervals=nu, nu_boundaries=nb)


def elastic_poles(A_cl: np.ndarray, plant: AsePlant) -> np.ndarray:
    """Closed-loop eigenvalues (``Im > 0``) whose plant part is mostly elastic motion.

    For an eigenvector ``v`` of ``A_cl`` (plant states first), the elastic energy
    ``Σ Ω_k^2 |eta_k|^2 + |eta_dot_k|^2`` (mass-normalised modes, [J]) is compared with the
    rigid energy ``m U^2 (|alpha|^2 + |theta|^2) + I_yy |q|^2``; eigenvalues whose elastic
    share exceeds 0.5 are returned, sorted by real part, largest first.

    Parameters
    ----------
    A_cl : numpy.ndarray, shape (N, N)
        A closed-loop (or open-loop) state matrix [1/s] whose first states are the plant's
        ``[alpha, q, theta, eta, eta_dot, ...]``, e.g. ``closed_loop(...).matrix(nu_x)``.
    plant : AsePlant
        The plant of those states (mode frequencies from its ``A``, its ``rigid_energy``
        weights).

    Returns
    -------
    numpy.ndarray of complex
        The elastic eigenvalues with ``Im > 0`` [1/s], largest real part first (the first is
        the least-damped elastic pole).

    Examples
    --------
    The 5-state toy plant of :func:`elastic_weight` (``Ω = 10`` rad/s, ``2 ζ Ω = 1``): the
    mode is ``-0.5 ± 9.987j``; the short-period pair ``-1 ± 2j`` is rigid:

    >>> import numpy as np
    >>> from ocmsweep.suppression.servo import AsePlant, elastic_poles
    >>> from ocmsweep.models.linear_model import LinearModel
    >>> A = np.zeros((5, 5))
    >>> A[:2, :2] = [[-1.0, 1.0], [-4.0, -1.0]]; A[2, 1] = 1.0
    >>> A[3, 4] = 1.0; A[4, 3:] = [-100.0, -1.0]
    >>> toy = AsePlant(model=LinearModel.from_matrices(A, np.ones((5, 5)), np.eye(3, 5)),
    ...                n_modes=1, mach=0.8, altitude_ft=25000.0, fuel_fraction=0.8)
    >>> elastic_poles(A, toy).round(4)
    array([-0.5+9.9875j])

    Tracking only (no flutter control) on the paper's plant at Mach 0.80: the unstable pair
    (the paper, Section V.A: ``0.1848 ± 39.69j``):

    >>> ctl = design_flutter_suppression(ase_plant(0.78, calibration="paper"))  # doctest: +SKIP
    >>> ref = reference_model_at(design_flutter_suppression(
    ...     ase_plant(0.70, calibration="paper")))                     # doctest: +SKIP
    >>> plant = ase_plant(0.80, delta_A=0.005, delta_B=-0.005,
    ...                   calibration="paper")                         # doctest: +SKIP
    >>> loop = closed_loop(ctl, ref, plant, flutter_control=False)     # doctest: +SKIP
    >>> elastic_poles(loop.matrix(np.inf), plant)[0].round(4)          # doctest: +SKIP
    np.complex128(0.185+39.8995j)
    """
    ev, V = np.linalg.eig(A_cl)
    ip, ir = plant.elastic_positions, plant.elastic_rates
    om2 = np.abs(plant.model.A[ir, ip])
    el = (om2[:, None] * np.abs(V[ip]) ** 2).sum(0) + (np.abs(V[ir]) ** 2).sum(0)
    rb = (np.asarray(plant.rigid_energy)[:, None] * np.abs(V[:N_RIGID]) ** 2).sum(0)
    sel = (el > rb) & (ev.imag > 0)
    out = ev[sel]
    return out[np.argsort(-out.real)]


def doublet(amplitude: float, width: float, t_start: float = 1.0):
    """``gamma_c(t)``: ``+amplitude`` on ``[t_start, t_start + width)``, ``-amplitude`` for
    the next ``width`` [s], 0 otherwise (a flight-path doublet, Figs. 12-14).

    The returned function carries its switch times in ``gamma_c.breakpoints`` [s] (the
    adaptive integrator ends steps there).

    Parameters
    ----------
    amplitude : float
        Command amplitude [rad] (e.g. ``np.radians(2.0)``).
    width : float
        Duration of each half of the doublet [s].
    t_start : float, optional
        Start of the first half [s] (default 1).

    Returns
    -------
    callable
        ``gamma_c(t)`` [rad], vectorised over ``t`` [s] (returns an array of the shape of
        ``t``), with the attribute ``breakpoints = (t_start, t_start + width,
        t_start + 2 width)``.

    Examples
    --------
    >>> import numpy as np
    >>> from ocmsweep.suppression.servo import doublet
    >>> g = doublet(0.035, 3.0, t_start=1.0)
    >>> g(np.array([0.5, 1.0, 3.9, 4.0, 6.9, 7.0])).tolist()
    [0.0, 0.035, 0.035, -0.035, -0.035, 0.0]
    >>> g.breakpoints
    (1.0, 4.0, 7.0)
    """
    def gamma_c(t):
        t = np.asarray(t, dtype=float)
        return amplitude * (((t >= t_start) & (t < t_start + width)).astype(float)
                            - ((t >= t_start + width) & (t < t_start + 2 * width)))
    gamma_c.breakpoints = (t_start, t_start + width, t_start + 2 * width)
    return gamma_c


def flutter_loop_system(design: FlutterDesign, reference: ReferenceModel, plant: AsePlant, *,
                        nu_x: float, gamma_x, limits: InputLimits | None = None,
                        observer_input: str = "commanded") -> LoopSystem:
    """The flutter-suppression loop (Eqs. 32, 42-49) as the core :class:`LoopSystem`.

    State ``z = [x (n_p); x_int; x̂ (n_c); x_ref (n_c + 1)]``, command ``gamma_c``::

        u       = [K^rb; K_f] x̄ + [K_r^rb; 0] gamma_c + [0; K_x] x̄        (Eqs. 41, 46, 49)
        x'      = A_p x + B_p u_a                                           (Eq. 32)
        x_int'  = C_p^t x - gamma_c                                         (Eq. 34)
        x̂'      = A_c x̂ + B_c u_o + L (y - ŷ),  y = C_p x + D_p u_a,  ŷ = C_c x̂ + D_c u_o
        x_ref'  = A_ref x_ref + B_ref gamma_c
        K_x'    = B_wf^T (P e + nu_x A_ref^-T P B_wf K_x x̄) x̄^T Γ_x         (Eq. 47)

    with ``x̄ = [x_int; x_rb; x̂_e]``, ``e = x_ref - x̄``, ``u_a = lim(u)`` (Eq. 33) reaching
    the plant *and its sensors* (the accelerometers' ``D_p u_a``), and ``u_o`` the commanded
    ``u`` (``observer_input="commanded"``, the paper: the limits are not known to the
    controller) or ``u_a`` (``"applied"``).  ``K_x`` is carried as a 5-row gain whose
    elevator row stays zero (``B^T P e`` and ``M`` padded with a zero row/column).

    Parameters
    ----------
    design, reference, plant
        As in :func:`simulate_adaptive`.
    nu_x : float
        OCM modification parameter [-].
    gamma_x : array_like, shape (n_c + 1,)
        Diagonal of ``Γ_x`` (zeros: not adapting).
    limits : InputLimits, optional
        Limits on the 5 plant inputs.
    observer_input : {"commanded", "applied"}
        What the observer's model receives.

    Returns
    -------
    LoopSystem

    Raises
    ------
    DesignError
        Bad ``gamma_x`` or ``observer_input``.

    Examples
    --------
    >>> sys = flutter_loop_system(d, ref, plant, nu_x=35.0, gamma_x=g)   # doctest: +SKIP
    >>> sys.A0.shape                                                     # doctest: +SKIP
    (1, 255, 255)
    """
    if observer_input not in ("commanded", "applied"):
        raise DesignError("observer_input must be 'commanded' or 'applied'",
                          key="suppression.runs.observer_input")
    loop = closed_loop(design, reference, plant)
    ctl, p = design.plant.model, plant.model
    n_p, n_c, m = loop.n_p, loop.n_c, ctl.n_inputs
    Gam = np.asarray(gamma_x, dtype=float)
    if Gam.shape != (n_c + 1,) or np.any(Gam < 0) or not np.all(np.isfinite(Gam)):
        raise DesignError(f"gamma_x must be {n_c + 1} finite non-negative entries",
                          key="simulate.gamma_x")
    N = loop.F_0.shape[0]
    Nz = N + n_c + 1
    ix = slice(n_p + 1, N)                              # x̂
    B = design.B_wf
    P, A_ref = reference.P, reference.A_ref
    L = design.L
    A0 = np.zeros((1, Nz, Nz))
    A0[0, :n_p, :n_p] = p.A
    A0[0, n_p, :n_p] = p.C[0]                           # x_int' = gamma (the plant's)
    A0[0, ix, :n_p] = L @ p.C
    A0[0, ix, ix] = ctl.A - L @ ctl.C
    A0[0, N:, N:] = A_ref
    A_s = A0[0].copy()                                  # A0 = A_s + U V: the observer's
    A_s[ix, :n_p] = 0.0                                 # output injection L (C_p x - C_c x̂)
    A_s[ix, ix] = ctl.A                                 # kept apart (rank n_y, dense)
    U = np.zeros((Nz, L.shape[1]))
    U[ix] = L
    V = np.zeros((L.shape[1], Nz))
    V[:, :n_p] = p.C
    V[:, ix] = -ctl.C
    Bp = np.zeros((1, Nz, m))                           # what u_a reaches: plant, sensors
    Bp[0, :n_p] = p.B
    Bp[0, ix] = L @ p.D
    Bo = np.zeros((1, Nz, m))                           # the observer's model input u_o
    Bo[0, ix] = ctl.B - L @ ctl.D
    K0 = np.zeros((m, Nz))
    K0[:, :N] = loop.G_u
    Phi = np.zeros((1, 1, n_c + 1, Nz))
    Phi[0, 0, :, :N] = loop.Phi
    BtP = B.T @ P
    C_e = np.zeros((m, Nz))                             # B^T P e (flap rows), e = x_ref - x̄
    C_e[1:, :N] = -BtP @ loop.Phi
    C_e[1:, N:] = BtP
    M = np.zeros((m, m))
    M[1:, 1:] = B.T @ np.linalg.solve(A_ref.T, P @ B)
    Ez = np.zeros((Nz, 1))
    Ez[n_p, 0] = -1.0                                   # x_int' = gamma - gamma_c
    Ez[N:, 0] = reference.B_ref[:, 0]
    weight = np.ones((1, m, n_c + 1))
    weight[0, 0] = 0.0
    return LoopSystem(A0=A0, Bp=Bp, Bo=Bo, K0=K0, E=None, Phi=Phi,
                      Gam=np.diag(Gam)[None, None], nu=np.full((1, 1), float(nu_x)), M=M,
                      C_e=C_e, limits=limits, obs_applied=observer_input == "applied",
                      Ce_eps=None, Dp=None, Dc=None, p=0, Ez=Ez, Kff=loop.g_r,
                      weight=weight, A0_split=(A_s, U, V))


def simulate_adaptive(design: FlutterDesign, reference: ReferenceModel, plant: AsePlant, *,
                      nu_x: float, gamma_x, gamma_c, t_final: float, dt: float = 1e-3,
                      limits: InputLimits | None = None, record_every: int = 10,
                      method: str = "fixed", rtol: float = 1e-6,
                      atol: float = 1e-9, observer_input: str = "commanded") -> AdaptiveRun:
    """Finite learning-rate OCM flutter loop (Eqs. 46, 47, 49) in the time domain.

    The loop is :func:`flutter_loop_system` (the plant and its accelerometers receive the
    limited ``u_a``; the observer's model the commanded ``u``, or ``u_a`` with
    ``observer_input="applied"``), run by the core engines: ``method="fixed"`` (default):
    :func:`ocmsweep.core.fixed_step.integrate_fixed` (Strang splitting: exact gain half
    steps around RK4, step ``dt``); ``method="adaptive"``: the error-controlled
    :func:`ocmsweep.core.integrator.integrate_adaptive` (steps end at the command switches
    ``gamma_c.breakpoints`` when given).

    Parameters
    ----------
    design : FlutterDesign
        The controller (:func:`design_flutter_suppression`; paper: Mach 0.78): tracking
        gains, nominal flutter gain ``K_f``, observer ``L`` and ``B_wf``.
    reference : ReferenceModel
        Reference model ``A_ref``, ``B_ref``, ``P`` (:func:`reference_model_at`; paper:
        Mach 0.70).
    plant : AsePlant
        True plant, same inputs and outputs as the controller's model (paper: Mach 0.80,
        ``δA = 0.005``, ``δB = -0.005``).
    nu_x : float
        OCM modification parameter (paper: 35, Section V.B).
    gamma_x : array_like, shape (n_c + 1,)
        Diagonal of ``Γ_x`` (paper: 0.00035 at ``x_int``, 0.0021 at ``eta_k``).
    gamma_c : callable
        ``gamma_c(t)`` [rad], vectorised; an optional attribute ``breakpoints`` lists its
        discontinuities [s] (:func:`doublet` sets it).
    t_final, dt : float
        [s]; ``dt`` is the fixed step, and the sample step of both methods (samples every
        ``record_every · dt``).
    limits : InputLimits, optional
        Limits on the 5 plant inputs (e.g. :func:`ocmsweep.core.simulate.eq33_limits` with
        channels ``(1, 2, 3, 4)`` in radians).
    record_every : int
        Store every k-th step ``dt``.
    method : {"adaptive", "fixed"}
        Integrator (above).
    rtol, atol : float
        Local error tolerances of the adaptive method (relative; absolute [rad, rad/s]).
    observer_input : {"commanded", "applied"}
        What the observer's model receives (the sensors always see the applied input).

    Returns
    -------
    AdaptiveRun

    Raises
    ------
    DesignError
        Bad ``gamma_x``, ``dt``, ``t_final`` or ``method``, or the run diverged.

    Examples
    --------
    >>> ctl = ase_plant(0.78)                                       # doctest: +SKIP
    >>> d = design_flutter_suppression(ctl)                         # doctest: +SKIP
    >>> ref = reference_model_at(design_flutter_suppression(ase_plant(0.70)))  # doctest: +SKIP
    >>> run = simulate_adaptive(d, ref, ase_plant(0.80), nu_x=35.0, gamma_x=np.zeros(64),
    ...                         gamma_c=doublet(0.035, 3.0), t_final=10.0)   # doctest: +SKIP
    """
    if method not in ("adaptive", "fixed"):
        raise DesignError("method must be 'adaptive' or 'fixed'", key="simulate.method")
    if not (np.isfinite(t_final) and t_final > 0):
        raise DesignError(f"t_final must be > 0, got {t_final}", key="simulate.t_final")
    if not (np.isfinite(dt) and 0 < dt <= t_final):
        raise DesignError(f"dt must be in (0, t_final], got {dt}", key="simulate.dt")
    if int(record_every) < 1:
        raise DesignError("record_every must be >= 1", key="simulate.record_every")
    system = flutter_loop_system(design, reference, plant, nu_x=nu_x, gamma_x=gamma_x,
                                 limits=limits, observer_input=observer_input)
    Nz = system.A0.shape[1]
    gain_shape = (1, 1) + system.weight.shape[1:]
    n_steps = int(round(t_final / dt))
    rec_idx = list(range(0, n_steps + 1, int(record_every)))
    if rec_idx[-1] != n_steps:
        rec_idx.append(n_steps)
    if method == "adaptive":
        t_out = np.asarray(rec_idx, dtype=float) * dt
        r_of = (lambda t: np.atleast_1d(np.asarray(gamma_c(t), dtype=float)).reshape(-1)[:1])
        sol = integrate_adaptive(system, np.zeros((1, Nz, 1)), np.zeros(gain_shape),
                                 t_out=t_out, rtol=rtol, atol=atol, command=r_of,
                                 breakpoints=tuple(getattr(gamma_c, "breakpoints", ())),
                                 h_init=dt, divergence_threshold=1e12,
                                 scheme=default_scheme(system, Nz, gain_shape))
        stats = {"method": "adaptive", "n_accepted": sol.n_steps, "n_rejected": sol.n_rejected}
        u_max = None
    else:
        sol = integrate_fixed(
            system, np.zeros((1, Nz)), h=float(dt), n_steps=n_steps, rec_idx=rec_idx,
            divergence_threshold=1e12,
            command=lambda t: np.asarray(gamma_c(t), dtype=float).reshape(-1, 1))
        stats = {"method": "fixed", "n_steps": sol.n_steps, "compiled": sol.compiled}
        u_max = sol.u_abs_max[0]
    if not sol.alive[0] or sol.t.size < len(rec_idx):
        raise DesignError("the simulation diverged", key="simulate")
    return _flutter_run(system, reference, plant, sol.t, sol.z[0], sol.K[0, 0], gamma_c,
                        float(dt), stats, u_max)


def _flutter_run(system, reference, plant, t, z, K, gamma_c, dt, stats, u_max) -> AdaptiveRun:
    """The :class:`AdaptiveRun` fields from samples ``z (k, Nz)``, ``K (k, 5, n_c + 1)``."""
    p = plant.model
    n_p = p.n_states
    n_x = K.shape[-1]
    r = np.asarray(gamma_c(t), dtype=float).reshape(-1, 1)
    u, _, ua, _ = system.inputs(z[:, None, :, None], K[None, :, None], None, r)
    u, ua = u[:, 0, :, 0], ua[:, 0, :, 0]
    y = z[:, :n_p] @ p.C.T + ua @ p.D.T
    xr = z[:, -n_x:]
    Kf = K[:, 1:]
    return AdaptiveRun(t=t, gamma=y[:, 0], gamma_c=r[:, 0],
                       gamma_ref=xr @ reference.design.servo.C_w[0], accel=y[:, 1:],
                       u_cmd=u, u_applied=ua, K_x_norm=np.linalg.norm(Kf, axis=(1, 2)),
                       K_x=Kf[-1], state_norm=np.linalg.norm(z, axis=1), z=z, dt=dt,
                       stats=stats,
                       u_cmd_abs_max=np.abs(u).max(0) if u_max is None else np.maximum(
                           u_max, np.abs(u).max(0)))
