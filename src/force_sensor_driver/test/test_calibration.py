import os

import numpy as np
import pytest
import yaml

from force_sensor_driver.calibrate_cli import main as calibrate_main
from force_sensor_driver.calibration import (CalibrationDataError, LinearCalibration, fit_calibration,
                                             fit_line, read_measurements)

HERE = os.path.dirname(os.path.abspath(__file__))
TABLE3 = os.path.join(HERE, '..', '..', '..', 'config', 'calibration', 'table3.csv')


def test_table3_reproduces_eq14():
    masses, voltages = read_measurements(TABLE3)
    fit = fit_calibration(masses, voltages, gravity=9.806)
    assert round(fit.calibration.gain, 4) == 67.3999
    assert round(fit.calibration.offset, 4) == 4.0161
    assert masses.size == 7
    assert 0.95 < fit.r_squared < 0.97


def test_fit_recovers_known_line_from_noisy_repeats():
    rng = np.random.default_rng(3)
    true = LinearCalibration(120.0, -2.5)
    masses = np.repeat(np.linspace(0.5, 10.0, 8), 5)      # 5 readings per mass, as the paper did
    forces = masses * 9.81
    voltages = true.voltage(forces) + rng.normal(0.0, 0.002, masses.size)
    fit = fit_calibration(masses, voltages, gravity=9.81)
    assert fit.calibration.gain == pytest.approx(120.0, rel=0.01)
    assert fit.calibration.offset == pytest.approx(-2.5, abs=0.3)
    assert fit.rms_residual == pytest.approx(120.0 * 0.002, rel=0.3)
    assert fit.r_squared > 0.999


def test_apply_and_inverse_round_trip():
    calibration = LinearCalibration(67.3999, 4.0161)
    forces = np.array([-30.0, 0.0, 4.0161, 186.39, 2500.0])
    assert np.allclose(calibration.force(calibration.voltage(forces)), forces)
    assert calibration.force(0.0) == pytest.approx(4.0161)
    assert calibration.voltage(4.0161) == pytest.approx(0.0)


def test_fit_refuses_degenerate_data():
    with pytest.raises(CalibrationDataError, match='2 or more distinct voltages'):
        fit_line([0.1, 0.1, 0.1], [1.0, 2.0, 3.0])
    with pytest.raises(CalibrationDataError, match='not positive'):
        fit_line([0.1, 0.2], [2.0, 1.0])
    with pytest.raises(ValueError, match='positive'):
        LinearCalibration(0.0, 1.0)


@pytest.mark.parametrize('content, message', [
    ('mass_kg,volts\n1,0.1\n', r'bad.csv:1: missing column\(s\) voltage_v'),
    ('mass_kg,voltage_v\n1,0.1\n2,abc\n', r'bad.csv:3: not a number'),
    ('# comment\nmass_kg,voltage_v\n1,0.1\n2\n', r'bad.csv:4: expected 2 columns'),
    ('mass_kg,voltage_v\n1,0.1\n2,0.1\n', r'2 measurement\(s\) at 1 distinct voltage'),
    ('mass_kg,voltage_v\n1,0.1\n2,nan\n', r'bad.csv:3: non-finite'),
    ('', 'empty file'),
])
def test_bad_csv_names_the_line(tmp_path, content, message):
    path = tmp_path / 'bad.csv'
    path.write_text(content)
    with pytest.raises(CalibrationDataError, match=message):
        read_measurements(str(path))


def test_cli_writes_params_file_and_plot(tmp_path, capsys):
    output, plot = tmp_path / 'cal.yaml', tmp_path / 'fit.png'
    assert calibrate_main([TABLE3, '--gravity', '9.806', '--output', str(output), '--plot', str(plot)]) == 0
    printed = capsys.readouterr().out
    assert 'F = 67.3999 V + 4.0161' in printed and 'residual' in printed
    params = yaml.safe_load(output.read_text())['/**']['ros__parameters']['calibration']
    assert params['gain'] == pytest.approx(67.3999, abs=5e-5)
    assert plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_cli_reports_bad_csv(tmp_path, capsys):
    path = tmp_path / 'bad.csv'
    path.write_text('mass,voltage_v\n')
    assert calibrate_main([str(path)]) == 1
    assert 'missing column(s) mass_kg' in capsys.readouterr().err
