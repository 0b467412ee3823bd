"""``make bench``: speed cases against naive baselines measured in the same run.

Writes ``results/bench.json`` with machine info, each case's median wall time over several
runs, the naive baseline's time and the ratio.  Targets are recorded beside the numbers; they
are not asserted (speed never fails the test suite).

``python benchmarks/run.py --only NAME [NAME ...]`` measures only those cases and merges them
into the existing ``--out`` file (same layout; the other cases are kept, each case carries the
``time_utc`` of its own measurement, ``machine`` describes the latest run).  Without
``--only`` the file is rewritten with every case.  ``--list`` prints the case names.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import sys
import time
from pathlib import Path

# Small dense problems gain nothing from threaded BLAS; on a busy 2-core machine its thread
# start-up dominates.  Both the fast paths and the naive baselines run under this setting.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from timing import interleaved_times, median_time  # noqa: E402

from ocmsweep.config.spec import load_config  # noqa: E402
from ocmsweep.core.ocm import asymptotic_closed_loop, design_ocm  # noqa: E402
from ocmsweep.sweeps.region import build_region_task, evaluate_region_scenario  # noqa: E402
from ocmsweep.models.linear_model import perturb  # noqa: E402

CASES = {}


def case(fn):
    CASES[fn.__name__] = fn
    return fn


@case
def region_two_state_400x400(repeat):
    """Two-state region map on a 400×400 (nu_x, nu_y) grid vs a per-point eigvals loop."""
    cfg = load_config(ROOT / "configs" / "two_state.yaml")
    cfg.sweep.nu_x.num = 400
    cfg.sweep.nu_y = None
    task, extra, nu_x, nu_y = build_region_task(cfg)

    def fast():
        return evaluate_region_scenario(task, {})

    def naive():
        w = task.weights
        d = design_ocm(task.model, Q_lqr=w.Q_lqr, R_lqr=w.R_lqr, Q_est=w.Q_est, R_est=w.R_est,
                       Q_lyap=w.Q_lyap)
        cl = asymptotic_closed_loop(d, perturb(task.plant_base, **task.perturbation))
        alpha = np.empty((nu_x.values.size, nu_y.values.size))
        for i, a in enumerate(nu_x.values):
            for j, b in enumerate(nu_y.values):
                alpha[i, j] = np.linalg.eigvals(cl.matrix(a, b)).real.max()
        return alpha

    t_fast, runs, res = median_time(fast, repeat)
    t_naive, naive_runs, alpha_naive = median_time(naive, max(1, repeat // 3))
    identical = bool(np.array_equal(res.spectral_abscissa < 0, alpha_naive < 0))
    return {"grid_points": int(alpha_naive.size), "median_s": t_fast, "runs_s": runs,
            "baseline": "one numpy.linalg.eigvals of the full 6x6 A_cl_inf per grid point",
            "baseline_median_s": t_naive, "baseline_runs_s": naive_runs,
            "ratio": t_naive / t_fast, "target_ratio": 30.0, "meets_target": t_naive / t_fast >= 30,
            "stable_masks_identical": identical}


def _naive_delay_margin(loop, omega):
    """A script's way: eigenvalues of L(jω) on a dense grid, unit-modulus crossings by
    linear interpolation, τ = θ/ω; approximate (grid-limited)."""
    lam = np.array([np.linalg.eigvals(loop.K_u @ np.linalg.solve(1j * w * np.eye(loop.A0.shape[0])
                                                                   - loop.A0, loop.B_u))
                    for w in omega])
    best = np.inf
    for k in range(lam.shape[1]):
        mod = np.abs(lam[:, k]) - 1.0
        for i in np.nonzero(np.sign(mod[:-1]) != np.sign(mod[1:]))[0]:
            f = mod[i] / (mod[i] - mod[i + 1])
            w = omega[i] + f * (omega[i + 1] - omega[i])
            theta = np.angle(lam[i, k]) % (2 * np.pi)   # e^{-jωτ} λ = 1  ⇒  ωτ = arg λ
            best = min(best, theta / w)
    return best


def _delay_loops(design, plant, nu, at="both"):
    from ocmsweep.core.delay import delayed_closed_loop
    return [delayed_closed_loop(design, plant, 2.0 / v, at=at, include_reference=False) for v in nu]


@case
def delay_two_state_1000(repeat):
    """t_d at 1,000 nu values for the two-state config, both exact methods; naive: dense
    frequency grid (20,000 points per nu) on 20 of the nu values."""
    from ocmsweep.core.delay import delay_margin_curve
    cfg = load_config(ROOT / "configs" / "two_state.yaml")
    task, *_ = build_region_task(cfg)
    w = task.weights
    d = design_ocm(task.model, Q_lqr=w.Q_lqr, R_lqr=w.R_lqr, Q_est=w.Q_est, R_est=w.R_est,
                   Q_lyap=w.Q_lyap)
    plant = perturb(task.plant_base, **task.perturbation)
    nu = np.logspace(-3, np.log10(1.17), 1000)          # the stable part of the diagonal
    out = {"points": 1000, "target_s": 2.0}
    curves = {}
    for method in ("pencil", "frequency"):
        t, runs, c = median_time(lambda: delay_margin_curve(d, plant, nu, method=method), repeat)
        curves[method] = c
        out[method] = {"median_s": t, "runs_s": runs, "per_point_ms": 1e3 * t / nu.size,
                       "meets_target": t < 2.0}
    fin = curves["pencil"].status == "finite"
    out["methods_max_rel_diff"] = float(np.max(np.abs(curves["pencil"].tau[fin] - curves["frequency"].tau[fin])
                                               / curves["pencil"].tau[fin]))
    sub = nu[::50]
    loops = _delay_loops(d, plant, sub)
    omega = np.logspace(-2, 5, 20000)
    t0 = time.perf_counter()
    naive = np.array([_naive_delay_margin(lp, omega) for lp in loops])
    t_naive = (time.perf_counter() - t0) / sub.size
    exact = curves["frequency"].tau[::50]
    out["baseline"] = "dense 20,000-point frequency grid per nu (numpy solve + eigvals per frequency)"
    out["baseline_per_point_ms"] = 1e3 * t_naive
    out["ratio_vs_frequency_method"] = t_naive / (out["frequency"]["median_s"] / nu.size)
    out["baseline_max_rel_error"] = float(np.max(np.abs(naive - exact) / exact))
    out["median_s"] = out["frequency"]["median_s"]
    out["ratio"] = out["ratio_vs_frequency_method"]
    return out


@case
def delay_random_128_states_4_inputs(repeat):
    """Frequency method at 50 nu values on a random 64-state, 4-input model (128 states in
    the delayed plant/observer loop); naive dense frequency grid on 3 of them."""
    from ocmsweep.core.delay import delay_margin_curve
    from ocmsweep.models.linear_model import LinearModel
    rng = np.random.default_rng(128)
    n, m, p = 64, 4, 4
    A = rng.standard_normal((n, n)) / np.sqrt(n) - 1.2 * np.eye(n)
    model = LinearModel.from_matrices(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)))
    d = design_ocm(model, Q_lqr=np.eye(n), R_lqr=np.eye(m), Q_est=np.eye(n), R_est=np.eye(p),
                   Q_lyap=np.eye(n))
    plant = perturb(model, delta_A=0.02, delta_B=-0.05)
    nu = np.logspace(-1, 2, 50)
    t, runs, c = median_time(lambda: delay_margin_curve(d, plant, nu, method="frequency"),
                              max(1, repeat // 2))
    sub = nu[[5, 25, 45]]
    loops = _delay_loops(d, plant, sub)
    omega = np.logspace(-2, 4, 4000)
    t0 = time.perf_counter()
    naive = np.array([_naive_delay_margin(lp, omega) for lp in loops])
    t_naive = (time.perf_counter() - t0) / sub.size
    exact = c.tau[[5, 25, 45]]
    return {"points": 50, "median_s": t, "runs_s": runs, "per_point_ms": 1e3 * t / nu.size,
            "statuses": {k: int(v) for k, v in zip(*np.unique(c.status, return_counts=True))},
            "baseline": "dense 4,000-point frequency grid per nu", "baseline_per_point_ms": 1e3 * t_naive,
            "ratio": t_naive / (t / nu.size),
            "baseline_max_rel_error": float(np.nanmax(np.abs(naive - exact) / exact))}


@case
def ase_gtm_model_63_states(repeat):
    """Generate the built-in 63-state gtm_like model: cold (modes solved) vs warm (modes cached)."""
    from ocmsweep.models.ase import wing as wing_mod
    from ocmsweep.models.ase.aircraft import gtm_like

    def cold():
        wing_mod._MODAL_CACHE.clear()
        return gtm_like(0.78, 25000, 0.8, n_modes=10)

    t_cold, runs_cold, ac = median_time(cold, repeat)
    t_warm, runs_warm, _ = median_time(lambda: gtm_like(0.80, 25000, 0.8, n_modes=10), repeat)
    return {"states": int(ac.model.n_states), "median_s": t_cold, "runs_s": runs_cold,
            "warm_median_s": t_warm, "target_s": 1.0, "meets_target": t_cold < 1.0,
            "baseline": "cold generation (structural modes recomputed)",
            "baseline_median_s": t_cold, "ratio": t_cold / t_warm}


@case
def flutter_map_40x40(repeat):
    """Open-loop flutter map of gtm_like over 40 Mach x 40 altitudes with exact boundary;
    2 jobs vs 1 job."""
    from ocmsweep.config.spec import parse_config
    from ocmsweep.sweeps.flutter import run_flutter
    cfg = parse_config({"name": "b", "model": {"builtin": "gtm_like", "parameters": {"mach": 0.78}},
                        "flutter": {"altitude_ft": {"linear": [5000, 35000], "num": 40},
                                    "mach": {"linear": [0.5, 0.95], "num": 40}}})
    reps = max(1, repeat // 3)
    t2, runs2, r = median_time(lambda: run_flutter(cfg, jobs=2), reps)
    t1, runs1, _ = median_time(lambda: run_flutter(cfg, jobs=1), reps)
    return {"grid": [40, 40], "median_s": t2, "runs_s": runs2, "target_s": 20.0,
            "meets_target": t2 < 20.0, "baseline": "same map on 1 job", "baseline_median_s": t1,
            "ratio": t1 / t2}


def _random_region_config(n, m=2, p=2, n_delta=1, seed=0):
    from ocmsweep.config.spec import parse_config
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) / np.sqrt(n) - 1.1 * np.eye(n)
    data = {"name": f"rand{n}", "model": {"A": A.tolist(), "B": rng.standard_normal((n, m)).tolist(),
                                          "C": rng.standard_normal((p, n)).tolist()},
            "plant": {"perturbation": {"delta_A": 0.02}},
            "sweep": {"diagonal": True, "nu_x": {"log": [1e-2, 1e3], "num": 201}}}
    if n_delta > 1:
        data["sweep"]["delta_B"] = {"linear": [0.0, -0.2], "num": n_delta}
    return parse_config(data)


def _region_identity(a, b):
    """Compare two RegionResults of one config: intervals/boundaries bit-identical, masks
    equal, largest abscissa difference [1/s]."""
    same = all(np.array_equal(x.s_stable, y.s_stable) and np.array_equal(x.s_boundaries, y.s_boundaries)
               for x, y in zip(a.scenarios, b.scenarios))
    out = {"intervals_identical": bool(same), "masks_identical": bool(np.array_equal(a.stable, b.stable))}
    if a.spectral_abscissa is not None and b.spectral_abscissa is not None:
        out["abscissa_max_abs_diff"] = float(np.max(np.abs(a.spectral_abscissa - b.spectral_abscissa)))
        out["abscissa_sign_equals_mask"] = bool(np.array_equal(a.spectral_abscissa < 0, b.stable))
    return out


@case
def region_random_60_states_201_nu(repeat):
    """One region scenario of a random 60-state, 2-input model, 201 nu on the diagonal: the
    modal-continuation abscissa (default) and the exact method alone (grid_abscissa=False)
    vs the LAPACK-at-every-point path of commit 82476f3 (abscissa_method="eig"), interleaved
    in one run, best of N; plus the parts (exact intervals, grid abscissa, config YAML)."""
    from ocmsweep.config.spec import config_to_yaml
    from ocmsweep.core.ocm import s_from_nu
    from ocmsweep.core.stability import spectral_abscissa_of_s, stable_s_intervals
    from ocmsweep.sweeps.region import run_region
    cfg = _random_region_config(60)
    reps = max(3, repeat)
    t = interleaved_times({
        "lapack": lambda: run_region(cfg, jobs=1, abscissa_method="eig"),
        "fast": lambda: run_region(cfg, jobs=1),
        "exact_only": lambda: run_region(cfg, jobs=1, grid_abscissa=False)}, reps)
    task, *_ = build_region_task(cfg)
    w = task.weights
    d = design_ocm(task.model, Q_lqr=w.Q_lqr, R_lqr=w.R_lqr, Q_est=w.Q_est, R_est=w.R_est,
                   Q_lyap=w.Q_lyap)
    cl = asymptotic_closed_loop(d, perturb(task.plant_base, **task.perturbation))
    s = s_from_nu(task.nu_x, task.nu_x)
    parts = interleaved_times({
        "intervals_lapack": lambda: stable_s_intervals(cl.F_0, cl.U, cl.Vt, abscissa_method="eig"),
        "intervals_fast": lambda: stable_s_intervals(cl.F_0, cl.U, cl.Vt),
        "grid_abscissa_lapack": lambda: spectral_abscissa_of_s(cl.F_0, cl.F_1, s, method="eig"),
        "grid_abscissa_fast": lambda: spectral_abscissa_of_s(cl.F_0, cl.F_1, s),
        "config_to_yaml": lambda: config_to_yaml(cfg)}, reps)
    base, fast, exact = t["lapack"][0], t["fast"][0], t["exact_only"][0]
    return {"states": 60, "inputs": 2, "nu_points": 201, "median_s": fast, "runs_s": t["fast"][1],
            "timing": f"best of {reps}, interleaved with the baseline",
            "baseline": "same scenario, LAPACK eigvals at every grid and test point (commit 82476f3 path)",
            "baseline_median_s": base, "baseline_runs_s": t["lapack"][1],
            "ratio": base / fast, "target_ratio": 3.0, "meets_target": base / fast >= 3.0,
            "exact_only_s": exact, "exact_only_runs_s": t["exact_only"][1],
            "ratio_exact_only": base / exact,
            "parts_best_s": {k: v[0] for k, v in parts.items()},
            "vs_baseline": _region_identity(t["fast"][2], t["lapack"][2]),
            "exact_only_vs_baseline": _region_identity(t["exact_only"][2], t["lapack"][2])}


@case
def scaling_region_60_states(repeat):
    """Region sweep of a random 60-state, 2-input model over 21 delta_B x 201 nu (diagonal):
    2 local jobs vs 1 job; the same sweep on the LAPACK-at-every-point path (commit 82476f3)
    on 2 jobs; and the cost per scenario as the state count grows (O(n^3)), both paths."""
    from ocmsweep.sweeps.region import run_region
    cfg = _random_region_config(60, n_delta=21)
    # at least 2 rounds: the first 2-job run of a process also starts the loky workers
    # (~0.6 s), so with one round only the fast path, timed first, would pay for it
    reps = max(2, repeat // 3)
    t = interleaved_times({"jobs2": lambda: run_region(cfg, jobs=2),
                           "jobs1": lambda: run_region(cfg, jobs=1),
                           "lapack_jobs2": lambda: run_region(cfg, jobs=2, abscissa_method="eig")},
                          reps)
    (t2, runs2, res2), (t1, runs1, res1), (tl, runsl, resl) = t["jobs2"], t["jobs1"], t["lapack_jobs2"]
    identical = bool(np.array_equal(res1.spectral_abscissa, res2.spectral_abscissa))
    per_n, per_n_lapack = {}, {}
    for n in (10, 30, 60, 120):
        c = _random_region_config(n)
        tn = interleaved_times({"fast": lambda: run_region(c, jobs=1),
                                "lapack": lambda: run_region(c, jobs=1, abscissa_method="eig")},
                               max(2, repeat // 2))
        per_n[str(n)] = tn["fast"][0]
        per_n_lapack[str(n)] = tn["lapack"][0]
    ns = np.array([10, 30, 60, 120.0])
    ts = np.array([per_n[str(int(k))] for k in ns])
    tl_n = np.array([per_n_lapack[str(int(k))] for k in ns])
    slope = float(np.polyfit(np.log(ns[1:]), np.log(ts[1:]), 1)[0])
    return {"scenarios": 21, "nu_points": 201, "median_s": t2, "runs_s": runs2,
            "timing": f"best of {reps}, the three variants interleaved",
            "baseline": "1 job", "baseline_median_s": t1, "ratio": t1 / t2,
            "jobs_results_identical": identical,
            "lapack_path_jobs2_s": tl, "lapack_path_runs_s": runsl,
            "ratio_vs_lapack_path": tl / t2, "target_ratio_vs_lapack_path": 3.0,
            "meets_target": tl / t2 >= 3.0, "vs_lapack_path": _region_identity(res2, resl),
            "seconds_per_scenario_by_states": per_n,
            "seconds_per_scenario_by_states_lapack_path": per_n_lapack,
            "ratio_by_states": {k: per_n_lapack[k] / per_n[k] for k in per_n},
            "loglog_slope_30_to_120": slope,
            "loglog_slope_30_to_120_lapack_path": float(np.polyfit(np.log(ns[1:]), np.log(tl_n[1:]), 1)[0])}


def _solve_ivp_baseline(t_final=30.0, nu=0.1, gamma=1e4, rtol=1e-8, atol=1e-10):
    """The Fig. 5 run as a script would write it: the whole adaptive loop (plant, observer,
    K_x, K_y of Eqs. 6-7) as one ODE for scipy's stiff-capable LSODA (rtol 1e-8)."""
    from scipy.integrate import solve_ivp
    from ocmsweep.models.linear_model import LinearModel
    Ac = np.array([[1, 2], [1, 0.5]])
    Bc, Cc = np.array([[1.0], [0.0]]), np.array([[0.0, 1.0]])
    m = LinearModel.from_matrices(Ac, Bc, Cc)
    d = design_ocm(m, Q_lqr=np.eye(2), R_lqr=np.eye(1), Q_est=np.eye(2), R_est=np.eye(1),
                   Q_lyap=np.eye(2))
    p = perturb(m, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)
    Mx = np.linalg.inv(d.A_ref).T @ d.P @ Bc

    def rhs(t, z):
        x, xh, Kx, Ky = z[:2], z[2:4], z[4:6].reshape(1, 2), z[6:7].reshape(1, 1)
        eps = p.C @ x - Cc @ xh
        u = d.K_lqr @ xh + Kx @ xh + Ky @ eps
        e = -xh
        dKx = Bc.T @ (d.P @ e + nu * Mx @ (Kx @ xh)) * gamma
        dKy = Bc.T @ (d.P @ e + nu * Mx @ (Ky @ eps)) * gamma
        return np.concatenate([p.A @ x + p.B @ u, Ac @ xh + Bc @ u + d.L @ eps,
                               (dKx[:, None] * xh[None, :]).ravel(), (dKy * eps).ravel()])

    z0 = np.zeros(7)
    z0[:2] = [10.0, -1.0]
    return solve_ivp(rhs, (0, t_final), z0, method="LSODA", rtol=rtol, atol=atol)


