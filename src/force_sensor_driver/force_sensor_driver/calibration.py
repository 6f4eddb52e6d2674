"""Load-cell calibration: least-squares line of force on voltage (the paper's Table 3 -> Eq. 14).

The paper hangs known masses under the cell, records the amplifier voltage, and fits
F = gain * V + offset with F = m * g (g = 9.806 m/s^2 in Harbin); Table 3 gives Eq. 14,
F = 67.3999 V + 4.0161. Several readings per mass are allowed: every row is one measurement.
"""
from __future__ import annotations

import csv
import math
import re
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
        if type(volts) is float:        # one sample (the drivers' 1 kHz path): no numpy dispatch
            return self.gain * volts + self.offset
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
# A column is found by its quantity, whatever the case and however the unit is attached:
# mass_kg, Mass [kg], mass (kg), mass/kg, MASS; voltage_v, Voltage [V], voltage (V). No unit means
# the one the fit is in; another unit is refused rather than silently scaled.
COLUMNS = {'mass': ('mass', 'kg'), 'voltage': ('voltage', 'v')}
_HEADER = re.compile(r'^\s*(?P<name>[a-z][a-z ]*?)\s*(?:[_/ ]\s*(?P<unit>[a-z]+)|\[\s*(?P<bracket>[^\]]*?)\s*\]'
                     r'|\(\s*(?P<paren>[^)]*?)\s*\))?\s*$')


def _column(cell: str) -> tuple[str | None, str | None]:
    """(quantity, unit) of a header cell: ``'Mass [kg]'`` -> ``('mass', 'kg')``, else (None, None)."""
    match = _HEADER.match(cell.lower())
    if match is None:
        return None, None
    name = match['name'].strip()
    unit = match['unit'] or match['bracket'] or match['paren']
    return (name, unit) if name in COLUMNS else (None, None)


def _decode(path: str) -> str:
    try:
        with open(path, 'rb') as stream:
            data = stream.read()
    except OSError as error:
        raise CalibrationDataError(f'{path}: cannot open: {error.strerror}') from error
    try:
        return data.decode('utf-8-sig')         # a byte-order mark (Excel's "CSV UTF-8") is not data
    except UnicodeDecodeError as error:
        line = data[:error.start].count(b'\n') + 1
        raise CalibrationDataError(
            f'{path}:{line}: not UTF-8 text (byte 0x{data[error.start]:02x}); save the file as UTF-8 CSV') \
            from None


def read_measurements(path: str) -> tuple[np.ndarray, np.ndarray]:
    """Read (mass [kg], voltage [V]) rows from a CSV with a mass and a voltage column.

    Lines starting with ``#`` are comments; a UTF-8 byte-order mark is skipped. The header names the
    columns (``mass_kg``, ``voltage_v``, any case, the unit attached as ``_kg``, `` [kg]`` or
    `` (kg)``). Every row has exactly the header's number of cells: a decimal comma (``10,1``) would
    otherwise split one number into two. Errors name the file and line.
    """
    text = _decode(path)
    masses, voltages = [], []
    lines = ((number, line) for number, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith('#'))
    header_number, header_line = next(lines, (None, None))
    if header_line is None:
        raise CalibrationDataError(f'{path}: empty file (expected a header {MASS_COLUMN},{VOLTAGE_COLUMN})')
    header = [name.strip() for name in next(csv.reader([header_line]))]
    found: dict[str, int] = {}
    for index, cell in enumerate(header):
        quantity, unit = _column(cell)
        if quantity is None:
            continue
        expected = COLUMNS[quantity][1]
        if unit is not None and unit.lower() != expected:
            raise CalibrationDataError(
                f'{path}:{header_number}: column {cell!r} is in {unit}; give {quantity} in {expected} '
                f'(header {MASS_COLUMN},{VOLTAGE_COLUMN})')
        if quantity in found:
            raise CalibrationDataError(f'{path}:{header_number}: two {quantity} columns in header {header}')
        found[quantity] = index
    missing = [column for quantity, column in (('mass', MASS_COLUMN), ('voltage', VOLTAGE_COLUMN))
               if quantity not in found]
    if missing:
        raise CalibrationDataError(
            f'{path}:{header_number}: missing column(s) {", ".join(missing)} in header {header}')
    mass_index, voltage_index = found['mass'], found['voltage']
    current = [header_number]          # the line the csv reader is on (one reader: 1e6 rows in seconds)

    def numbered():
        for current[0], line in lines:
            yield line
    rows = csv.reader(numbered(), strict=True)
    while True:
        try:
            row = next(rows, None)
        except csv.Error as error:
            raise CalibrationDataError(f'{path}:{current[0]}: not a CSV row ({error})') from None
        if row is None:
            break
        number = current[0]
        cells = [cell.strip() for cell in row]
        if len(cells) != len(header):
            decimal_comma = len(cells) > len(header)
            raise CalibrationDataError(
                f'{path}:{number}: {len(cells)} cells {cells!r}, the header has {len(header)}'
                + (' (a decimal comma? write 10.1, not 10,1)' if decimal_comma else ''))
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
