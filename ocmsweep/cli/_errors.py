"""The one-line error contract of the command line, for typer's own errors too.

Every way a command can fail on input the user can fix ends in **one** line on stderr,
``error: <key>: <problem>``, and exit status 2:

* :class:`ocmsweep.errors.OcmSweepError` raised by a workflow (``user_errors`` in
  :mod:`._common` prints it);
* typer/click usage errors — a bad option value (``--jobs abc``), an unknown option, a
  missing CONFIG argument, an unknown command — which typer would otherwise print as a usage
  block or a rich box (:class:`OneLineErrors`, the root command's class);
* Python warnings (scipy ``RuntimeWarning``, matplotlib ``UserWarning`` on a one-point axis)
  are not printed at all, in this process and in the worker processes it starts, unless the
  user asks for them with ``PYTHONWARNINGS`` or ``python -W`` (:func:`quiet_warnings`).

``--help`` and ``--version`` still print and exit 0; a bare ``ocmsweep`` (or
``ocmsweep model``) still prints the help.
"""

from __future__ import annotations

import contextlib
import os
import sys
import warnings

import typer
from typer.core import TyperGroup

try:                                   # typer >= 0.20 vendors click as typer._click
    from typer._click import exceptions as _click_exc
except ImportError:                    # pragma: no cover - older typer on click
    from click import exceptions as _click_exc

__all__ = ["OneLineErrors", "quiet_warnings", "usage_error_line"]


class OneLineErrors(TyperGroup):
    """Root command group: usage errors become ``error: <key>: <message>``, exit status 2.

    Used as ``typer.Typer(cls=OneLineErrors)``; works the same from the console script and
    from typer's ``CliRunner``.  Asked for ``standalone_mode=False``, it behaves exactly like
    typer (exceptions propagate to the caller).
    """

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True,
             **extra):
        """Run the command line and exit with its status (click's ``main``, one-line errors).

        In standalone mode (the console script, ``CliRunner``) the command runs inside
        :func:`quiet_warnings` and this method always ends with ``sys.exit(code)``:

        * 0, or the command's integer return value / ``typer.Exit`` code (``user_errors``
          turns an :class:`~ocmsweep.errors.OcmSweepError` into ``typer.Exit(2)``);
        * 2 for a click/typer usage error, printed as the one line of
          :func:`usage_error_line` on stderr;
        * the help's exit code for a bare ``ocmsweep`` (the help is printed);
        * 1 for ``typer.Abort`` (``error: aborted``) and for a closed stdout pipe
          (``ocmsweep ... | head``; nothing more is printed).

        Parameters
        ----------
        args : list of str, optional
            Command-line arguments without the program name (default: ``sys.argv[1:]``).
        prog_name : str, optional
            Program name shown in help and usage text (default: from ``sys.argv[0]``).
        complete_var : str, optional
            Environment variable that triggers shell completion (click's default when
            ``None``).
        standalone_mode : bool, optional
            ``True`` (default): handle errors as above and exit.  ``False``: exactly
            typer's behaviour -- exceptions propagate and the return value is returned.
        **extra
            Passed on to click's ``Context`` (e.g. ``obj``, ``terminal_width``).

        Returns
        -------
        object
            Only with ``standalone_mode=False``: what click's ``main`` returns (the
            command's return value or an exit code).

        Raises
        ------
        SystemExit
            Always in standalone mode, with the exit status above.

        Examples
        --------
        >>> from typer.testing import CliRunner
        >>> from ocmsweep.cli import app
        >>> res = CliRunner().invoke(app, ["region", "configs/scalar.yaml", "--bogus"])
        >>> res.exit_code
        2
        >>> print(res.stderr, end="")
        error: --bogus: no such option (did you mean --jobs, --out?)
        >>> res = CliRunner().invoke(app, ["region", "does_not_exist.yaml"])
        >>> res.exit_code
        2
        >>> print(res.stderr, end="")
        error: does_not_exist.yaml: cannot read config file: No such file or directory
        """
        if not standalone_mode:
            return super().main(args=args, prog_name=prog_name, complete_var=complete_var,
                                standalone_mode=False, **extra)
        code = 0
        with quiet_warnings():
            try:
                rv = super().main(args=args, prog_name=prog_name, complete_var=complete_var,
                                  standalone_mode=False, **extra)
                code = rv if isinstance(rv, int) and not isinstance(rv, bool) else 0
            except _click_exc.NoArgsIsHelpError as exc:
                if exc.format_message().strip():  # rich help is already printed on stdout
                    exc.show()                    # bare `ocmsweep`: the help, as before
                code = exc.exit_code
            except _click_exc.ClickException as exc:
                typer.echo(usage_error_line(exc), err=True)
                code = 2
            except typer.Abort:
                typer.echo("error: aborted", err=True)
                code = 1
            except BrokenPipeError:              # `ocmsweep ... | head`: stop quietly
                sys.stdout = open(os.devnull, "w")
                code = 1
        sys.exit(code)


