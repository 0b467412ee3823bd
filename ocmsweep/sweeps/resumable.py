"""Shared machinery of the sweeping workflows: backend choice, chunk store, resume, Ctrl-C."""

from __future__ import annotations

from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Callable, Optional

from .chunkstore import ChunkStore, check_complete_result
from ..errors import ConfigError, OcmSweepError
from .engine import Backend, make_chunks
from .lock import result_lock

__all__ = ["Interrupted", "make_backend", "run_resumable", "write_then_summary"]


class Interrupted(OcmSweepError):
    """The sweep was interrupted (Ctrl-C); completed chunks are kept for ``--resume``."""

    exit_code = 130


def make_backend(backend: str, jobs: int, scheduler: Optional[str],
                 chunk_size: Optional[int]) -> Backend:
    """Validate the command-line backend options."""
    if jobs < 1:
        raise ConfigError(f"must be >= 1, got {jobs}", key="--jobs")
    if backend not in ("loky", "dask"):
        raise ConfigError(f"must be 'loky' or 'dask', got {backend!r}", key="--backend")
    if chunk_size is not None and chunk_size < 1:
        raise ConfigError(f"must be >= 1, got {chunk_size}", key="--chunk-size")
    return Backend(backend, jobs=jobs, scheduler=scheduler)


def run_resumable(*, h5: Path, digest: str, n_items: int, backend: Backend,
                  chunk_size: Optional[int], resume: bool, command: str,
                  compute: Callable[[dict, Callable, int], object],
                  finish: Callable[[object], dict]):
    """Run ``compute(completed, on_chunk, chunk_size)`` with chunks saved beside ``h5``.

    ``finish(result)`` writes ``h5`` (atomically) and returns the summary; the partial
    directory is removed only after it succeeded.  The whole run holds the exclusive lock
    of ``h5`` (:func:`~ocmsweep.sweeps.lock.result_lock`): a second run with the same output
    refuses at once instead of deleting this run's partial folder.  Saved chunks are
    verified before anything in them is decoded (:class:`~ocmsweep.sweeps.chunkstore.ChunkStore`).

    Returns
    -------
    (result, summary)
        ``(None, summary stored in the file)`` when ``resume`` finds ``h5`` already complete
        for this config.
    """
    with result_lock(h5):
        partial = Path(str(h5) + ".partial")
        if resume and not partial.exists() and h5.exists():
            return None, check_complete_result(h5, digest)
        chunks = make_chunks(n_items, chunk_size=chunk_size,
                             workers=backend.jobs if backend.kind == "loky" else 4)
        store = ChunkStore(h5, digest, chunks, resume=resume)
        done = store.completed()
        try:
            result = compute(done, store.save, len(store.chunks[0]))
        except OcmSweepError:
            store.remove()
            raise
        except KeyboardInterrupt:
            raise Interrupted(f"interrupted; {store.n_saved()} of {len(store.chunks)} chunks "
                              f"are saved in {store.dir}; run the same command with --resume "
                              "to continue", key=command) from None
        except BrokenProcessPool:            # a worker was killed (OOM killer, kill -9)
            raise OcmSweepError(f"a worker process died (killed, or out of memory); "
                                f"{store.n_saved()} of {len(store.chunks)} chunks are saved in "
                                f"{store.dir}; run the same command with --resume to continue",
                                key=command) from None
        except Exception:                    # an internal error: a resume would fail again,
            store.remove()                   # so no partial folder is left behind
            raise
        summary = finish(result)
        store.remove()
        return result, summary


def write_then_summary(writer, result, h5: Path, summary: dict) -> dict:
    """``writer(result, h5, summary=summary)``; return ``summary`` (a ``finish`` callback)."""
    writer(result, h5, summary=summary)
    return summary
