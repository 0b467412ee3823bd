"""Backends, chunking and determinism of scenario sweeps."""

import h5py
import numpy as np
import pytest
from conftest import CONFIGS
from typer.testing import CliRunner

from ocmsweep.cli import app
from ocmsweep.config.spec import load_config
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
