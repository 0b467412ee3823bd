"""Backends, chunking and determinism of scenario sweeps."""

import dataclasses

import h5py
import numpy as np
import pytest
from conftest import CONFIGS
from typer.testing import CliRunner

from ocmsweep.cli import app
from ocmsweep.config.spec import load_config, parse_config
from ocmsweep.sweeps.engine import Backend, make_chunks
from ocmsweep.core.ocm import design_ocm
from ocmsweep.sweeps.region import (build_region_task, evaluate_region_scenario, run_region,
                                    scenario_grid)
from ocmsweep.workflows.region import region

runner = CliRunner()
IGNORED_ATTRS = {"created_utc"}


def _datasets(path):
    with h5py.File(path) as f:
        data = {k: f[k][()] for k in f}
        attrs = {k: v for k, v in f.attrs.items() if k not in IGNORED_ATTRS}
    return data, attrs


def _assert_same_file(a, b):
    da, aa = _datasets(a)
    db, ab = _datasets(b)
    assert sorted(da) == sorted(db)
    for k in da:
        np.testing.assert_array_equal(da[k], db[k], err_msg=k)   # bit-identical (NaN == NaN)
    assert aa == ab


def test_make_chunks_cover_everything_once():
    for n, size in [(1, None), (10, 3), (144, None), (7, 100)]:
        chunks = make_chunks(n, chunk_size=size, workers=2)
        assert [i for c in chunks for i in c] == list(range(n))


def _busiest_worker(chunks, workers):
    """Items run by the busiest worker when each chunk (in order) goes to the first free
    worker, every item taking the same time (an event simulation, independent of engine)."""
    import heapq
    free = [(0, k) for k in range(workers)]            # (time the worker is free, worker)
    for c in chunks:
        t, k = heapq.heappop(free)
        heapq.heappush(free, (t + len(c), k))
    return max(t for t, _ in free)


@pytest.mark.parametrize("n, workers", [(21, 2), (9, 2), (13, 2), (144, 2), (100, 4), (5, 1),
                                        (2, 2), (1000, 2), (37, 3)])
