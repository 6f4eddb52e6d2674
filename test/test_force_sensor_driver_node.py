"""force_sensor_driver as its own process (and, for the CAN source, in-process on a virtual bus)."""
from __future__ import annotations

import math

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from force_sensor_driver.calibrate_cli import main as calibrate_main
from leg_common.testing import wait_until


class Probe:
    """Test side (the shared RosProbe): publishes voltages, collects forces and diagnostics."""

    def __init__(self, ros_probe):
        self.ros = ros_probe
        self.node = ros_probe.node
        self.voltage = ros_probe.publisher('/foot_load_cell/voltage', Float64)
        self.forces: list[WrenchStamped] = ros_probe.collect('/foot_force', WrenchStamped)
        self.diagnostics: list[DiagnosticArray] = ros_probe.collect_diagnostics(10)
        self.spin = ros_probe.spin

    def connect(self, timeout=15.0):
        assert wait_until(lambda: self.voltage.get_subscription_count() > 0
                          and self.node.count_publishers('/foot_force') > 0, timeout, self.spin), \
            'driver did not come up'
        # One sample through the whole path proves both directions are matched.
        assert wait_until(lambda: self.publish(0.0) or bool(self.forces), timeout,
                          lambda: wait_until(lambda: bool(self.forces), 0.1, self.spin))
        self.drain()

    def drain(self, quiet=0.3):
        """Let in-flight forces arrive, then forget them."""
        wait_until(lambda: False, quiet, self.spin)
        self.forces.clear()

    def publish(self, volts):
        self.voltage.publish(Float64(data=volts))

    def send_and_collect(self, volts_list, timeout=10.0):
        start = len(self.forces)
        expected = sum(1 for v in volts_list if math.isfinite(v))
        for volts in volts_list:
            self.publish(volts)
            self.spin()
        assert wait_until(lambda: len(self.forces) - start >= expected, timeout, self.spin)
        return [f.wrench.force.z for f in self.forces[start:]]


@pytest.fixture
def probe(ros_probe):
    return Probe(ros_probe)


def test_forces_follow_the_calibration_file_and_nan_never_passes(probe, start_node, tmp_path):
    # A calibration written by the CLI (different from the default) must be what the node applies.
    csv = tmp_path / 'cal.csv'
    csv.write_text('mass_kg,voltage_v\n1,0.1\n2,0.2\n3,0.3\n')
    params = tmp_path / 'cal.yaml'
    assert calibrate_main([str(csv), '--gravity', '10.0', '--output', str(params)]) == 0
    gain = yaml.safe_load(params.read_text())['/**']['ros__parameters']['calibration']['gain']
    assert gain == pytest.approx(100.0)
    start_node('force_sensor_driver', '--ros-args', '--params-file', str(params))
    probe.connect()

    volts = [0.5, math.nan, 1.0, math.inf, 2.0, -math.inf, 3.0]
    forces = probe.send_and_collect(volts)
    assert forces == pytest.approx([50.0, 100.0, 200.0, 300.0], abs=1e-9)
    assert all(math.isfinite(f) for f in forces)
    assert all(f.header.frame_id == 'foot_load_cell' for f in probe.forces)

    # The rejected samples are counted on /diagnostics.
    def reports_rejections():
        for array in probe.diagnostics:
            for status in array.status:
                values = {kv.key: kv.value for kv in status.values}
                if values.get('rejected_non_finite') == '3':
                    return True
        return False
    assert wait_until(reports_rejections, 5.0, probe.spin)
    # Calibrated with 10..30 N (1..3 kg at g = 10), used up to 300 N: every sample above 30 N counts.
    values = {kv.key: kv.value for array in probe.diagnostics for status in array.status
              for kv in status.values}
    assert values['calibrated_range_n'] == '10..30'
    assert values['beyond_calibrated_range'] == '4' and values['largest_force_n'] == '300'


def test_tare_sets_the_zero_offset(probe, start_node):
    start_node('force_sensor_driver', '--ros-args', '-p', 'tare_samples:=20')
    probe.connect()
    client = probe.node.create_client(Trigger, '/force_sensor_driver/tare')
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(Trigger.Request())
    # Feed the unloaded cell (0.1 V) until the tare answers.
    assert wait_until(lambda: probe.publish(0.1) or future.done(), 15.0, probe.spin)
    response = future.result()
    probe.drain()
    expected_offset = 67.3999 * 0.1 + 4.0161
    assert response.success, response.message
    assert f'{expected_offset:.4f} N' in response.message
    forces = probe.send_and_collect([0.1, 1.1])
    assert forces[-2:] == pytest.approx([0.0, 67.3999], abs=1e-6)


