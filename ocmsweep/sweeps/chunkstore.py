"""Resume records for long sweeps: completed chunks kept beside the result file.

While ``<name>.h5`` is being computed, each finished chunk of scenarios is saved as its own
file in ``<name>.h5.partial/`` (written to a temporary name, flushed and renamed, so a
``kill -9`` at any moment leaves only whole chunk files).  ``manifest.json`` records the
SHA-256 of the resolved config and the chunk layout.  The HDF5 file itself is written once,
atomically, when every chunk is done, so it is never left unreadable; the partial directory is
then removed.  ``--resume`` reloads the saved chunks and computes only the missing ones; it
refuses a partial directory or a result file made from a different config.
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
import tempfile
from pathlib import Path

import h5py

from ..errors import ConfigError

__all__ = ["ChunkStore", "check_complete_result"]

_FORMAT = "ocmsweep-chunks-1"


def check_complete_result(path: Path, digest: str) -> dict:
    """Validate an existing result file for ``--resume``; return its stored summary.

    Raises
    ------
    ConfigError
        If the file is not readable HDF5, not an ocmsweep result, or from another config.
    """
    try:
        with h5py.File(path, "r") as f:
            attrs = dict(f.attrs)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{path} is not a readable HDF5 file ({str(exc).splitlines()[0]}); "
                          "remove it or run without --resume", key="--resume") from None
    if "config_sha256" not in attrs or "summary_json" not in attrs:
        raise ConfigError(f"{path} is not an ocmsweep result file; remove it or run without "
                          "--resume", key="--resume")
    if attrs["config_sha256"] != digest:
        raise ConfigError(f"{path} was computed from a different config; refusing to resume "
                          "(run without --resume to recompute)", key="--resume")
    return json.loads(attrs["summary_json"])


class ChunkStore:
    """Completed chunks of one sweep, stored in ``<result>.partial/``.

    Parameters
    ----------
    result_path : Path
        The final result file (``<out>/<name>.h5``).
    digest : str
        :func:`ocmsweep.h5io.config_hash` of the resolved config.
    chunks : list of list of int
        Chunk layout (scenario indices) of a fresh run.
    resume : bool
        Reuse a matching partial directory; otherwise any old one is discarded.
    """

    def __init__(self, result_path: Path, digest: str, chunks: list, *, resume: bool):
        self.dir = Path(str(result_path) + ".partial")
        self.digest = digest
        manifest = self.dir / "manifest.json"
        if resume and self.dir.exists():
            try:
                meta = json.loads(manifest.read_text())
            except (OSError, ValueError):
                raise ConfigError(f"{self.dir} has no readable manifest; remove it or run "
                                  "without --resume", key="--resume") from None
            if meta.get("format") != _FORMAT or meta.get("config_sha256") != digest:
                raise ConfigError(f"the partial results in {self.dir} were computed from a "
                                  "different config; refusing to resume (run without --resume "
                                  "to start over)", key="--resume")
            self.chunks = meta["chunks"]
        else:
            if self.dir.exists():
                shutil.rmtree(self.dir)
            self.dir.mkdir(parents=True)
            self.chunks = chunks
            _atomic_write(manifest, json.dumps({"format": _FORMAT, "config_sha256": digest,
                                                "chunks": chunks}).encode())

    def completed(self) -> dict:
        """``{chunk_id: results}`` of every saved chunk."""
        out = {}
        for p in sorted(self.dir.glob("chunk_*.pkl")):
            try:
                with open(p, "rb") as fh:
                    cid, digest, results = pickle.load(fh)
            except Exception:
                raise ConfigError(f"{p} is corrupt; remove it to recompute that chunk",
                                  key="--resume") from None
            if digest != self.digest:
                raise ConfigError(f"{p} belongs to a different config", key="--resume")
            out[cid] = results
        return out

    def save(self, cid: int, results: list) -> None:
        """Save one finished chunk atomically."""
        _atomic_write(self.dir / f"chunk_{cid:06d}.pkl",
                      pickle.dumps((cid, self.digest, results), protocol=pickle.HIGHEST_PROTOCOL))

    def n_saved(self) -> int:
        return len(list(self.dir.glob("chunk_*.pkl")))

    def remove(self) -> None:
        """Delete the partial directory (after the result file is in place)."""
        shutil.rmtree(self.dir, ignore_errors=True)


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
