"""Exact decisions do not depend on the machine's rounding.

The exact functions (:func:`~ocmsweep.core.stability.stable_s_intervals` and
:func:`~ocmsweep.core.lyapunov.lyapunov_bounds`) run on the paper's cases, on the sweep
scenarios that crashed on an AVX2-only machine, and on random models, each unperturbed and
with every input matrix perturbed at 1e-14 relative (``DRAWS`` draws).  They must give the
same decisions (stable at s = 0 or not, number of boundaries and intervals, boundaries found
by the algebra, Lyapunov readings feasible or not and which inequalities fail) and
boundaries equal within ``BOUNDARY_RTOL``, Lyapunov range ends within ``RANGE_RTOL``:

* in this process, across the perturbation draws (a rounding difference made visible), and
  between the LAPACK-only and the fast (continuation) evaluation of the test points;
* in subprocesses under every ``OPENBLAS_CORETYPE`` this CPU can run, and with numpy's
  AVX-512 kernels disabled (``NPY_DISABLE_CPU_FEATURES``) together with the Haswell
  OpenBLAS kernels: the code path of an AVX2-only machine (slow test).

Run as a script (``python tests/test_portability.py OUT.json``) it writes the records the
subprocess test compares.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from ocmsweep.core.lyapunov import lyapunov_bounds
from ocmsweep.core.ocm import asymptotic_closed_loop, design_ocm, s_from_nu
from ocmsweep.core.stability import DEGENERATE_RTOL, nu_critical, stable_s_intervals
from ocmsweep.errors import DesignError
from ocmsweep.models.linear_model import LinearModel, perturb

JITTER = 1e-14                   # relative size of the input perturbations (the house standard)
DRAWS = 3                        # perturbed draws besides the unperturbed inputs
BOUNDARY_RTOL = DEGENERATE_RTOL  # stated precision of the exact boundaries (docs/verified.md)
RANGE_RTOL = 1e-8                # Lyapunov range ends (square-root sensitivity near tangency)
RANGE_ATOL = 1e-12               # ... or equal ν within this, or equal 1/ν within this: a
# constant that is zero unperturbed (c3, c9, c10 when the plant is the model) is ~1e-14
# perturbed, so an end at 0 moves to ~1e-15 and an end at ∞ to ~1e28: the same range

SCALAR = ([[1.0]], [[-3.0]], [[1.0]])                              # Eqs. (19)-(20)
TWO_STATE = ([[1.0, 2.0], [1.0, 0.5]], [[1.0], [0.0]], [[0.0, 1.0]])  # Eq. (29)
NU = np.logspace(-2, 2, 101)     # the sweep grid of the AVX2 cases: the continuation path
S_GRID = s_from_nu(NU[:, None], NU[None, :])
_D41 = np.linspace(-0.15, 0.15, 41)          # delta_A, delta_B axes of the AVX2 cases
_D12 = np.linspace(-0.02, -0.12, 12)         # delta_B of tests/test_chunkstore.py

# (name, model, plant perturbation, rho).  The last three put a test point at a boundary
# where the fast abscissa and the LAPACK abscissa have different signs on an AVX2-only
# machine (OPENBLAS_CORETYPE=Haswell, numpy AVX-512 off): a sign that must be decided
# with the stated tolerance, not by brentq on rounding noise.
MODEL_CASES = [
    ("scalar", SCALAR, {}, None),
    ("scalar_perturbed", SCALAR, dict(delta_A=0.1, delta_B=-0.1), None),
    ("fig5", TWO_STATE, dict(delta_A=0.05, delta_B=-0.05, delta_C=-0.05), None),
    *[(f"fig9_rho={r}", TWO_STATE, dict(delta_A=0.15, delta_B=-0.15), r)
      for r in (None, 1.0, 0.1, 0.01, 0.001)],
    ("chunkstore_crash", TWO_STATE, dict(delta_A=0.1, delta_B=_D12[9], delta_C=-0.05), None),
    ("sweep_crash_1", TWO_STATE, dict(delta_A=_D41[14], delta_B=_D41[3]), None),
    ("sweep_crash_2", TWO_STATE, dict(delta_A=_D41[36], delta_B=_D41[22]), 1.0),
]
# F(s) = [[0, 1], [s - 3, 1 - s]]: the safety scan puts a test point exactly on the boundary s = 1.
LOOP_CASES = [("doctest", np.array([[0.0, 1.0], [-3.0, 1.0]]), np.array([[0.0], [1.0]]),
               np.array([[-1.0, 1.0]]))]
for _seed in range(12):
    _rng = np.random.default_rng(_seed)
    _N, _m = 2 + _seed % 6, 1 + _seed % 3
    LOOP_CASES.append((f"random_loop_{_seed}", _rng.standard_normal((_N, _N)),
                       _rng.standard_normal((_N, _m)), _rng.standard_normal((_m, _N))))
RANDOM_MODEL_SEEDS = range(10)


def _jitter(X, rng):
    X = np.asarray(X, dtype=float)
    return X if rng is None else X * (1 + JITTER * rng.standard_normal(X.shape))


def _design(model, rho=None):
    n, m, p = model.n_states, model.n_inputs, model.n_outputs
    return design_ocm(model, Q_lqr=np.eye(n), R_lqr=np.eye(m), Q_est=np.eye(n),
                      R_est=np.eye(p), Q_lyap=np.eye(n), rho=rho)


def _intervals_record(F_0, U, Vt, **kw):
    si = stable_s_intervals(F_0, U, Vt, **kw)
    return {"stable_at_zero": si.stable_at_zero, "n_intervals": int(si.intervals.shape[0]),
            "starts_at_zero": bool(si.intervals.size and si.intervals[0, 0] == 0),
            "n_missed": si.n_missed, "boundaries": si.boundaries.tolist()}


def _lyapunov_record(design, plant):
    out = {}
    for ideal in ("observer", "plant"):
        b = lyapunov_bounds(design, plant, ideal=ideal)
        for r in (b.literal, b.corrected):
            out[f"{ideal}/{r.name}"] = {
                "feasible": r.feasible,
                "fails": sorted(set(re.findall(r"\(14[a-d]'?\)", r.reason))),
                "nu_x_range": None if r.nu_x_range is None else list(r.nu_x_range),
                "nu_y_range": None if r.nu_y_range is None else list(r.nu_y_range)}
    return out


def _model_case(A, B, C, plant_kw, rho, rng):
    model = LinearModel.from_matrices(_jitter(A, rng), _jitter(B, rng), _jitter(C, rng))
    p = perturb(LinearModel.from_matrices(A, B, C), **plant_kw)
    plant = LinearModel.from_matrices(_jitter(p.A, rng), _jitter(p.B, rng), _jitter(p.C, rng))
    d = _design(model, rho)
    cl = asymptotic_closed_loop(d, plant)
    rec = {"lapack": _intervals_record(cl.F_0, cl.U, cl.Vt, abscissa_method="eig"),
           "sweep": _intervals_record(cl.F_0, cl.U, cl.Vt, abscissa_at=S_GRID),
           "lyapunov": _lyapunov_record(d, plant)}
    rec["nu_critical"] = nu_critical(np.array(rec["sweep"]["boundaries"])).tolist()
    return rec


def records(draws: int = DRAWS) -> dict:
    """Decision records ``{case/draw: record}``; draw 0 is unperturbed."""
    out = {}
    for draw in range(draws + 1):
        rng = None if draw == 0 else np.random.default_rng(1000 + draw)
        for name, (A, B, C), kw, rho in MODEL_CASES:
            out[f"{name}/{draw}"] = _model_case(A, B, C, kw, rho, rng)
        for name, F_0, U, Vt in LOOP_CASES:
            F_0, U, Vt = (_jitter(x, rng) for x in (F_0, U, Vt))
            out[f"{name}/{draw}"] = {
                "lapack": _intervals_record(F_0, U, Vt, abscissa_method="eig"),
                "sweep": _intervals_record(F_0, U, Vt, abscissa_at=S_GRID)}
        for seed in RANDOM_MODEL_SEEDS:
            g = np.random.default_rng(500 + seed)
            n = 1 + seed % 2
            A, B, C = g.normal(size=(n, n)), g.normal(size=(n, 1)), g.normal(size=(1, n))
            kw = dict(zip(("delta_A", "delta_B"), g.uniform(-0.5, 0.5, 2)))
            try:
                out[f"random_model_{seed}/{draw}"] = _model_case(A, B, C, kw, None, rng)
            except DesignError as e:          # the same models fail to design everywhere
                out[f"random_model_{seed}/{draw}"] = {"design_error": str(e).split(":")[0]}
    return out


def _close(a, b, rtol):
    return len(a) == len(b) and all(abs(x - y) <= rtol * max(abs(x), abs(y)) or x == y
                                    for x, y in zip(a, b))


def _same_end(x, y):
    """Range ends equal within RANGE_RTOL, or as ν or 1/ν within RANGE_ATOL."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = abs(np.float64(1) / x - np.float64(1) / y)
    return _close([x], [y], RANGE_RTOL) or abs(x - y) <= RANGE_ATOL or inv <= RANGE_ATOL