@case
def sim_two_state_30s(repeat):
    """One 30 s two-state OCM run (Fig. 5 case, Γ = 1e4, ν = 0.1): ocmsweep's simulator vs
    scipy LSODA on the same equations (also an independent accuracy check)."""
    from sim_cases import sim_two_state_30s as ours
    out = ours(repeat)
    t0 = time.perf_counter()
    sol = _solve_ivp_baseline()
    out["baseline"] = "scipy solve_ivp LSODA (rtol 1e-8) on the full adaptive ODE"
    out["baseline_median_s"] = time.perf_counter() - t0
    out["ratio"] = out["baseline_median_s"] / out["median_s"]
    out["baseline_nfev"] = int(sol.nfev)
    out["baseline_final_state"] = sol.y[:2, -1].tolist()
    return out


@case
def transient_1000(repeat):
    """A 1,000-point transient grid (10 ν × 10 Γ scale × 10 τ, 10 s runs) on 2 cores."""
    from sim_cases import transient_1000 as grid
    out = grid(1, jobs=2)
    out["baseline"] = "the same grid on 1 job"
    out["baseline_median_s"] = grid(1, jobs=1)["median_s"]
    out["ratio"] = out["baseline_median_s"] / out["median_s"]
    return out


@case
def cli_help(repeat):
    """``ocmsweep --help`` and a usage error (fresh processes) vs ``python -c "import typer"``:
    the CLI imports numpy/scipy/sweeps only inside the commands."""
    import subprocess

    exe = [sys.executable, "-m", "ocmsweep"]

    def run(args):
        return lambda: subprocess.run(args, capture_output=True, check=False)

    n = max(3, repeat)
    t_help, runs, _ = median_time(run(exe + ["--help"]), n)
    t_usage, usage_runs, _ = median_time(run(exe + ["region", "--jobs", "abc", "x.yaml"]), n)
    t_typer, typer_runs, _ = median_time(run([sys.executable, "-c", "import typer"]), n)
    t_numpy, _, _ = median_time(run([sys.executable, "-c", "import numpy, scipy.linalg"]), n)
    return {"median_s": t_help, "runs_s": runs, "usage_error_median_s": t_usage,
            "usage_error_runs_s": usage_runs,
            "baseline": 'python -c "import typer" (fresh process)', "baseline_median_s": t_typer,
            "baseline_runs_s": typer_runs, "ratio": t_help / t_typer,
            "import_numpy_scipy_median_s": t_numpy,
            "target": "--help and usage errors well under 1 s", "meets_target":
            max(t_help, t_usage) < 1.0}


