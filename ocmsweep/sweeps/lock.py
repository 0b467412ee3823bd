"""One writer per result: an exclusive lock file beside each result (``<name>.h5.lock``).

A run that writes ``<out>/<name>.h5`` (and its ``<name>.h5.partial/`` resume folder) first
takes ``fcntl.flock(LOCK_EX | LOCK_NB)`` on ``<name>.h5.lock`` and records its pid, host and
start time in it.  A second run with the same output refuses at once, naming the first run,
so it never deletes or overwrites the first run's partial folder or file.  The kernel drops
the lock when its owner exits, however it exits (``kill -9`` included), so a stale lock file
never blocks a later run; the owner removes the file when it is done.
"""

from __future__ import annotations

import contextlib
import datetime
import fcntl
import json
import os
import socket
import stat
import time
from pathlib import Path
from typing import Iterator

from ..errors import ConfigError
from ..models.reader import file_kind

__all__ = ["result_lock", "lock_path"]


def lock_path(result) -> Path:
    """The lock file of a result: ``<result>.lock``.

    Parameters
    ----------
    result : str or Path

    Examples
    --------
    >>> lock_path("results/x.h5").name
    'x.h5.lock'
    """
    return Path(str(result) + ".lock")


@contextlib.contextmanager
def result_lock(result, *, key: str = "--out") -> Iterator[Path]:
    """Hold the exclusive lock of ``result`` for the duration of the ``with`` block.

    Parameters
    ----------
    result : str or Path
        The result file about to be written (its directory must exist).
    key : str
        Locator named in the error.

    Yields
    ------
    Path
        The lock file.

    Raises
    ------
    ConfigError
        At once, if another process holds the lock; the message names its pid, host and
        start time.

    Examples
    --------
    >>> import tempfile
    >>> d = tempfile.mkdtemp()
    >>> with result_lock(Path(d) / "x.h5") as lk:
    ...     lk.name
    'x.h5.lock'
    """
    path = lock_path(result)
    fd = _acquire(path, Path(result), key)
    try:
        yield path
    finally:
        try:
            os.unlink(path)          # still ours: we hold the lock on this very inode
        except OSError:
            pass
        os.close(fd)


def _acquire(path: Path, result: Path, key: str) -> int:
    for _ in range(100):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW
                         | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0), 0o666)
        except OSError as exc:
            raise ConfigError(f"cannot create the lock file {path}: {exc.strerror}",
                              key=key) from None
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            os.close(fd)
            raise ConfigError(f"the lock file {path} is {file_kind(mode)}, not a regular file; "
                              "remove it", key=key)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            owner = _owner(fd)
            os.close(fd)
            raise ConfigError(f"{result} is being written by another ocmsweep run ({owner}); "
                              "wait for it to finish, or use another name or --out",
                              key=key) from None
        try:
            same = os.stat(path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.write(fd, json.dumps({
                "pid": os.getpid(), "host": socket.gethostname(),
                "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                "result": str(result)}).encode())
            return fd
        os.close(fd)                 # the previous owner removed it meanwhile: retry
    raise ConfigError(f"cannot take the lock {path} (it keeps being replaced)", key=key)


def _owner(fd: int) -> str:
    """``pid N on HOST, started T`` from a held lock file (its owner may still be writing it)."""
    for _ in range(20):
        try:
            raw = os.pread(fd, 4096, 0)
            info = json.loads(raw.decode())
            return f"pid {int(info['pid'])} on {info['host']}, started {info['started']}"
        except (OSError, ValueError, KeyError, TypeError):
            time.sleep(0.025)
    return "pid unknown"
