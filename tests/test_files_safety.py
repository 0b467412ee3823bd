"""What a run leaves on disk.

* results honour the umask (not ``tempfile.mkstemp``'s 0600 mode of the temporary file);
* a temporary file left by a kill during the final write is removed by the next run;
* bad input is refused before the output directory is created;
* an internal error that a resume could not fix leaves no partial folder (a dead worker,
  which a resume can fix, keeps it);
* killing the main process (SIGKILL) leaves no worker process running.
"""

import importlib
import os
import signal
import stat
import subprocess
import sys
import textwrap
import time
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from conftest import CONFIGS
from typer.testing import CliRunner

from ocmsweep.cli import app
from ocmsweep.errors import OcmSweepError
from ocmsweep.io.hdf5 import atomic_path, remove_stale_temps
from ocmsweep.workflows.region import region

region_mod = importlib.import_module("ocmsweep.workflows.region")   # the module, not the function

runner = CliRunner()

SCALAR = {"name": "s", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
          "sweep": {"nu_x": {"log": [0.1, 10.0], "num": 5}, "nu_y": {"log": [0.1, 10.0], "num": 5}}}


def _cfg(tmp_path, data, name="c.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def _mode(p):
    return stat.S_IMODE(os.stat(p).st_mode)


@pytest.fixture
def umask():
    old = os.umask(0o022)
    os.umask(old)

    def set_(mask):
        os.umask(mask)
    yield set_
    os.umask(old)


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077])
def test_results_honour_the_umask(tmp_path, umask, mask):
    umask(mask)
    out = tmp_path / "o"
    res = runner.invoke(app, ["region", str(_cfg(tmp_path, SCALAR)), "--out", str(out)])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["model", "export", str(_cfg(tmp_path, SCALAR)), "--out", str(out),
                              "--format", "npz"])
    assert res.exit_code == 0, res.output
    files = sorted(out.iterdir())
    assert {p.suffix for p in files} == {".h5", ".png", ".npz"}
    for p in files:                       # what open(..., "w") would create under this umask
        assert _mode(p) == 0o666 & ~mask, (p.name, oct(_mode(p)))