@case
def sim_two_state_adaptive(repeat):
    """The adaptive engine (RODAS5P, default tolerances) vs LSODA (rtol 1e-8) and
    the fixed engine, 30 s two-state runs, interleaved."""
    from sim_cases import sim_two_state_adaptive as run
    return run(max(3, repeat),
               lsoda=lambda T, nu, rtol, atol: _solve_ivp_baseline(T, nu, rtol=rtol, atol=atol))


@case
def tune_two_state_vs_brute_force(repeat):
    """``ocmsweep tune`` on configs/two_state_tune.yaml (201 candidates, the
    2-axis box; the time check off) against a brute-force grid over the box: the exact
    stable set at 21 x 21 plants (robust set) and t_d, tracking at 11 x 11 plants for every
    robust candidate.  Same answer: robust end, worst cases (the search's worst is at least
    as bad as every grid point) and the best candidate."""
    from ocmsweep.core.robust import intersect_intervals, s_intervals_to_nu
    from ocmsweep.core.stability import in_intervals
    from ocmsweep.sweeps.tune import build_tune_task, run_tune
    cfg = load_config(ROOT / "configs" / "two_state_tune.yaml")
    cfg.tune.check = None
    t, runs, r = median_time(lambda: run_tune(cfg, jobs=1), repeat)
    problem, nu, mode = build_tune_task(cfg)
    t0 = time.perf_counter()
    robust_s = intersect_intervals(problem.intervals(u) for u in problem.box.grid(21))
    g = problem.box.grid(11)
    brute = []
    for c in r.candidates:
        if not bool(in_intervals(c.s, robust_s)):
            brute.append((c.nu, 0.0, np.inf))
            continue
        brute.append((c.nu, min(problem.delay_margin(u, c.s) for u in g),
                      max(problem.tracking(u, c.s) for u in g)))
    t_brute = time.perf_counter() - t0
    robust_nu = s_intervals_to_nu(robust_s)
    td = np.array([b[1] for b in brute])
    tr = np.array([b[2] for b in brute])
    ours_td, ours_tr = r.array("delay_margin"), r.array("tracking")
    rs = r.array("robust_stable").astype(bool)
    f = cfg.tune.boundary_factor
    eligible = rs & (nu * f <= robust_nu[0, 1])
    brute_best = float(nu[eligible][np.argmax(td[eligible])])
    ours_best_candidate = float(nu[eligible][np.argmax(ours_td[eligible])])
    return {"median_s": t, "runs_s": runs, "baseline": "brute force: 21 x 21 exact stable "
            "sets + 11 x 11 delay margins and H2 norms per robust candidate",
            "baseline_median_s": t_brute, "ratio": t_brute / t,
            "robust_nu_end": float(r.robust_nu[0, 1]),
            "brute_robust_nu_end": float(robust_nu[0, 1]),
            "robust_end_rel_diff": float(abs(r.robust_nu[0, 1] / robust_nu[0, 1] - 1)),
            "same_robust_candidates": bool(np.array_equal(rs, np.isfinite(tr))),
            "worst_td_never_above_brute": bool(np.all(ours_td[rs] <= td[rs] * (1 + 1e-9))),
            "worst_td_max_rel_diff": float(np.max(np.abs(ours_td[rs] / td[rs] - 1))),
            "worst_tracking_never_below_brute": bool(np.all(ours_tr[rs] >= tr[rs] * (1 - 1e-9))),
            "worst_tracking_max_rel_diff": float(np.max(np.abs(ours_tr[rs] / tr[rs] - 1))),
            "best_candidate": ours_best_candidate, "brute_best_candidate": brute_best,
            "best_refined_nu": float(r.best.nu), "best_delay_margin_s": float(r.best.delay_margin),
            "exact_stable_sets": r.robust.n_evaluations,
            "candidate_evaluations": int(sum(c.n_evaluations for c in r.candidates))}


