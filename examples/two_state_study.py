"""The two-state study of Section III.B (Eq. 29): exact stable region, Lyapunov bounds, Fig. 6.

Run:  python examples/two_state_study.py [OUT_DIR]      (writes two_state.h5 and .png there)
"""

import sys
from pathlib import Path

import control as ct
import numpy as np

import ocmsweep as ocm


def main(out_dir: Path) -> dict:
    # Eq. (29) and the Fig. 5 / 6(b) perturbation of the plant
    model = ct.ss([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]], 0)
    plant = ocm.perturb(model, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)

    # defaults as the YAML schema: Q = R = I for LQR and Kalman, no LTR, nu_y = nu_x
    r = ocm.region(model, plant=plant, nu_x=np.logspace(-3, 3, 201), name="two_state")
    print("critical nu (nu_x = nu_y):", r.nu_critical)           # paper: 1.175
    print("stable diagonal intervals:", r.nu_diagonal_stable)

    # LTR (Eq. 31) enlarges the stable region (Fig. 9): sweep rho, None = no LTR
    ltr = ocm.region(model, plant=plant, nu_x=np.logspace(-3, 3, 61),
                     sweep={"rho": [None, 1.0, 0.1, 0.01]}, name="two_state_ltr")
    for params, nu_max in zip(ltr.params, ltr.max_stable_nu):
        print(f"rho = {params['rho']:g}: max stable nu = {nu_max:.6g}")

    out_dir.mkdir(parents=True, exist_ok=True)
    r.save(out_dir / "two_state.h5")
    r.plot().savefig(out_dir / "two_state_region.png", dpi=110)
    ds = r.to_xarray()
    print(ds["stable"].mean().item() * 100, "% of the (nu_x, nu_y) grid is stable")
    return {"nu_critical": r.nu_critical, "max_stable_nu_ltr": ltr.max_stable_nu}


if __name__ == "__main__":
    import matplotlib
    matplotlib.use("Agg")
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "results/examples"))
