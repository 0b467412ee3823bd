"""Nothing in a resume folder is ever executed; chunks round-trip exactly.

Chunks are stored as a plain ``.npz`` plus a JSON sidecar (:mod:`ocmsweep.sweeps.chunkstore`).
These tests plant hostile files (pickles whose ``__reduce__`` would create a marker directory)
in every place a chunk, the manifest or a sidecar is read, and tamper with the manifest and the
sidecars; each must end in exit 2 and one ``error: --resume:`` line, and the marker must not
exist.  The round-trip tests store the real chunk results of every resumable sweep (region,
delay margin, flutter map, transient) and compare them bit for bit after reloading.
"""

import hashlib
import io
import json
import os
import pickle
import zipfile

import numpy as np
import pytest
import yaml
from conftest import CONFIGS
from typer.testing import CliRunner

from ocmsweep.cli import app
from ocmsweep.config.spec import config_to_yaml, load_config
from ocmsweep.errors import ConfigError
from ocmsweep.io.hdf5 import config_hash
from ocmsweep.sweeps.chunkstore import CHUNK_FORMAT, ChunkStore, decode_results, encode_results
from ocmsweep.sweeps.delay import run_delay
from ocmsweep.sweeps.engine import Backend, make_chunks
from ocmsweep.sweeps.flutter import run_flutter
from ocmsweep.sweeps.region import run_region
from ocmsweep.sweeps.simulation import run_transient

runner = CliRunner()