@case
def figure_fig7_21_panels(repeat):
    """Issue 22: drawing + saving the 21-panel δB region figure (Fig. 7's sweep,
    configs/two_state_fig7.yaml, 121 × 121 ν grid per panel) against computing it, both
    in this run, interleaved.  Here ``ratio`` = drawing time / compute time (lower is
    better; target ≤ 3)."""
    import tempfile

    from ocmsweep.plots.common import save_figure
    from ocmsweep.plots.region import max_nu_vs_norm_figure, region_figure, region_figures
    from ocmsweep.sweeps.region import run_region

    cfg = load_config(ROOT / "configs" / "two_state_fig7.yaml")
    result = run_region(cfg, jobs=1)            # warm-up (imports, caches) outside the timing
    with tempfile.TemporaryDirectory() as d:
        png = Path(d) / "fig7_region.png"

        def compute():
            return run_region(cfg, jobs=1)

        def draw():                              # what r.plot() + fig.savefig cost a user
            return save_figure(region_figure(result), png)

        def notebook():                          # the inline backend's display: png, tight bbox
            import io
            return region_figure(result).savefig(io.BytesIO(), format="png",
                                                 bbox_inches="tight")

        def cli_figures():                       # what `ocmsweep region` draws: 2 pages + Fig. 7
            for k, fig in enumerate(region_figures(result)):
                save_figure(fig, Path(d) / f"page{k}.png")
            return save_figure(max_nu_vs_norm_figure(result), Path(d) / "fig7.png")

        draw()
        got = interleaved_times({"compute": compute, "draw": draw, "cli": cli_figures,
                                 "notebook": notebook}, max(3, repeat))
        size = png.stat().st_size
        cpu = {}                                 # CPU time: less moved by other sessions' load
        for name, fn in (("compute", compute), ("draw", draw)):
            ts = []
            for _ in range(max(3, repeat)):
                t0 = time.process_time()
                fn()
                ts.append(time.process_time() - t0)
            cpu[name] = min(ts)
    (t_c, runs_c, res), (t_d, runs_d, _), (t_cli, runs_cli, _) = (
        got["compute"], got["draw"], got["cli"])
    ratio = t_d / t_c
    return {"panels": len(res.scenarios), "grid_points_per_panel": int(res.nu_x.values.size
                                                                       * res.nu_y.values.size),
            "median_s": t_d, "runs_s": runs_d, "png_bytes": size,
            "baseline": "computing the same sweep (run_region, 1 job)",
            "baseline_median_s": t_c, "baseline_runs_s": runs_c,
            "cli_figures_s": t_cli, "cli_figures_runs_s": runs_cli,
            "cli_figures_ratio": t_cli / t_c,
            "notebook_display_s": got["notebook"][0],
            "notebook_display_ratio": got["notebook"][0] / t_c,
            "ratio": ratio, "ratio_meaning": "drawing + saving time / compute time (best runs)",
            "cpu_compute_s": cpu["compute"], "cpu_draw_s": cpu["draw"],
            "ratio_cpu": cpu["draw"] / cpu["compute"],
            "target_ratio_max": 3.0, "meets_target": ratio <= 3.0}


