"""Stop a run at a step boundary on SIGINT (Ctrl-C) or SIGTERM, keeping what it computed.

:func:`stop_requests` installs handlers that only record the signal; the runtimes look at
:attr:`StopRequest.signal_name` between steps (NumPy) or between chunks of steps (C), and
raise :class:`~modeler.runtime.errors.Interrupted` with the rows so far. The previous
handlers come back afterwards. Signal handlers can only be set in the main thread: in any
other thread nothing is installed and a run stops only by itself.
"""
from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

#: the signals that stop a run, by name
STOP_SIGNALS = ("SIGINT", "SIGTERM")


class StopRequest:
    """The first stop signal received while installed (None: none)."""

    def __init__(self):
        self.signal_name: str | None = None

    def _handler(self, signum, _frame) -> None:
        if self.signal_name is None:
            self.signal_name = signal.Signals(signum).name


@contextmanager
def stop_requests():
    """A :class:`StopRequest` that SIGINT and SIGTERM set while the block runs."""
    request = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield request
        return
    previous = {}
    try:
        for name in STOP_SIGNALS:
            number = getattr(signal, name)
            if signal.getsignal(number) is signal.SIG_IGN:   # e.g. nohup: keep ignoring
                continue
            previous[number] = signal.signal(number, request._handler)
        yield request
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
