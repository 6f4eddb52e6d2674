"""Parameters of the force_sensor_driver node (values in config/force_sensor.yaml), without rclpy.

``CALIBRATION_PARAMS`` (Eq. 14 line and ADC range) are shared with the sim bridge, which turns the
axial load into volts through the inverse of the same line; ``field`` names their attributes in the
sim's flat ``SimConfig``. ``live=True``: settable at run time, applied from the next sample on.
"""
from __future__ import annotations

import struct
from typing import Any, Mapping

from leg_common.param_spec import Config, ParameterSet, ParamSpec, less_than, non_zero, rule

from .can_adc import BYTE_ORDERS, DATA_TYPES, MAX_EXTENDED_ID, MAX_STANDARD_ID

NODE_NAME = 'force_sensor_driver'
CONFIG_FILES = ('leg.yaml', 'force_sensor.yaml')

CALIBRATION_PARAMS = ParameterSet((
    ParamSpec('calibration.gain', 'double', 'Eq. 14 slope: F = gain V + offset', 1e-6, 1e7, unit='N/V',
              live=True, field='calibration_gain'),
    ParamSpec('calibration.offset', 'double', 'Eq. 14 intercept', -1e6, 1e6, unit='N', live=True,
              field='calibration_offset'),
    ParamSpec('adc.min_voltage', 'double', 'lowest valid reading; below is saturated', -1e3, 1e3, unit='V',
              live=True, field='adc_min_voltage'),
    ParamSpec('adc.max_voltage', 'double', 'highest valid reading; above is saturated', -1e3, 1e3, unit='V',
              live=True, field='adc_max_voltage'),
    ParamSpec('adc.bits', 'integer', 'ADC resolution over the range', 1, 32, field='adc_bits'),
), validators=(
    less_than('adc.min_voltage', 'adc.max_voltage'),
))

# The load range the calibration table covered (force_sensor_calibrate writes it): beyond it Eq. 14 is an
# extrapolation, which the driver's diagnostics and the trial report say. The driver's own, not the sim's.
CALIBRATED_RANGE_PARAMS = ParameterSet((
    ParamSpec('calibration.range_min', 'double', 'smallest load of the calibration table', -1e6, 1e6,
              unit='N', live=True, field='calibration_range_min'),
    ParamSpec('calibration.range_max', 'double',
              'largest load of the calibration table: beyond it Eq. 14 is extrapolated', -1e6, 1e6, unit='N',
              live=True, field='calibration_range_max'),
), validators=(
    less_than('calibration.range_min', 'calibration.range_max'),
))

# Statistics of the Table 3 fit that force_sensor_calibrate writes next to the line, for the record.
FIT_PARAMS = ParameterSet((
    ParamSpec('calibration.gravity', 'double', 'gravity used to turn the calibration masses into N',
              0.0, 30.0, unit='m/s^2'),
    ParamSpec('calibration.r_squared', 'double', 'coefficient of determination of the fit', 0.0, 1.0),
    ParamSpec('calibration.rms_residual', 'double', 'RMS residual of the fit', 0.0, 1e6, unit='N'),
    ParamSpec('calibration.max_residual', 'double', 'largest residual of the fit', 0.0, 1e6, unit='N'),
))


def _frame_id_fits(v: Mapping[str, Any]) -> str | None:
    limit = MAX_EXTENDED_ID if v['can.extended_id'] else MAX_STANDARD_ID
    if v['can.frame_id'] <= limit:
        return None
    return (f"parameter 'can.frame_id' = 0x{v['can.frame_id']:X} is invalid (allowed: 0..0x{limit:X} "
            f"for {'extended' if v['can.extended_id'] else 'standard 11-bit'} ids; see can.extended_id)")


def _sample_fits(v: Mapping[str, Any]) -> str | None:
    size = struct.calcsize(DATA_TYPES[v['can.data_type']])
    if v['can.byte_offset'] <= 8 - size:
        return None
    return (f"parameter 'can.byte_offset' = {v['can.byte_offset']} is invalid (allowed: 0..{8 - size} "
            f"for a {v['can.data_type']} sample in 8 data bytes)")


DRIVER_PARAMS = CALIBRATION_PARAMS + CALIBRATED_RANGE_PARAMS + FIT_PARAMS + ParameterSet((
    ParamSpec('source', 'string', 'where voltage samples come from: the voltage topic or the CAN ADC board',
              choices=('topic', 'can')),
    ParamSpec('frame_id', 'string', 'frame of the published wrench'),
    ParamSpec('sensor_data_qos', 'bool', 'best-effort sensor-data QoS on voltage in and force out'),
    ParamSpec('input_timeout', 'double', 'no sample for longer -> diagnostics ERROR', 0.001, 60.0, unit='s'),
    ParamSpec('max_stamp_lead', 'double',
              'a sample stamped this far past the last one is held as from the future until the stream '
              'confirms the jump; stamps that go back and stay resynchronise (the source restarted)',
              0.001, 1e6, unit='s'),
    ParamSpec('tare_samples', 'integer', 'samples averaged by ~/tare', 1, 100000, live=True),
    ParamSpec('zero_offset', 'double', 'subtracted after calibration (~/tare sets it)', -1e6, 1e6,
              unit='N', live=True),
    ParamSpec('diagnostics_period', 'double', '/diagnostics period', 0.05, 60.0, unit='s'),
    ParamSpec('can.interface', 'string', 'python-can interface (socketcan on the robot)'),
    ParamSpec('can.channel', 'string', 'python-can channel'),
    ParamSpec('can.bitrate', 'integer', 'CAN bit rate', 10000, 8000000, unit='bit/s'),
    ParamSpec('can.port', 'integer', 'UDP port of the multicast group (udp_multicast only)', 1, 65535),
    ParamSpec('can.frame_id', 'integer', 'arbitration id of the ADC frame', 0, MAX_EXTENDED_ID),
    ParamSpec('can.extended_id', 'bool', '29-bit arbitration id'),
    ParamSpec('can.byte_offset', 'integer', 'first byte of the sample in the data field', 0, 7),
    ParamSpec('can.data_type', 'string', 'sample encoding', choices=tuple(DATA_TYPES)),
    ParamSpec('can.byte_order', 'string', 'sample byte order', choices=tuple(BYTE_ORDERS)),
    ParamSpec('can.scale', 'double', 'volts per raw count', -1e6, 1e6, unit='V'),
    ParamSpec('can.voltage_offset', 'double', 'volts added after scaling', -1e3, 1e3, unit='V'),
), validators=(
    non_zero('can.scale'),
    rule('can.frame_id fits can.extended_id', ('can.frame_id', 'can.extended_id'), _frame_id_fits),
    rule('can.byte_offset fits can.data_type', ('can.byte_offset', 'can.data_type'), _sample_fits),
))

# What the sensor core takes (also the in-process trial path).
SENSOR_CORE_PARAMS = CALIBRATION_PARAMS + ParameterSet(
    spec for spec in DRIVER_PARAMS if spec.name in ('zero_offset', 'max_stamp_lead'))


def sensor_config(values: Mapping[str, Any]) -> Config:
    """The sensor core's nested frozen configuration (``config.calibration.gain``)."""
    return SENSOR_CORE_PARAMS.config(values)
