"""Load-cell calibration: least-squares line of force on voltage (the paper's Table 3 -> Eq. 14).

The paper hangs known masses under the cell, records the amplifier voltage, and fits
F = gain * V + offset with F = m * g (g = 9.806 m/s^2 in Harbin); Table 3 gives Eq. 14,
F = 67.3999 V + 4.0161. Several readings per mass are allowed: every row is one measurement.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np


class CalibrationDataError(ValueError):
    """Calibration measurements that cannot be fitted (the message names the CSV line)."""


@dataclass(frozen=True)
class LinearCalibration:
    """F = gain * V + offset (Eq. 14), and its inverse for the simulator."""
    gain: float     # N/V
    offset: float   # N

    def __post_init__(self):
        if not (math.isfinite(self.gain) and self.gain > 0.0):
            raise ValueError(f'calibration gain must be a positive finite number, got {self.gain}')
        if not math.isfinite(self.offset):
            raise ValueError(f'calibration offset must be finite, got {self.offset}')

    def force(self, volts):
        """Voltage [V] -> axial force [N]."""
        return self.gain * np.asarray(volts, dtype=float) + self.offset if np.ndim(volts) \
            else self.gain * float(volts) + self.offset

    def voltage(self, newtons):
        """Axial force [N] -> the voltage the amplifier would output [V]."""
        return (np.asarray(newtons, dtype=float) - self.offset) / self.gain if np.ndim(newtons) \
            else (float(newtons) - self.offset) / self.gain


@dataclass(frozen=True)
class CalibrationFit:
    calibration: LinearCalibration
    gravity: float
    masses: np.ndarray      # kg, one per measurement
    voltages: np.ndarray    # V
    forces: np.ndarray      # N = m g
    residuals: np.ndarray   # N, measured minus fitted force
    r_squared: float
    rms_residual: float
    max_residual: float


def fit_line(voltages: Sequence[float], forces: Sequence[float]) -> LinearCalibration:
    """Ordinary least squares of force on voltage."""
    v = np.asarray(voltages, dtype=float)
    f = np.asarray(forces, dtype=float)
    if v.shape != f.shape or v.ndim != 1:
        raise CalibrationDataError('voltages and forces must be 1-D sequences of equal length')
    if np.unique(v).size < 2:
        raise CalibrationDataError('need measurements at 2 or more distinct voltages to fit a line')
    design = np.column_stack([v, np.ones_like(v)])
    (gain, offset), *_ = np.linalg.lstsq(design, f, rcond=None)
    if not gain > 0:
        raise CalibrationDataError(
            f'fitted gain {gain:.6g} N/V is not positive: force must rise with voltage '
            '(check the wiring or the column order)')
    return LinearCalibration(float(gain), float(offset))


def fit_calibration(masses: Sequence[float], voltages: Sequence[float],
                    gravity: float = 9.806) -> CalibrationFit:
    """Fit F = m g against V and report the fit statistics."""
    if not (math.isfinite(gravity) and gravity > 0):
        raise CalibrationDataError(f'gravity must be positive, got {gravity}')
    m = np.asarray(masses, dtype=float)
    v = np.asarray(voltages, dtype=float)
    forces = m * gravity
    calibration = fit_line(v, forces)
    residuals = forces - calibration.force(v)
    total = float(np.sum((forces - forces.mean()) ** 2))
    r_squared = 1.0 - float(np.sum(residuals ** 2)) / total if total > 0 else 1.0
    return CalibrationFit(calibration, float(gravity), m, v, forces, residuals, r_squared,
                          float(np.sqrt(np.mean(residuals ** 2))), float(np.max(np.abs(residuals))))


MASS_COLUMN = 'mass_kg'
VOLTAGE_COLUMN = 'voltage_v'


def read_measurements(path: str) -> tuple[np.ndarray, np.ndarray]:
    """Read (mass, voltage) rows from a CSV with columns ``mass_kg`` and ``voltage_v``.

    Lines starting with ``#`` are comments. Errors name the file and line.
    """
    masses, voltages = [], []
    try:
        stream = open(path, newline='', encoding='utf-8')
    except OSError as error:
        raise CalibrationDataError(f'{path}: cannot open: {error.strerror}') from error
    with stream:
        rows = ((number, line) for number, line in enumerate(stream, start=1)
                if line.strip() and not line.lstrip().startswith('#'))
        header_number, header_line = next(rows, (None, None))
        if header_line is None:
            raise CalibrationDataError(f'{path}: empty file (expected a header {MASS_COLUMN},{VOLTAGE_COLUMN})')
        header = [name.strip() for name in next(csv.reader([header_line]))]
        missing = [c for c in (MASS_COLUMN, VOLTAGE_COLUMN) if c not in header]
        if missing:
            raise CalibrationDataError(
                f'{path}:{header_number}: missing column(s) {", ".join(missing)} in header {header}')
        mass_index, voltage_index = header.index(MASS_COLUMN), header.index(VOLTAGE_COLUMN)
        for number, line in rows:
            cells = [cell.strip() for cell in next(csv.reader([line]))]
            if len(cells) <= max(mass_index, voltage_index):
                raise CalibrationDataError(f'{path}:{number}: expected {len(header)} columns, got {len(cells)}')
            try:
                mass, volts = float(cells[mass_index]), float(cells[voltage_index])
            except ValueError:
                raise CalibrationDataError(
                    f'{path}:{number}: not a number in {cells!r}') from None
            if not (math.isfinite(mass) and math.isfinite(volts)):
                raise CalibrationDataError(f'{path}:{number}: non-finite value in {cells!r}')
            if mass < 0:
                raise CalibrationDataError(f'{path}:{number}: negative mass {mass}')
            masses.append(mass)
            voltages.append(volts)
    if len(set(voltages)) < 2:
        raise CalibrationDataError(
            f'{path}: {len(voltages)} measurement(s) at {len(set(voltages))} distinct voltage(s); '
            'a line needs 2 or more distinct voltages')
    return np.array(masses), np.array(voltages)


def params_document(fit: CalibrationFit) -> dict:
    """The fit as a ROS 2 params file (shared ``/**`` section, as config/force_sensor.yaml has it)."""
    return {'/**': {'ros__parameters': {'calibration': {
        'gain': round(fit.calibration.gain, 6),
        'offset': round(fit.calibration.offset, 6),
        'gravity': fit.gravity,
        'r_squared': round(fit.r_squared, 6),
        'rms_residual': round(fit.rms_residual, 6),
        'max_residual': round(fit.max_residual, 6),
        'range_min': round(float(np.min(fit.forces)), 6),
        'range_max': round(float(np.max(fit.forces)), 6),
    }}}}
