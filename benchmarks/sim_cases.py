"""Speed cases of issue 5 (wire into benchmarks/run.py with ``CASES.update(...)``).

* ``sim_two_state_30s`` — one 30 s Fig. 5 run (Eq. 29 perturbed, Γ_x = 1e4 I, Γ_y = 1e4,
  x(0) = [10, -1], ν = 0.1); target < 1 s.  Baseline: the same run with explicit RK4 on the
  full (states + gains) system at the step the stiff ν-term needs is not practical, so the
  record is the absolute time against the target.
* ``transient_1000`` — a 10 ν × 10 Γ-scale × 10 τ = 1,000-point ``transient`` grid on the
  same case (10 s runs), 2 worker processes; target < 60 s.
"""

from __future__ import annotations

from pathlib import Path


from timing import median_time  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

__all__ = ["sim_two_state_30s", "transient_1000", "SIM_CASES"]


def _cfg(extra):
    from ocmsweep.config.spec import parse_config
    import yaml
    d = yaml.safe_load((ROOT / "configs" / "two_state_sim.yaml").read_text())
    d.pop("verify", None)
    d.update(extra)
    return parse_config(d)


def sim_two_state_30s(repeat: int = 5) -> dict:
    """One 30 s two-state run with Γ = 1e4 (every step stored)."""
    from ocmsweep.sweeps.simulation import resolve_cases, run_cases
    cfg = _cfg({"simulation": {"defaults": {"gamma_x": 1e4, "gamma_y": 1e4, "x0": [10.0, -1.0],
                                            "t_final": 30.0, "record_every": 1},
                               "cases": [{"name": "ocm_nu_0.1", "nu": 0.1}]}})
    runs = resolve_cases(cfg)
    med, runs_s, res = median_time(lambda: run_cases(runs), repeat)
    return {"median_s": med, "runs_s": runs_s, "n_steps": int(res[0].n_steps),
            "dt": float(res[0].dt), "growth_rate": float(res[0].growth_rate[0]),
            "target_s": 1.0, "meets_target": med < 1.0}


def transient_1000(repeat: int = 1, jobs: int = 2) -> dict:
    """A 1,000-point transient grid (10 ν × 10 Γ scale × 10 τ, 10 s runs) on ``jobs`` cores."""
    from ocmsweep.sweeps.simulation import run_transient
    cfg = _cfg({"transient": {
        "run": {"gamma_x": 1e4, "gamma_y": 1e4, "x0": [10.0, -1.0], "t_final": 10.0},
        "nu": {"log": [0.01, 1.5], "num": 10}, "gamma_scale": {"log": [0.1, 3.0], "num": 10},
        "tau": {"linear": [0.0, 0.009], "num": 10}}})
    med, runs_s, res = median_time(lambda: run_transient(cfg, jobs=jobs), max(1, repeat))
    return {"grid_points": int(res.metrics["peak_abs_u"].size), "batches": res.n_batches,
            "median_s": med, "runs_s": runs_s, "jobs": jobs,
            "diverged": int(res.metrics["diverged"].sum()), "target_s": 60.0,
            "meets_target": med < 60.0}


SIM_CASES = {"sim_two_state_30s": sim_two_state_30s, "transient_1000": transient_1000}

if __name__ == "__main__":
    import json
    import os
    import sys
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    sys.path.insert(0, str(ROOT))
    print(json.dumps({k: f(1 if k == "transient_1000" else 5) for k, f in SIM_CASES.items()},
                     indent=2))
