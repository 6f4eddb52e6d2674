"""``force_sensor_calibrate CSV``: fit the load-cell line (Eq. 14) and write the params file the driver loads."""
from __future__ import annotations

import argparse
import os
import sys

import yaml

from .calibration import CalibrationDataError, CalibrationFit, fit_calibration, params_document, read_measurements


def format_report(fit: CalibrationFit, source: str) -> str:
    c = fit.calibration
    lines = [
        f'Calibration of {source}: {fit.masses.size} measurements, g = {fit.gravity} m/s^2',
        f'  F = {c.gain:.4f} V + {c.offset:.4f}   [N, V]   (the paper\'s Eq. 14: F = 67.3999 V + 4.0161)',
        f'  R^2 = {fit.r_squared:.6f}   RMS residual = {fit.rms_residual:.4f} N   max |residual| = {fit.max_residual:.4f} N',
        '',
        f'  {"mass [kg]":>10} {"voltage [V]":>12} {"m g [N]":>10} {"fit [N]":>10} {"residual [N]":>13}',
    ]
    fitted = c.force(fit.voltages)
    for m, v, f, fit_f, r in zip(fit.masses, fit.voltages, fit.forces, fitted, fit.residuals):
        lines.append(f'  {m:10.4f} {v:12.7f} {f:10.4f} {fit_f:10.4f} {r:13.4f}')
    return '\n'.join(lines)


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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='force_sensor_calibrate',
        description='Least-squares fit of force (mass x g) on load-cell voltage; writes a params file.')
    parser.add_argument('csv', help='measurements: columns mass_kg, voltage_v (one row per reading)')
    parser.add_argument('--gravity', type=float, default=9.806, help='g at the bench [m/s^2] (default 9.806)')
    parser.add_argument('--output', help='params file to write (e.g. config/force_sensor_calibration.yaml)')
    parser.add_argument('--plot', help='PNG of points, fit and residuals')
    args = parser.parse_args(argv)
    try:
        masses, voltages = read_measurements(args.csv)
        fit = fit_calibration(masses, voltages, args.gravity)
    except CalibrationDataError as error:
        print(f'force_sensor_calibrate: {error}', file=sys.stderr)
        return 1
    print(format_report(fit, args.csv))
    if args.output:
        os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
        with open(args.output, 'w', encoding='utf-8') as stream:
            stream.write(f'# Written by force_sensor_calibrate from {os.path.basename(args.csv)}; '
                         'load with --ros-args --params-file\n')
            yaml.safe_dump(params_document(fit), stream, sort_keys=False)
        print(f'\nwrote {args.output}')
    if args.plot:
        write_plot(fit, args.plot)
        print(f'wrote {args.plot}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
