"""Where the host's time comes from: the wall clock, or a simulator's.

The link client asks its port for a clock (``getattr(port, "clock", None)
or RealClock()``). Hardware ports have none and get the monotonic wall clock
(``sim://?realtime=1`` hands over one that runs its board while the host sleeps);
``sim://`` and ``simavr://?speed=fast`` hand over a virtual clock, so sleeping
on it advances the simulated board instead of waiting. This is the only difference between a
simulated and a real robot that the host code ever sees.
"""

from __future__ import annotations

import time
from typing import Callable, Protocol


class Clock(Protocol):
    """Seconds since an arbitrary origin, and a way to let time pass."""

    def now(self) -> float: ...

    def sleep(self, seconds: float) -> None: ...


class RealClock:
    """The monotonic wall clock (hardware, ``sim://?realtime=1``, ``simavr://?speed=realtime``)."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)


def stamp_origin(clock: Clock, t: float) -> float:
    """The stamp, in seconds, of the clock's reading `t`: Unix time on the wall clock, so a
    recording made on hardware carries the real date and time; on a simulator's clock its
    own seconds (simulated time has no date)."""
    if isinstance(clock, RealClock):
        return time.time() - (time.monotonic() - t)
    return t


class VirtualClock:
    """Simulated time: ``sleep`` runs the simulation forward instead of waiting.

    ``advance(seconds)`` is the simulator's step function; it must move
    ``now()`` forward by exactly ``seconds``. Results are therefore a pure
    function of the inputs, independent of the host machine's speed.
    """

    def __init__(self, now: Callable[[], float], advance: Callable[[float], None]) -> None:
        self._now = now
        self._advance = advance

    def now(self) -> float:
        return self._now()

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            self._advance(seconds)
