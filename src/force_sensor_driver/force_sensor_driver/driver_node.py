"""``force_sensor_driver``: load-cell voltage -> /foot_force (geometry_msgs/WrenchStamped, force.z = F_r).

Every /foot_force carries the stamp of the sample it converts, taken where the sample was measured: the
voltage message's header (``geometry_msgs/Vector3Stamped``, the axial channel in ``vector.z``; the sim
bridge stamps it with its step's sim time) or, for the CAN ADC source, the node clock at the frame's
receipt. The driver never derives a stamp from its own clock for a stamped sample, so two samples can
never share one (under ``use_sim_time`` the node clock follows /clock, which may lag a step behind).
"""
from __future__ import annotations

import time
from typing import Callable

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from std_srvs.srv import Trigger

from leg_common.cdr_template import STAMP_FIELDS, CdrTemplate
from leg_common.diagnostics import DiagnosticsPublisher
from leg_common.errors import with_cause
from leg_common.fast_clock import FastClock
from leg_common.health import ERROR, OK, WARN, Freshness, RateMeter, StatusReport
from leg_common.interfaces import FOOT_FORCE, VOLTAGE
from leg_common.node_main import make_main
from leg_common.param_spec import ParameterValidationError
from leg_common.qos import stream_qos
from leg_common.ros_params import declare_parameters
from leg_common.stamp_guard import DUPLICATE, FUTURE, OUT_OF_ORDER, RESYNC_BACK, RESYNC_FORWARD

from .can_adc import AdcFrameFormat
from .parameters import CONFIG_FILES, DRIVER_PARAMS, NODE_NAME
from .sensor_core import CalibratedRange, make_sensor_core

TARE_TIMEOUT_MARGIN = 2.0   # s beyond input_timeout * tare_samples before a tare gives up
TIME_BASE_ERROR_HOLD = 10.0  # s (wall) /diagnostics stays ERROR after a resync or a future stamp


def make_frame_format(p: dict) -> AdcFrameFormat:
    """The ADC frame layout (its consistency rules are in the parameter spec)."""
    return AdcFrameFormat(p['can.frame_id'], p['can.extended_id'], p['can.byte_offset'],
                          p['can.data_type'], p['can.byte_order'], p['can.scale'], p['can.voltage_offset'])


def stamp_from_ns(nanoseconds: int) -> Time:
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


