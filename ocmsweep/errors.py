"""User-facing error types.

Every problem a user can fix (a bad config value, a design that has no solution, an
output directory that cannot be written) is raised as :class:`OcmSweepError`.  The CLI
turns it into one line ``error: <key>: <message>`` and exit status 2.
"""

from __future__ import annotations

__all__ = ["OcmSweepError", "DesignError", "ConfigError"]


class OcmSweepError(Exception):
    """An error the user can fix; ``key`` names the config key (dotted path) at fault.

    Parameters
    ----------
    message : str
        One-line description of the problem.
    key : str, optional
        Dotted config path (``design.lqr``) or other locator (``--out``).
    """

    exit_code = 2

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.message = message
        self.key = key

    def with_key(self, key: str) -> "OcmSweepError":
        """Return a copy of this error attributed to ``key`` (keeps an existing key).

        Used where a low-level check raised without knowing which config entry it was
        checking: the caller re-raises the error under the dotted path it was resolving.
        An error that already has a key keeps it (the more specific location wins).

        Parameters
        ----------
        key : str
            Dotted config path (``sweep.nu_x``) or option name (``--out``) to attribute
            the error to when it has no key yet.

        Returns
        -------
        OcmSweepError
            A new error of the same class (``ConfigError`` stays ``ConfigError``) with the
            same message and ``self.key or key`` as its key; ``self`` is not modified.

        Examples
        --------
        >>> from ocmsweep.errors import ConfigError, DesignError
        >>> err = ConfigError("must be > 0").with_key("sweep.nu_x.num")
        >>> type(err).__name__, str(err)
        ('ConfigError', 'sweep.nu_x.num: must be > 0')
        >>> str(DesignError("no stabilizing solution", key="design.lqr").with_key("design"))
        'design.lqr: no stabilizing solution'
        """
        return type(self)(self.message, key=self.key or key)

    def __str__(self) -> str:
        return f"{self.key}: {self.message}" if self.key else self.message


class DesignError(OcmSweepError):
    """A control design step has no valid solution (Riccati, Lyapunov, Hurwitz checks)."""


class ConfigError(OcmSweepError):
    """The configuration file or a command-line option is invalid."""
