"""leg_buffer_stack on the robot's buses: ADC frames in, motor command frames out (functional, not timed).

The composed process (force driver with ``source: can``, controller, CAN motor driver) against
can_motor_emulator on python-can udp_multicast buses (scripts/test's loopback-only network namespace): this
test is the ADC board (frames in the layout of config/force_sensor.yaml, ``AdcFrameFormat.encode``) and a
tap on the motors' bus. Armed through ``/buffer_controller/arm``, a touchdown-sized load on the ADC frames
starts the buffer: MIT velocity frames with the plan's non-zero joint rates go to both motors, computed in
the sample's own callback. When the ADC frames stop, the controller's input timeout holds the joints
(zero-velocity frames only). The loop reads both buses itself (its diagnostics count the socket
wake-ups). The timing figures are bench/robot_path.py's.
"""
from __future__ import annotations

import subprocess
import time

import can
import pytest
import yaml

from leg_common.testing import free_udp_port, wait_until

ADC_GROUP, MOTOR_GROUP = '239.74.163.3', '239.74.163.2'
FRAME_PERIOD = 0.002                      # [s] the ADC board's frame period
TOUCHDOWN_VOLTS = 2.0                     # [V] ~139 N (Eq. 14), above the 40 N touchdown threshold
MOVING = 0.05                             # [rad/s] a command this fast is a buffer command, not a hold


def require_isolated_loopback() -> None:
    from can_motor_driver.bus import non_loopback_interfaces_up
    others = non_loopback_interfaces_up()
    routes = subprocess.run(['ip', 'route', 'show', 'table', 'all'], capture_output=True, text=True).stdout
    if others or '224.0.0.0/4 dev lo' not in routes:
        pytest.fail('udp_multicast CAN frames must stay on this machine: run through scripts/test '
                    f'(interfaces up besides lo: {others or "none"}; multicast route on lo: '
                    f'{"224.0.0.0/4 dev lo" in routes})')


class MotorBusTap:
    """MIT command frames on the motors' bus: (kernel time, motor id, commanded velocity [rad/s motor])."""

    def __init__(self, port: int):
        from can_motor_driver.bus_tap import BusTap
        from can_motor_driver.parameters import load_driver
        from can_motor_driver.protocols import mit
        ranges = {spec.motor_id: spec.ranges for spec in load_driver()[2]}

        def command(message):
            data = bytes(message.data)
            if message.arbitration_id not in ranges or len(data) != 8 or mit.special_frame(data) is not None:
                return None
            velocity = mit.decode_command(data, ranges[message.arbitration_id]).velocity
            return message.timestamp, message.arbitration_id, velocity
        self._tap = BusTap(MOTOR_GROUP, port, keep=command)

    def moving(self, motor: int, since: float = 0.0, until: float = float('inf')) -> int:
        return sum(1 for t, m, v in self._tap.snapshot() if m == motor and since <= t < until and abs(v) > MOVING)

    def frames(self, since: float) -> int:
        return sum(1 for t, _, _ in self._tap.snapshot() if t >= since)

    def close(self):
        self._tap.close()


