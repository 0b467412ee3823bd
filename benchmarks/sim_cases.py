"""Speed cases of the simulation commands (wire into benchmarks/run.py with ``CASES.update(...)``).

* ``sim_two_state_30s`` — one 30 s Fig. 5 run (Eq. 29 perturbed, Γ_x = 1e4 I, Γ_y = 1e4,
  x(0) = [10, -1], ν = 0.1); target < 1 s.  Baseline: the same run with explicit RK4 on the
  full (states + gains) system at the step the stiff ν-term needs is not practical, so the
  record is the absolute time against the target.
* ``transient_1000`` — a 10 ν × 10 Γ-scale × 10 τ = 1,000-point ``transient`` grid on the
  same case (10 s runs), 2 worker processes; target < 60 s.
"""

from __future__ import annotations

import time
from pathlib import Path


from timing import interleaved_times, median_time  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

__all__ = ["sim_two_state_30s", "transient_1000", "SIM_CASES", "sim_two_state_adaptive",
           "scalar_delayed_adaptive", "gtm_suppression_20s", "transient_1000_adaptive",
           "rosenbrock_structured_solve", "transient_1000_vs_issue_time", "ISSUE14_COMMIT",
           "gtm_suppression_20s_vs_issue_time",
           "ADAPTIVE_CASES"]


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
    med, runs_s, res = median_time(lambda: run_transient(cfg, jobs=jobs, check=False),
                                   max(1, repeat))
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


# ---- the adaptive engine against the fixed-step engine and LSODA (same run) ----------------

