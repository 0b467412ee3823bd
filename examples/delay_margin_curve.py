"""Time-delay margin against nu = nu_x = nu_y for the two-state system (Eq. 22, Fig. 1 style).

Run:  python examples/delay_margin_curve.py [OUT_DIR]   (writes two_state_delay.png/.h5)
"""

import sys
from pathlib import Path

import numpy as np

import ocmsweep as ocm


def main(out_dir: Path) -> dict:
    A, B, C = [[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]]          # Eq. (29), a plain tuple
    model = ocm.LinearModel.from_matrices(A, B, C)
    plant = ocm.perturb(model, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)

    nu = np.logspace(-2, np.log10(1.15), 40)                    # up to the stability boundary
    d = ocm.delay_margin(model, plant=plant, nu=nu, name="two_state_delay")
    for v, t, w in zip(nu[::8], d.delay_margin[::8], d.omega[::8]):
        print(f"nu = {v:8.4f}: t_d = {t:.5f} s at omega = {w:.4g} rad/s")

    out_dir.mkdir(parents=True, exist_ok=True)
    d.save(out_dir / "two_state_delay.h5")
    d.plot().savefig(out_dir / "two_state_delay.png", dpi=110)
    return {"nu": nu, "delay_margin": d.delay_margin}


if __name__ == "__main__":
    import matplotlib
    matplotlib.use("Agg")
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "results/examples"))
