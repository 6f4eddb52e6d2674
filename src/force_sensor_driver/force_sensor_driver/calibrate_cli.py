"""``force_sensor_calibrate CSV``: fit the load-cell line (Eq. 14) and write the params file the driver loads."""
from __future__ import annotations

import argparse
import os
import sys
import tempfile

import numpy as np

import yaml

from .calibration import CalibrationDataError, CalibrationFit, fit_calibration, params_document, read_measurements


TABLE_ROWS = 40          # larger data sets are summarised (a million rows would print a 62 MB table)
LARGEST_RESIDUALS = 10


def _row(m, v, f, fit_f, r) -> str:
    return f'  {m:10.4f} {v:12.7f} {f:10.4f} {fit_f:10.4f} {r:13.4f}'


def format_report(fit: CalibrationFit, source: str, table_rows: int = TABLE_ROWS) -> str:
    """The fit and its measurements: every row up to ``table_rows``; above that one row per mass when
    the masses repeat (count, mean voltage, residual spread), else the largest residuals only."""
    c = fit.calibration
    header = f'  {"mass [kg]":>10} {"voltage [V]":>12} {"m g [N]":>10} {"fit [N]":>10} {"residual [N]":>13}'
    lines = [
        f'Calibration of {source}: {fit.masses.size} measurements, g = {fit.gravity} m/s^2',
        f'  F = {c.gain:.4f} V + {c.offset:.4f}   [N, V]   (the paper\'s Eq. 14: F = 67.3999 V + 4.0161)',
        f'  R^2 = {fit.r_squared:.6f}   RMS residual = {fit.rms_residual:.4f} N   max |residual| = {fit.max_residual:.4f} N',
        '',
    ]
    fitted = c.force(fit.voltages)
    if fit.masses.size <= table_rows:
        lines.append(header)
        for row in zip(fit.masses, fit.voltages, fit.forces, fitted, fit.residuals):
            lines.append(_row(*row))
        return '\n'.join(lines)
    masses, group = np.unique(fit.masses, return_inverse=True)
    if masses.size <= table_rows:
        lines.append(f'  {fit.masses.size} measurements at {masses.size} masses (one row per mass):')
        lines.append(f'  {"mass [kg]":>10} {"count":>8} {"mean V":>12} {"std V":>11} '
                     f'{"mean residual [N]":>18} {"max |residual| [N]":>19}')
        for k, mass in enumerate(masses):
            selected = group == k
            v, r = fit.voltages[selected], fit.residuals[selected]
            lines.append(f'  {mass:10.4f} {v.size:8d} {v.mean():12.7f} {v.std():11.7f} {r.mean():18.4f} '
                         f'{np.abs(r).max():19.4f}')
        return '\n'.join(lines)
    worst = np.argsort(-np.abs(fit.residuals), kind='stable')[:LARGEST_RESIDUALS]
    lines.append(f'  {fit.masses.size} measurements at {masses.size} masses: the {worst.size} largest '
                 'residuals (not every row)')
    lines.append(header)
    for i in worst:
        lines.append(_row(fit.masses[i], fit.voltages[i], fit.forces[i], fitted[i], fit.residuals[i]))
    return '\n'.join(lines)


class OutputError(Exception):
    """A file the tool cannot write (the message names it and the reason)."""


def write_atomically(path: str, text: str) -> None:
    """All or nothing: a temporary file next to ``path``, synced, then renamed over it; a full disk or
    a killed process leaves the old file (or none), never a truncated one."""
    if os.path.isdir(path):
        raise OutputError(f'--output {path}: is a directory (give a file name, e.g. {path}/calibration.yaml)')
    folder = os.path.dirname(os.path.abspath(path))
    tmp = None
    try:
        os.makedirs(folder, exist_ok=True)
        descriptor, tmp = tempfile.mkstemp(prefix=f'.{os.path.basename(path)}.', suffix='.tmp', dir=folder)
        with os.fdopen(descriptor, 'w', encoding='utf-8') as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, path)
        tmp = None
    except OSError as error:
        raise OutputError(f'--output {path}: cannot write: {error.strerror or error}'
                          + (f' ({error.filename})' if error.filename and error.filename != path else '')) \
            from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def write_plot(fit: CalibrationFit, path: str) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    figure, (top, bottom) = plt.subplots(2, 1, figsize=(6, 6), sharex=True,
                                         gridspec_kw={'height_ratios': [3, 1]})
    line_v = np.linspace(fit.voltages.min(), fit.voltages.max(), 50)
    top.plot(fit.voltages, fit.forces, 'o', label='measurements (m g)')
    top.plot(line_v, fit.calibration.force(line_v), '-',
             label=f'F = {fit.calibration.gain:.4f} V + {fit.calibration.offset:.4f}')
    top.set_ylabel('force [N]')
    top.legend()
    top.set_title(f'Load-cell calibration, R² = {fit.r_squared:.4f}')
    bottom.axhline(0.0, color='grey', lw=0.8)
    bottom.plot(fit.voltages, fit.residuals, 's')
    bottom.set_xlabel('voltage [V]')
    bottom.set_ylabel('residual [N]')
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


EXIT_BAD_INPUT = 2


def fail(message: str) -> int:
    print(f'force_sensor_calibrate: {message}', file=sys.stderr, flush=True)
    return EXIT_BAD_INPUT


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='force_sensor_calibrate',
        description='Least-squares fit of force (mass x g) on load-cell voltage; writes a params file. '
                    'Exit code 2 on a file it cannot read or write (the message names it and the line).')
    parser.add_argument('csv', help='measurements: columns mass_kg, voltage_v (any case, or "Mass [kg]", '
                                    '"Voltage [V]"; one row per reading)')
    parser.add_argument('--gravity', type=float, default=9.806, help='g at the bench [m/s^2] (default 9.806)')
    parser.add_argument('--output', help='params file to write (e.g. config/force_sensor_calibration.yaml)')
    parser.add_argument('--plot', help='PNG of points, fit and residuals')
    args = parser.parse_args(argv)
    try:
        masses, voltages = read_measurements(args.csv)
        fit = fit_calibration(masses, voltages, args.gravity)
    except CalibrationDataError as error:
        return fail(str(error))
    print(format_report(fit, args.csv))
    try:
        if args.output:
            write_atomically(args.output, (
                f'# Written by force_sensor_calibrate from {os.path.basename(args.csv)}; '
                'load with --ros-args --params-file\n'
                + yaml.safe_dump(params_document(fit), sort_keys=False)))
            print(f'\nwrote {args.output}')
        if args.plot:
            try:
                write_plot(fit, args.plot)
            except OSError as error:
                raise OutputError(f'--plot {args.plot}: cannot write: {error.strerror or error}') from None
            print(f'wrote {args.plot}')
    except OutputError as error:
        return fail(str(error))
    return 0


if __name__ == '__main__':
    sys.exit(main())