class ForceSensorDriver(Node):
    def __init__(self, polled_can: bool = False, **node_options):
        """``polled_can``: with ``source: can`` on an interface with a socket, no reader thread: the
        caller waits on ``can_fileno()`` and calls ``poll_can()`` (leg_buffer_stack); otherwise the reader
        thread wakes the executor through ``can_guard``."""
        super().__init__(NODE_NAME, **node_options)
        self._polled_can = polled_can
        self.params = p = declare_parameters(self, DRIVER_PARAMS, CONFIG_FILES,
                                             on_change=self._on_parameters_set)
        self.core = make_sensor_core(p)
        try:
            self._calibrated = CalibratedRange(p['calibration.range_min'], p['calibration.range_max'])
        except ValueError as error:
            raise ParameterValidationError(f"parameter 'calibration.range_min': {error}") from None
        frame_format = make_frame_format(p)   # checked even for the topic source: a bad config is bad
        self._message = WrenchStamped()
        self._message.header.frame_id = p['frame_id']
        # Published as pre-serialised CDR, byte for byte rclpy's (rclpy's conversion was the largest
        # cost per sample in leg_buffer_stack's profile); the message object is for force_sink.
        self._force_cdr = CdrTemplate(WrenchStamped(header=self._message.header),
                                      STAMP_FIELDS + (('wrench.force.z', 'float64'),))
        self._unstamped = 0      # samples with a zero stamp (the controller then uses its own clock)
        self._time_base_event: float | None = None    # monotonic time of the last resync / future stamp
        # Called with each /foot_force before it is published (leg_buffer_stack: the controller in-process).
        self.force_sink: Callable[[WrenchStamped], None] | None = None
        # Names from the interface table: relative, remappable (-r foot_force:=...).
        self._publisher = self.create_publisher(WrenchStamped, FOOT_FORCE.node_name(NODE_NAME),
                                                stream_qos(p['sensor_data_qos']))
        # (publisher, type) of every output, for a composition that records them in-process.
        self.output_publishers = ((self._publisher, FOOT_FORCE.type),)
        self._rate = RateMeter(window=1.0)
        self._freshness = Freshness(p['input_timeout'])
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._tare_future: Future | None = None
        self._can_source = None
        self.can_guard = None
        self.voltage_subscription = None
        if p['source'] == 'topic':
            self.voltage_subscription = self.create_subscription(
                Vector3Stamped, VOLTAGE.node_name(NODE_NAME), self._on_voltage_message,
                stream_qos(p['sensor_data_qos']))
        else:
            self._can_source = self._open_can(p, frame_format)
        # The tare service awaits samples from the voltage callback: it must not sit in the default
        # (mutually exclusive) callback group, or it would block the very callback it waits for.
        self._tare_group = ReentrantCallbackGroup()
        self.create_service(Trigger, '~/tare', self._on_tare, callback_group=self._tare_group)
        self._diagnostics = DiagnosticsPublisher(self, self._health, p['diagnostics_period'])
        self.get_logger().info(
            f"source={p['source']} F = {self.core.calibration.gain:.4f} V + "
            f"{self.core.calibration.offset:.4f} N, publishing {self._publisher.topic_name}")

    def spin(self, executor) -> None:
        """Run alone (``leg_common.node_main``): the voltage subscription or the CAN reader's guard served
        by ``leg_common.hot_loop`` (no executor turn per sample); the executor every 20 ms for the rest."""
        from leg_common.hot_loop import spin_hot
        spin_hot(self, executor, [self.voltage_subscription], [self.can_guard])

    def _on_parameters_set(self, names: tuple[str, ...], values: dict) -> None:
        # Samples are independent: a new line, range or offset applies from the next one. A tare
        # in progress keeps averaging raw forces, which the zero offset does not touch.
        self.core.reconfigure(values)

    def _open_can(self, p: dict, frame_format: AdcFrameFormat):
        import can

        from .can_source import POLLABLE, CanVoltageSource
        kwargs = {'interface': p['can.interface'], 'channel': p['can.channel']}
        if p['can.interface'] == 'udp_multicast':
            # Classic CAN frames, the group's own port: python-can's default (43113) is the motors' bus.
            kwargs.update(port=p['can.port'], fd=False)
        elif p['can.interface'] != 'virtual':
            kwargs['bitrate'] = p['can.bitrate']
        try:
            bus = can.Bus(**kwargs)
        except (can.CanError, ImportError, ValueError, OSError) as error:
            raise ParameterValidationError(
                f"parameter 'can.interface' = {p['can.interface']!r} / 'can.channel' = "
                f"{p['can.channel']!r}: cannot open the bus: {with_cause(error)}") from None
        clock = self._fast_clock = FastClock(self.get_clock())
        if self._polled_can and p['can.interface'] in POLLABLE:
            return CanVoltageSource(bus, frame_format, None, clock.now_ns, polled=True)
        self.can_guard = guard = self.create_guard_condition(self._drain_can)
        return CanVoltageSource(bus, frame_format, guard.trigger, clock.now_ns)

    @property
    def can_polled(self) -> bool:
        """True when the caller reads the CAN source (``can_fileno``, ``poll_can``)."""
        return self._can_source is not None and self._can_source.polled

    def can_fileno(self) -> int:
        return self._can_source.fileno()

    def poll_can(self) -> None:
        """Polled CAN source: the ADC frames that arrived, each handled to its /foot_force now."""
        self._handle_can(self._can_source.poll())

    # --- samples ---
    def _on_voltage_message(self, message: Vector3Stamped) -> None:
        self.process_sample(message.vector.z, message.header.stamp)

    def _drain_can(self) -> None:
        self._handle_can(self._can_source.drain())

    def _handle_can(self, samples) -> None:
        for volts, received_ns in samples:
            # Stamped with this node's clock: the same clock tells a stamp from the future.
            self.process_sample(volts, stamp_from_ns(received_ns), self._fast_clock.now_s())

    def process_sample(self, volts: float, stamp: Time, clock_now: float | None = None) -> None:
        """One sample measured at ``stamp`` (its source's time) -> one /foot_force with that stamp.

        ``clock_now``: a clock on the stamp's time base (s) when the caller has one."""
        now = time.monotonic()
        self._rate.tick(now)
        self._freshness.mark(now)
        if stamp.sec or stamp.nanosec:
            resyncs = self._resyncs()
            if not self.core.check_stamp(stamp.sec + stamp.nanosec * 1e-9, clock_now):
                self._time_base_event = now
                self.get_logger().error(self.core.time_base_error, throttle_duration_sec=1.0)
                return
            if self._resyncs() != resyncs:
                self._time_base_event = now
                self.get_logger().error(self.core.time_base_error)
        reading = self.core.process(volts)
        if reading is None:
            self.get_logger().warning(f'rejected non-finite load-cell sample {volts!r} '
                                      f'({self.core.rejected} so far)', throttle_duration_sec=1.0)
            return
        message = self._message       # one message, refilled: publish() serialises it at once
        if stamp.sec == 0 and stamp.nanosec == 0:
            self._unstamped += 1     # a source that does not stamp (or sim time 0), counted; passed on
        message.header.stamp = stamp
        message.wrench.force.z = reading.force
        if self.force_sink is not None:
            self.force_sink(message)
        self._publisher.publish(self._force_cdr.fill(stamp.sec, stamp.nanosec, reading.force))
        self._calibrated.check(reading.force)
        if self._tare_future is not None and self.core.tare_result is not None:
            self._tare_future.set_result(self.core.tare_result)

    def _resyncs(self) -> int:
        counts = self.core.stamps.counts
        return counts[RESYNC_BACK] + counts[RESYNC_FORWARD]

    # --- ~/tare ---
    async def _on_tare(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self._tare_future is not None:
            response.success, response.message = False, 'a tare is already running'
            return response
        samples = self.params['tare_samples']
        self._tare_future = future = Future()
        self.core.start_tare(samples)
        timeout = samples * self.params['input_timeout'] + TARE_TIMEOUT_MARGIN

        def give_up():
            if not future.done():
                future.set_result(None)
        timer = self.create_timer(timeout, give_up, clock=self._steady, callback_group=self._tare_group)
        result = await future
        self.destroy_timer(timer)
        self._tare_future = None
        if result is None:
            self.core.cancel_tare()
            response.success = False
            response.message = (f'tare failed: fewer than {samples} unsaturated samples in {timeout:.1f} s; '
                                f'zero offset unchanged at {self.core.zero_offset:.4f} N')
        else:
            response.success = True
            response.message = f'zero offset {result.zero_offset:.4f} N (mean of {result.samples} samples)'
            # The parameter follows, so a later run-time set of the calibration keeps the tare.
            self.set_parameters([Parameter('zero_offset', Parameter.Type.DOUBLE, result.zero_offset)])
            self.get_logger().info(response.message)
        return response

    # --- /diagnostics ---
    def _health(self) -> list[StatusReport]:
        now = time.monotonic()
        values = {'input_rate_hz': self._rate.rate(now), 'samples': self._rate.total,
                  'rejected_non_finite': self.core.rejected, 'saturated': self.core.saturated,
                  'zero_offset_n': self.core.zero_offset, 'source': self.params['source'],
                  'unstamped_samples': self._unstamped,
                  'future_stamps': self.core.stamps.counts[FUTURE],
                  'duplicate_stamps': self.core.stamps.counts[DUPLICATE],
                  'out_of_order_stamps': self.core.stamps.counts[OUT_OF_ORDER],
                  'time_base_resyncs': self._resyncs(), 'time_base_error': self.core.time_base_error,
                  'calibrated_range_n': f'{self._calibrated.range_min:g}..{self._calibrated.range_max:g}',
                  'beyond_calibrated_range': self._calibrated.beyond,
                  'largest_force_n': -1.0 if self._calibrated.largest is None else self._calibrated.largest}
        if self._can_source is not None:
            values.update(bus_errors=self._can_source.bus_errors,
                          malformed_frames=self._can_source.malformed_frames)
        age = self._freshness.age(now)
        values['input_age_s'] = -1.0 if age is None else age
        if self._freshness.is_stale(now):
            level = ERROR
            message = 'no load-cell input' if age is None else f'no load-cell input for {age:.3f} s'
        elif self._time_base_event is not None and now - self._time_base_event < TIME_BASE_ERROR_HOLD:
            level, message = ERROR, self.core.time_base_error
        elif self.core.rejected or self.core.saturated:
            level, message = WARN, f'{self.core.rejected} rejected, {self.core.saturated} saturated samples'
        elif self._calibrated.beyond:
            level, message = WARN, self._calibrated.warning()
        else:
            level, message = OK, 'ok'
        return [StatusReport('load cell', level, message, values)]

    def on_shutdown(self) -> None:
        if self._can_source is not None:
            self._can_source.close()


main = make_main(ForceSensorDriver)
