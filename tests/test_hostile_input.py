"""Hostile input: one test (at least) per class of failure.

1 data loss on export · 2 files outside the output · 3 hangs · 4 memory · 5 tracebacks ·
6 nonsense accepted · 7 messages that do not name the thing.  Each CLI case checks the
error contract: exit status 2, exactly one line ``error: <key>: ...`` on stderr.
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import scipy.io
import yaml
from typer.testing import CliRunner

import ocmsweep as ocm
from ocmsweep.cli import app
from ocmsweep.config.limits import Resources
from ocmsweep.errors import ConfigError
from ocmsweep.sweeps import engine
from ocmsweep.sweeps.budget import check_fixed_steps

runner = CliRunner()
ROOT = Path(__file__).resolve().parent.parent
SCALAR = {"name": "scalar", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
          "sweep": {"nu_x": {"log": [1e-3, 1e3], "num": 5}, "nu_y": {"log": [1e-3, 1e3], "num": 5}}}
SIM = {"name": "s", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
       "simulation": {"defaults": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
                                   "t_final": 2.0},
                      "cases": [{"name": "a", "nu": 0.0}]}}


@pytest.fixture(autouse=True)
def _bounded_in_time():
    """Every case here must end: a regression to a hang fails after 240 s instead of blocking
    (generous: the machine may be shared; the hang cases assert their own seconds too)."""
    def boom(*_):
        raise TimeoutError("hung: a hostile-input case did not end")
    old = signal.signal(signal.SIGALRM, boom)
    signal.alarm(240)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


def _cfg(path: Path, data: dict, name: str = "c.yaml") -> Path:
    p = path / name
    p.write_text(yaml.safe_dump(data))
    return p


def _refused(res, key: str):
    """The error contract: exit 2, one stderr line naming ``key``, nothing on stdout."""
    assert res.exit_code == 2, (res.exit_code, res.stdout, res.stderr)
    assert res.stderr.count("\n") == 1, res.stderr
    assert res.stderr.startswith(f"error: {key}"), res.stderr
    assert res.stdout == ""
    return res.stderr


def _digest(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


# ---- 1. data loss on export ---------------------------------------------------------------------

def test_export_config_to_a_named_mat_leaves_the_default_file_alone(tmp_path):
    res_dir = tmp_path / "res"
    assert runner.invoke(app, ["export", str(ROOT / "configs/scalar.yaml"), "-o",
                               str(res_dir)]).exit_code == 0
    before = _digest(res_dir / "scalar_models.mat")
    res = runner.invoke(app, ["export", str(ROOT / "configs/scalar.yaml"), "-o",
                              str(res_dir / "custom.mat")])
    assert res.exit_code == 0 and res.stdout == f"wrote {res_dir / 'custom.mat'}\n"
    assert _digest(res_dir / "scalar_models.mat") == before        # untouched
    # the paper's scalar LQR gain, Eqs. (19)-(21): k_lqr = 1.3874
    assert scipy.io.loadmat(res_dir / "custom.mat")["design_K_lqr"].round(4).tolist() == [[1.3874]]
    assert sorted(p.name for p in res_dir.iterdir()) == ["custom.mat", "scalar_models.mat"]


def test_export_to_a_mat_that_is_a_directory_names_it_and_leaves_nothing(tmp_path):
    (tmp_path / "res" / "custom.mat").mkdir(parents=True)
    res = runner.invoke(app, ["export", str(ROOT / "configs/scalar.yaml"), "-o",
                              str(tmp_path / "res" / "custom.mat")])
    assert "custom.mat' is a directory" in _refused(res, "--out")
    assert [p.name for p in (tmp_path / "res").iterdir()] == ["custom.mat"]


def test_simulation_case_named_sim_would_overwrite_the_overview(tmp_path):
    data = json.loads(json.dumps(SIM))
    data["simulation"]["cases"][0]["name"] = "sim"
    res = runner.invoke(app, ["simulate", str(_cfg(tmp_path, data)), "-o", str(tmp_path / "o")])
    assert "'sim' is reserved" in _refused(res, "simulation.cases.0.name")
    assert not (tmp_path / "o").exists()


def test_check_targets_refuses_a_path_named_twice(tmp_path):
    from ocmsweep.io.hdf5 import check_targets
    with pytest.raises(ConfigError, match="would be written twice"):
        check_targets([tmp_path / "a.png", tmp_path / "b.h5", tmp_path / "." / "a.png"])


def test_export_keeps_user_datasets_named_attrs_and_meta(tmp_path):
    with h5py.File(tmp_path / "u.h5", "w") as f:
        f["attrs"] = np.arange(3.0)
        f["meta"] = np.ones(2)
        f.attrs["kind"] = "mine"
    res = runner.invoke(app, ["export", str(tmp_path / "u.h5")])
    assert res.exit_code == 0, res.stderr
    m = scipy.io.loadmat(tmp_path / "u.mat", simplify_cells=True)
    assert m["attrs_2"].tolist() == [0.0, 1.0, 2.0] and m["meta_2"].tolist() == [1.0, 1.0]
    assert m["attrs"]["kind"] == "mine" and m["meta"]["attrs_2"]["h5_path"] == "/attrs"


# ---- 2. files outside the output copied into a result -------------------------------------------

def test_export_never_copies_an_external_or_virtual_file(tmp_path):
    (tmp_path / "private.txt").write_bytes(b"SECRET" * 100)
    with h5py.File(tmp_path / "ext.h5", "w") as f:
        f.create_dataset("x", shape=(600,), dtype="u1", external=[("private.txt", 0, 600)])
    with h5py.File(tmp_path / "src.h5", "w") as f:
        f["y"] = np.frombuffer(b"SECRET" * 2, dtype="u1")
    layout = h5py.VirtualLayout(shape=(12,), dtype="u1")
    layout[:] = h5py.VirtualSource(str(tmp_path / "src.h5"), "y", shape=(12,))
    with h5py.File(tmp_path / "virt.h5", "w") as f:
        f.create_virtual_dataset("v", layout)
    for name, what in (("ext", "keeps its data in an external file"),
                       ("virt", "is a virtual dataset")):
        res = runner.invoke(app, ["export", str(tmp_path / f"{name}.h5")])
        assert what in _refused(res, "RESULT")
        assert not (tmp_path / f"{name}.mat").exists()
    assert not any(b"SECRET" in p.read_bytes() for p in tmp_path.glob("*.mat"))


# ---- 3. hangs ---------------------------------------------------------------------------------

def test_fifo_config_and_fifo_model_file_are_refused_at_once(tmp_path):
    os.mkfifo(tmp_path / "c.yaml")
    t = time.monotonic()
    res = runner.invoke(app, ["region", str(tmp_path / "c.yaml")])
    assert _refused(res, str(tmp_path / "c.yaml")).endswith(
        ": the config file is a FIFO (named pipe), not a regular file; give a regular config "
        "file\n")
    os.mkfifo(tmp_path / "m.npz")
    data = dict(SCALAR, model={"file": str(tmp_path / "m.npz")})
    res = runner.invoke(app, ["region", str(_cfg(tmp_path, data, "m.yaml"))])
    assert "m.npz is a FIFO" in _refused(res, "model.file")
    assert time.monotonic() - t < 10


def test_model_hdf5_stored_externally_in_a_fifo_is_refused(tmp_path):
    os.mkfifo(tmp_path / "pipe")
    with h5py.File(tmp_path / "m.h5", "w") as f:
        f.create_dataset("A", shape=(1, 1), dtype="f8", external=[("pipe", 0, 8)])
        f["B"], f["C"] = [[-3.0]], [[1.0]]
    data = dict(SCALAR, model={"file": str(tmp_path / "m.h5")})
    res = runner.invoke(app, ["region", str(_cfg(tmp_path, data))])
    assert "external file" in _refused(res, "model.file")


@pytest.fixture
def silent_server():
    """A loopback TCP server that accepts connections and never says a word."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    yield f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    srv.close()