def _two_state(nu, t_final, **kw):
    import numpy as np
    from ocmsweep.core.ocm import design_ocm
    from ocmsweep.core.simulate import simulate
    from ocmsweep.models.linear_model import LinearModel, perturb
    m = LinearModel.from_matrices([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]])
    d = design_ocm(m, Q_lqr=np.eye(2), R_lqr=np.eye(1), Q_est=np.eye(2), R_est=np.eye(1),
                   Q_lyap=np.eye(2))
    p = perturb(m, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
    return simulate(d, p, t_final=t_final, x0=[10.0, -1.0], gamma_x=1e4, gamma_y=1e4, nu_x=nu,
                    **kw)


def sim_two_state_adaptive(repeat: int = 5, lsoda=None) -> dict:
    """30 s two-state runs (Γ = 1e4, x0 = [10, -1], ν = 0.1 — a Fig. 5 case —
    and the harder unstable ν = 1.5): the adaptive engine at its default tolerances vs
    ``lsoda(t_final, nu, rtol, atol)`` (scipy LSODA, rtol 1e-8, the script a user would
    write) vs the fixed-step engine (dt = 1 ms, ending at 30 s exactly), interleaved, best of
    ``repeat``; final states against
    LSODA at rtol 1e-12 (the reference).  Each timing includes the design (``design_ocm``),
    as the LSODA script does."""
    import numpy as np
    from timing import interleaved_times
    out = {"t_final_s": 30.0, "target": "adaptive at least as fast as LSODA (ratio >= 1) with "
           "the final state within 1e-6 relative of the reference (the run at nu = 0.1)",
           "timing": f"best of {repeat}, the three interleaved"}
    T, dt = 30.0, 30.0 / 3000                     # samples every 10 ms, t_end = 30 s exactly
    for nu in (0.1, 1.5):
        ref = lsoda(T, nu, 1e-12, 1e-14).y[:2, -1]
        t = interleaved_times({
            "adaptive": lambda: _two_state(nu, T, dt=dt, method="adaptive"),
            "lsoda": lambda: lsoda(T, nu, 1e-8, 1e-10),
            "fixed": lambda: _two_state(nu, T, dt=T / 30000, record_every=10, method="fixed")},
            repeat)
        (t_a, runs, ra), (t_l, runs_l, sol), (t_f, _, rf) = t["adaptive"], t["lsoda"], t["fixed"]
        rel = (lambda x: float(np.abs(x - ref).max() / np.abs(ref).max()))
        out[f"nu_{nu}"] = {
            "adaptive_s": t_a, "adaptive_runs_s": runs, "adaptive_scheme": ra.stats["scheme"],
            "adaptive_steps": ra.stats["n_accepted"], "adaptive_rejected": ra.stats["n_rejected"],
            "adaptive_final_rel_error": rel(ra.x[0, -1]),
            "fixed_s": t_f, "fixed_steps": int(rf.n_steps), "fixed_final_rel_error": rel(rf.x[0, -1]),
            "lsoda_s": t_l, "lsoda_runs_s": runs_l, "lsoda_nfev": int(sol.nfev),
            "lsoda_final_rel_error": rel(sol.y[:2, -1]),
            "ratio_vs_lsoda": t_l / t_a, "ratio_vs_fixed": t_f / t_a,
            "meets_target": bool(t_l / t_a >= 1.0 and rel(ra.x[0, -1]) <= 1e-6)}
    out["median_s"] = out["nu_0.1"]["adaptive_s"]
    out["baseline"] = "scipy solve_ivp LSODA (rtol 1e-8) on the full adaptive ODE, nu = 0.1"
    out["baseline_median_s"] = out["nu_0.1"]["lsoda_s"]
    out["ratio"] = out["nu_0.1"]["ratio_vs_lsoda"]
    out["target_ratio"] = 1.0
    out["meets_target"] = out["nu_0.1"]["meets_target"]
    out["meets_target_nu_1.5_too"] = out["nu_1.5"]["meets_target"]
    return out


def scalar_delayed_adaptive(repeat: int = 1) -> dict:
    """Scalar Fig. 2 system (Γ = 1e6, ν = 1, x0 = 1, 10 s) with τ = 0.13 s and 0.25 s:
    verdicts and growth rates of the adaptive engine vs the fixed engine at a quarter of its
    default step (the fine-step result), and the time of both."""
    import numpy as np
    from ocmsweep.core.ocm import design_ocm
    from ocmsweep.core.simulate import simulate
    from ocmsweep.models.linear_model import LinearModel
    m = LinearModel.from_matrices([[1.0]], [[-3.0]], [[1.0]])
    d = design_ocm(m, Q_lqr=np.eye(1), R_lqr=np.eye(1), Q_est=np.eye(1), R_est=np.eye(1),
                   Q_lyap=np.eye(1))
    out = {"target": "same verdicts, growth rates within 1 % of the fine fixed-step result"}
    ok = True
    for tau in (0.13, 0.25):
        kw = dict(t_final=10.0, x0=[1.0], gamma_x=1e6, gamma_y=1e6, nu_x=1.0, delay=tau,
                  record_every=2)
        t_f, _, fine = median_time(lambda: simulate(d, m, step_safety=0.25, **kw), repeat)
        t_d, _, dflt = median_time(lambda: simulate(d, m, **kw), repeat)
        t_a, _, ad = median_time(lambda: simulate(d, m, method="adaptive", **kw), repeat)
        g_f, g_a = float(fine.growth_rate[0]), float(ad.growth_rate[0])
        rel = abs(g_a / g_f - 1)
        ok &= (g_a < 0) == (g_f < 0) and rel <= 0.01
        out[f"tau_{tau}"] = {"fine_growth_rate": g_f, "adaptive_growth_rate": g_a,
                             "fixed_default_growth_rate": float(dflt.growth_rate[0]),
                             "growth_rel_diff": rel, "fine_fixed_s": t_f, "fixed_default_s": t_d,
                             "adaptive_s": t_a, "adaptive_steps": ad.stats["n_accepted"],
                             "ratio_vs_fixed_default": t_d / t_a}
    out["median_s"] = out["tau_0.13"]["adaptive_s"]
    out["ratio"] = min(out[k]["ratio_vs_fixed_default"] for k in ("tau_0.13", "tau_0.25"))
    out["meets_target"] = bool(ok)
    return out


def suppression_simulate_converged(repeat: int = 1) -> dict:
    """``flutter-suppression configs/gtm_suppression.yaml --simulate`` (the three
    runs of Figs. 12-14 at their automatic steps, each checked at half its step), 2 jobs,
    nothing written; target ≤ 30 s with every run converged to 1 %.  Reference, in the same
    bench run: the same three runs at a quarter of each step, their metrics compared."""
    import dataclasses
    from ocmsweep.suppression import runs as R
    from ocmsweep.sweeps.engine import Backend
    from ocmsweep.sweeps.suppression import run_suppression_cases
    from ocmsweep.workflows.suppression import flutter_suppression
    cfg = str(ROOT / "configs" / "gtm_suppression.yaml")
    med, times, run = median_time(
        lambda: flutter_suppression(config=cfg, write=False, simulate=True, jobs=2), repeat)
    cases = run.cases
    converged = all(c.convergence is not None and c.convergence.converged for c in cases)
    # the reference: each run at a quarter of its step (no check), 2 jobs
    from ocmsweep.suppression import servo as S
    ctl = S.ase_plant(0.78, calibration="paper")
    plant = S.ase_plant(0.80, delta_A=0.005, delta_B=-0.005, calibration="paper")
    w = S.FlutterWeights(rho=0.5)
    d = S.design_flutter_suppression(ctl, w)
    ref = S.reference_model_at(S.design_flutter_suppression(S.ase_plant(0.70, calibration="paper"), w))
    quarter = {}
    t0 = time.perf_counter()
    for c in cases:
        st = dataclasses.replace(R.RunSettings(), dt=c.dt / 4, check=False)
        q, = run_suppression_cases(d, ref, plant, st, cases=(c.name,),
                                   backend=Backend("loky", jobs=2)).cases
        quarter[c.name] = R.with_convergence(c, q).convergence
    t_ref = time.perf_counter() - t0
    worst = max(v.max_relative_change for v in quarter.values())
    return {"median_s": med, "runs_s": times, "target_s": 30.0,
            "meets_target": bool(med <= 30.0 and converged and worst <= 0.01),
            "all_converged_at_half_step": converged,
            "cases": {c.name: {"dt": c.dt, "accel_rms": c.accel_rms,
                               "max_rel_change_half_step": c.convergence.max_relative_change,
                               "max_rel_change_quarter_step":
                                   quarter[c.name].max_relative_change} for c in cases},
            "reference": "the same runs at a quarter of the step (same bench run)",
            "reference_s": t_ref, "max_rel_change_vs_quarter_step": worst}


def transient_1000_adaptive(repeat: int = 1, jobs: int = 2) -> dict:
    """The transient grid with ``method: adaptive`` vs the fixed engine on 3 of its 10 τ
    slices (τ = 0, 1 ms, 9 ms: 300 of the 1,000 points; a run of the full adaptive grid
    was stopped unfinished after 14 min, which is the finding); target ≥ 3x."""
    from ocmsweep.sweeps.simulation import run_transient
    base = {"gamma_x": 1e4, "gamma_y": 1e4, "x0": [10.0, -1.0], "t_final": 10.0}
    grid = {"nu": {"log": [0.01, 1.5], "num": 10}, "gamma_scale": {"log": [0.1, 3.0], "num": 10},
            "tau": [0.0, 0.001, 0.009]}
    fixed = _cfg({"transient": {"run": base, **grid}})
    adapt = _cfg({"transient": {"run": {**base, "method": "adaptive"}, **grid}})
    t_f, _, rf = median_time(lambda: run_transient(fixed, jobs=jobs, check=False), repeat)
    t_a, runs, ra = median_time(lambda: run_transient(adapt, jobs=jobs, check=False), repeat)
    same = int((rf.metrics["diverged"] == ra.metrics["diverged"]).sum())
    return {"grid_points": 300, "subset": "tau in {0, 1 ms, 9 ms} of the 1,000-point grid",
            "jobs": jobs, "median_s": t_a, "runs_s": runs,
            "baseline": "the same points with method: fixed", "baseline_median_s": t_f,
            "ratio": t_f / t_a, "target_ratio": 3.0, "meets_target": t_f / t_a >= 3.0,
            "diverged_verdicts_identical": same}


def rosenbrock_structured_solve(repeat: int = 3) -> dict:
    """RODAS5P on a random 32-state, 1-input loop (160 unknowns: 96 loop states, K_x and
    K_y of 32 entries each; Γ = 1e3, 5 s): the linear
    solves with ``W`` by the dense inverse vs the structured (gain-block elimination) solve,
    interleaved; the same steps, results equal to rounding."""
    import numpy as np
    from ocmsweep.core import integrator as I
    from ocmsweep.core.ocm import design_ocm
    from ocmsweep.core.simulate import simulate
    from ocmsweep.models.linear_model import LinearModel, perturb
    n = 32
    rng = np.random.default_rng(n)
    A = rng.normal(size=(n, n)) / np.sqrt(n)
    A -= (np.linalg.eigvals(A).real.max() + 0.5) * np.eye(n)
    model = LinearModel.from_matrices(A, rng.normal(size=(n, 1)), rng.normal(size=(1, n)))
    plant = perturb(model, delta_A=0.05, delta_B=-0.05)
    d = design_ocm(model, Q_lqr=np.eye(n), R_lqr=np.eye(1), Q_est=np.eye(n), R_est=np.eye(1),
                   Q_lyap=np.eye(n))
    kw = dict(t_final=5.0, x0=np.ones(n), gamma_x=1e3, gamma_y=1e3, nu_x=0.3, dt=0.01,
              method="adaptive")

    def with_threshold(v):
        def run():
            old = I.STRUCTURED_MIN_UNKNOWNS
            I.STRUCTURED_MIN_UNKNOWNS = v       # the switch integrate_adaptive reads
            try:
                return simulate(d, plant, **kw)
            finally:
                I.STRUCTURED_MIN_UNKNOWNS = old
        return run

    res = interleaved_times({"dense": with_threshold(10 ** 9), "structured": with_threshold(0)},
                            max(3, repeat))
    (t_d, runs_d, rd), (t_s, runs_s, rs) = res["dense"], res["structured"]
    diff = float(np.abs(rd.x - rs.x).max() / np.abs(rd.x).max())
    return {"unknowns": 5 * n, "plant_states": n, "scheme": rs.stats["scheme"],
            "median_s": t_s, "runs_s": runs_s, "baseline": "the dense inverse of W (jacobian="
            "'dense')", "baseline_median_s": t_d, "baseline_runs_s": runs_d, "ratio": t_d / t_s,
            "n_accepted": [rd.stats["n_accepted"], rs.stats["n_accepted"]],
            "max_rel_state_difference": diff}


#: The baseline commit of the transient speed target: the code before the compiled
#: fixed-step kernels and the adaptive engine, against which the ≥ 3× target is measured.
ISSUE14_COMMIT = "6f456e1"


def transient_1000_vs_issue_time(repeat: int = 1, jobs: int = 2) -> dict:
    """The 1,000-point transient grid (fixed engine, 2 jobs) with this checkout vs the code of
    :data:`ISSUE14_COMMIT` (``git archive`` into a temporary folder), each in a fresh
    process (``transient_driver.py``), interleaved, best of at least two rounds (each
    includes process start-up and loading the compiled kernels; the first after a source
    change also compiles them); the target is ≥ 3×."""
    import json
    import subprocess
    import sys
    import tempfile
    import numpy as np
    driver = str(Path(__file__).resolve().parent / "transient_driver.py")
    with tempfile.TemporaryDirectory() as tmp:
        old_root = _issue_time_root(tmp)
        if old_root is None:
            return {"skipped": f"git archive {ISSUE14_COMMIT} failed"}

        def run(root, tag):
            out = str(Path(tmp) / f"{tag}.npz")
            p = subprocess.run([sys.executable, driver, str(root), out, str(jobs)],
                               check=True, capture_output=True, text=True, cwd=tmp)
            return json.loads(p.stdout.strip().splitlines()[-1])["seconds"], np.load(out)

        times = {"old": [], "new": []}
        res = {}
        # two rounds at least: the first run of a changed checkout compiles the kernels
        # (numba caches them on disk), which is a one-time cost, not the grid's
        for _ in range(max(2, repeat)):
            for tag, root in (("old", old_root), ("new", ROOT)):
                sec, data = run(root, tag)
                times[tag].append(sec)
                res[tag] = {k: data[k] for k in data.files}
    t_old, t_new = min(times["old"]), min(times["new"])
    same = bool(np.array_equal(res["old"]["diverged"], res["new"]["diverged"]))
    pu_o, pu_n = res["old"]["peak_abs_u"], res["new"]["peak_abs_u"]
    div = np.asarray(res["new"]["diverged"], dtype=bool)
    rel = np.abs(pu_o - pu_n) / np.maximum(np.abs(pu_o), 1e-300)
    # a diverging member's peak is read where it crosses the threshold, after rounding
    # differences have grown with it; compare the bounded runs
    dpu = float(np.nanmax(rel[~div]))
    return {"grid_points": int(pu_n.size), "jobs": jobs, "median_s": t_new,
            "runs_s": times["new"], "first_run_s": times["new"][0],
            "baseline": f"the same grid with ocmsweep at "
            f"{ISSUE14_COMMIT} (when issue 14 was filed), fresh process each",
            "baseline_median_s": t_old, "baseline_runs_s": times["old"], "ratio": t_old / t_new,
            "target_ratio": 3.0, "meets_target": t_old / t_new >= 3.0,
            "diverged_verdicts_identical": same,
            "n_diverged": int(np.asarray(res["new"]["diverged"]).sum()),
            "peak_abs_u_max_rel_diff_bounded_runs": dpu}


def _issue_time_root(tmp):
    """An archive of :data:`ISSUE14_COMMIT` extracted under ``tmp`` (None if git fails)."""
    import subprocess
    import tarfile
    root = Path(tmp) / "old"
    root.mkdir()
    tar = Path(tmp) / "old.tar"
    try:
        subprocess.run(["git", "-C", str(ROOT), "archive", "-o", str(tar), ISSUE14_COMMIT],
                       check=True, capture_output=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    with tarfile.open(tar) as tf:
        tf.extractall(root, filter="data")
    return root


ADAPTIVE_CASES = {"scalar_delayed_adaptive": scalar_delayed_adaptive,
                  "transient_1000_vs_issue_time": transient_1000_vs_issue_time,
                  "rosenbrock_structured_solve": rosenbrock_structured_solve,
                  "suppression_simulate_converged": suppression_simulate_converged,
                  "transient_1000_adaptive": transient_1000_adaptive}