def test_default_chunks_balance_the_workers(n, workers):
    """Default chunks: contiguous, uniform size (the resume layout), about four per worker at
    most, and no worse balanced than the former ceil(n / 4 workers) size; 21 scenarios on
    2 workers: the busiest runs 11, not 12 (chunks of 3)."""
    chunks = make_chunks(n, workers=workers)
    assert [i for c in chunks for i in c] == list(range(n))
    size = len(chunks[0])
    assert all(len(c) == size for c in chunks[:-1]) and 0 < len(chunks[-1]) <= size
    former = max(1, -(-n // (4 * workers)))
    assert size <= former
    assert _busiest_worker(chunks, workers) <= _busiest_worker(make_chunks(
        n, chunk_size=former, workers=workers), workers)
    assert _busiest_worker(chunks, workers) >= -(-n // workers)
    if (n, workers) == (21, 2):
        assert _busiest_worker(chunks, workers) == 11


@pytest.mark.parametrize("jobs, chunk_size", [(2, None), (2, 1), (1, 4), (2, 5)])
def test_bit_identical_whatever_jobs_and_chunking(tmp_path, jobs, chunk_size):
    ref = region(config=CONFIGS / "two_state_perturbations.yaml", out_dir=tmp_path / "ref",
                 jobs=1, plot=False)
    run = region(config=CONFIGS / "two_state_perturbations.yaml", out_dir=tmp_path / "x",
                 jobs=jobs, chunk_size=chunk_size, plot=False)
    _assert_same_file(ref.h5_path, run.h5_path)


@pytest.mark.slow
def test_dask_local_cluster_matches_local_backend(tmp_path):
    """A real dask.distributed LocalCluster (scheduler and 2 worker processes on loopback)."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        res = runner.invoke(app, ["region", str(CONFIGS / "two_state_ltr.yaml"), "--out",
                                  str(tmp_path / "dask"), "--backend", "dask", "--scheduler",
                                  cluster.scheduler_address, "--chunk-size", "2", "--no-plot"])
        assert res.exit_code == 0, res.output
    local = region(config=CONFIGS / "two_state_ltr.yaml", out_dir=tmp_path / "local", jobs=2,
                   plot=False)
    _assert_same_file(local.h5_path, tmp_path / "dask" / "two_state_ltr.h5")


def test_unreachable_scheduler_fails_fast(tmp_path):
    import time
    t0 = time.perf_counter()
    res = runner.invoke(app, ["region", str(CONFIGS / "two_state.yaml"), "--out", str(tmp_path),
                              "--backend", "dask", "--scheduler", "tcp://127.0.0.1:9"])
    assert res.exit_code == 2
    assert res.stderr.startswith("error: --scheduler: cannot reach the dask scheduler at tcp://127.0.0.1:9")
    assert time.perf_counter() - t0 < 15
    assert not (tmp_path / "two_state.h5").exists()


def test_dask_without_scheduler_is_an_error(tmp_path):
    res = runner.invoke(app, ["region", str(CONFIGS / "two_state.yaml"), "--out", str(tmp_path),
                              "--backend", "dask"])
    assert res.exit_code == 2 and "--scheduler" in res.stderr


@pytest.mark.parametrize("name", ["two_state_perturbations.yaml", "two_state_ltr.yaml"])
def test_shared_design_gives_the_per_scenario_results(name):
    """run_region designs once when every scenario has the same rho (a delta sweep; the
    rho sweep designs per scenario): every result equals evaluating each scenario alone
    with its own design (a task without precomputed designs), bit for bit."""
    cfg = load_config(CONFIGS / name)
    r = run_region(cfg, jobs=1)
    task, extra, _, _ = build_region_task(cfg)
    assert task.designs == ()
    params = scenario_grid(extra)
    assert len(params) > 1
    for sc, p in zip(r.scenarios, params):
        alone = evaluate_region_scenario(task, p)
        for f in dataclasses.fields(sc):
            a, b = getattr(sc, f.name), getattr(alone, f.name)
            if f.name == "lyapunov":
                assert a == b
            elif isinstance(a, np.ndarray):
                np.testing.assert_array_equal(a, b, err_msg=f.name)
            else:
                assert a == b, f.name


@pytest.mark.parametrize("name, shared", [("two_state_perturbations.yaml", True),
                                          ("two_state_ltr.yaml", False)])
def test_designs_once_per_distinct_rho(monkeypatch, name, shared):
    import ocmsweep.sweeps.region as region_mod
    calls = []

    def counting(*a, **kw):
        calls.append(kw.get("rho"))
        return design_ocm(*a, **kw)

    monkeypatch.setattr(region_mod, "design_ocm", counting)
    r = run_region(load_config(CONFIGS / name), jobs=1)
    assert len(calls) == (1 if shared else len(r.scenarios))


def test_precomputed_design_is_used_only_for_its_rho():
    cfg = load_config(CONFIGS / "two_state_ltr.yaml")
    task, extra, _, _ = build_region_task(cfg)
    p0, p1 = scenario_grid(extra)[:2]
    assert p0["rho"] != p1["rho"]
    first = evaluate_region_scenario(task, p0)
    # a design for p0's rho, planted as if computed ahead: p1 (another rho) ignores it
    rho0 = None if np.isinf(p0["rho"]) else p0["rho"]
    w = task.weights
    d0 = design_ocm(task.model, Q_lqr=w.Q_lqr, R_lqr=w.R_lqr, Q_est=w.Q_est, R_est=w.R_est,
                    Q_lyap=w.Q_lyap, rho=rho0, G_x=w.G_x, A_ref=w.A_ref)
    planted = dataclasses.replace(task, designs=((rho0, d0),))
    np.testing.assert_array_equal(evaluate_region_scenario(planted, p0).L, first.L)
    np.testing.assert_array_equal(evaluate_region_scenario(planted, p1).L,
                                  evaluate_region_scenario(task, p1).L)
    assert not np.array_equal(first.L, evaluate_region_scenario(task, p1).L)


def test_run_region_completed_chunks_are_not_recomputed():
    cfg = load_config(CONFIGS / "two_state_perturbations.yaml")
    full = run_region(cfg, jobs=1, chunk_size=2)
    seen = []
    partial = {0: full.scenarios[0:2]}
    again = run_region(cfg, backend=Backend("loky", jobs=1), chunk_size=2, completed=partial,
                       on_chunk=lambda cid, out: seen.append(cid))
    assert sorted(seen) == [1, 2]
    np.testing.assert_array_equal(again.spectral_abscissa, full.spectral_abscissa)


def _padded_two_state_config(n_extra=18, seed=0):
    """The Fig. 5 two-state plant (Eq. 29 perturbation) plus ``n_extra`` stable, randomly
    coupled modes: 20 states, so A_cl∞'s plant/observer block has N = 40 and the large-model
    (modal continuation) abscissa path runs; the seed keeps one stability boundary."""
    import scipy.linalg as sla
    rng = np.random.default_rng(seed)
    E = rng.standard_normal((n_extra, n_extra)) / np.sqrt(n_extra) - 1.5 * np.eye(n_extra)
    A = sla.block_diag(np.array([[1.0, 2.0], [1.0, 0.5]]), E)
    B = np.vstack([[[1.0], [0.0]], 0.3 * rng.standard_normal((n_extra, 1))])
    C = np.hstack([[[0.0, 1.0]], 0.3 * rng.standard_normal((1, n_extra))])
    return parse_config({
        "name": "padded", "model": {"A": A.tolist(), "B": B.tolist(), "C": C.tolist()},
        "plant": {"perturbation": {"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05}},
        "sweep": {"nu_x": {"log": [1e-3, 1e2], "num": 41}, "nu_y": {"log": [1e-3, 1e2], "num": 41},
                  "delta_B": [-0.05, -0.1]}})


def test_large_model_abscissa_and_mask_equal_the_lapack_path():
    """20-state model, 41 x 41 grid, 2 scenarios: the fast abscissa equals LAPACK at every
    grid point (1e-9), the exact-interval mask equals LAPACK's sign everywhere, intervals and
    boundaries are bit-identical, and skipping the grid changes nothing else."""
    cfg = _padded_two_state_config()
    fast = run_region(cfg, jobs=1)
    ref = run_region(cfg, jobs=1, abscissa_method="eig")
    bare = run_region(cfg, jobs=1, grid_abscissa=False)
    assert all(sc.s_boundaries.size == 1 for sc in fast.scenarios)
    assert 0.2 < fast.stable.mean() < 0.95          # both sides of the boundary on the grid
    np.testing.assert_allclose(fast.spectral_abscissa, ref.spectral_abscissa, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(fast.stable, ref.spectral_abscissa < 0)
    np.testing.assert_array_equal(fast.stable, fast.spectral_abscissa < 0)
    assert bare.spectral_abscissa is None
    np.testing.assert_array_equal(bare.stable, fast.stable)
    for a, b, c in zip(fast.scenarios, ref.scenarios, bare.scenarios):
        for attr in ("s_stable", "s_boundaries", "nu_critical", "boundary_nu_y"):
            np.testing.assert_array_equal(getattr(a, attr), getattr(b, attr), err_msg=attr)
            np.testing.assert_array_equal(getattr(a, attr), getattr(c, attr), err_msg=attr)


@pytest.mark.parametrize("name", ["two_state_perturbations.yaml", "two_state_ltr.yaml",
                                  "scalar.yaml"])
def test_exact_mask_equals_abscissa_sign_at_every_grid_point(name):
    """The stable mask from the exact s-intervals (and a Hurwitz A_ref) equals the sign of
    the independently computed spectral-abscissa map at every grid point."""
    r = run_region(load_config(CONFIGS / name), jobs=1)
    np.testing.assert_array_equal(r.stable, r.spectral_abscissa < 0)
    assert r.stable.any()


def test_named_adapt_mask_resolves_in_the_region_task():
    """design.adapt_mask by state and group names (G_x of Eq. 50) equals the same mask by
    indices, in the task and in the whole sweep's results."""
    base = {"name": "named", "model": {"A": [[1, 2, 0], [1, 0.5, 0], [0, 0, -1]],
                                       "B": [[1], [0], [0.5]], "C": [[0, 1, 0]],
                                       "state_names": ["x1", "x2", "x3"],
                                       "groups": {"states": {"rigid": ["x1", "x2"]}}},
            "sweep": {"nu_x": {"log": [1e-2, 1e2], "num": 5}, "delta_B": [0.0, -0.1]}}
    by_name = parse_config({**base, "design": {"adapt_mask": ["rigid"]}})
    by_index = parse_config({**base, "design": {"adapt_mask": [1, 1, 0]}})
    np.testing.assert_array_equal(build_region_task(by_name)[0].weights.G_x, np.diag([1.0, 1.0, 0.0]))
    a, b = run_region(by_name, jobs=1), run_region(by_index, jobs=1)
    np.testing.assert_array_equal(a.spectral_abscissa, b.spectral_abscissa)
    for x, y in zip(a.scenarios, b.scenarios):
        np.testing.assert_array_equal(x.s_boundaries, y.s_boundaries)
