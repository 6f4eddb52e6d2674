"""The python-can bus at the edge: open from BusConfig, send Frames, a reader thread, reopen after errors.

No rclpy. The reader thread hands every received frame (with its receive time) to ``on_frame``; the
driver node queues them for its executor thread. A failing bus (send errors, bus-off, a dead socket) is
closed and reopened after ``reopen_period``, the wait doubling up to ``reopen_max_period`` while it fails.

``polled=True`` (leg_buffer_stack's one-thread loop, on an interface with a socket: ``POLLABLE``): no
reader thread; the caller waits on ``fileno()`` (select) and calls ``poll()`` to hand the frames that
arrived to ``on_frame`` in its own thread, and ``service()`` now and then for the reopening. A second
Python thread reading the bus cost the loop the GIL on every frame: with it the composed process
answered fewer than half of 1 kHz ADC frames in time (bench/robot_path.py, docs/architecture.md).
"""
from __future__ import annotations

import ipaddress
import logging
import socket
import threading
import time
from typing import Callable

import can

from leg_common.errors import with_cause

from .frames import Frame
from .parameters import BusConfig

log = logging.getLogger(__name__)

CAN_ERR_MASK = 0x1FFFFFFF
SOL_CAN_RAW = 101
CAN_RAW_ERR_FILTER = 2


def non_loopback_interfaces_up() -> list[str]:
    """Network interfaces other than ``lo`` that are up (udp_multicast frames could leave through them)."""
    up = []
    for _, name in socket.if_nameindex():
        if name == 'lo':
            continue
        try:
            with open(f'/sys/class/net/{name}/operstate', encoding='ascii') as stream:
                state = stream.read().strip()
            with open(f'/sys/class/net/{name}/flags', encoding='ascii') as stream:
                flags = int(stream.read().strip(), 16)
        except OSError:
            continue
        if flags & 0x1 or state == 'up':   # IFF_UP
            up.append(name)
    return up


def isolation_problem(config: BusConfig) -> str | None:
    """Why a udp_multicast bus would not stay on this machine, or None."""
    if config.interface != 'udp_multicast':
        return None
    try:
        group = ipaddress.ip_address(config.channel)
    except ValueError:
        return f"bus.channel {config.channel!r} is not an IP multicast group"
    if not group.is_multicast:
        return f'bus.channel {config.channel} is not a multicast group'
    others = non_loopback_interfaces_up()
    if others:
        return ('udp_multicast CAN frames may leave the machine through ' + ', '.join(others) +
                ": run inside a loopback-only network namespace (unshare -n; ip link set lo up multicast on; "
                'ip route add 224.0.0.0/4 dev lo)')
    return None


RECEIVE_BUFFER = 8 * 1024 * 1024
POLLABLE = ('socketcan', 'udp_multicast')     # python-can interfaces whose bus has a selectable fileno()


def enlarge_receive_buffer(bus: can.BusABC) -> None:
    """udp_multicast: a few MB of socket buffer so a process descheduled for tens of ms loses no frame
    (the default ~200 datagrams last 50 ms at 4000 frames/s)."""
    sock = getattr(getattr(bus, '_multicast', None), '_socket', None)
    if sock is None:
        return
    for option in (getattr(socket, 'SO_RCVBUFFORCE', None), socket.SO_RCVBUF):
        if option is None:
            continue
        try:
            sock.setsockopt(socket.SOL_SOCKET, option, RECEIVE_BUFFER)
            return
        except OSError:
            continue


def open_bus(config: BusConfig) -> can.BusABC:
    kwargs: dict = {'interface': config.interface, 'channel': config.channel}
    if config.interface not in ('virtual', 'udp_multicast'):
        kwargs['bitrate'] = config.bitrate
    if config.interface == 'udp_multicast':
        kwargs['fd'] = False
        kwargs['port'] = config.port
    if config.interface == 'virtual':
        kwargs['receive_own_messages'] = False
    bus = can.Bus(**kwargs)
    if config.interface == 'udp_multicast':
        enlarge_receive_buffer(bus)
    if config.interface == 'socketcan':
        # Ask the kernel for error frames (bus-off, error passive, ...), off by default in SocketCAN.
        try:
            bus.socket.setsockopt(SOL_CAN_RAW, CAN_RAW_ERR_FILTER, CAN_ERR_MASK.to_bytes(4, 'little'))
        except (AttributeError, OSError) as error:
            log.warning('cannot enable SocketCAN error frames: %s', error)
    return bus


def to_message(frame: Frame) -> can.Message:
    return can.Message(arbitration_id=frame.arbitration_id, data=frame.data,
                       is_extended_id=frame.is_extended_id, is_remote_frame=frame.is_remote_frame,
                       is_error_frame=frame.is_error_frame, dlc=8 if frame.is_remote_frame else None)


def to_frame(message: can.Message) -> Frame:
    return Frame(message.arbitration_id, bytes(message.data), message.is_extended_id,
                 message.is_remote_frame, message.is_error_frame)


