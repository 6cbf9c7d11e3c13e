"""marl.interrupts: inside a run a Ctrl-C is recorded and raised at the next safe point, never lost."""

import os
import signal

import pytest

from marl import interrupts


class Bar:
    def __init__(self):
        self.n = 0

    def update(self, n=1):
        self.n += n


@pytest.fixture
def sigint_default():
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_a_press_is_raised_at_the_next_bar_update_not_inside_whatever_ran(sigint_default):
    bar = interrupts.CheckedBar(Bar())
    with interrupts.catching_interrupts():
        bar.update(3)
        os.kill(os.getpid(), signal.SIGINT)  # delivered here; it must not raise here
        ran_on = True
        with pytest.raises(KeyboardInterrupt):
            bar.update(1)
        interrupts.clear()
        bar.update(2)  # handled: no second raise
    assert ran_on and bar.n == 5  # the wrapped bar counted every update that went through
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored on the way out
    with pytest.raises(KeyboardInterrupt):  # outside, Ctrl-C raises at once as usual
        os.kill(os.getpid(), signal.SIGINT)
        signal.pthread_sigmask(signal.SIG_BLOCK, [])  # a bytecode boundary for the handler to run at


def test_a_background_job_that_ignores_ctrl_c_keeps_ignoring_it():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with interrupts.catching_interrupts():
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
            os.kill(os.getpid(), signal.SIGINT)
            interrupts.raise_if_interrupted()  # nothing recorded
    finally:
        signal.signal(signal.SIGINT, previous)
