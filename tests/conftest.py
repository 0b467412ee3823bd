"""Shared fixtures: the paper's toy systems (Eqs. 19-20 and 29)."""

from pathlib import Path

import numpy as np
import pytest

from ocmsweep.models.linear_model import LinearModel, perturb
from ocmsweep.core.ocm import asymptotic_closed_loop, design_ocm

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"


def unit_design(model, rho=None, **kw):
    """Q = R = I for LQR, Kalman and Lyapunov: the choice behind the paper's printed toy-problem
    gains (k_lqr = 1.3874, l = 2.4142, Section III.A; L = [8.3, 4.7], Section III.B.3)."""
    n, m, p = model.n_states, model.n_inputs, model.n_outputs
    return design_ocm(model, Q_lqr=np.eye(n), R_lqr=np.eye(m), Q_est=np.eye(n), R_est=np.eye(p),
                      Q_lyap=np.eye(n), rho=rho, **kw)


@pytest.fixture
def scalar_model():
    """Eqs. (19)-(20): x' = x - 3u, y = x."""
    return LinearModel.from_matrices([[1.0]], [[-3.0]], [[1.0]])


@pytest.fixture
def two_state_model():
    """Eq. (29)."""
    return LinearModel.from_matrices([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]])


@pytest.fixture
def fig5_plant(two_state_model):
    """Fig. 5 / 6(b) perturbation: delta_A = 0.05, delta_B = -0.05, delta_C = -0.05."""
    return perturb(two_state_model, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)


@pytest.fixture
def fig5_loop(two_state_model, fig5_plant):
    return asymptotic_closed_loop(unit_design(two_state_model), fig5_plant)


@pytest.fixture(autouse=True)
def _outputs_in_tmp(tmp_path, monkeypatch):
    """Run every test from its own temporary folder, so a command's default ``--out results``
    never writes into the checkout (tests that need the repository root chdir there)."""
    monkeypatch.chdir(tmp_path)
