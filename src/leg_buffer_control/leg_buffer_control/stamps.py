"""Time windows on sample stamps, compared the same way wherever the stamps come from.

The same instant is 0.0299999 s after the fall started from one time base and 0.0300001 s from another:
accumulated sim time in the in-process path (``t += dt``), a message's integer nanoseconds in the node set
(``sec + nanosec * 1e-9``), and a different release time moves the round-off too. A window compared
without a tolerance then ends one sample earlier or later depending on when the leg was released:
stopping_guidance's force switch (385.3 against 396.6 N, found 2026-12-22) and the free-fall
confirmation (396.6 against 397.6 N in lockstep trials that released at another time, 2026-12-25)
both moved by a sample that way.
"""
from __future__ import annotations

STAMP_TOLERANCE = 1e-6     # [s] far below a sample period (1 ms), far above float round-off (~1e-16 s)


def reached(elapsed: float, duration: float) -> bool:
    """``elapsed >= duration`` for times measured on sample stamps."""
    return elapsed >= duration - STAMP_TOLERANCE


def exceeded(elapsed: float, duration: float) -> bool:
    """``elapsed > duration`` for times measured on sample stamps."""
    return elapsed > duration + STAMP_TOLERANCE
