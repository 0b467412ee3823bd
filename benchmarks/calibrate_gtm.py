"""Fit the ``calibration="paper"`` preset of ``gtm_like`` (docs/ase_model.md §4).

Run ``.venv/bin/python benchmarks/calibrate_gtm.py`` (about 1 minute on one core: the local
stage from the stored start point) or ``... calibrate_gtm.py --global`` (differential
evolution first, 10-20 minutes).  It prints the fitted parameters, the residuals and the
checks; the rounded values are stored by hand in
``ocmsweep.models.ase.aircraft.PAPER_CALIBRATION``.

Targets (the paper, Section V.A and Fig. 11; 25,000 ft, 80 % fuel, 10 modes):
  * the unstable elastic pair at Mach 0.80 is 0.1848 ± 39.69j (weights 0.02 s^-1, 1 rad/s);
  * the flutter Mach is 0.79, i.e. the largest elastic real part at Mach 0.79 is 0 (0.02);
  * stable at Mach 0.78 (largest elastic real part < -0.05, one-sided);
  * exactly one unstable pair at Mach 0.80, and the rigid short period stable at 0.70,
    0.78 and 0.80 (all other roots but the theta integrator below -0.1, one-sided).
Fitted (7 physically meaningful parameters, box bounds): root torsional and bending
stiffness GJ_root, EI_root, structural c.g. and radius of gyration (chord fractions),
engine span station and c.g. offset from the elastic axis [m], modal structural damping.
Regularisation 0.1 * (log(GJ/GJ_0)^2 + log(EI/EI_0)^2 + sum of the scaled shifts of the
other four geometric parameters^2) keeps the fit near the 757-class defaults (the problem
has more unknowns than targets).  Local stage: ``scipy.optimize.minimize`` (adaptive
Nelder-Mead, 500 evaluations, parameters clipped to the box) from ``START``, the best point
of an earlier differential-evolution search (``--global`` repeats such a search, seed 4,
and starts the local stage from its result instead).  The fit ends with the structural
damping at its lower bound 0 (damping only moves the crossing; the stiffness, mass and
engine parameters set the slope) and the engine 3.2 m outboard of the side of body.
"""

from __future__ import annotations

import dataclasses
import sys
import time

import numpy as np
import scipy.optimize as so

from ocmsweep.models.ase.aircraft import (GTMParams, flutter_mach, gtm_like,
                                          gtm_structural_eigenvalues)

P0 = GTMParams()
NAMES = ("GJ_root", "EI_root", "cg_fraction", "gyration_fraction", "engine_y", "engine_x",
         "structural_damping")
X0 = np.array([P0.GJ_root, P0.EI_root, P0.cg_fraction, P0.gyration_fraction, P0.engine_y,
               P0.engine_x, 0.01])
SCALE = np.array([P0.GJ_root, P0.EI_root, 0.1, 0.1, P0.engine_y, 1.0, 0.01])
LOWER = np.array([0.5 * P0.GJ_root, 0.15 * P0.EI_root, 0.38, 0.18, 3.0, -4.0, 0.0])
UPPER = np.array([1.6 * P0.GJ_root, 2.0 * P0.EI_root, 0.50, 0.35, 10.0, -1.0, 0.02])
ZL, ZU = (LOWER - X0) / SCALE, (UPPER - X0) / SCALE
TARGET = 0.1848 + 39.69j           # the paper's unstable pair at Mach 0.80 (Section V.A)
REG = 0.1
#: Start of the local stage (an earlier differential-evolution optimum, engine at the bound).
START = np.array([2.0712e8, 4.0085e9, 0.4002, 0.32, 3.0, -1.4436, 0.0])


def params(z) -> GTMParams:
    x = X0 + np.clip(z, ZL, ZU) * SCALE
    return dataclasses.replace(P0, **{k: float(v) for k, v in zip(NAMES, x)})


def spectra(mach, p):
    ac = gtm_like(mach, 25000.0, 0.8, n_modes=10, params=p)
    st = gtm_structural_eigenvalues(ac)
    st = st[np.argsort(-st.real)]
    ev = np.linalg.eigvals(ac.model.A)
    ev = np.delete(ev, np.argmin(np.abs(ev)))                 # the theta integrator
    return st, np.sort(ev.real)[::-1]


def residuals(z, p=None) -> np.ndarray:
    p = params(z) if p is None else p
    (s80, a80), (s79, _), (s78, a78), (_, a70) = (spectra(M, p) for M in (0.80, 0.79, 0.78,
                                                                          0.70))
    top = s80[0]
    return np.array([(top.real - TARGET.real) / 0.02, (abs(top.imag) - TARGET.imag) / 1.0,
                     s79[0].real / 0.02, max(0.0, s78[0].real + 0.05) / 0.02,
                     max(0.0, a80[2] + 0.1) / 0.02, max(0.0, a78[0] + 0.1) / 0.02,
                     max(0.0, a70[0] + 0.1) / 0.02])


def cost(z) -> float:
    z = np.clip(z, ZL, ZU)
    x = X0 + z * SCALE
    reg = np.sum(np.log(x[:2] / X0[:2]) ** 2) + np.sum(z[2:6] ** 2)
    return float(np.sum(residuals(z) ** 2) + REG * reg)


def main(global_search: bool = False) -> dict:
    t0 = time.perf_counter()
    z0 = (START - X0) / SCALE
    if global_search:
        z0 = so.differential_evolution(cost, list(zip(ZL, ZU)), maxiter=60, popsize=12, seed=4,
                                       tol=1e-10, polish=False).x
    nm = so.minimize(cost, z0, method="Nelder-Mead",
                     options={"maxfev": 500, "xatol": 1e-5, "fatol": 1e-7, "adaptive": True})
    z = np.clip(nm.x, ZL, ZU)
    x = X0 + z * SCALE
    fitted = {k: float(v) for k, v in zip(NAMES, x)}
    rounded = {k: float(f"{v:.4g}") for k, v in fitted.items()}
    p = dataclasses.replace(P0, **rounded)
    out = {"fitted": fitted, "rounded": rounded, "cost": nm.fun,
           "residuals_rounded": residuals(None, p).tolist(), "seconds": time.perf_counter() - t0}
    for n in (10, 20):
        out[f"flutter_mach_{n}_modes"] = flutter_mach(25000.0, 0.8, n_modes=n, params=p).mach
    out["pair_mach_0.80"] = complex(spectra(0.80, p)[0][0])
    return out


if __name__ == "__main__":
    res = main("--global" in sys.argv[1:])
    for k, v in res.items():
        print(f"{k}: {v}")
