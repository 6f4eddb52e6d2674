"""A node's 1 kHz inputs served outside rclpy's executor: wait on them alone, take them raw.

One ``SingleThreadedExecutor`` turn rebuilds, in Python, a wait set of every entity of the node (its
parameter services, timers, QoS-event handlers): about 1 ms on this machine, and it serves ONE callback.
A lockstep step went through four of them (bridge, driver, controller twice): 3.5 ms a step, 0.28 x real
time (bench/results/leg_sim_bridge_lockstep.md). ``spin_hot`` instead waits on the hot subscriptions (and
guard conditions) only, takes everything they hold as raw CDR, decodes the fields the callbacks read
(``leg_common.cdr_view``; an rclpy message where it has no decoder) and runs the node's own callbacks;
calls the node's own hot timers (a staleness check, a lockstep watchdog) when due, on their clocks, from
the same thread, kept from the executor; and gives the executor a non-blocking turn every
``service_period`` for everything else (services, parameters, diagnostics, the other timers). One
thread: the callbacks never run concurrently, as under the executor.

The separate nodes run it for one node; ``leg_buffer_stack`` for its composed nodes when its inputs are
DDS topics (the sim), with a per-pass hook for its checks (on CAN it selects on the sockets instead).
"""
from __future__ import annotations

import time
from contextlib import ExitStack
from typing import Callable, Sequence

SERVICE_PERIOD = 0.02       # [s] between the executor's non-blocking turns


def decoder_for(subscription) -> Callable | None:
    """``cdr_view``'s decoder for the subscription's type, None when it has none (take an rclpy message)."""
    from leg_common import cdr_view
    kind = subscription.msg_type
    return cdr_view.DECODERS.get(f"{kind.__module__.split('.')[0]}/msg/{kind.__name__}")


def spin_hot(nodes, executor, subscriptions: Sequence, guards: Sequence = (), timers: Sequence = (),
             service_period: float = SERVICE_PERIOD, with_info: bool = False,
             after_pass: Callable[[], None] | None = None, max_wait: float | None = None) -> None:
    """Run until the context shuts down (SIGINT/SIGTERM). ``nodes``: the node, or the nodes (one
    context) the entities belong to. ``subscriptions`` are served in their order after each wake-up;
    ``timers`` (the nodes' own) are called from this thread when due, on their own clocks (a sim-time
    timer when sim time has advanced by its period, as under the executor), and kept from the
    executor's view; ``with_info``: the callbacks take (message, message info) as rclpy gives them when
    they ask for it; ``after_pass`` is called after each wake-up's callbacks, and ``max_wait`` bounds
    the wait for it."""
    from rclpy._rclpy_pybind11 import RCLError, WaitSet
    from rclpy.clock import ClockType

    from leg_common.take import kept_from_executor, take_pending

    subscriptions = [s for s in subscriptions if s is not None]
    guards = [g for g in guards if g is not None]
    timers = [t for t in timers if t is not None]
    served = [(s, decoder_for(s)) for s in subscriptions]
    # A timer on the wall (steady or system) clock can bound the wait; a sim-time one becomes due only
    # when a /clock message comes, which wakes the wait anyway.
    wall_timers = [t for t in timers if t.clock.clock_type != ClockType.ROS_TIME or not t.clock.ros_time_is_active]
    nodes = list(nodes) if isinstance(nodes, (list, tuple)) else [nodes]
    context = nodes[0].context
    wait_set = WaitSet(len(subscriptions), len(guards), 0, 0, 0, 0, context.handle)
    with ExitStack() as held:
        for entity in (*subscriptions, *guards, *timers):
            held.enter_context(entity.handle)       # nothing destroyed under the wait
        for node in nodes:
            held.enter_context(kept_from_executor(
                node, [s for s in subscriptions if s in node._subscriptions],
                [g for g in guards if g in node._guards], [t for t in timers if t in node._timers]))
        next_turn = 0.0
        while context.ok():
            timeout = max(next_turn - time.monotonic(), 0.0)
            if max_wait is not None:
                timeout = min(timeout, max_wait)
            for timer in wall_timers:
                until = timer.handle.time_until_next_call()         # None once canceled
                if until is not None:
                    timeout = min(timeout, max(until, 0) * 1e-9)
            wait_set.clear_entities()
            for subscription in subscriptions:
                wait_set.add_subscription(subscription.handle)
            for guard in guards:
                wait_set.add_guard_condition(guard.handle)
            wait_set.wait(int(timeout * 1e9))
            ready = wait_set.get_ready_entities('subscription')
            for subscription, decode in served:
                if subscription.handle.pointer in ready:
                    for data, info in take_pending(subscription, raw=decode is not None):
                        message = decode(data) if decode is not None else data
                        if with_info:
                            subscription.callback(message, info)
                        else:
                            subscription.callback(message)
            if guards:
                triggered = wait_set.get_ready_entities('guard_condition')
                for guard in guards:
                    if guard.handle.pointer in triggered:
                        guard.callback()
            for timer in timers:
                if timer.handle.is_timer_ready():
                    timer.handle.call_timer()       # what the executor does: the next period starts now
                    timer.callback()
            if after_pass is not None:
                after_pass()
            now = time.monotonic()
            if now >= next_turn:
                next_turn = now + service_period
                try:
                    executor.spin_once(timeout_sec=0.0)
                except RCLError:
                    if context.ok():
                        raise
                    return          # the context shut down by another thread while this one waited
