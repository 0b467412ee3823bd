"""numba's JIT decorator with its on-disk cache in a writable place (or no cache).

numba caches compiled machine code beside the source (``__pycache__`` of the package) or,
when that is read-only, in a user-wide cache directory under ``$HOME``.  In a read-only
install run by a user whose ``HOME`` is not writable neither works, and ``@njit(cache=True)``
raises ``RuntimeError: cannot cache function '_steps': no locator available`` at import.
:func:`cache_dir` chooses, before numba is imported, the first writable of

1. ``NUMBA_CACHE_DIR`` when the user set it (respected as it is);
2. the package's own directory (numba's default: nothing to set);
3. ``$XDG_CACHE_HOME/ocmsweep/numba`` or ``~/.cache/ocmsweep/numba``;
4. ``<tempdir>/ocmsweep-numba-<uid>`` (created mode 0700, owned by this user);

and :func:`njit` compiles with ``cache=True`` there, or without a cache (compiled again in
each process, no message) when none is writable.  Results do not depend on any of this.

Examples
--------
>>> from ocmsweep.core.jit import njit
>>> @njit()
... def add(a, b):
...     return a + b
>>> add(1.5, 2.0)
3.5
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import Optional

__all__ = ["cache_dir", "njit"]

_CHOICE: dict = {}


def _writable_dir(path: Path, *, private: bool = False) -> bool:
    """Create ``path`` if needed and check a file can be made in it."""
    try:
        path.mkdir(parents=True, exist_ok=True, mode=0o700 if private else 0o777)
        if private:
            st = path.stat()
            if st.st_uid != os.getuid() or st.st_mode & 0o022:
                return False                 # someone else's (or shared-writable) tmp folder
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=path)
        os.close(fd)
        os.unlink(probe)
        return True
    except OSError:
        return False


def cache_dir() -> Optional[str]:
    """The directory numba caches compiled code in, chosen once per process (see module doc).

    Sets ``NUMBA_CACHE_DIR`` (and numba's loaded configuration, if numba was imported
    already) when the package directory is not writable.

    Returns
    -------
    str or None
        The cache directory; ``None`` when nothing is writable (compile without a cache).

    Examples
    --------
    >>> d = cache_dir()
    >>> d is None or os.path.isdir(d)
    True
    """
    if "dir" in _CHOICE:
        return _CHOICE["dir"]
    chosen: Optional[str] = None
    if os.environ.get("NUMBA_CACHE_DIR"):
        chosen = os.environ["NUMBA_CACHE_DIR"]
    else:
        pkg = Path(__file__).resolve().parent
        pycache = pkg / "__pycache__"
        if (pycache.is_dir() and os.access(pycache, os.W_OK | os.X_OK)) or \
                (not pycache.exists() and os.access(pkg, os.W_OK | os.X_OK)):
            chosen = str(pycache)            # numba's default locator works
        else:
            xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(
                os.path.expanduser("~"), ".cache")
            tmp = Path(tempfile.gettempdir()) / f"ocmsweep-numba-{os.getuid()}"
            for cand, private in ((Path(xdg) / "ocmsweep" / "numba", False), (tmp, True)):
                if _writable_dir(cand, private=private):
                    chosen = str(cand)
                    os.environ["NUMBA_CACHE_DIR"] = chosen
                    config = sys.modules.get("numba.core.config")
                    if config is not None:   # numba was imported first: update it too
                        config.CACHE_DIR = chosen
                    break
    _CHOICE["dir"] = chosen
    return chosen


def njit(**options):
    """``numba.njit(cache=..., **options)``: cached where :func:`cache_dir` says, else not.

    Parameters
    ----------
    **options
        Further ``numba.njit`` options (``fastmath``, ``error_model``, ...).

    Returns
    -------
    callable
        The decorator.
    """
    cache = cache_dir() is not None
    import numba                              # after NUMBA_CACHE_DIR is settled

    def decorate(fn):
        if cache:
            try:
                return numba.njit(cache=True, **options)(fn)
            except (RuntimeError, OSError):   # "cannot cache function ...: no locator"
                pass
        return numba.njit(cache=False, **options)(fn)

    return decorate
