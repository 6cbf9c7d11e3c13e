"""Ctrl-C that is never lost, and never a traceback, during a long run.

Python turns SIGINT into a ``KeyboardInterrupt`` raised at the next bytecode the main
thread runs. When that bytecode belongs to a Python callback that C code is running,
the exception cannot travel through the C frames: the library prints "Exception ignored
in ... Traceback ..." and the press is lost. Training hits this often: every reset frees
the previous Pymunk space through a cffi ``gc`` callback, and numba loads cached kernels
through ctypes. So inside :func:`catching_interrupts` a Ctrl-C only records the press,
and :func:`raise_if_interrupted` raises it where the training loop passes often: the
progress bar's ``update`` (:class:`CheckedBar`: every env step of PPO, every 2,000
agent-steps of IQL, every iteration of RLlib) and between chunks. Outside (start-up,
evaluation) Ctrl-C raises at once, as usual.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

_pressed = threading.Event()


def _on_sigint(signum, frame) -> None:
    _pressed.set()  # raised at the next safe point (module docstring)


@contextmanager
def catching_interrupts():
    """Inside: SIGINT is recorded, for :func:`raise_if_interrupted` (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        yield  # a background job that ignores Ctrl-C keeps ignoring it
        return
    previous = signal.signal(signal.SIGINT, _on_sigint)
    _pressed.clear()
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        _pressed.clear()


def raise_if_interrupted() -> None:
    """Raise ``KeyboardInterrupt`` if Ctrl-C was pressed and the press has not been handled yet."""
    if _pressed.is_set():
        raise KeyboardInterrupt


def clear() -> None:
    """The interrupt was caught: forget the press."""
    _pressed.clear()


class CheckedBar:
    """A progress bar (tqdm) whose ``update`` first raises a recorded Ctrl-C; all else is the bar's."""

    def __init__(self, bar):
        self._bar = bar

    def update(self, n=1):
        raise_if_interrupted()
        return self._bar.update(n)

    def __getattr__(self, name):
        return getattr(self._bar, name)
