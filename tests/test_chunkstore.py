"""Resumable sweeps: SIGKILL, Ctrl-C, refusal of foreign or mismatched files."""

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
import yaml
from conftest import CONFIGS
from test_sweep import _assert_same_file
from typer.testing import CliRunner

from ocmsweep.cli import app

runner = CliRunner()


def _long_config(tmp_path, name="long"):
    """144 scenarios of the Eq. (29) system: a few seconds of work in one process."""
    cfg = yaml.safe_load((CONFIGS / "two_state_perturbations.yaml").read_text())
    cfg["name"] = name
    cfg["sweep"]["delta_A"] = {"linear": [0.0, 0.1], "num": 12}
    cfg["sweep"]["delta_B"] = {"linear": [-0.02, -0.12], "num": 12}
    cfg["sweep"]["nu_x"] = cfg["sweep"]["nu_y"] = {"log": [1e-3, 1e3], "num": 161}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def _start(cfg, out, *extra):
    return subprocess.Popen([sys.executable, "-m", "ocmsweep", "region", str(cfg), "--out", str(out),
                             "--jobs", "1", "--chunk-size", "4", "--no-plot", "--no-progress", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_chunks(partial, n, proc, timeout=120):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if partial.exists() and len(list(partial.glob("chunk_*.json"))) >= n:
            return
        if proc.poll() is not None:
            pytest.fail(f"sweep ended early: {proc.stderr.read()}")
        time.sleep(0.05)
    pytest.fail("no chunks appeared")


@pytest.mark.slow
def test_sigkill_then_resume_equals_uninterrupted(tmp_path):
    cfg = _long_config(tmp_path)
    out = tmp_path / "out"
    result = out / "long.h5"
    partial = out / "long.h5.partial"
    proc = _start(cfg, out)
    _wait_for_chunks(partial, 3, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not result.exists()                       # never a half-written result file
    saved = len(list(partial.glob("chunk_*.json")))
    assert saved >= 3
    res = runner.invoke(app, ["region", str(cfg), "--out", str(out), "--jobs", "2", "--chunk-size",
                              "4", "--no-plot", "--resume", "--json"])
    assert res.exit_code == 0, res.output
    assert not partial.exists()
    with h5py.File(result) as f:                     # readable, complete
        assert f["spectral_abscissa"].shape == (12, 12, 161, 161)
    ref = runner.invoke(app, ["region", str(cfg), "--out", str(tmp_path / "ref"), "--jobs", "2",
                              "--no-plot", "--json"])
    assert ref.exit_code == 0
    _assert_same_file(result, tmp_path / "ref" / "long.h5")


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_with_resume_hint(tmp_path):
    cfg = _long_config(tmp_path, "ctrlc")
    out = tmp_path / "out"
    proc = _start(cfg, out)
    _wait_for_chunks(out / "ctrlc.h5.partial", 1, proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert err.strip().startswith("error: region: interrupted;") and "--resume" in err
    assert len(err.strip().splitlines()) == 1
    assert not (out / "ctrlc.h5").exists()


def test_resume_refuses_a_different_config(tmp_path):
    cfg = _long_config(tmp_path, "diff")
    out = tmp_path / "out"
    partial = out / "diff.h5.partial"
    partial.mkdir(parents=True)
    (partial / "manifest.json").write_text('{"format": "ocmsweep-chunks-2", "config_sha256": "x", "n_items": 144, "chunk_size": 4, "n_chunks": 36}')
    res = runner.invoke(app, ["region", str(cfg), "--out", str(out), "--resume"])
    assert res.exit_code == 2
    assert res.stderr.startswith("error: --resume: the partial results in") and "different config" in res.stderr
    assert (partial / "manifest.json").exists()      # left as it was


@pytest.mark.parametrize("kind", ["corrupt", "foreign", "other_config"])
def test_resume_refuses_bad_result_files(tmp_path, kind):
    out = tmp_path / "out"
    out.mkdir()
    target = out / "two_state.h5"
    if kind == "corrupt":
        target.write_bytes(b"\x89HDF\r\n\x1a\n garbage")
    elif kind == "foreign":
        with h5py.File(target, "w") as f:
            f["x"] = np.arange(3)
    else:
        with h5py.File(target, "w") as f:
            f.attrs["config_sha256"] = "0" * 64
            f.attrs["summary_json"] = "{}"
    before = target.read_bytes()
    res = runner.invoke(app, ["region", str(CONFIGS / "two_state.yaml"), "--out", str(out), "--resume"])
    assert res.exit_code == 2
    assert res.stderr.startswith("error: --resume:") and len(res.stderr.strip().splitlines()) == 1
    assert target.read_bytes() == before


def test_resume_of_a_complete_file_computes_nothing(tmp_path):
    args = ["region", str(CONFIGS / "two_state.yaml"), "--out", str(tmp_path), "--json", "--no-plot"]
    first = runner.invoke(app, args)
    mtime = os.stat(tmp_path / "two_state.h5").st_mtime_ns
    again = runner.invoke(app, args + ["--resume"])
    assert again.exit_code == 0 and again.stdout == first.stdout
    assert os.stat(tmp_path / "two_state.h5").st_mtime_ns == mtime


def test_read_only_output_directory(tmp_path):
    target = "/proc/self"      # exists, and not writable even by root
    if os.access(target, os.W_OK):
        try:
            open(os.path.join(target, "probe"), "w").close()
            pytest.skip("/proc/self is writable here")
        except OSError:
            pass
    res = runner.invoke(app, ["region", str(CONFIGS / "two_state.yaml"), "--out", target])
    assert res.exit_code == 2
    assert res.stderr.startswith("error: --out: output directory '/proc/self' is not writable")
