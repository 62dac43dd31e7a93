"""An interruption Python would lose (raised inside a finaliser or a weakref callback,
printed as "Exception ignored") is raised again a moment later instead."""

from __future__ import annotations

import gc
import signal
import sys
import time

import pytest

from rtla import interrupts

pytestmark = pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="no interval timer")


class _SignalledWhileCollected:
    """Its finaliser receives SIGTERM: the Interrupted raised there leaves ``__del__``,
    where Python hands it to ``sys.unraisablehook`` instead of the caller."""

    def __del__(self) -> None:
        interrupts._raise(signal.SIGTERM, sys._getframe())


def test_an_interruption_lost_in_a_finaliser_is_raised_after_it():
    printed = []
    former = sys.unraisablehook
    sys.unraisablehook = printed.append  # what Python would print as "Exception ignored"
    try:
        with pytest.raises(interrupts.Interrupted) as caught, interrupts.handle_signals():
            _SignalledWhileCollected()  # collected at once: __del__ runs here
            gc.collect()
            time.sleep(0.5)  # the re-raised interruption arrives during this sleep
            pytest.fail("the lost interruption was not raised again")
        assert sys.unraisablehook == printed.append  # the former hook is back
    finally:
        sys.unraisablehook = former
    assert caught.value.signum == signal.SIGTERM
    assert printed == []  # nothing was printed as ignored
    assert signal.getsignal(signal.SIGALRM) is signal.SIG_DFL


def test_other_unraisable_exceptions_go_to_the_former_hook():
    printed = []
    former = sys.unraisablehook
    sys.unraisablehook = printed.append
    try:
        with interrupts.handle_signals():

            class Failing:
                def __del__(self) -> None:
                    raise ValueError("not an interruption")

            Failing()
            gc.collect()
    finally:
        sys.unraisablehook = former
    assert [type(record.exc_value) for record in printed] == [ValueError]


def test_a_signal_elsewhere_raises_at_once():
    with pytest.raises(interrupts.Interrupted), interrupts.handle_signals():
        interrupts._raise(signal.SIGINT, sys._getframe())
