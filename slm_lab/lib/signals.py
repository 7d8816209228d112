"""SIGINT / SIGTERM as a request to stop at the next safe point, not an exception mid-write."""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """While active, SIGINT and SIGTERM set `signum` instead of killing the process.

    `on_signal` (optional) also runs, e.g. to forward the signal to child processes.
    Outside the main thread signals cannot be caught; the request then stays inactive.
    """

    def __init__(self, on_signal: Callable[[int], None] | None = None):
        self.signum: int | None = None
        self.on_signal = on_signal
        self._previous: dict[int, object] = {}

    def __bool__(self) -> bool:
        return self.signum is not None

    def _handle(self, signum, _frame) -> None:
        self.signum = signum
        if self.on_signal is not None:
            self.on_signal(signum)

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in STOP_SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