def test_stack_answers_a_touchdown_on_the_adc_bus_with_buffer_frames_on_the_motor_bus(start_node, ros_probe,
                                                                                      tmp_path):
    require_isolated_loopback()
    from force_sensor_driver.can_adc import AdcFrameFormat
    from force_sensor_driver.parameters import CONFIG_FILES
    from leg_common.params_file import config_path, node_parameters

    adc_port, motor_port = free_udp_port(), free_udp_port()
    params = tmp_path / 'robot.yaml'
    params.write_text(yaml.safe_dump({
        'force_sensor_driver': {'ros__parameters': {
            'source': 'can', 'can': {'interface': 'udp_multicast', 'channel': ADC_GROUP, 'port': adc_port}}},
        'can_motor_driver': {'ros__parameters': {
            'bus': {'interface': 'udp_multicast', 'channel': MOTOR_GROUP, 'port': motor_port},
            # A shared 2-core machine stalls processes for seconds (load averages of 60 seen): the
            # motors' CAN timeout, the reply freshness (a stale motor is held, not driven) and the enable
            # check get seconds, not the robot's 0.1 s, or they would trip with nothing wrong.
            'safety': {'firmware_timeout': 5.0, 'enable_timeout': 2.0}, 'reply_timeout': 5.0,
            'enable_on_start': True}},
        'can_motor_emulator': {'ros__parameters': {'emulator': {'firmware_timeout': 5.0}}},
        'buffer_controller': {'ros__parameters': {'input_timeout': 0.5}},
        'leg_buffer_stack': {'ros__parameters': {'motor_driver': True}},
    }))
    p = node_parameters([config_path(name) for name in CONFIG_FILES], 'force_sensor_driver')
    frame_format = AdcFrameFormat(p['can.frame_id'], p['can.extended_id'], p['can.byte_offset'],
                                  p['can.data_type'], p['can.byte_order'], p['can.scale'], p['can.voltage_offset'])

    def adc_frame(volts):
        return can.Message(arbitration_id=frame_format.frame_id, is_extended_id=frame_format.extended_id,
                           data=frame_format.encode(volts))

    # In the air the load cell reads its offset (~4 N at 0 V, Eq. 14): the detector is ready only after
    # it has seen the foot unloaded (below release_threshold, 15 N), as in a fall off an obstacle.
    airborne, touchdown = adc_frame(0.0), adc_frame(TOUCHDOWN_VOLTS)    # ~4 N, ~139 N (Eq. 14)
    tap = MotorBusTap(motor_port)
    board = can.Bus(interface='udp_multicast', channel=ADC_GROUP, port=adc_port, fd=False)
    try:
        emulator = start_node('can_motor_emulator', '--params-file', str(params))
        assert wait_until(lambda: 'ready' in emulator.output() or emulator.poll() is not None, 30.0), \
            emulator.output()
        diagnostics = ros_probe.collect_diagnostics()
        stack = start_node('leg_buffer_stack', '--ros-args', '--params-file', str(params))
        # Enabled: the driver holds the motors (zero-velocity frames) before any sample came.
        assert wait_until(lambda: tap.frames(0.0) > 10 or stack.poll() is not None, 60.0), stack.output()
        assert stack.poll() is None, stack.output()
        assert tap.moving(1) == 0 and tap.moving(2) == 0
        # The foot unloaded first (the controller's inputs fresh), then armed, then the touchdown.
        assert wait_until(lambda: board.send(airborne) or ros_probe.call('/buffer_controller/arm').success,
                          60.0, spin=lambda: time.sleep(FRAME_PERIOD)), stack.output()[-3000:]
        falling_until = time.time() + 0.1        # the fall: the armed detector sees the foot unloaded
        while time.time() < falling_until:
            board.send(airborne)
            time.sleep(FRAME_PERIOD)
        start = time.time()
        assert wait_until(lambda: board.send(touchdown) or min(tap.moving(1, start), tap.moving(2, start)) > 5,
                          60.0, spin=lambda: time.sleep(FRAME_PERIOD)), \
            (f'no buffer frames answered the touchdown: hip {tap.moving(1, start)}, knee {tap.moving(2, start)}'
             f'\n{stack.output()[-3000:]}')
        # The ADC frames stop: the controller's input timeout holds the joints; only holds go out then.
        stopped = time.time()
        assert wait_until(lambda: tap.frames(stopped + 2.0) > 10, 30.0), 'no frames after the ADC stopped'
        settled = stopped + 2.0
        assert tap.moving(1, settled) == 0 and tap.moving(2, settled) == 0, 'buffer frames without ADC frames'
        assert stack.poll() is None, stack.output()
        # The robot's loop: both buses read in the loop's own thread (select on their sockets), none by
        # a reader thread; the joint states reached the controller in-process.
        def loop_values():
            statuses = [status for message in list(diagnostics) for status in message.status
                        if status.name == 'leg_buffer_stack: loop']
            return {v.key: v.value for v in statuses[-1].values} if statuses else {}
        assert ros_probe.spin_until(lambda: int(loop_values().get('wakeups_motor_bus', 0)) > 100, 10.0), \
            loop_values()
    finally:
        board.shutdown()
        tap.close()
