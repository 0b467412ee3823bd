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
    """Validate the command-line backend options and build the :class:`Backend`.

    Parameters
    ----------
    backend : str
        ``--backend``: ``"loky"`` (local processes) or ``"dask"``.
    jobs : int
        ``--jobs``: local worker processes, >= 1.
    scheduler : str or None
        ``--scheduler``: ``tcp://HOST:PORT`` of a dask scheduler (only with ``dask``).
    chunk_size : int or None
        ``--chunk-size``: only checked here (>= 1); it is passed on to the sweep separately.

    Returns
    -------
    Backend

    Raises
    ------
    ConfigError
        Keyed by the option: ``--jobs`` < 1, an unknown ``--backend``, ``--chunk-size`` < 1,
        or a ``--scheduler`` problem (see :class:`~ocmsweep.sweeps.engine.Backend`).

    Examples
    --------
    >>> make_backend("loky", 2, None, None)
    Backend(kind='loky', jobs=2, scheduler=None)
    >>> make_backend("loky", 0, None, None)
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: --jobs: must be >= 1, got 0
    """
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

    Without ``resume`` any old partial directory is replaced.  On an
    :class:`~ocmsweep.errors.OcmSweepError` or an unexpected exception inside ``compute``
    the partial directory is removed and the exception propagates; on Ctrl-C or a killed
    worker the saved chunks are kept for ``--resume``.

    Parameters
    ----------
    h5 : Path
        The result file to be written (``<name>.h5``); chunks go to ``<name>.h5.partial/``.
    digest : str
        SHA-256 (hex) of the resolved config; recorded with every chunk and checked on resume.
    n_items : int
        Number of items (scenarios) of the sweep.
    backend : Backend
        Its job count sets the automatic chunk layout (:func:`~ocmsweep.sweeps.engine.make_chunks`).
    chunk_size : int or None
        Items per chunk (``None``: automatic).  On resume the layout recorded in the partial
        directory is used instead.
    resume : bool
        Reuse saved chunks (``--resume``); with a complete ``h5`` and no partial directory,
        return its stored summary without computing anything.
    command : str
        Error key of the interruption messages (the command name, e.g. ``"region"``).
    compute : callable
        ``compute(completed, on_chunk, chunk_size) -> result``: runs the sweep, typically
        through :func:`~ocmsweep.sweeps.engine.run_chunks` with these three arguments
        (``completed``: ``{chunk_id: results}`` already saved; ``on_chunk``: saves a chunk;
        ``chunk_size``: the layout's chunk size).
    finish : callable
        ``finish(result) -> summary``: writes ``h5`` and returns the summary dict (see
        :func:`write_then_summary`).

    Returns
    -------
    result : object or None
        What ``compute`` returned; ``None`` when ``resume`` found ``h5`` already complete
        for this config.
    summary : dict
        What ``finish`` returned, or the summary stored in the complete file.

    Raises
    ------
    ConfigError
        A lock held by another run (key of :func:`~ocmsweep.sweeps.lock.result_lock`), or
        ``--resume`` / ``--out`` problems with the partial directory or the complete file.
    Interrupted
        On Ctrl-C (key ``command``, exit status 130).
    OcmSweepError
        When a worker process died (key ``command``).

    Examples
    --------
    >>> import operator, tempfile
    >>> from ocmsweep.sweeps.engine import run_chunks
    >>> out = Path(tempfile.mkdtemp())
    >>> serial = make_backend("loky", 1, None, None)
    >>> def compute(completed, on_chunk, chunk_size):
    ...     return run_chunks(operator.mul, 10, [1, 2, 3], backend=serial,
    ...                       chunk_size=chunk_size, completed=completed, on_chunk=on_chunk)
    >>> run_resumable(h5=out / "toy.h5", digest="abc", n_items=3, backend=serial,
    ...               chunk_size=2, resume=False, command="toy", compute=compute,
    ...               finish=lambda result: {"n": len(result)})
    ([10, 20, 30], {'n': 3})
    >>> sorted(p.name for p in out.iterdir())     # partial folder and lock removed
    []
    """
    with result_lock(h5):
        partial = Path(str(h5) + ".partial")
        if resume and not partial.exists() and h5.exists():
            return None, check_complete_result(h5, digest, command)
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
        except Exception as exc:             # an internal error: a resume would fail again,
            store.remove()                   # so no partial folder is left behind
            if done:                         # most likely saved chunks that decode but do not fit
                why = (str(exc).splitlines() or [type(exc).__name__])[0]
                raise ConfigError(f"the saved chunks in {store.dir} could not be used "
                                  f"({type(exc).__name__}: {why}); they were removed, run "
                                  "again to recompute", key="--resume") from None
            raise
        try:
            summary = finish(result)
        except OcmSweepError:                # e.g. disk full while writing: nothing is left
            store.remove()                   # half-written, the partial folder included
            raise
        store.remove()
        return result, summary


def write_then_summary(writer, result, h5: Path, summary: dict) -> dict:
    """``writer(result, h5, summary=summary)``; return ``summary`` (a ``finish`` callback).

    Parameters
    ----------
    writer : callable
        ``writer(result, h5, *, summary)``, e.g. :func:`ocmsweep.io.hdf5.write_region`.
    result : object
        The sweep result to write.
    h5 : Path
        The output file.
    summary : dict
        The summary to store in the file and return.

    Returns
    -------
    dict
        ``summary`` itself.

    Examples
    --------
    >>> def writer(result, h5, *, summary):
    ...     print("writing", result, "to", h5.name)
    >>> write_then_summary(writer, [1, 2], Path("toy.h5"), {"n": 2})
    writing [1, 2] to toy.h5
    {'n': 2}
    """
    writer(result, h5, summary=summary)
    return summary
