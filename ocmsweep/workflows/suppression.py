"""``ocmsweep flutter-suppression``: the Sections IV.B-V workflow on the built-in ``gtm_like``."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config.spec import Config, RangeAxis, config_to_yaml, load_config
from ..config.limits import check_config_size
from ..errors import ConfigError
from ..io.hdf5 import ensure_out_dir, write_suppression
from ..io.jsonenc import complex_number, intervals

__all__ = ["SuppressionRun", "flutter_suppression"]


@dataclass(frozen=True)
class SuppressionRun:
    """Summary (JSON-ready) and the written file."""

    summary: dict
    h5_path: Path | None


def flutter_suppression(*, config, out_dir="results", write: bool = True) -> SuppressionRun:
    """Tracking + flutter LQG, OCM reference model and the exact stable ``nu_x`` set.

    The controller model is ``model`` (``builtin: gtm_like`` parameters), the true plant is
    ``plant`` (``builtin: gtm_like`` at its trim, with ``plant.perturbation`` δA, δB), the
    reference model is designed at ``suppression.reference_mach`` (Section V.B).  Reports the
    elastic poles without and with the nominal flutter controller, whether the reference model
    is Hurwitz, the exact stable ``nu_x`` intervals (Eq. 50 with G_x on x_int and the elastic
    positions) and, on the ``suppression.nu_x`` axis, the spectral abscissa of A_cl∞.
    """
    from ..flutter import servo as S

    cfg = config if isinstance(config, Config) else load_config(config)
    check_config_size(cfg, "flutter-suppression")  # sizes bounded before any allocation
    sp = cfg.suppression
    if sp is None:
        raise ConfigError("missing suppression section", key="suppression")
    if cfg.model.builtin != "gtm_like" or cfg.plant.builtin != "gtm_like":
        raise ConfigError("needs model.builtin and plant.builtin: gtm_like", key="model.builtin")
    known = {f.name for f in dataclasses.fields(S.FlutterWeights)}
    bad = set(sp.weights) - known
    if bad:
        raise ConfigError(f"unknown weight(s) {sorted(bad)}; known: {sorted(known)}",
                          key="suppression.weights")
    w = S.FlutterWeights(**sp.weights)
    mp, pp = dict(cfg.model.parameters), dict(cfg.plant.parameters)
    common = {k: mp.get(k, d) for k, d in (("altitude_ft", 25000.0), ("fuel_fraction", 0.8),
                                           ("n_modes", 10))}
    pert = cfg.plant.perturbation
    if pert.delta_C or pert.delta_D:
        raise ConfigError("only delta_A and delta_B are supported here", key="plant.perturbation")
    ctl = S.ase_plant(mp.get("mach", 0.78), **common)
    plant = S.ase_plant(pp.get("mach", 0.80), pp.get("altitude_ft", common["altitude_ft"]),
                        pp.get("fuel_fraction", common["fuel_fraction"]),
                        delta_A=pert.delta_A, delta_B=pert.delta_B,
                        n_modes=pp.get("n_modes", common["n_modes"]))
    refp = S.ase_plant(sp.reference_mach, **common)
    design = S.design_flutter_suppression(ctl, w)
    ref = S.reference_model_at(S.design_flutter_suppression(refp, w))
    no_flutter = S.closed_loop(design, ref, plant, flutter_control=False)
    loop = S.closed_loop(design, ref, plant)
    stable = S.stable_nu_x(loop)
    nu = sp.nu_x.values() if isinstance(sp.nu_x, RangeAxis) else np.asarray(sp.nu_x, float)
    alpha = np.array([np.linalg.eigvals(loop.matrix(v)).real.max() for v in nu])

    def poles(A):
        return [complex_number(z) for z in S.elastic_poles(A, plant)[:3]]

    summary = {
        "name": cfg.name,
        "nu_x": [float(v) for v in nu],
        "spectral_abscissa": [float(a) for a in alpha],
        "elastic_poles_tracking_only": poles(no_flutter.matrix(np.inf)),
        "elastic_poles_nominal_flutter_control": poles(loop.matrix(np.inf)),
        "nominal_abscissa": float(np.linalg.eigvals(loop.matrix(np.inf)).real.max()),
        "reference_abscissa": float(np.linalg.eigvals(ref.A_ref).real.max()),
        "nu_x_stable": intervals(stable.nu_intervals),
        "nu_x_boundaries": [float(b) for b in stable.nu_boundaries],
    }
    h5 = None
    if write:
        h5 = write_suppression(ensure_out_dir(out_dir) / f"{cfg.name}_suppression.h5",
                               name=cfg.name, config_yaml=config_to_yaml(cfg), nu_x=nu,
                               spectral_abscissa=alpha, summary=summary)
    return SuppressionRun(summary=summary, h5_path=h5)