def test_scheduler_that_accepts_but_does_not_speak_dask(tmp_path, silent_server, monkeypatch):
    monkeypatch.setattr(engine, "CONNECT_TIMEOUT", 0.5)
    t = time.monotonic()
    res = runner.invoke(app, ["region", str(_cfg(tmp_path, SCALAR)), "-o", str(tmp_path / "o"),
                              "--backend", "dask", "--scheduler", silent_server, "--no-plot"])
    msg = _refused(res, "--scheduler")
    assert "sent no Dask handshake within 0.5 s" in msg
    assert time.monotonic() - t < 20


def test_api_flutter_speed_axis_over_the_limit_is_refused_not_run():
    t = time.monotonic()
    with pytest.raises(ConfigError, match=r"flutter.speed.num: 1e\+08 wing speeds exceeds "
                                          r"resources.max_model_evaluations"):
        ocm.flutter(ocm.models.wing("goland"), density=1.225,
                    speed={"linear": [50, 300], "num": 10 ** 8})
    assert time.monotonic() - t < 20


def test_suppression_step_budget():
    """600 s at 10 µs is 6e7 steps per run (> 1e7); the paper's 30 s at 1 ms is 3e4."""
    lim = Resources()
    assert check_fixed_steps(t_final=30.0, dt=1e-3, n_runs=3, limits=lim,
                             key="suppression.runs")["n_steps"] == 30_000
    with pytest.raises(ConfigError, match=r"suppression.runs.dt: .*6e\+07 integration steps"):
        check_fixed_steps(t_final=600.0, dt=1e-5, n_runs=1, limits=lim, key="suppression.runs")
    with pytest.raises(ConfigError, match="suppression.runs.dt: dt = 5 s is longer"):
        check_fixed_steps(t_final=2.0, dt=5.0, limits=lim, key="suppression.runs")
    with pytest.raises(ConfigError, match="suppression.runs: 2e\\+05 runs exceeds"):
        check_fixed_steps(t_final=1.0, dt=1e-3, n_runs=200_000, limits=lim,
                          key="suppression.runs")


