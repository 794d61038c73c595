"""How a ``pamid`` command runs: one error line and an exit code for every failure, logging
with ``-v``, whole-number options."""

from __future__ import annotations

import logging
import math
import signal
import sys
import warnings
from contextlib import contextmanager

import typer
from rich.markup import escape

from pamid.cli.console import _emit, _quiet_streams, err
from pamid.errors import ConfigError, Interrupted, PamidError, PamidWarning, shown
from pamid.interrupts import exit_code, signal_name, signal_number, stop_signals


def _whole(value: str | None, option: str) -> int | None:
    """An option's whole number: digits, or a whole number in scientific notation (1e6); else
    one error line. The config's validation then checks its range."""
    if value is None:
        return None
    text = value.strip()
    try:
        return int(text)
    except ValueError:
        pass
    try:
        number = float(text)
    except ValueError:
        number = math.nan
    if math.isfinite(number) and number.is_integer():
        return int(number)
    raise ConfigError(f"{shown(value)} is not a whole number", where=option, hint=f"e.g. {option} 500")


class _StderrHandler(logging.Handler):
    """Log records as plain lines on the stderr of the moment (user text is never markup);
    ``verbose`` is the ``-v`` count it was set up for."""

    verbose = 0

    def emit(self, record: logging.LogRecord) -> None:
        try:
            sys.stderr.write(self.format(record) + "\n")
            sys.stderr.flush()
        except Exception:  # logging must never break a command
            self.handleError(record)


@contextmanager
def _logging(verbose: int):
    """Python logging of the ``pamid`` logger on stderr while a command runs: INFO for one
    ``-v``, DEBUG for two or more (those given before the command and after it add up);
    nothing is configured without ``-v``."""
    if verbose <= 0:
        yield
        return
    logger = logging.getLogger("pamid")
    handler = next((h for h in logger.handlers if isinstance(h, _StderrHandler)), None)
    added = handler is None
    if handler is None:
        handler = _StderrHandler()
        handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
        logger.addHandler(handler)
    level, before = logger.level, handler.verbose
    handler.verbose = before + verbose
    logger.setLevel(logging.INFO if handler.verbose == 1 else logging.DEBUG)
    try:
        yield
    finally:
        handler.verbose = before
        logger.setLevel(level)
        if added:
            logger.removeHandler(handler)


@contextmanager
def _friendly_errors(*, json_output: bool = False, verbose: int = 0):
    """Run a command: a PamidError is one line and exit code 1; Ctrl-C, SIGTERM and SIGHUP
    are one line and exit code 128 + the signal (130, 143, 129); numpy's floating-point
    warnings (an overflow in an invalid candidate) are not printed (results are unchanged:
    a warning changes no number).

    Parameters
    ----------
    json_output : bool
        ``--json``: an error or an interrupt is also one object ``{"error": LINE,
        "exit_code": CODE}`` on stdout (the line is still printed on stderr).
    verbose : int
        The command's ``-v`` count (added to the one before the command): log on stderr.
    """
    import threading

    from pamid.errors import one_line_text

    def fail(line: str, code: int) -> typer.Exit:
        if json_output:
            try:
                _emit({"error": line, "exit_code": code})
            except OSError:  # stdout cannot be written (a full disk, a closed pipe): the line is on stderr
                _quiet_streams()
        return typer.Exit(code)

    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.default_int_handler) if main else None
    try:
        with warnings.catch_warnings(), stop_signals(), _logging(verbose):
            warnings.filterwarnings("ignore", message=r".*encountered in", category=RuntimeWarning)
            shown_before = warnings.showwarning

            def show(message, category, filename, lineno, file=None, line=None):
                if issubclass(category, PamidWarning):
                    text = escape(one_line_text(str(message)))
                    err.print(f"[yellow]warning:[/] {text}", highlight=False, soft_wrap=True)
                else:
                    shown_before(message, category, filename, lineno, file, line)

            warnings.showwarning = show
            from pamid.environment import check as check_environment

            check_environment()  # before numba and matplotlib load (NUMBA_*, MPLBACKEND, ulimit -v, caches)
            yield
    except Interrupted as exc:
        err.print(f"[bold yellow]interrupted:[/] {escape(exc.one_line())}", highlight=False, soft_wrap=True)
        raise fail(f"interrupted: {exc.one_line()}", exit_code(exc.signum)) from None
    except PamidError as exc:
        err.print(f"[bold red]error:[/] {escape(exc.one_line())}", highlight=False, soft_wrap=True)
        raise fail(f"error: {exc.one_line()}", 1) from None
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM / SIGHUP outside the GA (no checkpoint to save)
        signum = signal_number(exc)
        err.print(
            f"[bold red]interrupted[/] ({escape(signal_name(signum))}); no result files were written",
            highlight=False,
            soft_wrap=True,
        )
        raise fail(f"interrupted ({signal_name(signum)}); no result files were written", exit_code(signum)) from None
    except typer.Exit:
        raise
    except BrokenPipeError:  # stdout or stderr is a pipe whose reader has gone (`pamid ... | head`)
        _quiet_streams()
        raise typer.Exit(1) from None  # quietly, as rich does for its own writes
    except MemoryError as exc:  # an allocation the machine (or ulimit -v) refused
        said = one_line_text(str(exc)) if str(exc) else "an allocation failed"
        line = (
            f"out of memory: {said} (lower ga.population, the number of islands or workers, or the logs' "
            "length; or free memory)"
        )
        err.print(f"[bold red]error:[/] {escape(line)}", highlight=False, soft_wrap=True)
        raise fail(f"error: {line}", 1) from None
    except Exception as exc:  # a bug, not a user mistake: still one line
        said = one_line_text(f"{type(exc).__name__}: {exc}")
        err.print(
            f"[bold red]internal error:[/] {escape(said)} (please report this with your config)",
            highlight=False,
            soft_wrap=True,
        )
        raise fail(f"internal error: {said}", 1) from None
    finally:
        if main and previous is not None:
            signal.signal(signal.SIGINT, previous)
