"""Progress on stderr: a rich bar with ETA on a terminal, plain throttled lines otherwise.

A :class:`Reporter` is both the ``progress(done, total)`` callback of the workflows and their
``status(text)`` callback ("writing x.h5", "plotting").  On a terminal it shows a transient bar
(count, elapsed, ETA) that disappears at the end.  When stderr is not a terminal it prints at
most one plain line every ``interval`` seconds (the first only after ``interval`` seconds, so
short runs print nothing and an error stays the only line on stderr), also during a long step
without callbacks; an in-memory stderr (typer's test runner) gets none.  stdout is never used.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from typing import Optional

__all__ = ["Reporter", "reporter"]


class Reporter:
    """Callable ``(done, total)`` progress sink with a :meth:`status` line (see module doc)."""

    def __init__(self, label: str, *, enabled: bool = True, interval: float = 10.0,
                 stream=None, terminal: Optional[bool] = None):
        self.label = label
        self.enabled = enabled
        self.interval = interval
        self.stream = stream if stream is not None else sys.stderr
        self.terminal = (self.stream.isatty() if terminal is None else terminal)
        if not self.terminal and terminal is None and not _is_os_stream(self.stream):
            self.enabled = False             # an in-memory stream (tests): no plain lines
        self._t0 = time.monotonic()
        self._lock = threading.Lock()
        self._ticker = None
        self._stop = threading.Event()
        self._last = self._t0
        self._done, self._total, self._text = 0, None, None
        self._prog = self._task = None

    # -- callbacks -------------------------------------------------------------------------
    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        self._done, self._total = int(done), int(total)
        if self.terminal:
            self._bar(completed=self._done, total=self._total, description=self.label)
        else:
            self._plain()

    def status(self, text: str) -> None:
        """Show what is happening now (writing, plotting).

        On a terminal the bar's description becomes ``"<label>: <text>"``; otherwise the
        text is appended to the plain progress line (printed at most once per
        ``interval``).  Nothing happens when the reporter is disabled.

        Parameters
        ----------
        text : str
            A short phrase such as ``"writing results/x.h5"``.  When its second word
            holds a ``/``, only the last path component is kept (``"writing x.h5"``).

        Examples
        --------
        >>> import io
        >>> buf = io.StringIO()
        >>> rep = Reporter("region", stream=buf, terminal=False, interval=0.0)
        >>> rep(3, 10)
        >>> rep.status("writing results/x.h5")
        >>> rep.close()
        >>> print(buf.getvalue(), end="")
        region, 3/10 (30%), ETA 0 s, 0 s elapsed
        region, 3/10 (30%), ETA 0 s, 0 s elapsed, writing x.h5
        """
        if not self.enabled:
            return
        verb, _, rest = text.partition(" ")
        if rest and "/" in rest:                  # "writing results/x.h5" → "writing x.h5"
            text = f"{verb} {rest.rsplit('/', 1)[-1]}"
        self._text = text
        if self.terminal:
            self._bar(description=f"{self.label}: {text}")
        else:
            self._plain()

    # -- lifecycle -------------------------------------------------------------------------
    def close(self) -> None:
        self._stop.set()
        if self._prog is not None:
            self._prog.stop()
            self._prog = None

    def line(self) -> str:
        """The plain progress line (also what the bar shows)."""
        el = time.monotonic() - self._t0
        parts = [self.label]
        if self._total:
            frac = self._done / self._total
            parts.append(f"{self._done}/{self._total} ({100 * frac:.0f}%)")
            if 0 < self._done < self._total:
                parts.append(f"ETA {_dur(el * (1 - frac) / frac)}")
        parts.append(f"{_dur(el)} elapsed")
        if self._text:
            parts.append(self._text)
        return ", ".join(parts)

    def _plain(self) -> None:
        with self._lock:
            now = time.monotonic()
            if now - self._last >= self.interval:
                self._last = now
                self.stream.write(self.line() + "\n")
                self.stream.flush()
        if self._ticker is None and self.interval > 0:
            # A long step with no callback (a design, one big simulation) still gets a line
            # every ``interval`` seconds.
            self._ticker = threading.Thread(target=self._tick, daemon=True)
            self._ticker.start()

    def _tick(self) -> None:
        while not self._stop.wait(self.interval / 4):
            with self._lock:
                now = time.monotonic()
                if now - self._last >= self.interval:
                    self._last = now
                    self.stream.write(self.line() + "\n")
                    self.stream.flush()

    def _bar(self, **update) -> None:
        if self._prog is None:
            from rich.console import Console
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress, SpinnerColumn,
                                       TextColumn, TimeElapsedColumn, TimeRemainingColumn)

            self._prog = Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                                  MofNCompleteColumn(), TimeElapsedColumn(),
                                  TextColumn("ETA"), TimeRemainingColumn(),
                                  console=Console(file=self.stream), transient=True)
            self._prog.start()
            self._task = self._prog.add_task(self.label, total=self._total)
        self._prog.update(self._task, **update)


@contextlib.contextmanager
def reporter(label: str, *, enabled: bool = True, interval: float = 10.0):
    """A :class:`Reporter` that is closed (its bar removed) however the block ends.

    The reporter writes to ``sys.stderr``: a transient rich bar when stderr is a terminal,
    else plain lines (none when stderr is an in-memory stream, as under typer's
    ``CliRunner``).

    Parameters
    ----------
    label : str
        Name shown first on the bar / line (the command name, ``"region"``).
    enabled : bool, optional
        ``False``: print nothing (``--no-progress``); default ``True``.
    interval : float, optional
        Least time between two plain lines [s] (default 10); the first line comes only
        after ``interval`` seconds.

    Yields
    ------
    Reporter
        The ``progress(done, total)`` callback, with ``.status(text)``.

    Examples
    --------
    >>> with reporter("region", enabled=False) as rep:
    ...     rep(1, 4)                        # disabled: nothing is printed
    ...     rep.status("plotting")
    >>> rep.label, rep.enabled, rep.interval
    ('region', False, 10.0)
    """
    rep = Reporter(label, enabled=enabled, interval=interval)
    try:
        yield rep
    finally:
        rep.close()


def _dur(s: float) -> str:
    s = int(round(s))
    if s < 60:
        return f"{s} s"
    m, s = divmod(s, 60)
    if m < 60:
        return f"{m} min {s:02d} s"
    h, m = divmod(m, 60)
    return f"{h} h {m:02d} min"


def _is_os_stream(stream) -> bool:
    try:
        stream.fileno()
    except (AttributeError, OSError, ValueError):
        return False
    return True
