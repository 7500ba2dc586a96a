"""The alpha's budget of wall-clock time (transcription.max_seconds), as one deadline that
every loop of its work asks.

A study opens the budget once per alpha (`within`); IPOPT asks at every iteration (an
iteration callback), refinement before each pass, the replays at every evaluation of
the dynamics. The deadline is the thread's own (a Monte-Carlo worker has its own alpha),
and a budget opened inside another never outlasts it.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

_state = threading.local()


class OutOfTime(FloatingPointError):
    """Raised inside an integration that passes the deadline: a replay that fails, never a
    result (a FloatingPointError, so every replay's failure handling takes it)."""


@contextmanager
def within(seconds: float) -> Iterator[None]:
    """The work inside has `seconds` from now (at most what an enclosing budget leaves)."""
    before = _current()
    at = time.monotonic() + seconds if math.isfinite(seconds) else math.inf
    _state.current = (at, float(seconds)) if at < before[0] else before
    try:
        yield
    finally:
        _state.current = before


def _current() -> tuple[float, float]:
    """(the deadline as a time.monotonic(), the seconds its budget had)."""
    return getattr(_state, "current", (math.inf, math.inf))


def remaining() -> float:
    """Seconds left before the deadline (inf without one)."""
    return _current()[0] - time.monotonic()


def expired() -> bool:
    return remaining() <= 0


def budget() -> float:
    """The seconds of the budget in force (inf without one), for messages."""
    return _current()[1]


def check(what: str) -> None:
    """Raise OutOfTime, naming `what`, once the deadline has passed."""
    if expired():
        raise OutOfTime(f"{what} stopped at the alpha's budget of {budget():g} s "
                        "(transcription.max_seconds, --max-seconds)")
