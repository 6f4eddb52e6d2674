"""Support for tests and benchmarks: a domain id per test, polling with a timeout.

The node processes themselves (``NodeProcess``, ``ros_env``) are production code: ``leg_common.processes``.
``scripts/test`` additionally runs everything in a loopback-only network namespace.
"""
from __future__ import annotations

import itertools
import os
import socket
import time
from typing import Callable

# Domain ids 1..100 for tests; each pytest process starts at an offset from its pid so two test runs
# on one machine (two developers, CI and a developer) do not share a domain even outside a netns.
_DOMAIN_BASE = 1 + (os.getpid() * 7) % 100
_domain_counter = itertools.count()


def next_domain_id() -> int:
    return 1 + (_DOMAIN_BASE + next(_domain_counter)) % 100


# UDP ports for python-can's udp_multicast buses in tests and benchmarks. A port in the kernel's
# ephemeral range (32768-60999 here) can already be held by any process's port-0 socket, and every
# rclpy process holds two (Fast DDS's send sockets): a bus opened there fails with EADDRINUSE, a
# flaky test (python-can's default 43113 is in that range). So: ports below the ephemeral range and
# in the gaps between the DDS well-known ports of each domain (RTPS 7400 + 250 * domain + 0, 1 for
# multicast, 10 + 2 * participant, 11 + 2 * participant for unicast), checked free when handed out.
_DDS_PORT_BASE, _DDS_DOMAIN_GAIN = 7400, 250
_DDS_FREE_OFFSETS = range(200, 250)     # participant ids >= 95 would be needed to reach these
_port_counter = itertools.count((os.getpid() * 13) % 5000)


def ephemeral_port_range() -> tuple[int, int]:
    try:
        with open('/proc/sys/net/ipv4/ip_local_port_range', encoding='ascii') as stream:
            low, high = (int(x) for x in stream.read().split())
    except (OSError, ValueError):
        low, high = 32768, 60999      # Linux's default
    return low, high


def _quiet_udp_ports() -> list[int]:
    low, _ = ephemeral_port_range()
    return [port for port in range(_DDS_PORT_BASE, min(low, 65536))
            if (port - _DDS_PORT_BASE) % _DDS_DOMAIN_GAIN in _DDS_FREE_OFFSETS]


def _udp_port_is_free(port: int) -> bool:
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.bind(('', port))      # no SO_REUSEADDR/SO_REUSEPORT: fails if anyone holds the port
        return True
    except OSError:
        return False
    finally:
        probe.close()


def free_udp_port() -> int:
    """A UDP port no other socket holds, outside the ephemeral range and the DDS ports (see above);
    successive calls in a process give different ports."""
    ports = _quiet_udp_ports()
    for _ in range(len(ports)):
        port = ports[next(_port_counter) % len(ports)]
        if _udp_port_is_free(port):
            return port
    raise RuntimeError('no free UDP port below the ephemeral range')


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
