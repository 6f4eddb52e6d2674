"""FastClock reads what rclpy's Clock.now() reads, without building a Time; LatencyRing quantiles."""
import time

from rclpy.clock import Clock, ClockType, ROSClock
from rclpy.time import Time

from leg_common import fast_clock
from leg_common.fast_clock import FastClock
from leg_common.realtime import LatencyRing


def test_system_and_steady_clocks_read_the_kernel_clocks():
    for clock, kernel in ((ROSClock(), time.time_ns), (Clock(clock_type=ClockType.SYSTEM_TIME), time.time_ns),
                          (Clock(clock_type=ClockType.STEADY_TIME), time.monotonic_ns)):
        before = kernel()
        fast = FastClock(clock).now_ns()
        reference = clock.now().nanoseconds
        after = kernel()
        assert before <= fast <= reference <= after, clock.clock_type


def test_sim_time_is_read_from_the_clock_and_followed_when_it_is_switched_on(monkeypatch):
    monkeypatch.setattr(fast_clock, 'REFRESH', 0.0)       # re-read the override on every call
    clock = ROSClock()
    fast = FastClock(clock)
    assert abs(fast.now_ns() - time.time_ns()) < 50_000_000
    clock._set_ros_time_is_active(True)                    # what use_sim_time:=true does
    clock.set_ros_time_override(Time(seconds=12, nanoseconds=345, clock_type=ClockType.ROS_TIME))
    assert fast.now_ns() == 12_000_000_345 == clock.now().nanoseconds
    assert fast.now_s() == 12_000_000_345 * 1e-9


def test_latency_ring_quantiles_over_the_last_samples():
    ring = LatencyRing(size=100)
    assert ring.quantiles(0.5) == []
    for v in range(1000, 0, -1):           # only the last 100 (100..1) are kept
        ring.add(v)
    assert ring.quantiles(0.0, 0.5, 0.99, 1.0) == [1, 50, 99, 100]
    assert sorted(ring.values()) == list(range(1, 101))


def test_is_sim_time_follows_the_override(monkeypatch):
    monkeypatch.setattr(fast_clock, 'REFRESH', 0.0)
    clock = ROSClock()
    fast = FastClock(clock)
    assert not fast.is_sim_time
    clock._set_ros_time_is_active(True)
    assert fast.is_sim_time
    assert not FastClock(Clock(clock_type=ClockType.STEADY_TIME)).is_sim_time