@pytest.mark.parametrize("jobs", ["99999999999999999999999", "100000000"])
def test_huge_jobs_is_capped_before_anything_is_sized(tmp_path, jobs):
    t = time.monotonic()
    res = runner.invoke(app, ["region", str(_cfg(tmp_path, SCALAR)), "-o", str(tmp_path / "o"),
                              "--jobs", jobs, "--no-plot"])
    assert res.exit_code == 0, res.stderr
    assert time.monotonic() - t < 30
    assert engine.Backend("loky", jobs=int(jobs)).jobs == engine.cpu_count()
    assert engine.make_chunks(5, workers=10 ** 23) == [[0], [1], [2], [3], [4]]


# ---- 4. memory exhaustion ---------------------------------------------------------------------

def test_dev_zero_as_config_and_as_command_samples(tmp_path):
    res = runner.invoke(app, ["region", "/dev/zero"])
    assert "the config file is a character device" in _refused(res, "/dev/zero")
    data = json.loads(json.dumps(SIM))
    data["simulation"]["cases"][0]["command"] = {"kind": "samples", "file": "/dev/zero"}
    res = runner.invoke(app, ["simulate", str(_cfg(tmp_path, data)), "-o", str(tmp_path / "o")])
    assert "/dev/zero is a character device" in _refused(res, "simulation.cases.0.command.file")


def test_export_checks_declared_sizes(tmp_path):
    with h5py.File(tmp_path / "big.h5", "w") as f:
        for k in range(3):
            f.create_dataset(f"d{k}", shape=(3 * 2 ** 27,), dtype="f4", compression="gzip",
                             chunks=(2 ** 16,))
    res = runner.invoke(app, ["export", str(tmp_path / "big.h5")])
    assert "declares shape (402653184,)" in _refused(res, "RESULT")


@pytest.mark.parametrize("call, key", [
    (lambda m: ocm.region(m, nu_x=np.logspace(0, 1, 10 ** 6)), "sweep.nu_x"),
    (lambda m: ocm.delay_margin(m, nu={"log": [1e-3, 1e3], "num": 10 ** 9}), "sweep.nu_x.num"),
    (lambda m: ocm.simulate(m, t_final=1e9, gamma=10.0, x0=[1.0]), "simulation.cases.0.t_final"),
])
def test_api_applies_the_cli_limits_before_allocating(call, key):
    with pytest.raises(ConfigError, match=rf"^{key}: .*exceeds resources\."):
        call(([[1.0]], [[-3.0]], [[1.0]]))


