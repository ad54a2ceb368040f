"""How a run stops (``stepcast.interrupts``): SIGTERM as a KeyboardInterrupt, blocks that defer
it, and an interrupt lost in C code sent again."""

from __future__ import annotations

import signal
import time

import pytest

from stepcast import interrupts
from stepcast.interrupts import Interrupted, deferred, handled


@pytest.fixture
def run():
    """The handlers of one run, as ``cli.main`` sets them (SIGINT raises, as from a shell)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    with handled() as received:
        yield received
    signal.signal(signal.SIGINT, previous)


def _lines(seconds: float) -> None:
    """Python lines, at which Python runs signal handlers."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        time.sleep(0.001)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_each_signal_raises_a_keyboard_interrupt_naming_it(run, signum):
    with pytest.raises(Interrupted, match=signal.Signals(signum).name) as caught:
        signal.raise_signal(signum)
        _lines(0.1)
    assert isinstance(caught.value, KeyboardInterrupt) and caught.value.signum == signum
    assert run == [signum]


def test_an_interrupt_in_a_deferred_block_is_raised_when_it_ends(run):
    finished = False
    with pytest.raises(Interrupted):
        with deferred():
            signal.raise_signal(signal.SIGTERM)
            _lines(0.1)
            finished = True
    assert finished


def test_handlers_are_restored_after_the_run():
    before = signal.getsignal(signal.SIGTERM)
    with handled():
        assert signal.getsignal(signal.SIGTERM) is not before
    assert signal.getsignal(signal.SIGTERM) is before


def test_an_interrupt_lost_in_a_lookup_of_c_code_is_sent_again(run):
    """NumPy looks up ``__array_ufunc__`` on the class of an operand and clears any error of a
    metaclass ``__getattr__`` (an ``enum``'s): a handler's exception raised there is gone, and
    the job ran on. The run sends the interrupt again until the job acts on it."""
    import enum

    import numpy as np

    sent = []

    class Lookup(enum.EnumMeta):
        def __getattr__(cls, name):
            if not sent:
                sent.append(name)
                signal.raise_signal(signal.SIGTERM)  # the handler runs here, and raises
            raise AttributeError(name)

    class Constraint(enum.IntEnum, metaclass=Lookup):
        NONE = 0

    lost = []
    with pytest.raises(Interrupted):
        np.array([0, 1]) != Constraint.NONE  # noqa: B015  (the lookup that loses it)
        lost.append(True)
        _lines(3 * interrupts.RESEND_EVERY)
    assert sent and lost  # the first one was lost; a resent one was raised


def test_an_interrupt_while_the_job_cleans_up_for_one_is_ignored(run):
    cleaned = False
    with pytest.raises(Interrupted):
        try:
            signal.raise_signal(signal.SIGTERM)
        except KeyboardInterrupt:  # the clean-up for it: a second one (Ctrl-C twice, a resend)
            signal.raise_signal(signal.SIGTERM)
            cleaned = True
            raise
    assert cleaned
