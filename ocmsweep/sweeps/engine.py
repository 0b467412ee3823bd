"""The parallel engine: items → chunks → joblib (loky processes) or a Dask cluster.

Every sweep (region, delay margin, flutter, simulation cases) runs its items through
:func:`run_chunks`; the worker function must be module-level and pure (every setting it needs
travels in its ``task`` argument), so results are identical on any backend.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

from joblib import Parallel, delayed, parallel_config
from threadpoolctl import threadpool_limits

from ..errors import ConfigError

__all__ = ["Backend", "make_chunks", "run_chunks", "iter_chunks"]


@dataclass(frozen=True)
class Backend:
    """Where scenario chunks run.

    Attributes
    ----------
    kind : {"loky", "dask"}
        ``loky``: joblib worker processes on this machine; ``dask``: joblib's dask backend on
        a ``dask.distributed`` cluster at ``scheduler``.
    jobs : int
        Local worker processes (loky); ignored by dask (the cluster's workers are used).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of the dask scheduler.
    """

    kind: str = "loky"
    jobs: int = 2
    scheduler: Optional[str] = None


def make_chunks(n: int, *, chunk_size: Optional[int] = None, workers: int = 2) -> list[list[int]]:
    """Split ``range(n)`` into contiguous chunks (about 4 per worker unless ``chunk_size``)."""
    if chunk_size is None:
        chunk_size = max(1, -(-n // max(1, 4 * workers)))
    return [list(range(i, min(n, i + chunk_size))) for i in range(0, n, chunk_size)]


def run_chunks(fn, task, items: list, *, backend: Backend, chunk_size: Optional[int] = None,
               completed: Optional[dict] = None,
               on_chunk: Optional[Callable[[int, list], None]] = None,
               progress: Optional[Callable[[int, int], None]] = None) -> list:
    """``[fn(task, item) for item in items]``, chunk by chunk on ``backend``, in item order.

    Parameters
    ----------
    completed : dict, optional
        ``{chunk_id: results}`` already computed (resume); those chunks are skipped.
    on_chunk : callable, optional
        ``on_chunk(chunk_id, results)`` in this process as each chunk arrives.
    progress : callable, optional
        ``progress(done, total)`` in items.
    """
    chunks = make_chunks(len(items), chunk_size=chunk_size,
                         workers=backend.jobs if backend.kind == "loky" else 4)
    done = dict(completed or {})
    pending = [i for i in range(len(chunks)) if i not in done]
    count = sum(len(chunks[i]) for i in done)
    if progress:
        progress(count, len(items))
    for cid, out in iter_chunks(fn, task, items, chunks, pending, backend):
        done[cid] = out
        if on_chunk:
            on_chunk(cid, out)
        count += len(out)
        if progress:
            progress(count, len(items))
    return [r for i in range(len(chunks)) for r in done[i]]


def iter_chunks(fn, task, scenarios, chunks, pending, backend: Backend):
    """Yield ``(chunk_id, [fn(task, params), ...])`` as chunks finish (in any order).

    ``fn`` must be a module-level function (it is pickled to worker processes) and pure:
    every setting it needs is in ``task``.
    """
    if not pending:
        return
    calls = (delayed(_eval_chunk)(fn, task, cid, [scenarios[i] for i in chunks[cid]])
             for cid in pending)
    if backend.kind == "dask":
        client = _dask_client(backend.scheduler)
        try:
            with parallel_config(backend="dask", client=client):
                yield from Parallel(n_jobs=-1, return_as="generator_unordered")(calls)
        finally:
            client.close()
    elif backend.jobs == 1 or len(pending) == 1:
        for cid in pending:
            yield _eval_chunk(fn, task, cid, [scenarios[i] for i in chunks[cid]])
    else:
        yield from Parallel(n_jobs=backend.jobs, return_as="generator_unordered")(calls)


def _dask_client(address):
    if not address:
        raise ConfigError("the dask backend needs --scheduler tcp://HOST:PORT", key="--scheduler")
    try:
        from dask.distributed import Client
    except ImportError:
        raise ConfigError("the dask backend needs the 'distributed' package "
                          "(pip install 'ocmsweep[cluster]')", key="--backend") from None
    try:
        return Client(address, timeout="5s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise ConfigError(f"cannot reach the dask scheduler at {address}: {exc}".splitlines()[0],
                          key="--scheduler") from None


def _eval_chunk(fn, task, cid, chunk):
    with threadpool_limits(limits=1):
        return cid, [fn(task, p) for p in chunk]
