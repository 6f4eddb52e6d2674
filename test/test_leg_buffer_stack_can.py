"""leg_buffer_stack on the robot's buses: ADC frames in, motor command frames out (functional, not timed).

The composed process (force driver with ``source: can``, controller, CAN motor driver) against
can_motor_emulator on python-can udp_multicast buses (scripts/test's loopback-only network namespace): this
test is the ADC board (frames in the layout of config/force_sensor.yaml, ``AdcFrameFormat.encode``) and a
tap on the motors' bus. The controller answers every sample with a zero-velocity command while IDLE, which
the driver sends as MIT velocity frames (kd = velocity_kd); without samples the driver only holds
(kd = hold_kd) once its command timeout passed. The timing figures are bench/robot_path.py's.
"""
from __future__ import annotations

import itertools
import os
import subprocess
import threading
import time

import can
import pytest
import yaml

from leg_common.testing import wait_until

ADC_GROUP, MOTOR_GROUP = '239.74.163.3', '239.74.163.2'
_ports = itertools.count(44400 + (os.getpid() % 200) * 10, 2)
VELOCITY_KD, HOLD_KD = 2.0, 1.0          # config/can_motor.yaml motors.velocity_kd / hold_kd
FRAMES = 300
FRAME_PERIOD = 0.005                     # [s] below the driver's 10 ms keepalive: every velocity frame is an answer


def require_isolated_loopback() -> None:
    from can_motor_driver.bus import non_loopback_interfaces_up
    others = non_loopback_interfaces_up()
    routes = subprocess.run(['ip', 'route', 'show', 'table', 'all'], capture_output=True, text=True).stdout
    if others or '224.0.0.0/4 dev lo' not in routes:
        pytest.fail('udp_multicast CAN frames must stay on this machine: run through scripts/test '
                    f'(interfaces up besides lo: {others or "none"}; multicast route on lo: '
                    f'{"224.0.0.0/4 dev lo" in routes})')


class MotorBusTap:
    """MIT command frames on the motors' bus: (kernel time, motor id, kd)."""

    def __init__(self, port: int):
        from can_motor_driver.protocols import mit
        self._mit = mit
        self.bus = can.Bus(interface='udp_multicast', channel=MOTOR_GROUP, port=port, fd=False)
        self.commands: list[tuple[float, int, float]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            message = self.bus.recv(timeout=0.05)
            if message is None or message.arbitration_id not in (1, 2) or len(message.data) != 8:
                continue
            data = bytes(message.data)
            if self._mit.special_frame(data) is None:
                kd = self._mit.decode_command(data, self._mit.AK80_9).kd
                self.commands.append((message.timestamp, message.arbitration_id, kd))

    def velocity_frames(self, motor: int, since: float = 0.0) -> int:
        return sum(1 for t, m, kd in list(self.commands) if m == motor and t >= since
                   and abs(kd - VELOCITY_KD) < 0.01)

    def close(self):
        self._stop.set()
        self._thread.join(timeout=2)
        self.bus.shutdown()


def test_stack_answers_adc_frames_with_motor_command_frames(start_node, tmp_path):
    require_isolated_loopback()
    from force_sensor_driver.can_adc import AdcFrameFormat
    from force_sensor_driver.parameters import CONFIG_FILES
    from leg_common.params_file import config_path, node_parameters

    adc_port, motor_port = next(_ports), next(_ports) + 1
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
        'leg_buffer_stack': {'ros__parameters': {'motor_driver': True}},
    }))
    p = node_parameters([config_path(name) for name in CONFIG_FILES], 'force_sensor_driver')
    frame_format = AdcFrameFormat(p['can.frame_id'], p['can.extended_id'], p['can.byte_offset'],
                                  p['can.data_type'], p['can.byte_order'], p['can.scale'], p['can.voltage_offset'])
    frame = can.Message(arbitration_id=frame_format.frame_id, is_extended_id=frame_format.extended_id,
                        data=frame_format.encode(0.2))        # ~17.5 N standing load (Eq. 14)
    tap = MotorBusTap(motor_port)
    board = can.Bus(interface='udp_multicast', channel=ADC_GROUP, port=adc_port, fd=False)
    try:
        emulator = start_node('can_motor_emulator', '--params-file', str(params))
        assert wait_until(lambda: 'ready' in emulator.output() or emulator.poll() is not None, 30.0), \
            emulator.output()
        stack = start_node('leg_buffer_stack', '--ros-args', '--params-file', str(params))
        # Enabled: the driver holds the motors (hold frames) before any sample came.
        assert wait_until(lambda: any(abs(kd - HOLD_KD) < 0.01 for _, _, kd in list(tap.commands))
                          or stack.poll() is not None, 60.0), stack.output()
        assert stack.poll() is None, stack.output()

        # The force driver's bus thread may still be subscribing: frames until the first answer.
        assert wait_until(lambda: board.send(frame) or tap.velocity_frames(1) > 0, 60.0,
                          spin=lambda: time.sleep(FRAME_PERIOD)), \
            f'no command frame answered the ADC frames\n{stack.output()[-3000:]}'
        time.sleep(0.2)            # the warm-up's answers in; then a counted stream
        start = time.time()
        for _ in range(FRAMES):
            board.send(frame)
            time.sleep(FRAME_PERIOD)
        assert wait_until(lambda: min(tap.velocity_frames(1, start), tap.velocity_frames(2, start)) >= FRAMES,
                          30.0), (f'{FRAMES} ADC frames, velocity frames hip {tap.velocity_frames(1, start)} '
                                  f'knee {tap.velocity_frames(2, start)}\n{stack.output()[-3000:]}')
        # The answers stop with the samples: the driver's watchdog holds again.
        stopped = time.time()
        assert wait_until(lambda: any(t > stopped and abs(kd - HOLD_KD) < 0.01 for t, _, kd in list(tap.commands)),
                          10.0), 'no hold after the ADC frames stopped'
        assert tap.velocity_frames(1, stopped + 0.5) == 0, 'velocity commands without ADC frames'
        assert stack.poll() is None, stack.output()
    finally:
        board.shutdown()
        tap.close()
