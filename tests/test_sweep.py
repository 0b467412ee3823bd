"""Backends, chunking and determinism of scenario sweeps."""

import h5py
import numpy as np
import pytest
from conftest import CONFIGS
from typer.testing import CliRunner

from ocmsweep.cli import app
from ocmsweep.config.spec import load_config, parse_config
from ocmsweep.sweeps.engine import Backend, make_chunks
from ocmsweep.sweeps.region import run_region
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
