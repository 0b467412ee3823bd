"""One writer per result; a second run refuses at once and touches nothing."""

import json
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import time

import h5py
import pytest
from test_chunkstore import _long_config, _start, _wait_for_chunks

from ocmsweep.errors import ConfigError
from ocmsweep.sweeps.lock import lock_path, result_lock


def test_second_holder_is_refused_with_the_owner_named(tmp_path):
    target = tmp_path / "r.h5"
    with result_lock(target) as lk:
        info = json.loads(lk.read_text())
        assert info["pid"] == os.getpid() and info["result"] == str(target)
        with pytest.raises(ConfigError, match=rf"pid {os.getpid()} on .*started"):
            with result_lock(target):
                pass
    assert not lock_path(target).exists()            # released and removed by its owner
    with result_lock(target):                         # and free again
        pass


def _hold(target, ready):
    with result_lock(target):
        ready.set()
        time.sleep(120)            # killed by the test long before


def test_lock_dies_with_its_owner(tmp_path):
    """flock is dropped by the kernel when the holder is killed (kill -9): no stale lock."""
    target = tmp_path / "r.h5"
    ctx = mp.get_context("spawn")
    ready = ctx.Event()            # set by the child; nobody waits on an event it could die in
    child = ctx.Process(target=_hold, args=(str(target), ready))
    child.start()
    try:
        assert ready.wait(60)
        with pytest.raises(ConfigError, match=rf"pid {child.pid} "):
            with result_lock(target):
                pass
        os.kill(child.pid, signal.SIGKILL)
        child.join(30)
        assert lock_path(target).exists()            # the file stays, the lock does not
        with result_lock(target):
            pass
    finally:
        if child.is_alive():
            child.kill()
        child.join(30)


@pytest.mark.slow
@pytest.mark.parametrize("second", [[], ["--resume"]])
def test_two_concurrent_runs_of_the_same_result(tmp_path, second):
    """The second run exits 2 at once naming the first; the first finishes untouched."""
    cfg = _long_config(tmp_path, "twice")
    out = tmp_path / "out"
    partial = out / "twice.h5.partial"
    first = _start(cfg, out)
    try:
        _wait_for_chunks(partial, 1, first)
        t0 = time.time()
        other = subprocess.run([sys.executable, "-m", "ocmsweep", "region", str(cfg), "--out",
                                str(out), "--no-plot", "--no-progress", *second],
                               capture_output=True, text=True, timeout=120)
        assert other.returncode == 2, other.stderr
        lines = other.stderr.strip().splitlines()
        assert len(lines) == 1, other.stderr
        assert lines[0].startswith("error: --out: ") and f"pid {first.pid} " in lines[0]
        assert "being written by another ocmsweep run" in lines[0]
        assert time.time() - t0 < 60                  # at once: no computing before refusing
        assert partial.is_dir() and list(partial.glob("chunk_*.json"))
        _, err = first.communicate(timeout=600)
        assert first.returncode == 0, err
    finally:
        if first.poll() is None:
            first.kill()
    assert not partial.exists() and not lock_path(out / "twice.h5").exists()
    with h5py.File(out / "twice.h5") as f:
        assert f["spectral_abscissa"].shape == (12, 12, 161, 161)
