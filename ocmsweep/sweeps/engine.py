"""The parallel engine: items → chunks → joblib (loky processes) or a Dask cluster.

Every sweep (region, delay margin, flutter, simulation cases) runs its items through
:func:`run_chunks`; the worker function must be module-level and pure (every setting it needs
travels in its ``task`` argument), so results are identical on any backend.
"""

from __future__ import annotations

import numbers
import os
import re
import threading
import time
from dataclasses import dataclass
from typing import Callable, Optional

from joblib import Parallel, cpu_count, delayed, parallel_config
from threadpoolctl import threadpool_limits

from ..defaults import JOBS
from ..errors import ConfigError

__all__ = ["Backend", "check_scheduler", "probe_scheduler", "make_chunks", "n_workers",
           "run_chunks", "iter_chunks", "cap_jobs", "CONNECT_TIMEOUT"]

#: Seconds allowed for a dask scheduler to accept a connection and send its handshake.
CONNECT_TIMEOUT = 5.0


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

    Raises
    ------
    ConfigError
        On construction: ``jobs`` not an integer >= 1 (key ``--jobs``), an unknown ``kind``
        (``--backend``), dask without a scheduler, a scheduler without dask or a malformed
        address (``--scheduler``, see :func:`check_scheduler`).  Local runs never start more
        workers than chunks or CPUs (:func:`n_workers`), and the workers exit when this
        process dies.

    Examples
    --------
    >>> Backend("loky", jobs=10 ** 23).jobs == cpu_count()    # capped at the CPUs
    True
    """

    kind: str = "loky"
    jobs: int = JOBS
    scheduler: Optional[str] = None

    def __post_init__(self):
        if self.kind not in ("loky", "dask"):
            raise ConfigError(f"must be 'loky' or 'dask', got {self.kind!r}", key="--backend")
        if isinstance(self.jobs, bool) or not isinstance(self.jobs, numbers.Integral) \
                or self.jobs < 1:
            raise ConfigError(f"must be an integer >= 1, got {self.jobs!r}", key="--jobs")
        object.__setattr__(self, "jobs", cap_jobs(self.jobs))
        if self.kind == "dask" and not self.scheduler:
            raise ConfigError("the dask backend needs --scheduler tcp://HOST:PORT",
                              key="--scheduler")
        if self.scheduler is not None:
            if self.kind != "dask":
                raise ConfigError("is only used with --backend dask", key="--scheduler")
            check_scheduler(self.scheduler)


def check_scheduler(address: str) -> str:
    """Validate a dask scheduler address ``tcp://HOST:PORT`` (or ``tls://``) before any use.

    Parameters
    ----------
    address : str
        The ``--scheduler`` value.

    Returns
    -------
    str
        ``address`` unchanged.

    Raises
    ------
    ConfigError
        If it is not ``tcp://HOST:PORT`` / ``tls://HOST:PORT`` with a port in 1..65535
        (key ``--scheduler``).

    Examples
    --------
    >>> check_scheduler("tcp://127.0.0.1:8786")
    'tcp://127.0.0.1:8786'
    """
    m = _SCHEDULER.fullmatch(address) if isinstance(address, str) else None
    if m is None or not 1 <= int(m["port"]) <= 65535:
        shown = address if isinstance(address, str) and len(address) <= 80 else "the value"
        raise ConfigError(f"expected tcp://HOST:PORT (port 1-65535), got {shown!r}",
                          key="--scheduler")
    return address


def cap_jobs(jobs: int) -> int:
    """``jobs`` capped at the CPUs this process may use (:func:`joblib.cpu_count`).

    Applied to ``--jobs`` and to every :class:`Backend` before anything is sized by the
    job count (chunk layouts, worker pools), so ``--jobs 99999999999999999999999`` costs
    nothing.

    Parameters
    ----------
    jobs : int
        Requested worker processes (>= 1).

    Returns
    -------
    int
        ``max(1, min(jobs, cpu_count()))``.

    Examples
    --------
    >>> cap_jobs(10 ** 23) == cpu_count(), cap_jobs(1)
    (True, 1)
    """
    return max(1, min(int(jobs), cpu_count()))


def n_workers(backend: Backend, n_pending: int) -> int:
    """Local worker processes actually started for ``n_pending`` chunks.

    Never more than the chunks to run, the CPUs available to this process
    (:func:`joblib.cpu_count`, which honours affinity and cgroup limits) or ``backend.jobs``,
    and never fewer than one.  Only meaningful for the ``loky`` backend (a dask cluster uses
    its own workers).

    Parameters
    ----------
    backend : Backend
        Its ``jobs`` is the requested number of local workers.
    n_pending : int
        Chunks still to run.

    Returns
    -------
    int
        ``max(1, min(backend.jobs, n_pending, cpu_count()))``.

    Examples
    --------
    >>> n_workers(Backend("loky", jobs=64), 1)
    1
    """
    return max(1, min(backend.jobs, n_pending, cpu_count()))


def make_chunks(n: int, *, chunk_size: Optional[int] = None, workers: int = 2) -> list[list[int]]:
    """Split ``range(n)`` into contiguous chunks of ``chunk_size`` items (the last may be shorter).

    Without ``chunk_size``, at most ``ceil(n / (4 workers))`` items a chunk (about four chunks
    per worker), and among those sizes the largest one whose chunks, handed to ``workers``
    equally fast workers as they become free, finish soonest: 21 items on 2 workers are
    chunks of 2 (the busiest worker runs 11 items), not of 3 (7 chunks: 12 items against 9).

    Parameters
    ----------
    n : int
        Number of items.
    chunk_size : int, optional
        Items per chunk; ``None`` chooses it as described above.
    workers : int
        Number of workers the automatic size is balanced for (values < 1 count as 1);
        ignored when ``chunk_size`` is given.

    Returns
    -------
    list of list of int
        The item indices of each chunk, in order; empty for ``n == 0``.

    Examples
    --------
    >>> [len(c) for c in make_chunks(21, workers=2)]
    [2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 1]
    >>> make_chunks(5, chunk_size=2)
    [[0, 1], [2, 3], [4]]
    """
    if chunk_size is None:
        w = max(1, min(workers, n))
        largest = max(1, -(-n // (4 * w)))
        chunk_size = min(range(largest, 0, -1), key=lambda c: _makespan(n, c, w))
    return [list(range(i, min(n, i + chunk_size))) for i in range(0, n, chunk_size)]


def run_chunks(fn, task, items: list, *, backend: Backend, chunk_size: Optional[int] = None,
               completed: Optional[dict] = None,
               on_chunk: Optional[Callable[[int, list], None]] = None,
               progress: Optional[Callable[[int, int], None]] = None) -> list:
    """``[fn(task, item) for item in items]``, chunk by chunk on ``backend``, in item order.

    The items are split by :func:`make_chunks` (balanced for ``backend.jobs`` workers on
    loky, for 4 on dask) and the pending chunks run through :func:`iter_chunks`; chunks may
    finish in any order, the returned list is in item order.  Chunk ids are the indices of
    the chunks from :func:`make_chunks`, so a resumed run must use the same ``chunk_size``
    and backend job count as the interrupted one.

    Parameters
    ----------
    fn : callable
        ``fn(task, item) -> result``; a module-level, pure function (it is pickled to the
        worker processes).
    task : object
        Everything ``fn`` needs besides the item (pickled once per chunk).
    items : list
        The items (scenario parameters) to evaluate.
    backend : Backend
        Where the chunks run (with one local worker, serially in this process).
    chunk_size : int, optional
        Items per chunk (default: see :func:`make_chunks`).
    completed : dict, optional
        ``{chunk_id: results}`` already computed (resume); those chunks are skipped and
        their stored results are returned as they are.
    on_chunk : callable, optional
        ``on_chunk(chunk_id, results)`` in this process as each chunk arrives (e.g. to
        store it for a later resume).
    progress : callable, optional
        ``progress(done, total)`` in items; called once before the first chunk (counting
        the completed chunks) and after each chunk.

    Returns
    -------
    list
        ``fn(task, item)`` for every item, in item order.

    Raises
    ------
    ConfigError
        ``--scheduler``/``--backend`` when a dask cluster cannot be reached or
        ``distributed`` is not installed.  Exceptions raised by ``fn`` propagate.

    Examples
    --------
    >>> import operator
    >>> serial = Backend("loky", jobs=1)
    >>> run_chunks(operator.mul, 10, [1, 2, 3, 4, 5], backend=serial, chunk_size=2)
    [10, 20, 30, 40, 50]

    Resuming: chunk 0 is taken from ``completed`` and not recomputed.

    >>> seen = []
    >>> run_chunks(operator.mul, 10, [1, 2, 3, 4, 5], backend=serial, chunk_size=2,
    ...            completed={0: [-1, -1]}, on_chunk=lambda cid, out: seen.append(cid))
    [-1, -1, 30, 40, 50]
    >>> seen
    [1, 2]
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
    every setting it needs is in ``task``.  Each chunk runs with BLAS/OpenMP thread pools
    limited to one thread.  With one local worker (:func:`n_workers`) the chunks run
    serially in this process, in the order of ``pending``; otherwise on loky worker
    processes (which exit when this process dies) or on the dask cluster.

    Parameters
    ----------
    fn : callable
        ``fn(task, params) -> result``, module-level and pure.
    task : object
        Settings shared by every call.
    scenarios : sequence
        All items; ``chunks`` index into it.
    chunks : list of list of int
        Item indices of every chunk (as from :func:`make_chunks`).
    pending : list of int
        Ids (indices into ``chunks``) of the chunks to run; nothing is yielded when empty.
    backend : Backend
        Where the chunks run.

    Yields
    ------
    chunk_id : int
        Index of the finished chunk in ``chunks``.
    results : list
        ``fn(task, scenarios[i])`` for the chunk's items, in chunk order.

    Raises
    ------
    ConfigError
        ``--scheduler``/``--backend`` when the dask cluster cannot be reached or
        ``distributed`` is missing.

    Examples
    --------
    >>> import operator
    >>> list(iter_chunks(operator.add, 100, [1, 2, 3], [[0, 1], [2]], [1, 0],
    ...                  Backend("loky", jobs=1)))
    [(1, [103]), (0, [101, 102])]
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
            _close_quietly(client)
    elif n_workers(backend, len(pending)) == 1:
        for cid in pending:
            yield _eval_chunk(fn, task, cid, [scenarios[i] for i in chunks[cid]])
    else:
        # each worker watches this process and exits when it dies (kill -9 included)
        with parallel_config(backend="loky", initializer=_exit_with_parent,
                             initargs=(os.getpid(),)):
            yield from Parallel(n_jobs=n_workers(backend, len(pending)),
                                return_as="generator_unordered")(calls)