class _Exploit:
    """Unpickling this calls ``os.mkdir(marker)``: proof that code ran."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.mkdir, (self.marker,))


def _region_setup(tmp_path):
    """A 6-scenario region config, its partial folder and the digest the workflow uses."""
    data = yaml.safe_load((CONFIGS / "two_state_perturbations.yaml").read_text())
    data["sweep"]["nu_x"] = data["sweep"]["nu_y"] = {"log": [1e-3, 1e3], "num": 9}
    cfg_path = tmp_path / "p.yaml"
    cfg_path.write_text(yaml.safe_dump(data))
    cfg = load_config(cfg_path)
    out = tmp_path / "out"
    out.mkdir()
    return cfg_path, cfg, out, out / f"{cfg.name}.h5.partial", config_hash(config_to_yaml(cfg))


def _manifest(partial, digest, n_items=6, chunk_size=2, n_chunks=3, fmt=CHUNK_FORMAT):
    partial.mkdir(exist_ok=True)
    (partial / "manifest.json").write_text(json.dumps(
        {"format": fmt, "config_sha256": digest, "n_items": n_items, "chunk_size": chunk_size,
         "n_chunks": n_chunks}))


def _sidecar(partial, digest, payload: bytes, tree, n_arrays=0, cid=0, n_results=2):
    name = f"chunk_{cid:06d}"
    (partial / f"{name}.npz").write_bytes(payload)
    (partial / f"{name}.json").write_text(json.dumps(
        {"format": CHUNK_FORMAT, "config_sha256": digest, "chunk": cid, "n_results": n_results,
         "payload": f"{name}.npz", "payload_sha256": hashlib.sha256(payload).hexdigest(),
         "payload_bytes": len(payload), "n_arrays": n_arrays, "tree": tree}))


def _resume(cfg_path, out):
    return runner.invoke(app, ["region", str(cfg_path), "--out", str(out), "--resume",
                               "--no-plot", "--jobs", "1", "--chunk-size", "2"])


def _assert_refused(res, marker, *words):
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --resume: "), res.stderr
    for w in words:
        assert w in lines[0], lines[0]
    assert not marker.exists(), "the planted payload ran"


def test_the_exploit_is_real(tmp_path):
    """Control: unpickling the planted bytes does create the marker (so absence means safety)."""
    marker = tmp_path / "pwned"
    pickle.loads(pickle.dumps(_Exploit(marker)))
    assert marker.is_dir()


@pytest.mark.parametrize("plant", ["old_format_pkl", "stray_pkl", "pickle_as_npz",
                                   "object_array_npz", "unknown_dataclass"])
def test_planted_pickle_never_runs(tmp_path, plant):
    cfg_path, cfg, out, partial, digest = _region_setup(tmp_path)
    marker = tmp_path / "pwned"
    evil = pickle.dumps((0, digest, [_Exploit(marker)]))
    words = []
    if plant == "old_format_pkl":        # the pre-issue-10 layout: v1 manifest + pickle chunk
        partial.mkdir()
        (partial / "manifest.json").write_text(json.dumps(
            {"format": "ocmsweep-chunks-1", "config_sha256": digest, "chunks": [[0, 1]]}))
        (partial / "chunk_000000.pkl").write_bytes(evil)
        words = ["not written by this version"]
    elif plant == "stray_pkl":           # a valid manifest, and a pickle beside it
        _manifest(partial, digest)
        (partial / "chunk_000000.pkl").write_bytes(evil)
        words = ["chunk_000000.pkl", "not a file this version"]
    elif plant == "pickle_as_npz":       # pickle bytes under the payload name, digest matching
        _manifest(partial, digest)
        _sidecar(partial, digest, evil, {"list": [{"array": 0}, {"array": 0}]}, n_arrays=1)
        words = ["malformed payload"]
    elif plant == "object_array_npz":    # a real .npz whose member is a pickled object array
        _manifest(partial, digest)
        buf = io.BytesIO()
        np.savez(buf, a0=np.array([_Exploit(marker), 1], dtype=object), allow_pickle=True)
        _sidecar(partial, digest, buf.getvalue(), {"list": [{"array": 0}, {"array": 0}]},
                 n_arrays=1)
        words = ["malformed payload", "object"]
    else:                                # a structure naming a class outside the fixed table
        _manifest(partial, digest)
        buf = io.BytesIO()
        np.savez(buf)
        tree = {"list": [{"dataclass": "posix.system", "fields": [["command", "mkdir x"]]}] * 2}
        _sidecar(partial, digest, buf.getvalue(), tree)
        words = ["unknown result type"]
    _assert_refused(_resume(cfg_path, out), marker, *words)
    assert not (out / f"{cfg.name}.h5").exists()
    assert partial.is_dir()              # refused, not deleted: the user decides


@pytest.mark.parametrize("tamper", ["n_items", "chunk_size", "n_chunks", "extra_key",
                                    "sidecar_index", "payload_bytes", "payload_digest",
                                    "result_count", "truncated_payload", "huge_declared_shape"])
def test_tampered_records_are_refused(tmp_path, tamper):
    """Real chunks of an interrupted run, then one record changed: exit 2, one line."""
    cfg_path, cfg, out, partial, digest = _region_setup(tmp_path)
    h5 = out / f"{cfg.name}.h5"
    store = ChunkStore(h5, digest, make_chunks(6, chunk_size=2), resume=False)
    run_region(cfg, backend=Backend("loky", jobs=1), chunk_size=2, on_chunk=store.save)
    man = json.loads((partial / "manifest.json").read_text())
    side_path = partial / "chunk_000001.json"
    side = json.loads(side_path.read_text())
    npz = partial / "chunk_000001.npz"
    if tamper == "n_items":
        man["n_items"] = 4
    elif tamper == "chunk_size":
        man["chunk_size"] = 3
    elif tamper == "n_chunks":
        man["n_chunks"] = 5
    elif tamper == "extra_key":
        man["chunks"] = [[0, 1], [2, 3], [4, 5]]
    elif tamper == "sidecar_index":      # chunk 1's record renamed to chunk 2
        os.replace(side_path, partial / "chunk_000002.json")
        os.replace(npz, partial / "chunk_000002.npz")
        side_path = partial / "chunk_000002.json"
        side["payload"] = "chunk_000002.npz"
    elif tamper == "payload_bytes":
        side["payload_bytes"] += 1
    elif tamper == "payload_digest":
        data = bytearray(npz.read_bytes())
        data[-30] ^= 0xFF
        npz.write_bytes(bytes(data))
    elif tamper == "result_count":
        side["n_results"] = 3
    elif tamper == "truncated_payload":  # cut, with the digest recomputed to match
        data = npz.read_bytes()[:200]
        npz.write_bytes(data)
        side.update(payload_bytes=len(data), payload_sha256=hashlib.sha256(data).hexdigest())
    else:                                # an .npy header declaring 1e12 elements
        npy = io.BytesIO()
        np.lib.format.write_array_header_1_0(
            npy, {"descr": "<f8", "fortran_order": False, "shape": (10 ** 12,)})
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as zf:
            zf.writestr("a0.npy", npy.getvalue() + bytes(32))
        data = buf.getvalue()
        npz.write_bytes(data)
        side.update(payload_bytes=len(data), payload_sha256=hashlib.sha256(data).hexdigest(),
                    n_arrays=1, tree={"list": [{"array": 0}, {"array": 0}]})
    (partial / "manifest.json").write_text(json.dumps(man))
    side_path.write_text(json.dumps(side))
    res = _resume(cfg_path, out)
    _assert_refused(res, tmp_path / "none")
    assert not h5.exists()


def test_stale_temp_files_are_dropped_and_resume_is_exact(tmp_path):
    cfg_path, cfg, out, partial, digest = _region_setup(tmp_path)
    ref = run_region(cfg, backend=Backend("loky", jobs=1))
    store = ChunkStore(out / f"{cfg.name}.h5", digest, make_chunks(6, chunk_size=2), resume=False)
    run_region(cfg, backend=Backend("loky", jobs=1), chunk_size=2,
               on_chunk=lambda cid, r: store.save(cid, r) if cid != 1 else None)
    (partial / ".chunk_000001.npz.abc123.tmp").write_bytes(b"half a write")
    res = _resume(cfg_path, out)
    assert res.exit_code == 0, res.output
    assert not partial.exists()
    import h5py
    with h5py.File(out / f"{cfg.name}.h5") as f:
        assert np.array_equal(f["spectral_abscissa"][()], ref.spectral_abscissa)


# ---- exact round trips of every sweep's chunk results -------------------------------------


def _same(a, b, where="results"):
    """Bit-for-bit equality, types and dtypes included."""
    assert type(a) is type(b), f"{where}: {type(a)} != {type(b)}"
    if isinstance(a, np.ndarray) or isinstance(a, np.generic):
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert a.tobytes() == b.tobytes(), where
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, dict):
        assert list(a) == list(b), where
        for k in a:
            _same(a[k], b[k], f"{where}[{k!r}]")
    elif hasattr(a, "__dataclass_fields__"):
        for k in a.__dataclass_fields__:
            _same(getattr(a, k), getattr(b, k), f"{where}.{k}")
    elif isinstance(a, float):
        assert a == b or (a != a and b != b), where
        assert np.float64(a).tobytes() == np.float64(b).tobytes(), where
    else:
        assert a == b, where


def _roundtrip(tmp_path, run, n_items, chunk_size, stacked):
    """Save every chunk of ``run``, reload, compare, and rerun from the reloaded chunks."""
    store = ChunkStore(tmp_path / "r.h5", "d" * 64, make_chunks(n_items, chunk_size=chunk_size),
                       resume=False)
    saved = {}

    def on_chunk(cid, results):
        saved[cid] = results
        store.save(cid, results)

    first = run(chunk_size=chunk_size, on_chunk=on_chunk)
    again = ChunkStore(tmp_path / "r.h5", "d" * 64, make_chunks(n_items, chunk_size=chunk_size),
                       resume=True)
    loaded = again.completed()
    assert sorted(loaded) == sorted(saved) == list(range(len(again.chunks)))
    for cid in saved:
        _same(saved[cid], loaded[cid], f"chunk {cid}")
    resumed = run(chunk_size=chunk_size, completed=loaded,
                  on_chunk=lambda *a: pytest.fail("a saved chunk was recomputed"))
    for name in stacked:
        _same(stacked[name](first), stacked[name](resumed), name)


def test_region_chunks_roundtrip(tmp_path):
    cfg = load_config(CONFIGS / "two_state_perturbations.yaml")
    _roundtrip(tmp_path, lambda **kw: run_region(cfg, backend=Backend("loky", jobs=1), **kw),
               6, 4, {"alpha": lambda r: r.spectral_abscissa,
                      "scenarios": lambda r: r.scenarios})


def test_delay_chunks_roundtrip(tmp_path):
    cfg = load_config(CONFIGS / "two_state_perturbations.yaml")
    _roundtrip(tmp_path, lambda **kw: run_delay(cfg, backend=Backend("loky", jobs=1), **kw),
               6, 4, {"tau": lambda r: r.stacked("tau"), "status": lambda r: r.stacked("status"),
                      "scenarios": lambda r: r.scenarios})


def test_flutter_chunks_roundtrip(tmp_path):
    data = yaml.safe_load((CONFIGS / "gtm_flutter.yaml").read_text())
    data["flutter"].update(altitude_ft=[10000.0, 30000.0], mach={"linear": [0.6, 0.95], "num": 5},
                           n_modes=[4])
    path = tmp_path / "f.yaml"
    path.write_text(yaml.safe_dump(data))
    cfg = load_config(path)
    _roundtrip(tmp_path, lambda **kw: run_flutter(cfg, backend=Backend("loky", jobs=1), **kw),
               2, 1, {"growth": lambda r: r.growth, "mach": lambda r: r.flutter_mach})


def test_transient_chunks_roundtrip(tmp_path):
    data = yaml.safe_load((CONFIGS / "two_state_transient.yaml").read_text())
    data["transient"].update(nu=[0.01, 0.1], gamma_scale=[1.0], tau=[0.0, 0.01], max_batch=1)
    data["transient"]["run"]["t_final"] = 2.0
    path = tmp_path / "t.yaml"
    path.write_text(yaml.safe_dump(data))
    cfg = load_config(path)
    _roundtrip(tmp_path, lambda **kw: run_transient(cfg, backend=Backend("loky", jobs=1), **kw),
               4, 1, {"metrics": lambda r: r.metrics})


@pytest.mark.parametrize("value", [
    [1, 2.5, -0.0, float("inf"), float("nan"), True, None, "s"],
    (np.float64(1.5), np.int64(3), np.bool_(True), np.str_("x")),
    {"a": np.array([["finite", "delay_independent"]]), "b": np.arange(6).reshape(2, 3).T},
    {"nested": [{"t": (1.0, float("inf"))}, np.array(2.0 + 1j), np.zeros((0, 3))]},
])
def test_encoder_roundtrip_values(value):
    tree, arrays = encode_results(value)
    text = json.dumps(tree, allow_nan=False)          # strict JSON: inf/nan are tagged
    _same(value, decode_results(json.loads(text), [np.array(a) for a in arrays]))


@pytest.mark.parametrize("value", [object(), np.array([None], dtype=object), {1: 2}, {1.0},
                                   _Exploit("x")])
def test_encoder_refuses_unknown_types(value):
    with pytest.raises(TypeError):
        encode_results(value)


def test_library_refusal_is_a_config_error(tmp_path):
    _, _, out, partial, digest = _region_setup(tmp_path)
    _manifest(partial, digest)
    (partial / "notes.txt").write_text("hello")
    with pytest.raises(ConfigError, match="notes.txt"):
        ChunkStore(out / "two_state_perturbations.h5", digest, make_chunks(6, chunk_size=2),
                   resume=True)