def _differences(ref: dict, other: dict, where: str) -> list[str]:
    """Every decision that differs and every value outside its tolerance."""
    out = []
    if set(ref) != set(other):
        return [f"{where}: keys {sorted(set(ref) ^ set(other))}"]
    for k, a in ref.items():
        b = other[k]
        if isinstance(a, dict):
            out += _differences(a, b, f"{where}.{k}")
        elif k in ("boundaries", "nu_critical"):
            if not _close(a, b, BOUNDARY_RTOL):
                out.append(f"{where}.{k}: {a} vs {b}")
        elif k in ("nu_x_range", "nu_y_range"):
            if (a is None) != (b is None) or (a is not None and not all(
                    _same_end(x, y) for x, y in zip(a, b))):
                out.append(f"{where}.{k}: {a} vs {b}")
        elif a != b:
            out.append(f"{where}.{k}: {a} vs {b}")
    return out


@pytest.fixture(scope="module")
def native():
    return records()


def test_decisions_survive_1e_14_perturbations(native):
    diffs = []
    for key, rec in native.items():
        name, draw = key.rsplit("/", 1)
        if draw != "0":
            diffs += _differences(native[f"{name}/0"], rec, key)
    assert not diffs, "\n".join(diffs)


def test_fast_and_lapack_test_points_decide_alike(native):
    """The sweep's path (continuation over the grid and the test points) and LAPACK at
    every test point give the same decisions and boundaries."""
    diffs = []
    for key, rec in native.items():
        if "lapack" in rec:
            diffs += _differences(rec["lapack"], rec["sweep"], key)
    assert not diffs, "\n".join(diffs)