# ---- 5. tracebacks ----------------------------------------------------------------------------

@pytest.mark.parametrize("make, what", [
    (lambda f: f.create_dataset("c", data=np.zeros(2, dtype=[("a", "f8"), ("b", "i4")])),
     "compound type"),
    (lambda f: f.create_dataset("r", data=f["x"].ref, dtype=h5py.ref_dtype), "object-reference"),
    (lambda f: f.create_dataset("n", data=h5py.Empty("f8")), "null dataspace"),
])
def test_export_of_unusual_hdf5_is_one_line(tmp_path, make, what):
    with h5py.File(tmp_path / "t.h5", "w") as f:
        f["x"] = 1.0
        make(f)
    assert what in _refused(runner.invoke(app, ["export", str(tmp_path / "t.h5")]), "RESULT")


def test_export_keeps_a_non_utf8_attribute_as_escapes(tmp_path):
    with h5py.File(tmp_path / "t.h5", "w") as f:
        f["x"] = 1.0
        f.attrs.create("s", np.array(b"caf\xe9"), dtype=h5py.string_dtype("utf-8"))
    assert runner.invoke(app, ["export", str(tmp_path / "t.h5")]).exit_code == 0
    assert scipy.io.loadmat(tmp_path / "t.mat", simplify_cells=True)["attrs"]["s"] == "caf\\xe9"


@pytest.fixture
def complete_region(tmp_path):
    cfg = _cfg(tmp_path, SCALAR)
    assert runner.invoke(app, ["region", str(cfg), "-o", str(tmp_path / "o"),
                               "--no-plot"]).exit_code == 0
    return cfg, tmp_path / "o" / "scalar.h5"


@pytest.mark.parametrize("attr, value, msg", [
    ("summary_json", "not json", "summary_json is not JSON"),
    ("summary_json", "{}", "summary_json.name: Field required"),
    ("summary_json", '{"name": "scalar", "sigma": "x", "axes": [], "scenarios": []}',
     "summary_json.sigma"),
    ("config_sha256", np.arange(3), "computed from a different config"),
])
def test_resume_against_a_damaged_complete_result(complete_region, attr, value, msg):
    cfg, h5 = complete_region
    with h5py.File(h5, "a") as f:
        f.attrs[attr] = value
    res = runner.invoke(app, ["region", str(cfg), "-o", str(h5.parent), "--no-plot", "--resume"])
    assert msg in _refused(res, "--resume")


def test_resume_a_genuine_complete_result_passes_the_summary_schema(complete_region):
    cfg, h5 = complete_region
    res = runner.invoke(app, ["region", str(cfg), "-o", str(h5.parent), "--no-plot", "--resume",
                              "--json"])
    assert res.exit_code == 0, res.stderr
    assert json.loads(res.stdout)["scenarios"][0]["baseline_stable"] in (True, False)


@pytest.fixture
def interrupted_region(tmp_path, monkeypatch):
    """A region run stopped by Ctrl-C after its first chunk: (command line, partial folder)."""
    from ocmsweep.sweeps import chunkstore

    data = dict(SCALAR, sweep=dict(SCALAR["sweep"], delta_A=[0.0, 0.1, 0.2]))
    cfg = _cfg(tmp_path, data)
    out = tmp_path / "o"
    original = chunkstore.ChunkStore.save

    def save_then_interrupt(self, cid, results):
        original(self, cid, results)
        raise KeyboardInterrupt
    monkeypatch.setattr(chunkstore.ChunkStore, "save", save_then_interrupt)
    args = ["region", str(cfg), "-o", str(out), "--no-plot", "--chunk-size", "1", "--jobs", "1"]
    assert runner.invoke(app, args).exit_code == 130
    monkeypatch.setattr(chunkstore.ChunkStore, "save", original)
    return args, out / "scalar.h5.partial"