def test_calibration_is_live_and_checked_by_the_spec(probe, start_node):
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    start_node('force_sensor_driver')
    probe.connect()
    client = AsyncParameterClient(probe.node, 'force_sensor_driver')
    assert wait_until(lambda: client.wait_for_services(timeout_sec=0.05), 20.0, probe.spin)

    def set_parameters(**values):
        future = client.set_parameters([Parameter(name.replace('__', '.'), value=value)
                                        for name, value in values.items()])
        assert wait_until(future.done, 10.0, probe.spin)
        return future.result().results

    assert probe.send_and_collect([1.0]) == pytest.approx([67.3999 + 4.0161])
    results = set_parameters(calibration__gain=100.0, calibration__offset=0.0)
    assert all(r.successful for r in results), results
    assert probe.send_and_collect([1.0, 2.0]) == pytest.approx([100.0, 200.0])
    (range_rule,) = set_parameters(adc__min_voltage=50.0)          # above adc.max_voltage = 45 V
    assert not range_rule.successful and "allowed: below 'adc.max_voltage' = 45.0" in range_rule.reason
    (structural,) = set_parameters(source='can')
    assert not structural.successful and 'read-only' in structural.reason
    assert probe.send_and_collect([0.5]) == pytest.approx([50.0])


def test_topics_follow_the_namespace(ros_probe, start_node):
    # Topic names are relative (leg_common.interfaces): a second leg is the same node in a namespace.
    voltage = ros_probe.publisher('/leg2/foot_load_cell/voltage', Float64)
    forces = ros_probe.collect('/leg2/foot_force', WrenchStamped)
    start_node('force_sensor_driver', '--ros-args', '-r', '__ns:=/leg2')
    assert ros_probe.spin_until(lambda: voltage.get_subscription_count() > 0
                                and ros_probe.node.count_publishers('/leg2/foot_force') > 0, 20.0)
    assert ros_probe.node.count_publishers('/foot_force') == 0
    assert ros_probe.spin_until(lambda: voltage.publish(Float64(data=1.0)) or bool(forces), 15.0)
    assert forces[-1].wrench.force.z == pytest.approx(67.3999 + 4.0161)


def test_silence_is_an_error_on_diagnostics(probe, start_node):
    start_node('force_sensor_driver', '--ros-args', '-p', 'input_timeout:=0.2',
               '-p', 'diagnostics_period:=0.2')
    probe.connect()
    probe.diagnostics.clear()

    def error_reported():
        return any(status.level == b'\x02' and 'no load-cell input' in status.message
                   for array in probe.diagnostics for status in array.status)
    assert wait_until(error_reported, 10.0, probe.spin)


@pytest.mark.parametrize('override, name', [
    ('calibration.gain:=0.0', 'calibration.gain'),
    ('source:=serial', 'source'),
    ('can.frame_id:=4096', 'can.frame_id'),
    ('can.byte_offset:=7', 'can.byte_offset'),
    ('adc.min_voltage:=50.0', 'adc.min_voltage'),
    ('input_timeout:=-1.0', 'input_timeout'),
])
def test_bad_parameter_stops_the_node_naming_it(start_node, override, name):
    process = start_node('force_sensor_driver', '--ros-args', '-p', override)
    assert process.wait(timeout=20) == 2
    assert f"parameter '{name}'" in process.output() and 'allowed' in process.output()


def test_can_source_on_a_virtual_bus(ros_context, ros_probe):
    """The ADC-board source: frames on a python-can virtual bus -> /foot_force. In one process,
    because the virtual bus does not cross processes (udp_multicast would, see can_motor_driver)."""
    import can
    from rclpy.parameter import Parameter

    from force_sensor_driver.can_adc import AdcFrameFormat
    from force_sensor_driver.driver_node import ForceSensorDriver

    channel = f'adc_test_{ros_context.get_domain_id()}'
    overrides = [Parameter('source', value='can'), Parameter('can.interface', value='virtual'),
                 Parameter('can.channel', value=channel), Parameter('can.frame_id', value=0x121),
                 Parameter('can.data_type', value='int32')]
    driver = ForceSensorDriver(context=ros_context, parameter_overrides=overrides)
    probe = Probe(ros_probe)
    probe.ros.executor.add_node(driver)
    board = can.Bus(interface='virtual', channel=channel)
    frame = AdcFrameFormat(0x121, False, 0, 'int32', 'little', 0.001, 0.0)
    try:
        assert wait_until(lambda: driver.count_subscribers('/foot_force') > 0, 10.0, probe.spin)
        board.send(can.Message(arbitration_id=0x7FF, data=frame.encode(9.0), is_extended_id=False))
        board.send(can.Message(arbitration_id=0x121, data=b'\x01', is_extended_id=False))  # too short
        for volts in (1.0, 2.0):
            board.send(can.Message(arbitration_id=0x121, data=frame.encode(volts), is_extended_id=False))
        assert wait_until(lambda: len(probe.forces) >= 2, 10.0, probe.spin)
        assert [f.wrench.force.z for f in probe.forces] == pytest.approx(
            [67.3999 + 4.0161, 2 * 67.3999 + 4.0161], abs=1e-6)
        assert driver._can_source.malformed_frames == 1
    finally:
        board.shutdown()
        driver.on_shutdown()
        probe.ros.executor.remove_node(driver)
        driver.destroy_node()
