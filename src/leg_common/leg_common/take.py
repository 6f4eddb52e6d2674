"""Take what DDS already holds for a subscription, outside the executor (rclpy)."""
from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator


@contextmanager
def kept_from_executor(node, subscriptions=(), guards=(), timers=()):
    """Hide these entities of ``node`` from any executor for the block (their owner takes them itself:
    a hot loop). An executor turn serves one ready entity; a 1 kHz subscription left in its view would
    take every turn, and services would starve. Restored (so ``destroy_node`` destroys them) on exit."""
    hidden = ([(node._subscriptions, s) for s in subscriptions] + [(node._guards, g) for g in guards]
              + [(node._timers, t) for t in timers])
    for entities, entity in hidden:
        entities.remove(entity)
    try:
        yield
    finally:
        for entities, entity in hidden:
            entities.append(entity)


def take_pending(subscription, raw: bool = False) -> Iterator[tuple]:
    """Yield every (message, info) the subscription holds now; stops quietly once it is destroyed.

    For a node that must act on data already delivered before its callbacks would run: a recorder
    draining at shutdown, a composed controller serving the pose before an in-process force sample.
    """
    while True:
        try:
            with subscription.handle:
                taken = subscription.handle.take_message(subscription.msg_type, raw)
        except Exception:  # noqa: BLE001 - handle gone (shutting down): nothing more to take
            return
        if taken is None:
            return
        yield taken