_SCHEDULER = re.compile(r"(tcp|tls)://(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]{1,253}):"
                        r"(?P<port>[0-9]{1,5})")


def _dask_client(address):
    if not address:
        raise ConfigError("the dask backend needs --scheduler tcp://HOST:PORT", key="--scheduler")
    check_scheduler(address)
    try:
        from dask.distributed import Client
    except ImportError:
        raise ConfigError("the dask backend needs the 'distributed' package "
                          "(pip install 'ocmsweep[cluster]')", key="--backend") from None
    probe_scheduler(address)
    box: dict = {}

    def connect():
        try:
            box["client"] = Client(address, timeout=f"{CONNECT_TIMEOUT}s", set_as_default=False)
        except Exception as exc:      # OSError, TimeoutError, or dask's own connection errors
            box["error"] = exc

    # dask's own timeout does not cover a server that accepts and never completes the
    # handshake: the connection runs in a daemon thread this process stops waiting for
    t = threading.Thread(target=connect, name="ocmsweep-dask-connect", daemon=True)
    t.start()
    t.join(3 * CONNECT_TIMEOUT)
    if "client" in box:
        return box["client"]
    exc = box.get("error")
    why = ((str(exc).strip().splitlines() or [type(exc).__name__])[0] if exc is not None
           else f"no Dask handshake within {3 * CONNECT_TIMEOUT:g} s")
    raise ConfigError(f"cannot reach the dask scheduler at {address}: {why}",
                      key="--scheduler")


