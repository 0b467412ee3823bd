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
