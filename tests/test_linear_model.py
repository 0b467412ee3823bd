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


# ---- signal names (issue 22) --------------------------------------------------------------

def _named_ss():
    return ct.ss(A, B, C, 0, inputs=["aileron"], outputs=["roll_rate"], states=["phi", "p"])


def test_names_round_trip_through_python_control():
    sys = _named_ss()
    m = LinearModel.from_statespace(sys)
    assert (m.state_names, m.input_names, m.output_names) == (("phi", "p"), ("aileron",),
                                                              ("roll_rate",))
    back = m.to_statespace()
    assert (back.state_labels, back.input_labels, back.output_labels) == (
        sys.state_labels, sys.input_labels, sys.output_labels)
    assert back(1j) == pytest.approx(sys(1j))           # same system, not only same names


def test_unnamed_model_keeps_python_controls_defaults():
    m = LinearModel.from_statespace(ct.ss(A, B, C, 0))
    assert (m.state_names, m.input_names, m.output_names) == (None, None, None)
    back = m.to_statespace()
    assert back.state_labels == ["x[0]", "x[1]"] and back.input_labels == ["u[0]"]
    assert back.output_labels == ["y[0]"]
    assert m.signal_names("states") == ("x[0]", "x[1]")


def test_perturb_keeps_names():
    p = perturb(_named_ss(), delta_A=0.1, delta_B=-0.1)
    assert p.input_names == ("aileron",) and p.state_names == ("phi", "p")
    np.testing.assert_array_equal(p.A, 1.1 * A)


@pytest.mark.parametrize("kw, match", [
    ({"input_names": ["a", "b"]}, "input_names: must have 1 names, got 2"),
    ({"state_names": ["x", "x"]}, "state_names: repeats the name 'x'"),
    ({"output_names": [""]}, "output_names: names must be non-empty strings"),
    ({"output_names": [3]}, "output_names: names must be non-empty strings"),
])
def test_bad_names_refused(kw, match):
    with pytest.raises(ConfigError, match=match):
        LinearModel.from_matrices(A, B, C, **kw)


def test_named_model_sets_the_names_on_its_model():
    from ocmsweep.models.files import NamedModel

    nm = NamedModel(model=LinearModel.from_matrices(A, B, C), input_names=("aileron",))
    assert nm.model.input_names == ("aileron",) and nm.input_names == ("aileron",)
    nm2 = NamedModel(model=LinearModel.from_statespace(_named_ss()))
    assert nm2.state_names == ("phi", "p")              # taken from the model


def test_names_reach_the_figures_through_the_api():
    """ct.ss names → ocm.simulate → design/plant models → the case figure's legends."""
    import matplotlib

    matplotlib.use("Agg")
    import ocmsweep as ocm

    s = ocm.simulate(_named_ss(), nu=0.1, gamma=10.0, t_final=0.5, x0=[1.0, 0.0])
    assert s.run.design.model.state_names == ("phi", "p")
    assert s.run.plant.output_names == ("roll_rate",)
    fig = s.plot()
    legends = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes]
    assert legends[0] == ["roll_rate"] and legends[1][0] == "aileron"
    assert "$K_x$[aileron, phi]" in legends[2]
