"""Parameters of the force_sensor_driver node (values in config/force_sensor.yaml)."""
from __future__ import annotations

from leg_common.param_spec import ParamSpec

from .can_adc import BYTE_ORDERS, DATA_TYPES, MAX_EXTENDED_ID

NODE_NAME = 'force_sensor_driver'
CONFIG_FILES = ('leg.yaml', 'force_sensor.yaml')

CALIBRATION_PARAMS = (
    ParamSpec('calibration.gain', 'double', 'Eq. 14 slope: F = gain V + offset', 1e-6, 1e7, unit='N/V'),
    ParamSpec('calibration.offset', 'double', 'Eq. 14 intercept', -1e6, 1e6, unit='N'),
    ParamSpec('adc.min_voltage', 'double', 'lowest valid reading; below is saturated', -1e3, 1e3, unit='V'),
    ParamSpec('adc.max_voltage', 'double', 'highest valid reading; above is saturated', -1e3, 1e3, unit='V'),
    ParamSpec('adc.bits', 'integer', 'ADC resolution over the range', 1, 32),
)

DRIVER_PARAMS = CALIBRATION_PARAMS + (
    ParamSpec('source', 'string', 'where voltage samples come from', choices=('topic', 'can')),
    ParamSpec('voltage_topic', 'string', 'geometry_msgs/Vector3Stamped voltage input, axial channel in vector.z (source topic)'),
    ParamSpec('force_topic', 'string', 'geometry_msgs/WrenchStamped output'),
    ParamSpec('frame_id', 'string', 'frame of the published wrench'),
    ParamSpec('sensor_data_qos', 'bool', 'best-effort sensor-data QoS on voltage in and force out'),
    ParamSpec('input_timeout', 'double', 'no sample for longer -> diagnostics ERROR', 0.001, 60.0, unit='s'),
    ParamSpec('tare_samples', 'integer', 'samples averaged by ~/tare', 1, 100000),
    ParamSpec('zero_offset', 'double', 'subtracted after calibration (tare)', -1e6, 1e6, unit='N'),
    ParamSpec('diagnostics_period', 'double', '/diagnostics period', 0.05, 60.0, unit='s'),
    ParamSpec('can.interface', 'string', 'python-can interface (socketcan on the robot)'),
    ParamSpec('can.channel', 'string', 'python-can channel'),
    ParamSpec('can.bitrate', 'integer', 'CAN bit rate', 10000, 8000000, unit='bit/s'),
    ParamSpec('can.frame_id', 'integer', 'arbitration id of the ADC frame', 0, MAX_EXTENDED_ID),
    ParamSpec('can.extended_id', 'bool', '29-bit arbitration id'),
    ParamSpec('can.byte_offset', 'integer', 'first byte of the sample in the data field', 0, 7),
    ParamSpec('can.data_type', 'string', 'sample encoding', choices=tuple(DATA_TYPES)),
    ParamSpec('can.byte_order', 'string', 'sample byte order', choices=tuple(BYTE_ORDERS)),
    ParamSpec('can.scale', 'double', 'volts per raw count', -1e6, 1e6, unit='V'),
    ParamSpec('can.voltage_offset', 'double', 'volts added after scaling', -1e3, 1e3, unit='V'),
)
