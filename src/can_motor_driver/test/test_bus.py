"""BusConnection on python-can's in-process virtual bus: send, receive, reopen after failures."""
import itertools
import os
import threading

import can

from can_motor_driver.bus import BusConnection, isolation_problem
from can_motor_driver.frames import Frame
from can_motor_driver.parameters import BusConfig
from leg_common.testing import free_udp_port, wait_until

_channels = itertools.count()


def virtual_config(**kwargs):
    return BusConfig('virtual', f'test-{os.getpid()}-{next(_channels)}', 1000000, **kwargs)


def test_send_receive_and_reopen():
    config = virtual_config(reopen_period=0.05, max_send_errors=2)
    received, lock = [], threading.Lock()

    def on_frame(frame, stamp):
        with lock:
            received.append(frame)

    connection = BusConnection(config, on_frame)
    peer = can.Bus(interface='virtual', channel=config.channel)
    try:
        connection.start()
        assert connection.is_open
        assert connection.send(Frame(0x001, bytes(8)))
        message = peer.recv(timeout=2.0)
        assert message.arbitration_id == 0x001 and bytes(message.data) == bytes(8)
        peer.send(can.Message(arbitration_id=0x000, data=b'\x01\x02', is_extended_id=False))
        assert wait_until(lambda: len(received) == 1, 5.0)
        assert received[0] == Frame(0x000, b'\x01\x02')
        connection.request_reopen('test: pretend the adapter failed')
        assert wait_until(lambda: connection.reopens == 1 and connection.is_open, 5.0)
        assert connection.send(Frame(0x002, b'\xaa'))
        assert peer.recv(timeout=2.0).arbitration_id == 0x002
    finally:
        connection.stop()
        peer.shutdown()
    assert not connection.is_open
    assert not connection.send(Frame(0x003, b''))     # a closed bus counts the failure, never raises
    assert connection.send_errors == 1


def test_unopenable_bus_is_reported_and_retried():
    config = BusConfig('socketcan', 'nonexistent-can9', 1000000, reopen_period=0.05)
    events = []
    connection = BusConnection(config, lambda frame, stamp: None, events.append)
    try:
        connection.start()
        assert not connection.is_open
        assert wait_until(lambda: connection.open_failures >= 2, 5.0)
        assert 'cannot open socketcan nonexistent-can9' in connection.last_error
        assert not connection.send(Frame(1, bytes(8)))
    finally:
        connection.stop()


def test_udp_multicast_isolation_check():
    assert isolation_problem(virtual_config()) is None
    bad = BusConfig('udp_multicast', '10.0.0.1', 1000000)
    assert 'not a multicast group' in isolation_problem(bad)


def require_loopback_only_multicast():
    """udp_multicast frames must not leave the machine: scripts/test's loopback-only namespace."""
    import subprocess

    import pytest

    from can_motor_driver.bus import non_loopback_interfaces_up
    routes = subprocess.run(['ip', 'route', 'show', 'table', 'all'], capture_output=True, text=True).stdout
    if non_loopback_interfaces_up() or '224.0.0.0/4 dev lo' not in routes:
        pytest.fail('run through scripts/test (a loopback-only network namespace with a multicast route)')


def test_polled_bus_is_read_in_the_callers_thread_and_reopened_by_service():
    """leg_buffer_stack's mode: no reader thread; frames arrive only through poll() in this thread."""
    import select
    import time

    require_loopback_only_multicast()
    port = free_udp_port()
    config = BusConfig('udp_multicast', '239.74.163.9', 1000000, reopen_period=0.05, port=port)
    received = []
    connection = BusConnection(config, lambda frame, stamp: received.append((frame, threading.get_ident())),
                               polled=True)
    peer = can.Bus(interface='udp_multicast', channel=config.channel, port=port, fd=False)
    try:
        connection.start()
        assert connection.polled and connection.is_open and connection.fileno() >= 0
        assert not connection._thread.is_alive()              # nobody else reads the bus
        peer.send(can.Message(arbitration_id=0x000, data=b'\x01\x02', is_extended_id=False))
        assert select.select([connection.fileno()], [], [], 5.0)[0]
        time.sleep(0.05)
        assert received == []                                  # nothing is read behind the caller's back
        assert connection.poll() == 1
        assert received == [(Frame(0x000, b'\x01\x02'), threading.get_ident())]
        assert connection.poll() == 0                          # never blocks
        connection.request_reopen('test: pretend the adapter failed')
        assert connection.fileno() == -1
        connection.service(time.monotonic())                   # closes the broken bus ...
        assert connection.reopens == 0
        assert wait_until(lambda: connection.service(time.monotonic()) or connection.reopens == 1, 5.0)
        assert connection.is_open and connection.fileno() >= 0  # ... and reopens it after reopen_period
        peer.send(can.Message(arbitration_id=0x001, data=b'\x03', is_extended_id=False))
        assert select.select([connection.fileno()], [], [], 5.0)[0] and connection.poll() == 1
    finally:
        connection.stop()
        peer.shutdown()


def test_polled_is_refused_where_the_bus_has_no_socket():
    """The virtual interface has no fileno(): the reader thread stays."""
    config = virtual_config()
    connection = BusConnection(config, lambda frame, stamp: None, polled=True)
    try:
        connection.start()
        assert not connection.polled and connection._thread.is_alive()
    finally:
        connection.stop()


def test_a_held_udp_multicast_port_is_reported_with_the_os_error():
    """python-can's 'could not create or configure socket' alone does not say that the port is taken."""
    import socket

    require_loopback_only_multicast()
    held = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    held.bind(('', 0))
    config = BusConfig('udp_multicast', '239.74.163.9', 1000000, reopen_period=0.05,
                       port=held.getsockname()[1])
    connection = BusConnection(config, lambda frame, stamp: None)
    try:
        connection.start()
        assert wait_until(lambda: connection.open_failures >= 1, 5.0)
        assert 'could not create or configure socket' in connection.last_error
        assert 'Address already in use' in connection.last_error
    finally:
        connection.stop()
        held.close()
