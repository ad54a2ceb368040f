"""Interrupts held off a block: not raised inside it, whichever thread the kernel handed them to."""

from __future__ import annotations

import signal
import threading
import time

import pytest

from stepcast.interrupts import held


@pytest.fixture
def sigint_raises():
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def _another_thread() -> tuple[threading.Thread, threading.Event]:
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait, daemon=True)  # signals not blocked in it
    thread.start()
    return thread, stop


@pytest.mark.parametrize("to_other_thread", [False, True])
def test_an_interrupt_in_the_block_is_raised_when_it_ends(sigint_raises, to_other_thread):
    thread, stop = _another_thread()
    lines_run = 0
    try:
        with pytest.raises(KeyboardInterrupt):
            with held():
                if to_other_thread:  # as the kernel does while this thread blocks the signal
                    signal.pthread_kill(thread.ident, signal.SIGINT)
                else:
                    signal.raise_signal(signal.SIGINT)
                deadline = time.monotonic() + 0.3
                while time.monotonic() < deadline:  # lines at which Python runs handlers
                    lines_run += 1
                    time.sleep(0.001)
                finished = True
        assert finished and lines_run > 10
    finally:
        stop.set()
        thread.join()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_no_interrupt_no_effect(sigint_raises):
    with held():
        pass
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, set())


@pytest.fixture
def cli_handlers():
    """The CLI's SIGTERM handler and a fresh resender, as ``cli.main`` sets them for a run (a
    resender left by an earlier run in this process has ended, and ignores interrupts)."""
    from stepcast import cli

    cli._received.clear()
    cli._resender = cli._Resender()
    previous = signal.signal(signal.SIGTERM, cli._raise_terminated)
    yield cli
    cli._resender.stop()
    signal.signal(signal.SIGTERM, previous)


def test_an_interrupt_swallowed_by_a_weakref_callback_is_raised_again_outside(capsys, cli_handlers):
    """Python runs signal handlers at any line, a garbage collector's callback's included, where
    the handler's exception is printed as ignored: the CLI's hook sends the signal again."""
    import sys
    import weakref

    cli = cli_handlers
    hook = sys.unraisablehook
    sys.unraisablehook = cli._redeliver_swallowed(hook)
    try:

        class Thing:
            pass

        thing = Thing()
        ref = weakref.ref(thing, lambda _ref: signal.raise_signal(signal.SIGTERM))
        with pytest.raises(cli._Terminated):
            del thing  # the callback runs here, and the handler in it
            for _ in range(100):
                time.sleep(0.001)
        assert ref() is None
    finally:
        sys.unraisablehook = hook
    assert "Traceback" not in capsys.readouterr().err  # not printed as ignored either


def test_an_interrupt_lost_in_a_lookup_of_c_code_is_sent_again(cli_handlers):
    """NumPy looks up ``__array_ufunc__`` on the class of an operand and clears any error of a
    metaclass ``__getattr__`` (an ``enum``'s): a handler's exception raised there is gone. The
    CLI sends the interrupt again until the job acts on it."""
    import enum

    import numpy as np

    cli = cli_handlers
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
    with pytest.raises(cli._Terminated):
        np.array([0, 1]) != Constraint.NONE  # noqa: B015  (the lookup that loses it)
        lost.append(True)
        deadline = time.monotonic() + 3 * cli.RESEND_EVERY
        while time.monotonic() < deadline:  # lines at which Python runs handlers
            time.sleep(0.001)
    assert sent and lost  # the first one was lost; a resent one was raised


def test_an_interrupt_while_the_job_cleans_up_for_one_is_ignored(cli_handlers):
    cli = cli_handlers
    cleaned = False
    with pytest.raises(cli._Terminated):
        try:
            signal.raise_signal(signal.SIGTERM)
        finally:  # the clean-up for it: a second one (Ctrl-C twice, or a resend) does not cut it
            signal.raise_signal(signal.SIGTERM)
            cleaned = True
    assert cleaned
    cli._resender.stop()  # the run has ended: one still on its way is not raised
    signal.raise_signal(signal.SIGTERM)