def probe_scheduler(address: str, timeout: float = None) -> None:
    """Refuse, within ``timeout`` seconds, a ``tcp://`` address that does not speak Dask.

    A dask scheduler sends its handshake as soon as it accepts a connection, so a server
    that accepts and stays silent (an HTTP server, a stuck process) is refused here
    instead of blocking the run.  ``tls://`` addresses are left to dask's own connection
    timeout (a TLS server waits for the client to speak first).

    Parameters
    ----------
    address : str
        ``tcp://HOST:PORT`` (validated by :func:`check_scheduler`).
    timeout : float, optional
        Seconds for the connection and for the first bytes (default
        :data:`CONNECT_TIMEOUT`).

    Raises
    ------
    ConfigError
        Key ``--scheduler``: nothing listens, the connection times out, or the server sends
        nothing.

    Examples
    --------
    A local server that accepts and never answers:

    >>> import socket
    >>> srv = socket.socket(); srv.bind(("127.0.0.1", 0)); srv.listen(1)
    >>> port = srv.getsockname()[1]
    >>> probe_scheduler(f"tcp://127.0.0.1:{port}", timeout=0.5)   # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: --scheduler: tcp://127.0.0.1:... accepted the connection but sent no Dask handshake within 0.5 s; is it a dask scheduler?
    >>> srv.close()
    """
    import socket

    timeout = CONNECT_TIMEOUT if timeout is None else float(timeout)
    m = _SCHEDULER.fullmatch(address)
    if m is None or address.startswith("tls://"):
        return
    host = m["host"].strip("[]")
    try:
        with socket.create_connection((host, int(m["port"])), timeout=timeout) as sock:
            sock.settimeout(timeout)
            try:
                first = sock.recv(1)
            except socket.timeout:
                raise ConfigError(f"{address} accepted the connection but sent no Dask "
                                  f"handshake within {timeout:g} s; is it a dask scheduler?",
                                  key="--scheduler") from None
    except OSError as exc:
        why = exc.strerror or str(exc) or type(exc).__name__
        raise ConfigError(f"cannot reach the dask scheduler at {address}: {why}",
                          key="--scheduler") from None
    if not first:
        raise ConfigError(f"{address} closed the connection without a Dask handshake",
                          key="--scheduler")


