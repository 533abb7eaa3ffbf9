"""Ctrl-C is answered inside a single long run, within half a second, whatever a step costs."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from exoctl import Scenario, _core
from exoctl.simulation import job_for

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGINT"), reason="needs SIGINT")


def _latency_of_sigint(job: _core.Job, after: float) -> float:
    """Seconds from SIGINT (sent `after` s into the run) to the KeyboardInterrupt."""
    sent: list[float] = []

    def interrupt() -> None:
        sent.append(time.monotonic())
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(after, interrupt)
    out = None
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            out = _core.simulate(job)
            time.sleep(30.0)  # a late signal would land here: `out` would be set
    finally:
        timer.cancel()
    assert out is None, "the run ended before the signal"
    return time.monotonic() - sent[0]


def test_keyboard_interrupt_stops_a_long_cheap_run() -> None:
    # 10^6 cheap steps (~0.3 µs each): the check must not wait for a fixed step count.
    job = job_for(Scenario.paper().replace(controller="csmc", duration=1000.0))
    assert _latency_of_sigint(job, 0.05) < 0.5


def test_keyboard_interrupt_stops_the_costliest_steps_allowed() -> None:
    # The largest memory (exact kernel: two 10^7-sample dot products a step) and the
    # largest substep count: steps of tens of milliseconds; the answer still comes within
    # 0.5 s (the target of the seam issue; today about two steps plus 20 ms of polling).
    sc = Scenario.paper().replace(
        duration=100.0,
        substeps=_core.MAX_SUBSTEPS,
        params={"memory": _core.MAX_MEMORY},
    )
    assert _latency_of_sigint(job_for(sc), 1.5) < 0.5
