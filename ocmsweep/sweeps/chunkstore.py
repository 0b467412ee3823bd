"""Resume records for long sweeps: completed chunks kept beside the result file.

While ``<name>.h5`` is being computed, each finished chunk of items is saved in
``<name>.h5.partial/`` as two files, each written to a temporary name, flushed and renamed
(so a ``kill -9`` at any moment leaves only whole files):

* ``chunk_NNNNNN.npz`` — the chunk's arrays, a plain uncompressed ``.npz`` (no object
  arrays; readable with ``numpy.load(..., allow_pickle=False)``);
* ``chunk_NNNNNN.json`` — written last, it commits the chunk: the config digest, the chunk
  index and item count, the SHA-256 and size of the ``.npz`` file and the *structure* of the
  results (lists, tuples, dicts, numbers, strings and a fixed set of result dataclasses,
  with references to the arrays).

``manifest.json`` records the SHA-256 of the resolved config and the chunk layout (number of
items and chunk size).  Nothing in the folder is ever unpickled or evaluated: before any
payload is decoded the manifest is checked against this run, the folder may hold only the
files named above, each sidecar must name this config and a chunk of the layout, and the
``.npz`` bytes must match the recorded digest; the ``.npz`` members are then read by an
explicit parser that checks each declared shape and dtype against the bytes present.  The
HDF5 file itself is written once, atomically, when every chunk is done; the partial
directory is then removed.  ``--resume`` reloads the saved chunks and computes only the
missing ones; it refuses a partial directory or a result file made from a different config.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import math
import os
import re
import shutil
import tempfile
import zipfile
from pathlib import Path

import h5py
import numpy as np

from ..errors import ConfigError
from .engine import make_chunks

__all__ = ["ChunkStore", "check_complete_result", "encode_results", "decode_results",
           "CHUNK_FORMAT"]

CHUNK_FORMAT = "ocmsweep-chunks-2"

_MAX_JSON_BYTES = 64 * 2 ** 20          # a sidecar or manifest larger than this is refused
_CHUNK_RE = re.compile(r"^chunk_(\d{6,})\.(npz|json)$")
_TMP_RE = re.compile(r"^\.(chunk_\d{6,}\.(npz|json)|manifest\.json)\..+\.tmp$")
_ARRAY_KINDS = "biufcUS"                 # bool, ints, floats, complex, str, bytes; never objects
_MANIFEST_KEYS = {"format", "config_sha256", "n_items", "chunk_size", "n_chunks"}
_SIDECAR_KEYS = {"format", "config_sha256", "chunk", "n_results", "payload", "payload_sha256",
                 "payload_bytes", "n_arrays", "tree"}


def check_complete_result(path: Path, digest: str, command: str = "") -> dict:
    """Validate an existing result file for ``--resume``; return its stored summary.

    Only the root attributes are read: ``config_sha256`` must equal ``digest`` and
    ``summary_json`` is decoded (JSON, never unpickled).

    Parameters
    ----------
    path : Path
        The complete result file (``<name>.h5``).
    digest : str
        SHA-256 (hex) of this run's resolved config.
    command : str
        The command that wrote it (``region``, ...): its summary schema
        (:func:`~ocmsweep.sweeps.summaries.validate_summary`) is checked.

    Returns
    -------
    dict
        The summary the file was written with (the ``summary_json`` attribute).

    Raises
    ------
    ConfigError
        Key ``--resume``: if the file is not readable HDF5, not an ocmsweep result (no
        ``config_sha256``/``summary_json`` attribute), from another config, or its summary
        does not fit the command's schema (not JSON, a field missing or of another type).

    Examples
    --------
    >>> import tempfile
    >>> h5 = Path(tempfile.mkdtemp()) / "toy.h5"
    >>> with h5py.File(h5, "w") as f:
    ...     f.attrs["config_sha256"] = "abc"
    ...     f.attrs["summary_json"] = json.dumps({"n_items": 3})
    >>> check_complete_result(h5, "abc")
    {'n_items': 3}
    >>> check_complete_result(h5, "def")          # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: --resume: ...toy.h5 was computed from a different config; ...
    """
    from ..models.files import MAX_MODEL_FILE_BYTES
    from ..models.reader import open_regular
    from .summaries import validate_summary

    with open_regular(path, key="--resume", max_bytes=MAX_MODEL_FILE_BYTES,
                      what="result file") as fh:
        try:
            with h5py.File(fh, "r") as f:
                attrs = {}
                for k in ("config_sha256", "summary_json"):
                    if k in f.attrs:
                        aid = f.attrs.get_id(k)
                        if aid.get_storage_size() > _MAX_JSON_BYTES:
                            raise ValueError(f"attribute {k} is larger than {_MAX_JSON_BYTES} bytes")
                        attrs[k] = f.attrs[k]
        except (OSError, ValueError, TypeError, KeyError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{path} is not a readable HDF5 file ({str(exc).splitlines()[0]});"
                              " remove it or run without --resume", key="--resume") from None
    if "config_sha256" not in attrs or "summary_json" not in attrs:
        raise ConfigError(f"{path} is not an ocmsweep result file; remove it or run without "
                          "--resume", key="--resume")
    stored = attrs["config_sha256"]
    if isinstance(stored, bytes):
        stored = stored.decode("utf-8", "replace")
    if not isinstance(stored, str) or stored != digest:
        raise ConfigError(f"{path} was computed from a different config; refusing to resume "
                          "(run without --resume to recompute)", key="--resume")
    return validate_summary(command, attrs["summary_json"], path=path)


def encode_results(obj) -> tuple[object, list]:
    """Split results into a JSON-ready structure and a list of arrays.

    Parameters
    ----------
    obj : object
        Supported: ``None``, ``bool``, ``int``, ``float``, ``str``, numpy scalars and
        arrays (no object dtype), ``list``, ``tuple``, ``dict`` with ``str`` keys, and the
        result dataclasses of the sweeps (:class:`~ocmsweep.sweeps.region.ScenarioResult`,
        :class:`~ocmsweep.sweeps.delay.DelayScenarioResult`), by name.

    Returns
    -------
    tree, arrays
        ``tree`` refers to ``arrays[i]`` as ``{"array": i}``.

    Raises
    ------
    TypeError
        For anything else (a programming error: nothing unknown is ever stored).

    Examples
    --------
    >>> tree, arrays = encode_results([{"x": np.arange(3)}, (1.5, "a")])
    >>> decode_results(json.loads(json.dumps(tree)), arrays)
    [{'x': array([0, 1, 2])}, (1.5, 'a')]
    """
    arrays: list = []
    return _encode(obj, arrays, _dataclass_names()), arrays


def decode_results(tree, arrays: list):
    """Inverse of :func:`encode_results` (raises ``ValueError`` on a malformed structure).

    Parameters
    ----------
    tree : JSON-ready structure
    arrays : list of ndarray

    Examples
    --------
    >>> decode_results({"tuple": [1, {"float": "inf"}, {"array": 0}]}, [np.zeros(2)])
    (1, inf, array([0., 0.]))
    """
    return _decode(tree, arrays, _dataclasses_by_name())


class ChunkStore:
    """Completed chunks of one sweep, stored in ``<result>.partial/``.

    Parameters
    ----------
    result_path : Path
        The final result file (``<out>/<name>.h5``).
    digest : str
        :func:`ocmsweep.io.hdf5.config_hash` of the resolved config.
    chunks : list of list of int
        Chunk layout (item indices, as :func:`~ocmsweep.sweeps.engine.make_chunks`) of a
        fresh run.
    resume : bool
        Reuse a matching partial directory; otherwise any old one is discarded.  The caller
        must hold the result's lock (:func:`ocmsweep.sweeps.lock.result_lock`).
    max_chunk_bytes : int
        A saved chunk larger than this [bytes] is refused on resume (before it is read).

    Raises
    ------
    ConfigError
        On resume, for a manifest that is unreadable, from another config or with a layout
        that does not fit this sweep, or for a partial path that is not a directory.
    """

    def __init__(self, result_path: Path, digest: str, chunks: list, *, resume: bool,
                 max_chunk_bytes: int = 2 ** 32):
        self.dir = Path(str(result_path) + ".partial")
        self.digest = digest
        self.max_chunk_bytes = int(max_chunk_bytes)
        n_items = sum(len(c) for c in chunks)
        manifest = self.dir / "manifest.json"
        if self.dir.is_symlink() or (self.dir.exists() and not self.dir.is_dir()):
            raise ConfigError(f"{self.dir} exists and is not a directory; remove it",
                              key="--resume" if resume else "--out")
        if resume and self.dir.exists():
            meta = _read_json(manifest, f"{self.dir} has no readable manifest; remove it or "
                                        "run without --resume")
            if not isinstance(meta, dict) or meta.get("format") != CHUNK_FORMAT:
                raise ConfigError(f"{self.dir} was not written by this version of ocmsweep "
                                  f"(format {meta.get('format') if isinstance(meta, dict) else None!r}); "
                                  "remove it or run without --resume", key="--resume")
            if meta.get("config_sha256") != digest:
                raise ConfigError(f"the partial results in {self.dir} were computed from a "
                                  "different config; refusing to resume (run without --resume "
                                  "to start over)", key="--resume")
            self.chunks = _layout(meta, n_items, manifest)
            self._check_listing()
        else:
            if self.dir.exists():
                shutil.rmtree(self.dir)
            self.dir.mkdir(parents=True)
            self.chunks = chunks
            _atomic_write(manifest, json.dumps(
                {"format": CHUNK_FORMAT, "config_sha256": digest, "n_items": n_items,
                 "chunk_size": len(chunks[0]) if chunks else 1,
                 "n_chunks": len(chunks)}).encode())

    def completed(self) -> dict:
        """``{chunk_id: results}`` of every saved chunk (each verified before decoding).

        Raises
        ------
        ConfigError
            For a sidecar or payload that does not match the manifest, its digest or the
            format (one line naming the file).
        """
        out = {}
        for p in sorted(self.dir.glob("chunk_*.json")):
            cid = int(_CHUNK_RE.match(p.name).group(1))
            out[cid] = self._load(p, cid)
        return out

    def save(self, cid: int, results: list) -> None:
        """Save one finished chunk atomically (payload first, then the committing sidecar).

        Parameters
        ----------
        cid : int
            Chunk index in the layout.
        results : list
            The chunk's results (see :func:`encode_results` for what may be stored).
        """
        tree, arrays = encode_results(list(results))
        buf = io.BytesIO()
        np.savez(buf, **{f"a{i}": a for i, a in enumerate(arrays)})
        payload = buf.getvalue()
        name = f"chunk_{cid:06d}"
        # the payload is not fsynced: the sidecar (fsynced, renamed last) commits the chunk, and
        # a payload torn by a power cut fails its digest on resume (kill -9 cannot tear it)
        _atomic_write(self.dir / f"{name}.npz", payload, sync=False)
        side = {"format": CHUNK_FORMAT, "config_sha256": self.digest, "chunk": cid,
                "n_results": len(results), "payload": f"{name}.npz",
                "payload_sha256": hashlib.sha256(payload).hexdigest(),
                "payload_bytes": len(payload), "n_arrays": len(arrays), "tree": tree}
        _atomic_write(self.dir / f"{name}.json", json.dumps(side).encode())

    def n_saved(self) -> int:
        """Number of committed chunks."""
        return len(list(self.dir.glob("chunk_*.json")))

    def remove(self) -> None:
        """Delete the partial directory (after the result file is in place)."""
        shutil.rmtree(self.dir, ignore_errors=True)

    # -- reading ------------------------------------------------------------------------

    def _check_listing(self) -> None:
        """Refuse a folder holding anything this module does not write; drop stale temps."""
        for p in sorted(self.dir.iterdir()):
            if _TMP_RE.match(p.name) and p.is_file() and not p.is_symlink():
                p.unlink()                  # a kill during a write; ours, never read
                continue
            ok = p.name == "manifest.json" or _CHUNK_RE.match(p.name)
            if not ok or p.is_symlink() or not p.is_file():
                raise ConfigError(f"{p} is not a file this version of ocmsweep writes; "
                                  "refusing to resume (remove it, or run without --resume)",
                                  key="--resume")

    def _load(self, sidecar: Path, cid: int) -> list:
        def bad(why):
            return ConfigError(f"{sidecar}: {why}; remove it to recompute that chunk",
                               key="--resume")

        meta = _read_json(sidecar, f"{sidecar} is not readable JSON; remove it to recompute "
                                   "that chunk")
        if not isinstance(meta, dict) or set(meta) != _SIDECAR_KEYS:
            raise bad("not a chunk record of this version")
        if meta["format"] != CHUNK_FORMAT:
            raise bad(f"unknown format {meta['format']!r}")
        if meta["config_sha256"] != self.digest:
            raise ConfigError(f"{sidecar} belongs to a different config; remove it",
                              key="--resume")
        if not _is_int(meta["chunk"]) or meta["chunk"] != cid or not 0 <= cid < len(self.chunks):
            raise bad(f"chunk index {meta['chunk']!r} does not fit the manifest "
                      f"({len(self.chunks)} chunks)")
        if not _is_int(meta["n_results"]) or meta["n_results"] != len(self.chunks[cid]):
            raise bad(f"{meta['n_results']!r} results where the manifest's chunk has "
                      f"{len(self.chunks[cid])}")
        if meta["payload"] != sidecar.with_suffix(".npz").name:
            raise bad(f"payload {meta['payload']!r} is not the chunk's own file")
        size = meta["payload_bytes"]
        n_arrays = meta["n_arrays"]
        if not (_is_int(size) and _is_int(n_arrays) and 0 <= size <= self.max_chunk_bytes
                and 0 <= n_arrays):
            raise bad(f"declares {size!r} bytes (at most {self.max_chunk_bytes} accepted)")
        payload = sidecar.with_suffix(".npz")
        try:
            st = os.lstat(payload)
        except OSError:
            raise bad(f"its payload {payload.name} is missing") from None
        if not os.path.isfile(payload) or os.path.islink(payload) or st.st_size != size:
            raise bad(f"its payload {payload.name} has {st.st_size} bytes, {size} recorded")
        with open(payload, "rb") as fh:
            data = fh.read(size + 1)
        if len(data) != size or hashlib.sha256(data).hexdigest() != meta["payload_sha256"]:
            raise bad(f"the SHA-256 of {payload.name} does not match the record")
        try:
            arrays = _read_npz(data, n_arrays)
            results = decode_results(meta["tree"], arrays)
        except (ValueError, TypeError, KeyError, RecursionError, RuntimeError, EOFError,
                zipfile.BadZipFile) as exc:
            raise bad(f"malformed payload ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
        if not isinstance(results, list) or len(results) != len(self.chunks[cid]):
            raise bad("the payload does not hold the chunk's results")
        return results


# ---- private helpers -------------------------------------------------------------------------


def _dataclasses_by_name() -> dict:
    """The result dataclasses a chunk may hold, by name (a fixed table, never a lookup)."""
    from .delay import DelayScenarioResult
    from .region import LyapunovReading, LyapunovSummary, ScenarioResult
    return {"ScenarioResult": ScenarioResult, "DelayScenarioResult": DelayScenarioResult,
            "LyapunovSummary": LyapunovSummary, "LyapunovReading": LyapunovReading}


def _dataclass_names() -> dict:
    return {cls: name for name, cls in _dataclasses_by_name().items()}


def _encode(obj, arrays, names):
    if obj is None or type(obj) in (bool, int, str):
        return obj
    if type(obj) is float:
        return {"float": obj.hex()} if not math.isfinite(obj) else obj
    if isinstance(obj, np.ndarray) or isinstance(obj, np.generic):
        arr = np.asarray(obj)
        if arr.dtype.hasobject or arr.dtype.kind not in _ARRAY_KINDS:
            raise TypeError(f"cannot store an array of dtype {arr.dtype} in a chunk")
        arrays.append(arr)
        return {"array" if isinstance(obj, np.ndarray) else "scalar": len(arrays) - 1}
    if type(obj) is list:
        return {"list": [_encode(v, arrays, names) for v in obj]}
    if type(obj) is tuple:
        return {"tuple": [_encode(v, arrays, names) for v in obj]}
    if type(obj) is dict:
        if not all(type(k) is str for k in obj):
            raise TypeError("chunk dicts must have str keys")
        return {"dict": [[k, _encode(v, arrays, names)] for k, v in obj.items()]}
    if type(obj) in names:
        return {"dataclass": names[type(obj)],
                "fields": [[f.name, _encode(getattr(obj, f.name), arrays, names)]
                           for f in dataclasses.fields(obj)]}
    raise TypeError(f"cannot store a {type(obj).__name__} in a chunk")


def _decode(node, arrays, classes):
    if node is None or isinstance(node, (bool, int, float, str)):
        return node
    if not isinstance(node, dict) or len(node) not in (1, 2):
        raise ValueError("unknown node")
    tag = next(iter(node))
    if len(node) == 1 and tag in ("array", "scalar"):
        i = node[tag]
        if not _is_int(i) or not 0 <= i < len(arrays):
            raise ValueError(f"array reference {i!r} out of range")
        return arrays[i] if tag == "array" else arrays[i][()]
    if len(node) == 1 and tag == "float":
        return float.fromhex(_str(node[tag]))
    if len(node) == 1 and tag in ("list", "tuple"):
        items = [_decode(v, arrays, classes) for v in _list(node[tag])]
        return items if tag == "list" else tuple(items)
    if len(node) == 1 and tag == "dict":
        out = {}
        for pair in _list(node[tag]):
            k, v = _pair(pair)
            out[k] = _decode(v, arrays, classes)
        return out
    if set(node) == {"dataclass", "fields"}:
        cls = classes.get(_str(node["dataclass"]))
        if cls is None:
            raise ValueError(f"unknown result type {node['dataclass']!r}")
        kw = {}
        for pair in _list(node["fields"]):
            k, v = _pair(pair)
            kw[k] = _decode(v, arrays, classes)
        if set(kw) != {f.name for f in dataclasses.fields(cls)}:
            raise ValueError(f"fields of {node['dataclass']} do not match")
        hints = _field_types(cls)
        for k, v in kw.items():
            if not _fits(v, hints[k]):
                raise ValueError(f"field {node['dataclass']}.{k} holds a {type(v).__name__}, "
                                 f"not {hints[k]}")
        return cls(**kw)
    raise ValueError("unknown node")


def _field_types(cls) -> dict:
    """Resolved annotations of a result dataclass (a fixed table per class)."""
    import typing
    return typing.get_type_hints(cls)


def _fits(value, hint) -> bool:
    """Whether a decoded value has the type its dataclass field declares."""
    import typing
    if hint is typing.Any:
        return True
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Union:
        return any(_fits(value, a) for a in args)
    if hint is type(None):
        return value is None
    if origin is not None:
        hint = origin
    if hint is np.ndarray:
        return isinstance(value, np.ndarray)
    if hint is bool:
        return isinstance(value, (bool, np.bool_))
    if hint is int:
        return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    if hint is float:
        return isinstance(value, (int, float, np.integer, np.floating)) and \
            not isinstance(value, (bool, np.bool_))
    if isinstance(hint, type):
        return isinstance(value, hint)
    return True


def _read_npz(data: bytes, n_arrays: int) -> list:
    """Arrays ``a0 … a{n-1}`` of an uncompressed ``.npz``, each header checked before reading."""
    zf = zipfile.ZipFile(io.BytesIO(data))
    infos = {i.filename: i for i in zf.infolist()}
    if set(infos) != {f"a{i}.npy" for i in range(n_arrays)}:
        raise ValueError("unexpected members")
    out = []
    for i in range(n_arrays):
        info = infos[f"a{i}.npy"]
        if info.flag_bits & 0x1:
            raise ValueError(f"member {info.filename} is encrypted")
        if (info.compress_type != zipfile.ZIP_STORED or info.file_size != info.compress_size
                or info.file_size > len(data)):
            raise ValueError("compressed or oversized member")
        with zf.open(info) as fh:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
            elif version == (2, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
            else:
                raise ValueError(f"npy version {version}")
            if dtype.hasobject or dtype.kind not in _ARRAY_KINDS:
                raise ValueError(f"dtype {dtype} is not accepted")
            nbytes = math.prod(shape) * dtype.itemsize
            if nbytes != info.file_size - fh.tell():
                raise ValueError("declared shape does not match the stored bytes")
            buf = bytearray(fh.read(nbytes))
        if len(buf) != nbytes:
            raise ValueError("truncated member")
        arr = np.frombuffer(buf, dtype=dtype)
        out.append(arr.reshape(shape, order="F" if fortran else "C"))
    return out


def _layout(meta: dict, n_items: int, manifest: Path) -> list:
    """The chunk layout of a manifest, checked against this sweep's item count."""
    if set(meta) != _MANIFEST_KEYS:
        raise ConfigError(f"{manifest} is not a manifest of this version; remove the folder "
                          "or run without --resume", key="--resume")
    n, size, k = meta["n_items"], meta["chunk_size"], meta["n_chunks"]
    if not (_is_int(n) and _is_int(size) and _is_int(k)) or n != n_items or size < 1:
        raise ConfigError(f"{manifest} describes {n!r} items in chunks of {size!r}, this sweep "
                          f"has {n_items} items; refusing to resume (remove the folder or run "
                          "without --resume)", key="--resume")
    chunks = make_chunks(n_items, chunk_size=size)
    if len(chunks) != k:
        raise ConfigError(f"{manifest} records {k} chunks where {n_items} items in chunks of "
                          f"{size} make {len(chunks)}; refusing to resume", key="--resume")
    return chunks


def _read_json(path: Path, message: str):
    try:
        if path.is_symlink() or path.stat().st_size > _MAX_JSON_BYTES:
            raise ValueError
        return json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, ValueError, RecursionError):
        raise ConfigError(message, key="--resume") from None


def _is_int(v) -> bool:
    return type(v) is int


def _str(v) -> str:
    if type(v) is not str:
        raise ValueError("expected a string")
    return v


def _list(v) -> list:
    if type(v) is not list:
        raise ValueError("expected a list")
    return v


def _pair(v):
    if type(v) is not list or len(v) != 2 or type(v[0]) is not str:
        raise ValueError("expected a [key, value] pair")
    return v[0], v[1]


def _atomic_write(path: Path, data: bytes, sync: bool = True) -> None:
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise ConfigError(f"cannot write {str(path)!r}: {exc.strerror}", key="--out") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            if sync:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:             # disk full, file too large: name the file
        raise ConfigError(f"cannot write {str(path)!r}: {exc.strerror}", key="--out") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
