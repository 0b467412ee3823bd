"""Continuous-time state-space models ``x' = A x + B u, y = C x + D u`` (Eq. 1).

The controller's model ``(A_c, B_c, C_c, D_c)`` and the true plant ``(A_p, B_p, C_p, D_p)``
are both :class:`LinearModel` instances.  The toy problems perturb the model
multiplicatively (Section III.B): ``A_p = (1 + delta_A) A_c`` and likewise for B, C, D.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

__all__ = ["LinearModel", "perturb"]


@dataclass(frozen=True)
class LinearModel:
    """A state-space model with real matrices of consistent shapes.

    Attributes
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    C : ndarray, shape (p, n)
    D : ndarray, shape (p, m)
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @classmethod
    def from_matrices(cls, A, B, C, D=None, *, key: str = "model") -> "LinearModel":
        """Build a model, checking shapes and finiteness.

        Parameters
        ----------
        A, B, C : array_like
            System matrices; 1-D ``B`` is a column, 1-D ``C`` a row.
        D : array_like, optional
            Feed-through; zeros of shape (p, m) when omitted.
        key : str
            Config key used in error messages.

        Raises
        ------
        ConfigError
            On non-finite entries or inconsistent shapes.
        """
        A = _as_matrix(A, f"{key}.A")
        B = _as_matrix(B, f"{key}.B", column=True)
        C = _as_matrix(C, f"{key}.C")
        n = A.shape[0]
        if A.shape != (n, n):
            raise ConfigError(f"must be square, got shape {A.shape}", key=f"{key}.A")
        if B.shape[0] != n:
            raise ConfigError(f"must have {n} rows to match A ({n}x{n}), got shape {B.shape}",
                              key=f"{key}.B")
        if C.shape[1] != n:
            raise ConfigError(f"must have {n} columns to match A ({n}x{n}), got shape {C.shape}",
                              key=f"{key}.C")
        p, m = C.shape[0], B.shape[1]
        if D is None:
            D = np.zeros((p, m))
        else:
            D = _as_matrix(D, f"{key}.D")
            if D.size == 1 and (p, m) != (1, 1) and float(D.ravel()[0]) == 0.0:
                D = np.zeros((p, m))
            if D.shape != (p, m):
                raise ConfigError(f"must have shape ({p}, {m}) to match C and B, got {D.shape}",
                                  key=f"{key}.D")
        return cls(A, B, C, D)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]


def perturb(model: LinearModel, *, delta_A: float = 0.0, delta_B: float = 0.0,
            delta_C: float = 0.0, delta_D: float = 0.0) -> LinearModel:
    """Multiplicatively perturbed copy of ``model`` (Section III.B).

    Returns ``((1 + delta_A) A, (1 + delta_B) B, (1 + delta_C) C, (1 + delta_D) D)``.
    """
    return LinearModel((1.0 + delta_A) * model.A, (1.0 + delta_B) * model.B,
                       (1.0 + delta_C) * model.C, (1.0 + delta_D) * model.D)


def _as_matrix(value, key: str, column: bool = False) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError("must be a matrix of numbers (a list of equal-length rows)",
                          key=key) from None
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        arr = arr.reshape(-1, 1) if column else arr.reshape(1, -1)
    elif arr.ndim != 2:
        raise ConfigError(f"must be 2-D, got {arr.ndim} dimensions", key=key)
    if arr.size == 0:
        raise ConfigError("must not be empty", key=key)
    if not np.all(np.isfinite(arr)):
        raise ConfigError("contains non-finite numbers (nan or inf)", key=key)
    return arr