def test_chunk_sidecar_with_a_wrong_typed_field(interrupted_region):
    """The SHA-256 covers only the .npz: a sidecar's result tree is checked field by field."""
    args, partial = interrupted_region
    side = partial / "chunk_000000.json"
    meta = json.loads(side.read_text())
    for pair in meta["tree"]["list"][0]["fields"]:
        if pair[0] == "observer_gain_norm":
            pair[1] = "not a number"
    side.write_text(json.dumps(meta))
    res = runner.invoke(app, args + ["--resume"])
    assert "observer_gain_norm holds a str" in _refused(res, "--resume")


def test_chunk_payload_with_an_encrypted_member(interrupted_region):
    """An .npz member flagged encrypted (zipfile raises RuntimeError reading it), with a
    sidecar whose size and SHA-256 match the tampered payload."""
    args, partial = interrupted_region
    npz, side = partial / "chunk_000000.npz", partial / "chunk_000000.json"
    raw = bytearray(npz.read_bytes())
    for sig, off in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        i = raw.find(sig)
        raw[i + off] |= 0x1
    npz.write_bytes(bytes(raw))
    meta = json.loads(side.read_text())
    meta["payload_sha256"] = hashlib.sha256(bytes(raw)).hexdigest()
    side.write_text(json.dumps(meta))
    res = runner.invoke(app, args + ["--resume"])
    assert "is encrypted" in _refused(res, "--resume")


def test_values_beyond_floating_point_range_are_one_line(tmp_path):
    """Found by tests/test_property_configs.py: A_11 = 1.34e154 and delta_A = 1.34e154 make
    the plant infinite; the design's LAPACK call raises LinAlgError."""
    data = json.loads(json.dumps(SCALAR))
    data["model"]["A"] = [[1.3407807929942597e154]]
    data["plant"] = {"perturbation": {"delta_A": 1.3407807929942597e154}}
    res = runner.invoke(app, ["region", str(_cfg(tmp_path, data)), "-o", str(tmp_path / "o"),
                              "--no-plot"])
    assert "beyond floating-point range" in _refused(res, "numerics")


def test_non_utf8_command_samples_file(tmp_path):
    (tmp_path / "cmd.txt").write_bytes(b"0 0\n1 1\n# caf\xe9\n")
    data = json.loads(json.dumps(SIM))
    data["simulation"]["cases"][0]["command"] = {"kind": "samples", "file": "cmd.txt"}
    res = runner.invoke(app, ["simulate", str(_cfg(tmp_path, data)), "-o", str(tmp_path / "o")])
    assert "not a UTF-8 text file (byte 0xe9 at offset 13)" in _refused(
        res, "simulation.cases.0.command.file")


@pytest.mark.slow
def test_file_size_limit_at_the_hdf5_flush_names_the_file_and_leaves_nothing(tmp_path):
    """``ulimit -f``: the chunks fit, the final HDF5 file does not (h5py's RuntimeError)."""
    data = dict(SCALAR, sweep={"nu_x": {"log": [1e-3, 1e3], "num": 200},
                               "nu_y": {"log": [1e-3, 1e3], "num": 200},
                               "delta_A": [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]})
    cfg = _cfg(tmp_path, data)
    code = "import sys; from ocmsweep.cli import main; sys.argv[0] = 'ocmsweep'; main()"
    limit = 400 * 1024                       # bytes: > one chunk (~330 kB), < the result

    def cap():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    proc = subprocess.run([sys.executable, "-c", code, "region", str(cfg), "-o",
                           str(tmp_path / "o"), "--no-plot", "--chunk-size", "1", "--jobs", "1"],
                          capture_output=True, text=True, timeout=120, preexec_fn=cap)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == f"error: --out: cannot write '{tmp_path / 'o' / 'scalar.h5'}': File too large\n"
    assert list((tmp_path / "o").iterdir()) == []           # no .partial, no temporary file


