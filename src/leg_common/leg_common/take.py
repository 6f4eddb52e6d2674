"""Take what DDS already holds for a subscription, outside the executor (rclpy)."""
from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator


@contextmanager
def kept_from_executor(node, subscriptions=(), guards=(), timers=(), with_event_handlers: bool = False):
    """Hide these entities of ``node`` from any executor for the block (their owner takes them itself:
    a hot loop). An executor turn serves one ready entity; a 1 kHz subscription left in its view would
    take every turn, and services would starve. Restored (so ``destroy_node`` destroys them) on exit.

    ``with_event_handlers``: the subscriptions' QoS event handlers (incompatible QoS / type warnings)
    too. Left in the executor's wait set, they woke it as data came for their hidden subscription:
    an executor waiting with a timeout then turned without pause until the timeout ran out (a 1 kHz
    /clock hidden so: a whole core, against 0.03 of one with its handlers hidden too, 2026-12-25). A
    loop that turns the executor with a zero timeout only pays one empty pass a turn for them."""
    hidden = ([(node._subscriptions, s) for s in subscriptions] + [(node._guards, g) for g in guards]
              + [(node._timers, t) for t in timers])
    handlers = [h for s in subscriptions for h in s.event_handlers] if with_event_handlers else []
    for entities, entity in hidden:
        entities.remove(entity)
    for handler in handlers:
        node.remove_waitable(handler)
    try:
        yield
    finally:
        for entities, entity in hidden:
            entities.append(entity)
        for handler in handlers:
            node.add_waitable(handler)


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
