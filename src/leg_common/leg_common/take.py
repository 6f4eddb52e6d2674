"""Take what DDS already holds for a subscription, outside the executor (rclpy)."""
from __future__ import annotations

from typing import Iterator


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