def test_temp_left_by_a_kill_during_the_final_write_is_removed(tmp_path):
    """A real process is SIGKILLed inside ``atomic_path``; the next run removes its temp file."""
    out = tmp_path / "o"
    out.mkdir()
    script = textwrap.dedent(f"""
        import time
        from ocmsweep.io.hdf5 import atomic_path
        with atomic_path({str(out / "s.h5")!r}) as tmp:
            tmp.write_bytes(b"half-written")
            print(tmp, flush=True)
            time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    tmp = Path(proc.stdout.readline().strip())
    assert tmp.exists() and tmp.parent == out and tmp.name.startswith(".s.tmp-")
    # a live writer's temp file is never touched
    assert remove_stale_temps(out / "s.h5") == [] and tmp.exists()
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert tmp.exists() and not (out / "s.h5").exists()       # what the kill leaves behind
    res = runner.invoke(app, ["region", str(_cfg(tmp_path, SCALAR)), "--out", str(out), "--no-plot"])
    assert res.exit_code == 0, res.output
    assert not tmp.exists()
    assert sorted(p.name for p in out.iterdir()) == ["s.h5"]
    with h5py.File(out / "s.h5") as f:
        assert f["stable"].shape == (5, 5)


def test_stale_temp_cleanup_only_touches_this_target(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()                                          # a pid that no longer runs
    mine = tmp_path / f".s.tmp-{dead.pid}-0123abcd.h5"
    other_target = tmp_path / f".t.tmp-{dead.pid}-0123abcd.h5"
    live = tmp_path / f".s.tmp-{os.getpid()}-0123abcd.h5"
    unrelated = tmp_path / ".s.tmp-notapid.h5"
    for p in (mine, other_target, live, unrelated):
        p.write_text("x")
    assert remove_stale_temps(tmp_path / "s.h5") == [mine]
    assert other_target.exists() and live.exists() and unrelated.exists()


def test_atomic_path_leaves_nothing_on_error(tmp_path):
    with pytest.raises(RuntimeError):
        with atomic_path(tmp_path / "r.h5") as tmp:
            tmp.write_text("partial")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


BAD = {
    "region": ({**SCALAR, "sweep": {"nu_x": [-1.0]}}, ["region"]),
    "delay-margin": ({**SCALAR, "sweep": {"diagonal": True, "nu_x": [0.0]}}, ["delay-margin"]),
    "flutter": ({**SCALAR}, ["flutter"]),                          # not a built-in ASE model
    "flutter-wing": ({"name": "w", "model": {"builtin": "wing", "parameters": {
        "speed": 100.0, "density": 1.225}}, "flutter": {"density": 1.225}}, ["flutter"]),
    "transient": ({**SCALAR}, ["transient"]),                      # no transient section
    "model-export": ({**SCALAR, "plant": {"A": [[1.0, 2.0]]}}, ["model", "export"]),
    "flutter-suppression": ({**SCALAR}, ["flutter-suppression"]),
    "simulate": ({**SCALAR}, ["simulate"]),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_validation_happens_before_the_output_directory_is_created(tmp_path, case):
    data, cmd = BAD[case]
    out = tmp_path / "new" / "out"
    res = runner.invoke(app, [*cmd, str(_cfg(tmp_path, data)), "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert len(res.stderr.splitlines()) == 1 and res.stderr.startswith("error: ")
    assert not (tmp_path / "new").exists()


def test_internal_error_leaves_no_partial_folder(tmp_path, monkeypatch):
    real = region_mod.run_region

    def broken(cfg, *, on_chunk, **kw):           # one chunk saved, then a bug
        def save_then_fail(cid, out):
            on_chunk(cid, out)
            raise ZeroDivisionError("a bug, not the user's input")
        return real(cfg, on_chunk=save_then_fail, **kw)

    monkeypatch.setattr(region_mod, "run_region", broken)
    with pytest.raises(ZeroDivisionError):
        region(config=CONFIGS / "two_state_perturbations.yaml", out_dir=tmp_path, jobs=1,
               chunk_size=2, plot=False)
    assert list(tmp_path.iterdir()) == []          # no <name>.h5.partial, no result


def test_dead_worker_keeps_the_partial_folder_for_resume(tmp_path, monkeypatch):
    real = region_mod.run_region
    cfg = CONFIGS / "two_state_perturbations.yaml"

    def worker_dies(cfg, *, on_chunk, **kw):
        def save_then_die(cid, out):
            on_chunk(cid, out)
            raise BrokenProcessPool("A task has failed to un-serialize / worker was killed")
        return real(cfg, on_chunk=save_then_die, **kw)

    monkeypatch.setattr(region_mod, "run_region", worker_dies)
    with pytest.raises(OcmSweepError, match="--resume") as err:
        region(config=cfg, out_dir=tmp_path / "a", jobs=1, chunk_size=2, plot=False)
    assert "\n" not in str(err.value)
    partial = tmp_path / "a" / "two_state_perturbations.h5.partial"
    assert partial.is_dir()
    monkeypatch.setattr(region_mod, "run_region", real)
    resumed = region(config=cfg, out_dir=tmp_path / "a", jobs=1, chunk_size=2, plot=False,
                     resume=True)
    fresh = region(config=cfg, out_dir=tmp_path / "b", jobs=1, chunk_size=2, plot=False)
    assert not partial.exists()
    with h5py.File(resumed.h5_path) as fa, h5py.File(fresh.h5_path) as fb:
        np.testing.assert_array_equal(fa["spectral_abscissa"][()], fb["spectral_abscissa"][()])


# --- SIGKILL of the main process -----------------------------------------------------------

def _children(pid):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d))
    return out


def _running(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")                 # a zombie has exited


def _cmdline(pid):
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_sigkill_of_the_main_process_leaves_no_worker_running(tmp_path):
    """loky alone leaves orphaned workers running (measured: still alive 30 s after the kill);
    the engine's worker initializer makes each of them exit within a second or so."""
    data = {"name": "slow", "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
            "sweep": {"nu_x": {"log": [1e-2, 1e2], "num": 201}, "nu_y": {"log": [1e-2, 1e2], "num": 201},
                      "delta_A": {"linear": [-0.2, 0.2], "num": 400}}}
    code = "import sys; from ocmsweep.cli import main; sys.argv[0] = 'ocmsweep'; main()"
    proc = subprocess.Popen([sys.executable, "-c", code, "region", str(_cfg(tmp_path, data)),
                             "--out", str(tmp_path / "o"), "--jobs", "2", "--no-plot"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        workers = []
        while time.monotonic() < deadline and len(workers) < 2:
            workers = [k for k in _children(proc.pid) if "LokyProcess" in _cmdline(k)]
            time.sleep(0.2)
        assert len(workers) == 2, "the run never started its 2 workers"
        time.sleep(1.0)                            # let them pick up chunks
        everything = set(_children(proc.pid))      # workers and loky's resource trackers
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline and any(_running(k) for k in everything):
        time.sleep(0.2)
    survivors = [k for k in everything if _running(k)]
    for k in survivors:                            # never leave them behind, even on failure
        os.kill(k, signal.SIGKILL)
    assert survivors == [], [_cmdline(k) for k in survivors]
