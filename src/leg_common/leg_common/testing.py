"""Support for tests and benchmarks: a domain id per test, polling with a timeout.

The node processes themselves (``NodeProcess``, ``ros_env``) are production code: ``leg_common.processes``.
``scripts/test`` additionally runs everything in a loopback-only network namespace.
"""
from __future__ import annotations

import itertools
import os
import time
from typing import Callable

# Domain ids 1..100 for tests; each pytest process starts at an offset from its pid so two test runs
# on one machine (two developers, CI and a developer) do not share a domain even outside a netns.
_DOMAIN_BASE = 1 + (os.getpid() * 7) % 100
_domain_counter = itertools.count()


def next_domain_id() -> int:
    return 1 + (_DOMAIN_BASE + next(_domain_counter)) % 100


def wait_until(predicate: Callable[[], bool], timeout: float, spin: Callable[[], None] | None = None,
               period: float = 0.01) -> bool:
    """Poll ``predicate`` (spinning ``spin`` in between) until true or ``timeout`` seconds pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        if spin is not None:
            spin()
        else:
            time.sleep(period)
    return predicate()
