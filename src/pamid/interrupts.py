"""Signals that stop a run: Ctrl-C (SIGINT), SIGTERM and SIGHUP.

The three are treated alike: a long run abandons the generation in progress, saves its
checkpoint and stops with one line; the exit code is 128 plus the signal's number (130,
143, 129). Python turns SIGINT into :class:`KeyboardInterrupt`; :func:`stop_signals`
makes SIGTERM and SIGHUP raise :class:`Stopped`, a :class:`KeyboardInterrupt` of its own
that carries the signal, so every ``except KeyboardInterrupt`` handles all three.
:func:`held` defers the three while a block that must not be cut (a checkpoint write, the
renames that put a result set in place) runs.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType

__all__ = ["Stopped", "STOP_SIGNALS", "signal_number", "exit_code", "signal_name", "stop_signals", "held"]

#: the signals that stop a run (those that exist on this platform)
STOP_SIGNALS = tuple(s for s in (getattr(signal, n, None) for n in ("SIGINT", "SIGTERM", "SIGHUP")) if s is not None)


class Stopped(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised like Ctrl-C's :class:`KeyboardInterrupt`.

    Parameters
    ----------
    signum : int
        The signal's number.
    """

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = int(signum)


def signal_number(exc: BaseException | None) -> int:
    """The signal behind an interrupt: a :class:`Stopped`'s, else SIGINT's."""
    return int(getattr(exc, "signum", signal.SIGINT))


def exit_code(signum: int) -> int:
    """The shell's exit code of a process stopped by ``signum``: 128 + its number."""
    return 128 + int(signum)


def signal_name(signum: int) -> str:
    """``"SIGTERM"`` for 15, ...; ``"Ctrl-C (SIGINT)"`` for SIGINT."""
    try:
        name = signal.Signals(signum).name
    except ValueError:
        name = f"signal {signum}"
    return "Ctrl-C (SIGINT)" if signum == signal.SIGINT else name


def _raise_stopped(signum, frame):  # noqa: ARG001 - a signal handler's signature
    raise Stopped(signum)


@contextlib.contextmanager
def stop_signals() -> Iterator[None]:
    """Within the block, SIGTERM and SIGHUP raise :class:`Stopped` (SIGINT keeps Python's
    :class:`KeyboardInterrupt`); the previous handlers are restored afterwards. Outside the
    main thread, where signals cannot be handled, the block just runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}
    for s in STOP_SIGNALS:
        if s != signal.SIGINT:
            previous[s] = signal.signal(s, _raise_stopped)
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


@contextlib.contextmanager
def held() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP until the block is done, then deliver the first one
    that arrived to the handler that was in place (Python's: KeyboardInterrupt; within
    :func:`stop_signals`: :class:`Stopped`). The block is then never abandoned halfway.
    Outside the main thread the block just runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[tuple[int, FrameType | None]] = []
    previous = {}
    for s in STOP_SIGNALS:
        previous[s] = signal.signal(s, lambda signum, frame: caught.append((signum, frame)))
    try:
        yield
    finally:
        for s, h in previous.items():
            if h is None:  # installed outside Python: restore Python's (SIGINT) or the default
                h = signal.default_int_handler if s == signal.SIGINT else signal.SIG_DFL
            previous[s] = h
            signal.signal(s, h)
        if caught:
            signum, frame = caught[0]
            h = previous[signum]
            if callable(h):
                h(signum, frame)
            elif h == signal.SIG_DFL:
                signal.raise_signal(signum)
