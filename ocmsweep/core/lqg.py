"""Baseline LQG design: LQR gain, Kalman observer gain and loop transfer recovery.

Conventions follow the paper (Section II, Eqs. 1-3): the state feedback is
``u = K x`` with ``K = -R^-1 B^T P``, so ``A + B K`` is Hurwitz (python-control's ``lqr``
returns the opposite sign).  The observer is ``x̂' = A x̂ + B u + L (y - ŷ)`` (Eq. 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..errors import DesignError

__all__ = ["LqrResult", "KalmanResult", "lqr", "kalman", "ltr_process_noise"]


@dataclass(frozen=True)
class LqrResult:
    """LQR design ``u = K x`` (Eq. 3).

    Attributes
    ----------
    K : ndarray, shape (m, n)
        State-feedback gain in the paper's sign convention.
    P : ndarray, shape (n, n)
        Stabilizing solution of ``A^T P + P A - P B R^-1 B^T P + Q = 0``.
    poles : ndarray
        Eigenvalues of ``A + B K``.
    """

    K: np.ndarray
    P: np.ndarray
    poles: np.ndarray


@dataclass(frozen=True)
class KalmanResult:
    """Kalman observer gain (Eq. 2).

    Attributes
    ----------
    L : ndarray, shape (n, p)
        Observer gain ``L = S C^T R^-1``.
    S : ndarray, shape (n, n)
        Stabilizing solution of ``A S + S A^T - S C^T R^-1 C S + Q = 0``.
    poles : ndarray
        Eigenvalues of ``A - L C``.
    """

    L: np.ndarray
    S: np.ndarray
    poles: np.ndarray


def lqr(A, B, Q, R) -> LqrResult:
    """Continuous-time LQR gain with ``u = K x`` (paper's sign, Eq. 3).

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    Q : ndarray, shape (n, n)
        State weight, symmetric positive semi-definite.
    R : ndarray, shape (m, m)
        Input weight, symmetric positive definite.

    Raises
    ------
    DesignError
        When the Riccati equation has no stabilizing solution ((A, B) not
        stabilizable or (Q, A) with unobservable modes on the imaginary axis).
    """
    A, B, Q, R = (np.asarray(x, dtype=float) for x in (A, B, Q, R))
    _check_weights(Q, R, A.shape[0], B.shape[1])
    P = _stabilizing_care(A, B, Q, R, what="(A, B) is not stabilizable")
    K = -np.linalg.solve(R, B.T @ P)
    poles = np.linalg.eigvals(A + B @ K)
    if not np.all(poles.real < 0):
        raise DesignError("the Riccati equation has no stabilizing solution "
                          "((A, B) is not stabilizable)")
    return LqrResult(K=K, P=P, poles=poles)


def kalman(A, C, Q, R) -> KalmanResult:
    """Steady-state Kalman gain ``L`` for ``(A, C)`` with process/measurement weights.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    C : ndarray, shape (p, n)
    Q : ndarray, shape (n, n)
        Process-noise weight ``Q_est`` (use :func:`ltr_process_noise` for LTR, Eq. 31).
    R : ndarray, shape (p, p)
        Measurement-noise weight ``R_est``.

    Raises
    ------
    DesignError
        When the dual Riccati equation has no stabilizing solution ((A, C) not
        detectable).
    """
    A, C, Q, R = (np.asarray(x, dtype=float) for x in (A, C, Q, R))
    _check_weights(Q, R, A.shape[0], C.shape[0])
    S = _stabilizing_care(A.T, C.T, Q, R, what="(A, C) is not detectable")
    L = np.linalg.solve(R, C @ S).T
    poles = np.linalg.eigvals(A - L @ C)
    if not np.all(poles.real < 0):
        raise DesignError("the Riccati equation has no stabilizing solution "
                          "((A, C) is not detectable)")
    return KalmanResult(L=L, S=S, poles=poles)


def ltr_process_noise(Q0, B, rho: float | None) -> np.ndarray:
    """Loop-transfer-recovery process noise ``Q_est = Q_0 + B B^T / rho`` (Eq. 31).

    Parameters
    ----------
    Q0 : ndarray, shape (n, n)
        Nominal process-noise weight.
    B : ndarray, shape (n, m)
        Input matrix of the controller's model.
    rho : float or None
        LTR parameter (> 0); ``None`` (or ``inf``) switches LTR off.
    """
    Q0 = np.asarray(Q0, dtype=float)
    if rho is None or np.isinf(rho):
        return Q0.copy()
    if not rho > 0:
        raise DesignError(f"rho must be > 0, got {rho}")
    B = np.asarray(B, dtype=float)
    return Q0 + (B @ B.T) / rho


def _check_weights(Q, R, n, m):
    if Q.shape != (n, n):
        raise DesignError(f"Q must be {n}x{n}, got shape {Q.shape}")
    if R.shape != (m, m):
        raise DesignError(f"R must be {m}x{m}, got shape {R.shape}")
    if not np.allclose(Q, Q.T) or np.linalg.eigvalsh((Q + Q.T) / 2).min() < -1e-12 * max(1.0, np.abs(Q).max()):
        raise DesignError("Q must be symmetric positive semi-definite")
    if not np.allclose(R, R.T) or np.linalg.eigvalsh((R + R.T) / 2).min() <= 0:
        raise DesignError("R must be symmetric positive definite")


def _stabilizing_care(A, B, Q, R, what: str) -> np.ndarray:
    try:
        X = sla.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"the Riccati equation has no stabilizing solution ({what}): {exc}") from None
    if not np.all(np.isfinite(X)):
        raise DesignError(f"the Riccati equation has no stabilizing solution ({what})")
    return (X + X.T) / 2
