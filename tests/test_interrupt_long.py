"""Ctrl-C is answered inside a single long run, not only between runs."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from exoctl import Scenario, _core
from exoctl.simulation import _core_kwargs


@pytest.mark.skipif(not hasattr(signal, "SIGINT"), reason="needs SIGINT")
def test_keyboard_interrupt_stops_a_long_core_run() -> None:
    # 10^6 steps: far longer than the 0.05 s after which SIGINT arrives (the plant alone
    # costs ~0.1 µs per step). If the run ended before the signal, `out` would be set and
    # the late KeyboardInterrupt would land in the sleep below; it must come from inside.
    kwargs = _core_kwargs(Scenario.paper().replace(controller="csmc", duration=1000.0))
    out = None
    timer = threading.Timer(0.05, os.kill, args=(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            out = _core.simulate(**kwargs)
            time.sleep(5.0)
    finally:
        timer.cancel()
    assert out is None
