import math

import pytest

from force_sensor_driver.calibration import LinearCalibration
from force_sensor_driver.can_adc import AdcFrameError, AdcFrameFormat
from force_sensor_driver.sensor_core import CalibratedRange, ForceSensorCore

CAL = LinearCalibration(67.3999, 4.0161)


def make_core():
    return ForceSensorCore(CAL, adc_min_voltage=-0.5, adc_max_voltage=45.0)


def test_non_finite_samples_are_rejected_and_counted():
    core = make_core()
    assert core.process(1.0).force == pytest.approx(71.416)
    for bad in (math.nan, math.inf, -math.inf, 'x', None):
        assert core.process(bad) is None
    assert (core.accepted, core.rejected, core.saturated) == (1, 5, 0)


def test_out_of_range_samples_are_clamped_and_flagged():
    core = make_core()
    reading = core.process(50.0)
    assert reading.saturated and reading.voltage == 45.0
    assert reading.force == pytest.approx(CAL.force(45.0))
    assert core.process(-3.0).saturated
    assert core.saturated == 2 and core.rejected == 0


def test_tare_averages_the_next_samples():
    core = make_core()
    core.start_tare(4)
    volts = [0.10, 0.12, 0.11, 0.13]
    for v in volts[:-1]:
        core.process(v)
        assert core.tare_in_progress
    core.process(100.0)                # saturated samples do not count towards a tare
    core.process(volts[-1])
    assert not core.tare_in_progress
    expected = sum(CAL.force(v) for v in volts) / 4
    assert core.tare_result.zero_offset == pytest.approx(expected)
    assert core.process(0.11).force == pytest.approx(CAL.force(0.11) - expected)


@pytest.mark.parametrize('data_type, order, volts', [
    ('int16', 'little', -1.234), ('uint16', 'big', 12.345), ('int32', 'big', 30.5),
    ('float32', 'little', 2.7061)])
def test_adc_frame_round_trip(data_type, order, volts):
    frame = AdcFrameFormat(0x120, False, 2, data_type, order, 0.001, 0.0)
    assert frame.decode(frame.encode(volts) + b'\0\0') == pytest.approx(volts, abs=6e-4)


def test_adc_frame_checks():
    with pytest.raises(ValueError, match='outside 0..0x7FF'):
        AdcFrameFormat(0x800, False, 0, 'int16', 'little', 0.001, 0.0)
    with pytest.raises(ValueError, match='does not fit'):
        AdcFrameFormat(0x120, False, 6, 'int32', 'little', 0.001, 0.0)
    frame = AdcFrameFormat(0x120, False, 4, 'int32', 'little', 0.001, 0.0)
    with pytest.raises(AdcFrameError, match='needs 8'):
        frame.decode(b'\x00' * 6)


def test_forces_beyond_the_calibrated_loads_are_counted():
    calibrated = CalibratedRange(4.903, 34.321)          # Table 3: 0.5 .. 3.5 kg
    assert not calibrated.check(0.0) and not calibrated.check(34.3) and calibrated.warning() == ''
    assert calibrated.check(1756.6) and calibrated.check(40.0) and not calibrated.check(-2.0)
    assert calibrated.beyond == 2 and calibrated.largest == 1756.6
    assert calibrated.warning() == ('used beyond its calibrated range: up to 1757 N, calibrated '
                                    '4.9..34.3 N (2 samples above)')
    with pytest.raises(ValueError):
        CalibratedRange(35.0, 5.0)


def test_a_future_stamp_is_dropped_and_a_restart_resynchronised():
    core = make_core()
    assert all(core.check_stamp(i * 0.001) for i in range(1, 6013))     # ran to 6.012 s
    assert not core.check_stamp(1006.0)                                   # one from the future
    assert 'past the last one, rejected' in core.time_base_error
    assert core.check_stamp(6.013)
    # The sim bridge restarted: its stamps go back and stay back. Every sample is passed on (the
    # controller decides on it with its clock); the driver's time base follows after three.
    assert all(core.check_stamp(i * 0.001) for i in range(1, 6))
    assert core.stamps.last == 0.005
    assert 'load-cell stamps went back' in core.time_base_error and 'restarted' in core.time_base_error
    # Duplicates and swaps are only counted here.
    assert core.check_stamp(0.005) and core.stamps.counts['duplicate'] == 1
