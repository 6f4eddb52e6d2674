"""The foot load cell as the driver sees it: axial force -> amplifier voltage -> ADC reading.

The voltage is the INVERSE of the configured calibration (Eq. 14, F = gain V + offset), so the
driver's forward calibration gives the axial load back, plus Gaussian noise, then the ADC's
quantisation and saturation over [min_voltage, max_voltage] with ``bits`` of resolution.
"""
from __future__ import annotations

import numpy as np

from force_sensor_driver.calibration import LinearCalibration


class LoadCellModel:
    NOISE_BLOCK = 4096      # Gaussian samples drawn at a time (one draw per sample costs ~1 µs)

    def __init__(self, calibration: LinearCalibration, noise_stddev: float, min_voltage: float,
                 max_voltage: float, bits: int):
        self.calibration = calibration
        self.noise_stddev = noise_stddev
        self.min_voltage = min_voltage
        self.max_voltage = max_voltage
        self.lsb = (max_voltage - min_voltage) / (2 ** bits - 1)
        self._noise: list[float] = []
        self._rng: np.random.Generator | None = None

    def read(self, axial_force: float, rng: np.random.Generator) -> tuple[float, bool]:
        """(ADC voltage, saturated) for the true axial load [N]."""
        volts = self.calibration.voltage(axial_force)
        if self.noise_stddev > 0.0:
            if rng is not self._rng or not self._noise:
                if rng is not self._rng:
                    self._rng = rng          # re-seeded (drop/reset): a fresh, repeatable stream
                self._noise = (self.noise_stddev * rng.standard_normal(self.NOISE_BLOCK)).tolist()
                self._noise.reverse()
            volts += self._noise.pop()
        saturated = volts <= self.min_voltage or volts >= self.max_voltage
        volts = min(max(volts, self.min_voltage), self.max_voltage)
        counts = round((volts - self.min_voltage) / self.lsb)
        return self.min_voltage + counts * self.lsb, saturated
