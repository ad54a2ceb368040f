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


def test_an_interrupt_swallowed_by_a_weakref_callback_is_raised_again_outside(capsys):
    """Python runs signal handlers at any line, a garbage collector's callback's included, where
    the handler's exception is printed as ignored: the CLI's hook sends the signal again."""
    import sys
    import weakref

    from stepcast import cli

    cli._received.clear()
    hook = sys.unraisablehook
    sys.unraisablehook = cli._redeliver_swallowed(hook)
    previous = signal.signal(signal.SIGTERM, cli._raise_terminated)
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
        signal.signal(signal.SIGTERM, previous)
        sys.unraisablehook = hook
    assert "Traceback" not in capsys.readouterr().err  # not printed as ignored either
