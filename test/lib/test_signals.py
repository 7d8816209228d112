"""StopRequest of slm_lab/lib/signals.py: SIGINT / SIGTERM set a flag while active; the old handlers come back.

Every test runs under a guard handler for both signals, so a signal the StopRequest fails to catch is
recorded by the guard instead of interrupting or killing the test process, and the handlers that were
installed before the test are put back afterwards.
"""

import os
import signal
import threading

import pytest

from slm_lab.lib.signals import STOP_SIGNALS, StopRequest


@pytest.fixture
def guard():
    """Installs a recording handler for SIGINT and SIGTERM; yields (handler, received signals)."""
    received = []

    def handler(signum, _frame):
        received.append(signum)

    old = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    try:
        yield handler, received
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _send(signum: int) -> None:
    os.kill(os.getpid(), signum)  # the Python-level handler runs before the next bytecode of the main thread


def test_stop_signals_are_sigint_and_sigterm():
    assert set(STOP_SIGNALS) == {signal.SIGINT, signal.SIGTERM}


def test_inactive_request_is_falsy(guard):
    with StopRequest() as stop:
        assert not stop and stop.signum is None
    assert not stop


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_signal_inside_sets_signum_and_calls_on_signal(guard, signum):
    _, received = guard
    calls = []
    with StopRequest(on_signal=calls.append) as stop:
        _send(signum)  # no KeyboardInterrupt, no termination
        assert stop and stop.signum == signum
    assert calls == [signum]
    assert received == []  # the StopRequest caught it, not the previous handler
    assert stop.signum == signum  # still readable after exit, e.g. to report which signal stopped training


def test_each_signal_is_forwarded_and_the_last_one_kept(guard):
    calls = []
    with StopRequest(on_signal=calls.append) as stop:
        _send(signal.SIGINT)
        _send(signal.SIGTERM)
    assert calls == [signal.SIGINT, signal.SIGTERM]
    assert stop.signum == signal.SIGTERM


def test_previous_handlers_restored_on_exit(guard):
    handler, received = guard
    with StopRequest() as stop:
        assert all(signal.getsignal(s) is not handler for s in STOP_SIGNALS)  # replaced while active
    assert all(signal.getsignal(s) is handler for s in STOP_SIGNALS)
    _send(signal.SIGTERM)  # after exit the previous handler gets it again
    assert received == [signal.SIGTERM] and not stop


def test_previous_handlers_restored_when_the_body_raises(guard):
    handler, _ = guard
    with pytest.raises(RuntimeError, match="boom"):  # the exception is not swallowed
        with StopRequest():
            raise RuntimeError("boom")
    assert all(signal.getsignal(s) is handler for s in STOP_SIGNALS)


def test_nested_requests_restore_the_outer_one(guard):
    handler, received = guard
    with StopRequest() as outer:
        with StopRequest() as inner:
            _send(signal.SIGINT)
        assert inner.signum == signal.SIGINT and not outer  # the innermost one catches it
        _send(signal.SIGTERM)
        assert outer.signum == signal.SIGTERM and inner.signum == signal.SIGINT
    assert all(signal.getsignal(s) is handler for s in STOP_SIGNALS) and received == []


def test_outside_the_main_thread_it_stays_inactive(guard):
    handler, _ = guard
    seen = {}

    def body():
        try:
            with StopRequest() as stop:  # signal.signal would raise ValueError off the main thread
                seen["handlers"] = [signal.getsignal(s) for s in STOP_SIGNALS]
            seen["stop"] = bool(stop)
        except Exception as err:  # reported to the main thread, which asserts
            seen["error"] = err

    thread = threading.Thread(target=body)
    thread.start()
    thread.join(5)
    assert "error" not in seen
    assert seen["handlers"] == [handler, handler] and seen["stop"] is False
    assert all(signal.getsignal(s) is handler for s in STOP_SIGNALS)