def test_cases_exercise_the_decisions(native):
    """The cases are not all alike: stable and unstable baselines, bounded and unbounded
    intervals, feasible and infeasible Lyapunov readings, a test point on a boundary."""
    recs = [r for k, r in native.items() if k.endswith("/0") and "sweep" in r]
    assert {r["sweep"]["stable_at_zero"] for r in recs} == {True, False}
    assert {r["sweep"]["n_intervals"] for r in recs} == {0, 1}
    assert {len(r["sweep"]["boundaries"]) for r in recs} == {0, 1, 2}
    feas = {v["feasible"] for r in recs if "lyapunov" in r for v in r["lyapunov"].values()}
    assert feas == {True, False}
    assert native["doctest/0"]["sweep"]["boundaries"] == pytest.approx([1.0, 3.0], rel=1e-12)
    assert native["doctest/0"]["sweep"]["n_missed"] == 0


def test_eq29_critical_nu_unchanged(native):
    """ν_critical = 1.17674338 for Eq. (29) with the Fig. 5 perturbation (docs/verified.md),
    re-derived here by bisection on LAPACK eigenvalues of the full A_cl∞ (independent of the
    candidates and of Brent's method), for every perturbation draw."""
    m = LinearModel.from_matrices(*TWO_STATE)
    cl = asymptotic_closed_loop(_design(m), perturb(m, delta_A=0.05, delta_B=-0.05,
                                                    delta_C=-0.05))
    lo, hi = 1.0, 1.5                       # stable at 1.0, unstable at 1.5 (Fig. 6(b))
    for _ in range(60):
        mid = (lo + hi) / 2
        stable = np.linalg.eigvals(cl.matrix(mid, mid)).real.max() < 0
        lo, hi = (mid, hi) if stable else (lo, mid)
    assert lo == pytest.approx(1.17674338, abs=5e-9)
    for draw in range(DRAWS + 1):
        assert native[f"fig5/{draw}"]["nu_critical"] == pytest.approx([lo], rel=BOUNDARY_RTOL)


# --- the AVX2 sweep, reduced to its degenerate scenarios ----------------------------------

