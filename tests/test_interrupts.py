"""A signal whose exception Python would lose is raised a moment later instead."""

from __future__ import annotations

import gc
import signal
import sys
import time

import pytest

from rtla import interrupts

pytestmark = pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="no interval timer")


class _SignalledWhileCollected:
    """Its finaliser receives SIGTERM: an exception raised there would be printed as
    "Exception ignored" and lost."""

    raised_inside = False

    def __del__(self) -> None:
        try:
            interrupts._raise(signal.SIGTERM, sys._getframe())
        except interrupts.Interrupted:
            type(self).raised_inside = True


def test_a_signal_inside_a_finaliser_is_raised_after_it_returns():
    with pytest.raises(interrupts.Interrupted) as caught, interrupts.handle_signals():
        _SignalledWhileCollected()  # collected at once: __del__ runs here
        gc.collect()
        time.sleep(0.5)  # the deferred signal arrives during this sleep
        pytest.fail("the deferred signal was not raised")
    assert caught.value.signum == signal.SIGTERM
    assert not _SignalledWhileCollected.raised_inside  # nothing raised inside __del__
    assert signal.getsignal(signal.SIGALRM) is signal.SIG_DFL


def test_a_signal_elsewhere_raises_at_once():
    with pytest.raises(interrupts.Interrupted), interrupts.handle_signals():
        interrupts._raise(signal.SIGINT, sys._getframe())


def test_only_frames_that_lose_exceptions_defer():
    def cb():  # the name alone is not enough: it must be importlib's callback
        return interrupts._swallowing(sys._getframe())

    assert not cb()
    assert not interrupts._swallowing(sys._getframe())