def _close_quietly(client):
    try:
        client.close(timeout=5)
    except Exception:                 # a lost scheduler must not hide the real outcome
        pass


def _exit_with_parent(parent_pid: int, period: float = 0.5) -> None:
    """Worker initializer: a daemon thread ends this worker once ``parent_pid`` is gone.

    loky does not stop idle or busy workers when the main process is killed (they linger
    until their idle timeout, 300 s, or the end of their chunk); an orphan is re-parented, so
    its parent pid changes.
    """
    def watch():
        while os.getppid() == parent_pid:
            time.sleep(period)
        os._exit(1)

    threading.Thread(target=watch, name="ocmsweep-parent-watch", daemon=True).start()


def _makespan(n: int, chunk_size: int, workers: int) -> int:
    """Items run by the busiest of ``workers`` equal workers taking ``n`` items in chunks of
    ``chunk_size`` in order, each chunk going to the first worker free (unit item cost)."""
    full, rest = divmod(n, chunk_size)
    rounds, extra = divmod(full, workers)       # full chunks: `rounds` each, `extra` one more
    loads = sorted([(rounds + (k < extra)) * chunk_size for k in range(workers)])
    if rest:
        loads[0] += rest                        # the short last chunk to the least loaded
    return max(loads)


def _eval_chunk(fn, task, cid, chunk):
    with threadpool_limits(limits=1):
        return cid, [fn(task, p) for p in chunk]