class BusConnection:
    """One bus with a reader thread and automatic reopening. ``send`` is called from one thread."""

    def __init__(self, config: BusConfig, on_frame: Callable[[Frame, float], None],
                 on_event: Callable[[str], None] | None = None, polled: bool = False):
        self.config = config
        # Polled only where select() can wait on the bus; elsewhere (virtual) the reader thread stays.
        self.polled = polled and config.interface in POLLABLE
        self._next_reopen = 0.0
        self._on_frame = on_frame
        self._on_event = on_event or (lambda text: None)
        self._bus: can.BusABC | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._broken = threading.Event()
        self.sent = 0
        self.received = 0
        self.send_errors = 0
        self.consecutive_send_errors = 0
        self.receive_errors = 0
        self.reopens = 0
        self.open_failures = 0
        self.last_error = ''
        self.last_problem: float | None = None     # monotonic time of the last error of any kind
        self._reopen_wait = config.reopen_period
        self._thread = threading.Thread(target=self._run, name='can-reader', daemon=True)

    @property
    def is_open(self) -> bool:
        return self._bus is not None and not self._broken.is_set()

    def start(self) -> None:
        if not self._try_open():
            self._next_reopen = time.monotonic() + self._reopen_wait
        if not self.polled:
            self._thread.start()

    def fileno(self) -> int:
        """The open bus's file descriptor (polled mode), -1 while it is closed or broken."""
        bus = self._bus
        if bus is None or self._broken.is_set():
            return -1
        try:
            return bus.fileno()
        except (NotImplementedError, OSError, ValueError):
            return -1

    def poll(self) -> int:
        """Polled mode: hand every frame already received to ``on_frame`` (never blocks); their count."""
        bus = self._bus
        count = 0
        while bus is not None and not self._broken.is_set():
            try:
                message = bus.recv(timeout=0.0)
            except (can.CanError, OSError, ValueError) as error:
                self.receive_errors += 1
                self.request_reopen(f'receive failed: {error}')
                break
            if message is None:
                break
            count += 1
            self._deliver(message)
        return count

    def service(self, now: float) -> None:
        """Polled mode, now and then: close a broken bus and reopen it when its wait has passed."""
        if not self.polled or (self._bus is not None and not self._broken.is_set()):
            return
        if self._bus is not None:
            self._on_event(f'closing the bus: {self.last_error}')
            self._close()
            self._next_reopen = now + self._reopen_wait
            return
        if now < self._next_reopen:
            return
        if self._try_open():
            self._reopened()
        else:
            self._reopen_wait = min(2.0 * self._reopen_wait, self.config.reopen_max_period)
            self._next_reopen = now + self._reopen_wait

    def _reopened(self) -> None:
        self.reopens += 1
        self.last_problem = time.monotonic()
        self._reopen_wait = self.config.reopen_period
        self._on_event(f'bus {self.config.interface} {self.config.channel} reopened')

    def _deliver(self, message: can.Message) -> None:
        self.received += 1
        stamp = message.timestamp if message.timestamp else time.time()
        self._on_frame(to_frame(message), stamp)

    def _try_open(self) -> bool:
        try:
            bus = open_bus(self.config)
        except Exception as error:   # python-can raises many kinds (OSError, CanError, ValueError...)
            self.open_failures += 1
            self.last_problem = time.monotonic()
            self.last_error = f'cannot open {self.config.interface} {self.config.channel}: {with_cause(error)}'
            self._on_event(self.last_error)
            return False
        with self._lock:
            self._bus = bus
        self._broken.clear()
        self.consecutive_send_errors = 0
        return True

    def _close(self) -> None:
        with self._lock:
            bus, self._bus = self._bus, None
        if bus is not None:
            try:
                bus.shutdown()
            except Exception:   # closing a dead bus must not stop the reopen loop
                pass

    def request_reopen(self, why: str) -> None:
        self.last_problem = time.monotonic()
        self.last_error = why
        self._broken.set()

    def send(self, frame: Frame) -> bool:
        bus = self._bus
        if bus is None or self._broken.is_set():
            self.send_errors += 1
            self.last_problem = time.monotonic()
            return False
        try:
            bus.send(to_message(frame), timeout=0.01)
        except (can.CanError, OSError, ValueError) as error:
            self.send_errors += 1
            self.last_problem = time.monotonic()
            self.consecutive_send_errors += 1
            self.last_error = f'send failed: {error}'
            if self.consecutive_send_errors >= self.config.max_send_errors:
                self.request_reopen(f'{self.consecutive_send_errors} consecutive send failures: {error}')
            return False
        self.consecutive_send_errors = 0
        self.sent += 1
        return True

    def _run(self) -> None:
        while not self._stop.is_set():
            bus = self._bus
            if bus is None or self._broken.is_set():
                if bus is not None:
                    self._on_event(f'closing the bus: {self.last_error}')
                    self._close()
                # Soon (below the motors' CAN timeout, like SocketCAN's restart-ms), then backing off.
                if self._stop.wait(self._reopen_wait):
                    break
                if self._try_open():
                    self._reopened()
                else:
                    self._reopen_wait = min(2.0 * self._reopen_wait, self.config.reopen_max_period)
                continue
            try:
                message = bus.recv(timeout=0.05)
            except (can.CanError, OSError, ValueError) as error:
                if self._stop.is_set():
                    break
                self.receive_errors += 1
                self.request_reopen(f'receive failed: {error}')
                continue
            if message is None:
                continue
            self._deliver(message)

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
        self._close()

    def stats(self) -> dict:
        return {'interface': self.config.interface, 'channel': self.config.channel,
                'open': self.is_open, 'frames_sent': self.sent, 'frames_received': self.received,
                'send_errors': self.send_errors, 'receive_errors': self.receive_errors,
                'reopens': self.reopens, 'open_failures': self.open_failures,
                'last_error': self.last_error or 'none'}