def test_numba_cache_goes_to_a_writable_place(tmp_path, monkeypatch):
    from ocmsweep.core import jit
    pkg_dir = Path(jit.__file__).resolve().parent
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: False if Path(p).resolve() in (
        pkg_dir, pkg_dir / "__pycache__") else real_access(p, mode, **kw))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("HOME", "/dev/null")                 # ~/.cache cannot be created
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setattr(jit, "_CHOICE", {})
    monkeypatch.setattr(jit.tempfile, "gettempdir", lambda: str(tmp_path))
    d = jit.cache_dir()
    assert d == str(tmp_path / f"ocmsweep-numba-{os.getuid()}")
    assert os.environ["NUMBA_CACHE_DIR"] == d and (os.stat(d).st_mode & 0o777) == 0o700
    monkeypatch.setattr(jit, "_CHOICE", {})                 # nothing writable: no cache
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setattr(jit.tempfile, "gettempdir", lambda: "/dev/null")
    assert jit.cache_dir() is None

    @jit.njit()
    def twice(x):
        return 2 * x
    assert twice(21) == 42


# ---- 6. nonsense accepted ----------------------------------------------------------------------

def test_duplicate_yaml_keys(tmp_path):
    (tmp_path / "d.yaml").write_text("name: t\nname: u\nmodel: {A: [[1]], B: [[1]], C: [[1]]}\n")
    res = runner.invoke(app, ["region", str(tmp_path / "d.yaml")])
    assert "found duplicate key 'name' (first at line 1)" in _refused(res, str(tmp_path / "d.yaml"))


@pytest.mark.parametrize("word, msg", [
    ("yes", "expected a number, got 'yes' (a YAML 1.1 boolean word)"),
    ("on", "expected a number, got 'on'"),
    ("true", "expected a number, got the boolean true"),
])
def test_booleans_where_numbers_are_expected(tmp_path, word, msg):
    text = yaml.safe_dump(SCALAR).replace("nu_x:\n    log:\n    - 0.001\n    - 1000.0\n    num: 5",
                                          f"nu_x: [{word}, 2.0]")
    assert f"[{word}, 2.0]" in text
    (tmp_path / "b.yaml").write_text(text)
    res = runner.invoke(app, ["region", str(tmp_path / "b.yaml")])
    assert msg in _refused(res, "sweep.nu_x.0")


def test_booleans_in_a_mapping_of_numbers_and_in_boolean_fields():
    from ocmsweep.config.spec import parse_config
    base = {"name": "g", "model": {"builtin": "gtm_like"}}
    with pytest.raises(ConfigError, match="^suppression.weights.q_elastic: expected a number, "
                                          "got the boolean true"):
        parse_config(dict(base, suppression={"weights": {"q_elastic": True}}))
    cfg = parse_config(dict(base, suppression={"runs": {"normalise": False, "limits": True}}))
    assert cfg.suppression.runs.normalise is False and cfg.suppression.runs.limits is True


def test_yaml11_words_still_work_for_booleans(tmp_path):
    from ocmsweep.config.spec import load_config
    text = yaml.safe_dump(SCALAR) + "design: {adapt_y: no}\n"
    (tmp_path / "a.yaml").write_text(text)
    assert load_config(tmp_path / "a.yaml").design.adapt_y is False


def test_complex_matrix_or_axis_refused_at_the_api():
    with pytest.raises(ConfigError, match="^model.A: must be real numbers, got complex128"):
        ocm.region((np.array([[1.0 + 1e-3j]]), [[-3.0]], [[1.0]]))
    with pytest.raises(ConfigError, match="^sweep.nu_x: must be real numbers"):
        ocm.region(([[1.0]], [[-3.0]], [[1.0]]), nu_x=np.array([1.0, 2.0 + 0j]))


def test_dt_longer_than_t_final(tmp_path):
    data = json.loads(json.dumps(SIM))
    data["simulation"]["defaults"]["dt"] = 10.0
    res = runner.invoke(app, ["simulate", str(_cfg(tmp_path, data)), "-o", str(tmp_path / "o")])
    assert "dt = 10 s is longer than the run (t_final = 2 s)" in _refused(
        res, "simulation.cases.0.dt")
    with pytest.raises(ConfigError, match="simulation.cases.0.dt: dt = 10 s is longer"):
        ocm.simulate(([[1.0]], [[-3.0]], [[1.0]]), t_final=2.0, dt=10.0, gamma=10.0, x0=[1.0])