def _adaptive_cases():
    from sim_cases import ADAPTIVE_CASES
    for name, fn in ADAPTIVE_CASES.items():
        CASES[name] = (lambda f: (lambda repeat: f(1)))(fn)


_adaptive_cases()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=str(ROOT / "results" / "bench.json"))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--only", nargs="*", default=None, metavar="NAME",
                    help="run only these cases and merge them into an existing --out file "
                         "(other cases there are kept); without --only the file is rewritten")
    ap.add_argument("--list", action="store_true", help="print the case names and exit")
    args = ap.parse_args(argv)
    if args.list:
        print("\n".join(CASES))
        return
    unknown = sorted(set(args.only or ()) - set(CASES))
    if unknown:
        ap.exit(2, f"error: --only: unknown case(s) {', '.join(unknown)}; "
                   f"known: {', '.join(CASES)}\n")
    out = Path(args.out)
    results = {}
    for name, fn in CASES.items():
        if args.only and name not in args.only:
            continue
        print(f"bench {name} ...", flush=True)
        results[name] = fn(args.repeat)
        r = results[name]
        r.setdefault("time_utc", time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
        print(f"  median {r['median_s']:.4f} s" + (f", ratio {r['ratio']:.1f}x" if "ratio" in r else ""),
              flush=True)
    info = {"python": platform.python_version(), "machine": platform.machine(),
            "processor": platform.processor(), "cpus": os.cpu_count(), "numpy": np.__version__,
            "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    out.parent.mkdir(parents=True, exist_ok=True)
    with _locked(out):              # re-read at write time: other --only runs may have merged
        cases = {**_previous_cases(out), **results} if args.only else results
        tmp = out.with_suffix(f".json.{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"machine": info, "cases": cases}, indent=2))
        os.replace(tmp, out)
    print(f"wrote {out}" + (f" ({', '.join(results)} merged)" if args.only else ""))


@contextlib.contextmanager
def _locked(path):
    """Exclusive lock on ``<path>.lock`` while the results file is read and replaced."""
    import fcntl
    with open(str(path) + ".lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _previous_cases(path):
    """The ``cases`` of an existing results file (``{}`` if absent or unreadable), so that
    ``--only`` replaces the named cases and keeps the others."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return {}
    cases = data.get("cases") if isinstance(data, dict) else None
    return dict(cases) if isinstance(cases, dict) else {}


if __name__ == "__main__":
    main()
