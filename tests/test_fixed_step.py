"""ocmsweep.core.fixed_step: the Strang splitting engine's order, also across command switches.

Reference: the scheme is second order (docs/simulation.md); the independent check is
Richardson's: the differences of the end state between steps h, h/2, h/4 shrink by 2^2 = 4 for
a second-order scheme (2 for first order).  The doublet switches lie on the step grids, where a
command evaluated at the stage times without its left limit costs O(h) per switch.
"""

import numpy as np
import pytest

from ocmsweep.core.ocm import design_ocm
from ocmsweep.core.simulate import Command, simulate
from ocmsweep.models.linear_model import LinearModel, perturb

I2, I1 = np.eye(2), np.eye(1)
MODEL = LinearModel.from_matrices([[1.0, 2.0], [1.0, 0.5]], [[1.0], [0.0]], [[0.0, 1.0]])  # Eq. 29
PLANT = perturb(MODEL, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
DESIGN = design_ocm(MODEL, Q_lqr=I2, R_lqr=I1, Q_est=I2, R_est=I1, Q_lyap=I2)
ORDER_MIN = 3.0     # observed ratio must exceed this (4 for second order, 2 for first)


def _end_state(h, **kw):
    r = simulate(DESIGN, PLANT, t_final=1.2, x0=[0.5, -0.2], gamma_x=10.0, gamma_y=10.0,
                 nu_x=0.5, dt=h, method="rk4", **kw)
    return np.concatenate([r.x[0, -1], r.x_hat[0, -1], r.K_x[0, -1].ravel()])


@pytest.mark.parametrize("command", [
    None,
    Command.doublet(1.0, 0.3, MODEL.B, t_start=0.2, K_ff=[[0.4]]),     # switches at 0.2, 0.5, 0.8
])
def test_second_order_with_and_without_command_switches(command):
    hs = [0.01, 0.005, 0.0025, 0.00125]             # 0.2, 0.5, 0.8 lie on every grid
    z = [_end_state(h, command=command) for h in hs]
    d = [np.abs(z[i] - z[i + 1]).max() for i in range(3)]
    assert d[0] / d[1] > ORDER_MIN and d[1] / d[2] > ORDER_MIN, d