def test_aircraft_axis_on_a_wing(tmp_path):
    data = yaml.safe_load((ROOT / "configs/goland.yaml").read_text())
    data["flutter"]["mach"] = [0.5, 0.6]
    res = runner.invoke(app, ["flutter", str(_cfg(tmp_path, data)), "-o", str(tmp_path / "o")])
    assert "an aircraft map axis" in _refused(res, "flutter.mach")


# ---- 7. messages that name the thing -------------------------------------------------------------

def test_lock_file_planted_as_a_fifo(tmp_path):
    (tmp_path / "o").mkdir()
    os.mkfifo(tmp_path / "o" / "scalar.h5.lock")
    res = runner.invoke(app, ["region", str(_cfg(tmp_path, SCALAR)), "-o", str(tmp_path / "o"),
                              "--no-plot"])
    assert "scalar.h5.lock is a FIFO (named pipe), not a regular file" in _refused(res, "--out")


def test_unwritable_home_gives_matplotlib_a_quiet_config_dir(tmp_path, monkeypatch):
    from ocmsweep import cli
    monkeypatch.delenv("MPLCONFIGDIR", raising=False)
    monkeypatch.delenv("XDG_CONFIG_HOME", raising=False)
    monkeypatch.setenv("HOME", "/dev/null")
    monkeypatch.setattr("tempfile.gettempdir", lambda: str(tmp_path))
    cli._matplotlib_config_dir()
    assert os.environ["MPLCONFIGDIR"] == str(tmp_path / f"ocmsweep-matplotlib-{os.getuid()}")


@pytest.mark.slow
def test_unwritable_home_subprocess_stderr_is_one_line(tmp_path):
    """A plotting command's error after matplotlib is imported: still exactly one line."""
    data = json.loads(json.dumps(SIM))
    cfg = _cfg(tmp_path, data)
    code = "import sys; from ocmsweep.cli import main; sys.argv[0] = 'ocmsweep'; main()"
    env = dict(os.environ, HOME="/dev/null", TMPDIR=str(tmp_path))
    env.pop("MPLCONFIGDIR", None)
    env.pop("XDG_CONFIG_HOME", None)
    proc = subprocess.run([sys.executable, "-c", code, "simulate", str(cfg), "-o",
                           str(tmp_path / "o"), "--no-progress"], env=env, capture_output=True,
                          text=True, timeout=300)
    # a fresh numba cache: the only line allowed on success is the one-time compile notice
    others = [ln for ln in proc.stderr.splitlines()
              if not ln.startswith("ocmsweep: compiling the simulation kernels once")]
    assert proc.returncode == 0 and others == [], proc.stderr
    (tmp_path / "o" / "s_a.png").unlink()
    (tmp_path / "o" / "s_a.png").mkdir()                 # the case plot cannot be replaced
    proc = subprocess.run([sys.executable, "-c", code, "simulate", str(cfg), "-o",
                           str(tmp_path / "o"), "--no-progress"], env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr


def test_flutter_suppression_refuses_a_step_over_the_budget_before_designing(tmp_path):
    """Through the CLI: `suppression.runs: {t_final: 600, dt: 1e-5}` with
    --simulate is refused in seconds (before the ~10 s design), one line, exit 2."""
    from typer.testing import CliRunner
    from ocmsweep.cli import app
    cfg = tmp_path / "fs.yaml"
    cfg.write_text("name: fs\nmodel: {builtin: gtm_like, parameters: {mach: 0.78}}\n"
                   "plant: {builtin: gtm_like, parameters: {mach: 0.80}}\n"
                   "suppression: {runs: {t_final: 600, dt: 1.0e-5}}\n")
    t = time.monotonic()
    res = CliRunner().invoke(app, ["flutter-suppression", str(cfg), "--simulate",
                                   "--out", str(tmp_path / "out")])
    assert res.exit_code == 2 and time.monotonic() - t < 8
    assert res.stderr.startswith("error: suppression.runs.dt: ") and res.stderr.count("\n") == 1
    assert not (tmp_path / "out").exists()
