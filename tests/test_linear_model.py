"""LinearModel conversions (ocmsweep/models/linear_model.py): python-control both ways,
tuples, the multiplicative perturbation of Section III.B."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from ocmsweep.errors import ConfigError
from ocmsweep.models.linear_model import LinearModel, as_linear_model, perturb

A = np.array([[1.0, 2.0], [1.0, 0.5]])
B = np.array([[1.0], [0.0]])
C = np.array([[0.0, 1.0]])


def test_statespace_round_trip():
    sys = ct.ss(A, B, C, [[0.5]])
    m = LinearModel.from_statespace(sys)
    for k in "ABCD":
        np.testing.assert_array_equal(getattr(m, k), np.asarray(getattr(sys, k)))
    back = m.to_statespace()
    assert isinstance(back, ct.StateSpace) and back.dt == 0
    # independent check: same transfer function value at s = 1j
    assert back(1j) == pytest.approx(sys(1j))
    # and against the textbook formula C (sI - A)^-1 B + D
    s = 2.0 + 1.0j
    g = (C @ np.linalg.solve(s * np.eye(2) - A, B))[0, 0] + 0.5
    assert back(s) == pytest.approx(g)


def test_from_statespace_copies():
    sys = ct.ss(A, B, C, 0)
    m = LinearModel.from_statespace(sys)
    m.A[0, 0] = 99.0
    assert sys.A[0, 0] == 1.0


@pytest.mark.parametrize("bad, match", [
    (ct.ss(A, B, C, 0, dt=0.01), "continuous-time"),
    (ct.tf([1.0], [1.0, 1.0]), "control.ss"),
    ("not a model", "expected a state-space model"),
])
def test_refused(bad, match):
    with pytest.raises(ConfigError, match=match):
        as_linear_model(bad)


def test_tuples():
    m3 = as_linear_model((A, B, C))
    m4 = as_linear_model((A, B, C, [[0.0]]))
    np.testing.assert_array_equal(m3.D, np.zeros((1, 1)))
    np.testing.assert_array_equal(m4.D, m3.D)
    with pytest.raises(ConfigError, match="tuple"):
        as_linear_model((A, B))
    with pytest.raises(ConfigError) as exc:
        as_linear_model((A, B, [[1.0, 2.0, 3.0]]), key="plant")
    assert exc.value.key == "plant.C"


def test_as_linear_model_keeps_a_model():
    m = LinearModel.from_matrices(A, B, C)
    assert as_linear_model(m) is m


def test_perturb_any_form():
    """(1 + delta) times each matrix (Section III.B), whatever the input form."""
    ref = LinearModel((1.05) * A, (0.95) * B, (0.95) * C, np.zeros((1, 1)))
    for form in (ct.ss(A, B, C, 0), (A, B, C), LinearModel.from_matrices(A, B, C)):
        p = perturb(form, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
        for k in "ABCD":
            np.testing.assert_array_equal(getattr(p, k), getattr(ref, k))
