"""One load-cell sample at a time: validate, calibrate, tare, check its stamp. No ROS here.

Non-finite samples are rejected and counted (they never become a force, so never a command spike);
samples outside the ADC range are clamped to the range edge, flagged and counted as saturated (the
true load is at least that large, which contact detection still needs to see).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from leg_common.stamp_guard import FUTURE, RESYNC_BACK, RESYNC_FORWARD, StampGuard

from .calibration import LinearCalibration
from .parameters import sensor_config


@dataclass(frozen=True)
class ForceReading:
    force: float        # N, axial load F_r (compression positive), tare applied
    voltage: float      # V, as used (clamped to the ADC range)
    saturated: bool


@dataclass(frozen=True)
class TareResult:
    zero_offset: float  # N, the new offset subtracted from every calibrated sample
    samples: int


def make_sensor_core(values) -> 'ForceSensorCore':
    """The core from resolved parameters (the node and the in-process trial path both use this)."""
    config = sensor_config(values)
    return ForceSensorCore(LinearCalibration(config.calibration.gain, config.calibration.offset),
                           config.adc.min_voltage, config.adc.max_voltage, config.zero_offset,
                           config.max_stamp_lead)


class ForceSensorCore:
    # adc_min_voltage < adc_max_voltage: the parameter spec's rule (parameters.CALIBRATION_PARAMS).
    def __init__(self, calibration: LinearCalibration, adc_min_voltage: float, adc_max_voltage: float,
                 zero_offset: float = 0.0, max_stamp_lead: float = 1.0):
        self.calibration = calibration
        self.adc_min_voltage = adc_min_voltage
        self.adc_max_voltage = adc_max_voltage
        self.zero_offset = zero_offset
        self.accepted = 0
        self.rejected = 0
        self.saturated = 0
        self._tare_remaining = 0
        self._tare_sum = 0.0
        self._tare_count = 0
        self.tare_result: TareResult | None = None   # set when the last requested tare completes
        self.stamps = StampGuard(max_stamp_lead)
        self.time_base_error = ''      # the last resync or future stamp, for diagnostics

    def reconfigure(self, values) -> None:
        """New calibration, ADC range and zero offset, from the next sample on (a run-time set)."""
        config = sensor_config(values)
        self.calibration = LinearCalibration(config.calibration.gain, config.calibration.offset)
        self.adc_min_voltage = config.adc.min_voltage
        self.adc_max_voltage = config.adc.max_voltage
        self.zero_offset = config.zero_offset
        self.stamps.max_lead = config.max_stamp_lead

    def check_stamp(self, t: float, now: float | None = None) -> bool:
        """False if the sample stamped ``t`` (s, its source's time) must be dropped: from the future.

        ``now``: a clock on the stamps' time base, if the caller has one (the CAN source stamps with the
        node clock). A topic source's stamps come from elsewhere (the sim bridge's step; in
        leg_buffer_stack the driver runs on the steady clock), so there a jump is judged from the
        stream itself (``now=None``)."""
        verdict = self.stamps.check(t, now)
        if verdict == FUTURE:
            self.time_base_error = (f'a load-cell sample stamped {t:.3f} s, {t - (self.stamps.last or 0.0):.3f} s '
                                    f'past the last one, rejected ({self.stamps.counts[FUTURE]} so far)')
            return False
        if verdict in (RESYNC_BACK, RESYNC_FORWARD):
            self.time_base_error = self.stamps.last_resync.describe('load-cell')
        return True

    def process(self, voltage: float) -> ForceReading | None:
        """Force for one sample, or None when the sample is rejected (NaN, inf, not a number)."""
        try:
            volts = float(voltage)
        except (TypeError, ValueError):
            volts = math.nan
        if not math.isfinite(volts):
            self.rejected += 1
            return None
        saturated = not (self.adc_min_voltage <= volts <= self.adc_max_voltage)
        if saturated:
            self.saturated += 1
            volts = min(max(volts, self.adc_min_voltage), self.adc_max_voltage)
        self.accepted += 1
        raw_force = self.calibration.force(volts)
        self._accumulate_tare(raw_force, saturated)
        return ForceReading(raw_force - self.zero_offset, volts, saturated)

    # --- tare: the next N accepted, unsaturated samples (leg unloaded) become the zero offset ---
    def start_tare(self, samples: int) -> None:
        if samples < 1:
            raise ValueError('tare needs at least one sample')
        self._tare_remaining = samples
        self._tare_sum = 0.0
        self._tare_count = 0
        self.tare_result = None

    @property
    def tare_in_progress(self) -> bool:
        return self._tare_remaining > 0

    def _accumulate_tare(self, raw_force: float, saturated: bool) -> None:
        if self._tare_remaining <= 0 or saturated:
            return
        self._tare_sum += raw_force
        self._tare_count += 1
        self._tare_remaining -= 1
        if self._tare_remaining == 0:
            self.zero_offset = self._tare_sum / self._tare_count
            self.tare_result = TareResult(self.zero_offset, self._tare_count)

    def cancel_tare(self) -> None:
        self._tare_remaining = 0


class CalibratedRange:
    """Counts forces outside the loads the calibration was fitted on (Eq. 14 is extrapolated there:
    the paper's cell was calibrated to 34 N and a 100 mm drop loads it to ~1.8 kN)."""

    def __init__(self, range_min: float, range_max: float):
        if not range_min < range_max:
            raise ValueError('calibration range_min must be below range_max')
        self.range_min, self.range_max = range_min, range_max
        self.beyond = 0
        self.largest: float | None = None      # N, the largest |force| seen

    def check(self, force: float) -> bool:
        """True if ``force`` lies beyond the calibrated loads (counted)."""
        magnitude = abs(force)
        if self.largest is None or magnitude > self.largest:
            self.largest = magnitude
        if force > self.range_max:
            self.beyond += 1
            return True
        return False

    def warning(self) -> str:
        """'' while within range; else what a report or diagnostics says."""
        if not self.beyond:
            return ''
        return (f'used beyond its calibrated range: up to {self.largest:.0f} N, calibrated '
                f'{self.range_min:.1f}..{self.range_max:.1f} N ({self.beyond} samples above)')
