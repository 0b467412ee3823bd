"""Continuous-time state-space models ``x' = A x + B u, y = C x + D u`` (Eq. 1).

The controller's model ``(A_c, B_c, C_c, D_c)`` and the true plant ``(A_p, B_p, C_p, D_p)``
are both :class:`LinearModel` instances.  The toy problems perturb the model
multiplicatively (Section III.B): ``A_p = (1 + delta_A) A_c`` and likewise for B, C, D.

:func:`as_linear_model` accepts the model forms of the public API: a :class:`LinearModel`,
a python-control ``StateSpace`` (continuous time) or a tuple ``(A, B, C[, D])``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

__all__ = ["LinearModel", "as_linear_model", "perturb"]


@dataclass(frozen=True)
class LinearModel:
    """A state-space model with real matrices of consistent shapes.

    Attributes
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    C : ndarray, shape (p, n)
    D : ndarray, shape (p, m)

    Examples
    --------
    >>> from ocmsweep import LinearModel
    >>> m = LinearModel.from_matrices([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]])
    >>> m.n_states, m.n_inputs, m.n_outputs
    (2, 1, 1)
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

        Returns
        -------
        LinearModel

        Raises
        ------
        ConfigError
            On non-finite entries or inconsistent shapes.

        Examples
        --------
        >>> LinearModel.from_matrices([[-1.0]], [1.0], [2.0]).D
        array([[0.]])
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

    @classmethod
    def from_statespace(cls, sys, *, key: str = "model") -> "LinearModel":
        """Convert a continuous-time python-control ``StateSpace``.

        Parameters
        ----------
        sys : control.StateSpace
            Continuous-time system (``sys.dt`` 0 or None).
        key : str
            Config key used in error messages.

        Returns
        -------
        LinearModel
            The same ``A, B, C, D`` (copied, as float arrays).

        Raises
        ------
        ConfigError
            For a discrete-time system, a transfer function, or bad matrices.

        Examples
        --------
        >>> import control as ct
        >>> sys = ct.ss([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]], 0)
        >>> LinearModel.from_statespace(sys).A
        array([[1. , 2. ],
               [1. , 0.5]])
        """
        if not all(hasattr(sys, k) for k in "ABCD"):
            raise ConfigError(f"expected a state-space model with A, B, C, D, got "
                              f"{type(sys).__name__} (convert a transfer function with "
                              "control.ss(sys); the OCM design depends on the state basis)",
                              key=key)
        dt = getattr(sys, "dt", 0)
        if dt not in (0, None):
            raise ConfigError(f"must be a continuous-time system (dt = 0), got dt = {dt}", key=key)
        return cls.from_matrices(np.array(sys.A, dtype=float), np.array(sys.B, dtype=float),
                                 np.array(sys.C, dtype=float), np.array(sys.D, dtype=float),
                                 key=key)

    def to_statespace(self):
        """The model as a continuous-time python-control ``StateSpace``.

        Returns
        -------
        control.StateSpace

        Examples
        --------
        >>> m = LinearModel.from_matrices([[-1.0]], [[1.0]], [[1.0]])
        >>> sys = m.to_statespace()
        >>> float(sys.dcgain())
        1.0
        """
        import control
        return control.ss(self.A, self.B, self.C, self.D)

    @property
    def n_states(self) -> int:
        """Number of states ``n``."""
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        """Number of inputs ``m``."""
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        """Number of outputs ``p``."""
        return self.C.shape[0]


def as_linear_model(model, *, key: str = "model") -> LinearModel:
    """A :class:`LinearModel` from any of the API's model forms.

    Parameters
    ----------
    model : LinearModel, control.StateSpace or tuple
        A model, a continuous-time python-control ``StateSpace``, or ``(A, B, C)`` /
        ``(A, B, C, D)`` (``D`` zeros when omitted).
    key : str
        Config key used in error messages.

    Returns
    -------
    LinearModel

    Raises
    ------
    ConfigError
        For anything else, or for matrices of inconsistent shapes.

    Examples
    --------
    >>> as_linear_model(([[-1.0]], [[1.0]], [[1.0]])).n_states
    1
    """
    if isinstance(model, LinearModel):
        return model
    if isinstance(model, (tuple, list)):
        if len(model) not in (3, 4):
            raise ConfigError(f"a model tuple must be (A, B, C) or (A, B, C, D), got "
                              f"{len(model)} items", key=key)
        return LinearModel.from_matrices(*model, key=key)
    return LinearModel.from_statespace(model, key=key)


def perturb(model, *, delta_A: float = 0.0, delta_B: float = 0.0,
            delta_C: float = 0.0, delta_D: float = 0.0) -> LinearModel:
    """Multiplicatively perturbed copy of ``model`` (Section III.B).

    Parameters
    ----------
    model : LinearModel, control.StateSpace or tuple
        Any form accepted by :func:`as_linear_model`.
    delta_A, delta_B, delta_C, delta_D : float
        Relative perturbations of the four matrices.

    Returns
    -------
    LinearModel
        ``((1 + delta_A) A, (1 + delta_B) B, (1 + delta_C) C, (1 + delta_D) D)``.

    Examples
    --------
    >>> import control as ct
    >>> m = ct.ss([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]], 0)
    >>> perturb(m, delta_A=0.05, delta_B=-0.05).B
    array([[0.95],
           [0.  ]])
    """
    model = as_linear_model(model)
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