def usage_error_line(exc) -> str:
    """``error: <option or argument>: <message>`` for a typer/click exception (one line).

    The key is the long option name (``--jobs``), the argument's name in capitals
    (``CONFIG``), ``COMMAND`` for an unknown command, the file name of a file error, or
    ``usage``; a multi-line message is joined with ``"; "``.

    Parameters
    ----------
    exc : click.exceptions.ClickException
        The usage error raised while parsing (``NoSuchOption``, ``BadParameter``,
        ``MissingParameter``, ``BadOptionUsage``, ``FileError``, ``UsageError``).

    Returns
    -------
    str
        The line without a trailing newline.

    Examples
    --------
    >>> from typer._click.exceptions import NoSuchOption
    >>> usage_error_line(NoSuchOption("--bogus", possibilities=["--out"]))
    'error: --bogus: no such option (did you mean --out?)'
    """
    key, msg = _describe(exc)
    return f"error: {key}: {_one_line(msg)}"


@contextlib.contextmanager
def quiet_warnings():
    """Silence Python warnings here and in worker processes started inside the block.

    Does nothing when the user asked for warnings (``PYTHONWARNINGS`` set, or ``python -W``).
    Worker processes (loky, dask local workers) inherit ``PYTHONWARNINGS=ignore`` from the
    environment, which is restored on exit.

    Examples
    --------
    >>> import warnings
    >>> with quiet_warnings():
    ...     warnings.warn("not shown")
    """
    if sys.warnoptions or "PYTHONWARNINGS" in os.environ:
        yield
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        os.environ["PYTHONWARNINGS"] = "ignore"
        try:
            yield
        finally:
            os.environ.pop("PYTHONWARNINGS", None)


def _describe(exc) -> tuple[str, str]:
    if isinstance(exc, _click_exc.NoSuchOption):
        hint = ""
        if exc.possibilities:
            hint = f" (did you mean {', '.join(sorted(exc.possibilities))}?)"
        return exc.option_name, f"no such option{hint}"
    if isinstance(exc, _click_exc.BadOptionUsage):
        return exc.option_name, exc.message
    if isinstance(exc, _click_exc.BadParameter):
        key = _param_key(exc)
        if isinstance(exc, _click_exc.MissingParameter):
            kind = exc.param_type or (exc.param.param_type_name if exc.param else "parameter")
            where = f"; see '{exc.ctx.command_path} --help'" if exc.ctx is not None else ""
            return key, f"missing {kind}{where}"
        return key, f"invalid value: {exc.message}"
    if isinstance(exc, _click_exc.FileError):
        return exc.filename, exc.message
    if isinstance(exc, _click_exc.UsageError) and exc.message.startswith("No such command"):
        return "COMMAND", exc.message
    return "usage", exc.format_message()


def _param_key(exc) -> str:
    hint = exc.param_hint
    if hint is not None:
        return hint if isinstance(hint, str) else " / ".join(hint)
    p = exc.param
    if p is None:
        return "usage"
    if p.param_type_name == "argument":
        return (p.name or "argument").upper()
    longs = [o for o in p.opts if o.startswith("--")]
    return (longs or list(p.opts) or [p.name or "option"])[0]


def _one_line(msg: str) -> str:
    parts = [line.strip() for line in str(msg).splitlines() if line.strip()]
    return "; ".join(parts).rstrip(".") or "invalid usage"