@pytest.mark.slow
def test_issue_sweep_runs_and_matches_per_point_eigenvalues(tmp_path):
    """``ocmsweep region`` on Eq. (29), rho [None, 1], nu_x, nu_y 101 points over [1e-2, 1e2].

    Of the 8405 scenarios of the sweep delta_A, delta_B 41 points each over [-0.15, 0.15],
    5 rho, two are degenerate under OPENBLAS_CORETYPE=Haswell with numpy's AVX-512 kernels
    off (an AVX2-only machine's rounding): (rho None, delta_A = -0.045, delta_B = -0.1275)
    and (rho 1, delta_A = 0.12, delta_B = 0.015), indices (14, 3) and (36, 22) of the
    41-point axes; a sign decided without a tolerance there fails the run.  This sweep keeps
    those two values of each axis (the same floats, from the same linspace) and both rho
    values: 8 scenarios, the same grid (which decides the continuation path).  Every grid point's stability equals LAPACK
    eigenvalues of F(s) at that point (independent of the candidates and of Brent's
    method), away from rounding distance of a boundary.
    """
    import h5py
    import yaml
    from typer.testing import CliRunner

    from ocmsweep.cli import app
    from ocmsweep.core.stability import spectral_abscissa

    dA, dB, rhos = _D41[[14, 36]], _D41[[3, 22]], [None, 1.0]
    cfg = {"name": "issue20", "model": dict(zip("ABC", TWO_STATE)),
           "sweep": {"nu_x": {"log": [1e-2, 1e2], "num": 101},
                     "nu_y": {"log": [1e-2, 1e2], "num": 101},
                     "delta_A": dA.tolist(), "delta_B": dB.tolist(), "rho": rhos}}
    path = tmp_path / "issue20.yaml"
    path.write_text(yaml.safe_dump(cfg))
    res = CliRunner().invoke(app, ["region", str(path), "--out", str(tmp_path / "out"),
                                   "--jobs", "2", "--no-plot", "--no-progress", "--json"])
    assert res.exit_code == 0, res.output
    with h5py.File(tmp_path / "out" / "issue20.h5") as f:
        stable, bounds = f["stable"][()].astype(bool), f["s_boundaries"][()]
    assert stable.shape == (2, 2, 2, 101, 101)
    m = LinearModel.from_matrices(*TWO_STATE)
    n_checked = 0
    for i, j, k in np.ndindex(2, 2, 2):
        d = _design(m, rhos[k])
        cl = asymptotic_closed_loop(d, perturb(m, delta_A=dA[i], delta_B=dB[j]))
        F = cl.F_0[None] + S_GRID.ravel()[:, None, None] * cl.F_1[None]
        alpha = np.maximum(spectral_abscissa(F), spectral_abscissa(d.A_ref)).reshape(S_GRID.shape)
        b = bounds[i, j, k][np.isfinite(bounds[i, j, k])]
        far = np.all(np.abs(S_GRID[..., None] - b) > BOUNDARY_RTOL * b, axis=-1)
        far &= np.abs(alpha) > 1e-12
        np.testing.assert_array_equal(stable[i, j, k][far], (alpha < 0)[far])
        n_checked += far.sum()
    assert n_checked > 0.99 * stable.size
    assert stable.any() and not stable.all()


# --- other CPU kernels, in subprocesses -----------------------------------------------------

CORETYPES = ("Haswell", "SkylakeX", "Sandybridge", "Nehalem", "Prescott")


def _avx512_features() -> str:
    """numpy's dispatched features above X86_V3 (AVX2): disabling them leaves the kernels an
    AVX2-only CPU runs."""
    from numpy._core._multiarray_umath import __cpu_dispatch__
    return " ".join(f for f in __cpu_dispatch__ if f == "X86_V4" or f.startswith("AVX512"))


def _run(env_extra: dict, out: Path):
    env = {**os.environ, **env_extra}
    res = subprocess.run([sys.executable, __file__, str(out)], env=env, capture_output=True,
                         text=True, timeout=600)
    return res


@pytest.mark.slow
def test_decisions_equal_on_every_cpu_kernel(native, tmp_path):
    envs = {f"OPENBLAS_CORETYPE={c}": {"OPENBLAS_CORETYPE": c} for c in CORETYPES}
    envs["AVX2 (Haswell, numpy AVX-512 off)"] = {"OPENBLAS_CORETYPE": "Haswell",
                                                  "NPY_DISABLE_CPU_FEATURES": _avx512_features()}
    names = list(envs)
    with ThreadPoolExecutor(2) as pool:
        results = list(pool.map(lambda i: _run(envs[names[i]], tmp_path / f"{i}.json"),
                                range(len(names))))
    ran, diffs = [], []
    for i, (name, res) in enumerate(zip(names, results)):
        if res.returncode == -signal.SIGILL:          # kernel this CPU cannot execute
            continue
        assert res.returncode == 0, f"{name}: {res.stderr[-2000:]}"
        got = json.loads((tmp_path / f"{i}.json").read_text())
        info = got.pop("_runtime")
        if "NPY_DISABLE_CPU_FEATURES" in envs[name]:
            assert not info["X86_V4"], f"{name}: numpy still dispatches AVX-512"
        assert info["openblas"], f"{name}: no OpenBLAS found"
        ran.append(f"{name} -> {info['openblas']}")
        diffs += _differences(native, got, name)
    assert len(ran) >= 3, ran
    assert not diffs, "\n".join(diffs[:40])


def _runtime_info() -> dict:
    from numpy._core._multiarray_umath import __cpu_features__
    from threadpoolctl import threadpool_info
    return {"X86_V4": bool(__cpu_features__.get("X86_V4")),
            "openblas": sorted({i.get("architecture", "?") for i in threadpool_info()
                                if i.get("internal_api") == "openblas"})}


if __name__ == "__main__":
    import scipy.linalg  # noqa: F401  (load scipy's OpenBLAS before reporting it)
    rec = records()
    rec["_runtime"] = _runtime_info()
    Path(sys.argv[1]).write_text(json.dumps(rec))
