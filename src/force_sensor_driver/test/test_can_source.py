"""CanVoltageSource: ADC frames -> (volts, receipt time) samples, by its reader thread or polled."""
import os
import select
import socket
import subprocess
import threading
import time

import can
import pytest

from force_sensor_driver.can_adc import AdcFrameFormat
from force_sensor_driver.can_source import CanVoltageSource
from leg_common.testing import free_udp_port

FORMAT = AdcFrameFormat(0x120, False, 0, 'int16', 'little', 0.001, 0.0)


def require_loopback_only_multicast():
    """udp_multicast frames must not leave the machine: scripts/test's loopback-only namespace."""
    others = [name for _, name in socket.if_nameindex() if name != 'lo']
    routes = subprocess.run(['ip', 'route', 'show', 'table', 'all'], capture_output=True, text=True).stdout
    if others or '224.0.0.0/4 dev lo' not in routes:
        pytest.fail('run through scripts/test (a loopback-only network namespace with a multicast route)')


def frame(volts, arbitration_id=0x120):
    return can.Message(arbitration_id=arbitration_id, is_extended_id=False, data=FORMAT.encode(volts))


def test_polled_source_reads_only_when_polled_in_the_callers_thread():
    require_loopback_only_multicast()
    port = free_udp_port()
    bus = can.Bus(interface='udp_multicast', channel='239.74.163.8', port=port, fd=False)
    board = can.Bus(interface='udp_multicast', channel='239.74.163.8', port=port, fd=False)
    clock = iter(range(1, 100))
    source = CanVoltageSource(bus, FORMAT, None, lambda: next(clock), polled=True)
    try:
        assert not any(t.name == 'can_adc_reader' for t in threading.enumerate())   # no reader thread
        board.send(frame(1.5))
        board.send(frame(9.9, arbitration_id=0x121))     # another board's frame: not a sample
        board.send(frame(-0.25))
        assert select.select([source.fileno()], [], [], 5.0)[0]
        time.sleep(0.05)
        samples = source.poll()
        assert [round(v, 3) for v, _ in samples] == [1.5, -0.25]
        assert [t for _, t in samples] == sorted(t for _, t in samples)    # stamped in arrival order
        assert source.poll() == []                                         # never blocks
    finally:
        source.close()
        board.shutdown()


def test_threaded_source_wakes_its_caller():
    channel = f'adc-{os.getpid()}'
    bus = can.Bus(interface='virtual', channel=channel)
    board = can.Bus(interface='virtual', channel=channel)
    woken = threading.Event()
    source = CanVoltageSource(bus, FORMAT, woken.set)
    try:
        board.send(frame(2.0))
        assert woken.wait(5.0)
        assert [round(v, 3) for v, _ in source.drain()] == [2.0]
    finally:
        source.close()
        board.shutdown()
