"""Continuous-time state-space models ``x' = A x + B u, y = C x + D u`` (Eq. 1).

The controller's model ``(A_c, B_c, C_c, D_c)`` and the true plant ``(A_p, B_p, C_p, D_p)``
are both :class:`LinearModel` instances.  The toy problems perturb the model
multiplicatively (Section III.B): ``A_p = (1 + delta_A) A_c`` and likewise for B, C, D.

:func:`as_linear_model` accepts the model forms of the public API: a :class:`LinearModel`,
a python-control ``StateSpace`` (continuous time) or a tuple ``(A, B, C[, D])``.

Signal names: a model may name its states, inputs and outputs (``state_names``,
``input_names``, ``output_names``; ``None`` when not named).  Names given in python-control
(``ct.ss(..., inputs=..., outputs=..., states=...)``) are read by
:meth:`LinearModel.from_statespace` and written back by :meth:`LinearModel.to_statespace`;
:func:`perturb` keeps them; figures label signals with them.  An unnamed model gets
python-control's default names ``x[i]``, ``u[i]``, ``y[i]`` in ``to_statespace``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from ..errors import ConfigError

__all__ = ["LinearModel", "as_linear_model", "perturb"]


@dataclass(frozen=True)
class LinearModel:
    """A state-space model with real matrices of consistent shapes and optional signal names.

    Attributes
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    C : ndarray, shape (p, n)
    D : ndarray, shape (p, m)
    state_names : tuple of str, length n, or None
        Names of the states ``x`` (``None``: not named).
    input_names : tuple of str, length m, or None
        Names of the inputs ``u``.
    output_names : tuple of str, length p, or None
        Names of the outputs ``y``.

    Raises
    ------
    ConfigError
        When a names tuple has the wrong length, repeats a name or holds an empty or
        non-string name (key ``model.state_names`` etc.).

    Examples
    --------
    >>> from ocmsweep import LinearModel
    >>> m = LinearModel.from_matrices([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]])
    >>> m.n_states, m.n_inputs, m.n_outputs, m.input_names
    (2, 1, 1, None)
    >>> m.with_names(inputs=["aileron"]).input_names
    ('aileron',)
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: Optional[tuple] = None
    input_names: Optional[tuple] = None
    output_names: Optional[tuple] = None

    def __post_init__(self):
        for field_name, size in (("state_names", self.A.shape[0]),
                                 ("input_names", self.B.shape[1]),
                                 ("output_names", self.C.shape[0])):
            value = getattr(self, field_name)
            if value is not None:
                object.__setattr__(self, field_name,
                                   _check_names(value, size, f"model.{field_name}"))

    @classmethod
    def from_matrices(cls, A, B, C, D=None, *, key: str = "model", state_names=None,
                      input_names=None, output_names=None) -> "LinearModel":
        """Build a model, checking shapes and finiteness.

        Parameters
        ----------
        A, B, C : array_like
            System matrices; 1-D ``B`` is a column, 1-D ``C`` a row.
        D : array_like, optional
            Feed-through; zeros of shape (p, m) when omitted.
        key : str
            Config key used in error messages.
        state_names, input_names, output_names : sequence of str, optional
            Signal names (n, m and p of them); default not named.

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
        names = {}
        for field_name, value, size in (("state_names", state_names, n),
                                        ("input_names", input_names, m),
                                        ("output_names", output_names, p)):
            if value is not None:
                names[field_name] = _check_names(value, size, f"{key}.{field_name}")
        return cls(A, B, C, D, **names)

    def with_names(self, *, states=None, inputs=None, outputs=None) -> "LinearModel":
        """A copy with these signal names (the others kept; the matrices shared).

        Parameters
        ----------
        states, inputs, outputs : sequence of str, optional
            New state, input and output names (n, m and p of them).

        Returns
        -------
        LinearModel

        Raises
        ------
        ConfigError
            For a names list of the wrong length, repeated or empty names.

        Examples
        --------
        >>> m = LinearModel.from_matrices([[-1.0]], [[1.0]], [[1.0]])
        >>> m2 = m.with_names(states=["h"], outputs=["altitude"])
        >>> m2.state_names, m2.input_names, m2.output_names
        (('h',), None, ('altitude',))
        """
        given = {"state_names": states, "input_names": inputs, "output_names": outputs}
        return replace(self, **{k: tuple(v) for k, v in given.items() if v is not None})

    def signal_names(self, kind: str) -> tuple:
        """The names of ``"states"``, ``"inputs"`` or ``"outputs"``, or python-control's
        defaults (``x[i]``, ``u[i]``, ``y[i]``) when not named.

        Parameters
        ----------
        kind : {"states", "inputs", "outputs"}

        Returns
        -------
        tuple of str

        Raises
        ------
        ValueError
            For another ``kind``.

        Examples
        --------
        >>> m = LinearModel.from_matrices(-np.eye(2), [[1.0], [0.0]], [[0.0, 1.0]],
        ...                               input_names=["elevator"])
        >>> m.signal_names("inputs"), m.signal_names("states")
        (('elevator',), ('x[0]', 'x[1]'))
        """
        if kind not in _DEFAULT_PREFIX:
            raise ValueError(f"kind must be one of {sorted(_DEFAULT_PREFIX)}, got {kind!r}")
        names = getattr(self, kind[:-1] + "_names")
        size = {"states": self.n_states, "inputs": self.n_inputs, "outputs": self.n_outputs}[kind]
        return names if names is not None else _default_names(kind, size)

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
            The same ``A, B, C, D`` (copied, as float arrays) and the system's state, input
            and output names; python-control's defaults (``x[i]``, ``u[i]``, ``y[i]``)
            read as not named.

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
        >>> named = ct.ss(-1.0, 1.0, 1.0, 0, inputs="throttle", outputs="speed", states="v")
        >>> m = LinearModel.from_statespace(named)
        >>> m.state_names, m.input_names, m.output_names
        (('v',), ('throttle',), ('speed',))
        """
        if not all(hasattr(sys, k) for k in "ABCD"):
            raise ConfigError(f"expected a state-space model with A, B, C, D, got "
                              f"{type(sys).__name__} (convert a transfer function with "
                              "control.ss(sys); the OCM design depends on the state basis)",
                              key=key)
        dt = getattr(sys, "dt", 0)
        if dt not in (0, None):
            raise ConfigError(f"must be a continuous-time system (dt = 0), got dt = {dt}", key=key)
        names = {}
        for kind, attr in (("states", "state_labels"), ("inputs", "input_labels"),
                           ("outputs", "output_labels")):
            labels = getattr(sys, attr, None)
            if labels is not None:
                labels = tuple(str(x) for x in labels)
                if labels != _default_names(kind, len(labels)):
                    names[kind[:-1] + "_names"] = labels
        return cls.from_matrices(np.array(sys.A, dtype=float), np.array(sys.B, dtype=float),
                                 np.array(sys.C, dtype=float), np.array(sys.D, dtype=float),
                                 key=key, **names)

    def to_statespace(self):
        """The model as a continuous-time python-control ``StateSpace``.

        Returns
        -------
        control.StateSpace
            With the model's signal names (python-control's defaults where not named).

        Examples
        --------
        >>> m = LinearModel.from_matrices([[-1.0]], [[1.0]], [[1.0]])
        >>> sys = m.to_statespace()
        >>> float(sys.dcgain()), sys.input_labels
        (1.0, ['u[0]'])
        >>> m.with_names(inputs=["throttle"]).to_statespace().input_labels
        ['throttle']
        """
        import control
        return control.ss(self.A, self.B, self.C, self.D,
                          states=list(self.signal_names("states")),
                          inputs=list(self.signal_names("inputs")),
                          outputs=list(self.signal_names("outputs")))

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
        ``((1 + delta_A) A, (1 + delta_B) B, (1 + delta_C) C, (1 + delta_D) D)``, with the
        model's signal names.

    Examples
    --------
    >>> import control as ct
    >>> m = ct.ss([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]], 0)
    >>> perturb(m, delta_A=0.05, delta_B=-0.05).B
    array([[0.95],
           [0.  ]])
    """
    model = as_linear_model(model)
    return replace(model, A=(1.0 + delta_A) * model.A, B=(1.0 + delta_B) * model.B,
                   C=(1.0 + delta_C) * model.C, D=(1.0 + delta_D) * model.D)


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


_DEFAULT_PREFIX = {"states": "x", "inputs": "u", "outputs": "y"}


def _default_names(kind: str, size: int) -> tuple:
    """python-control's default signal names: ``x[0]``, ``u[0]``, ``y[0]`` …"""
    return tuple(f"{_DEFAULT_PREFIX[kind]}[{i}]" for i in range(size))


def _check_names(names, size: int, key: str) -> tuple:
    if isinstance(names, str):
        names = [names]
    try:
        out = tuple(names)
    except TypeError:
        raise ConfigError(f"must be a list of {size} names", key=key) from None
    if not all(isinstance(x, str) and x for x in out):
        raise ConfigError("names must be non-empty strings", key=key)
    if len(out) != size:
        raise ConfigError(f"must have {size} names, got {len(out)}", key=key)
    if len(set(out)) != len(out):
        dup = next(x for x in out if out.count(x) > 1)
        raise ConfigError(f"repeats the name {dup!r}", key=key)
    return out
