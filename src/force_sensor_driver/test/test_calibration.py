import os
import shutil
import subprocess

import numpy as np
import pytest
import yaml

from force_sensor_driver.calibrate_cli import format_report, main as calibrate_main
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
    ('# comment\nmass_kg,voltage_v\n1,0.1\n2\n', r'bad.csv:4: 1 cells .*the header has 2'),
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
    path.write_text('weight,voltage_v\n')
    assert calibrate_main([str(path)]) == 2
    assert 'missing column(s) mass_kg' in capsys.readouterr().err


# -- files as people make them (spreadsheets, other locales) and outputs that cannot be written --------
TABLE3_ROWS = [line for line in open(TABLE3, encoding='utf-8').read().splitlines()
               if line and not line.startswith('#')][1:]


def test_a_decimal_comma_row_is_refused_saying_why(tmp_path, capsys):
    """``10,1,5`` is 10.1 kg and 5 V written with decimal commas: three cells, not a 10 kg / 1 V row."""
    path = tmp_path / 'comma.csv'
    path.write_text('mass_kg,voltage_v\n10,1,5\n20,2,5\n30,3,5\n')
    with pytest.raises(CalibrationDataError, match=r'comma.csv:2: 3 cells.*header has 2.*decimal comma'):
        read_measurements(str(path))
    output = tmp_path / 'cal.yaml'
    assert calibrate_main([str(path), '--output', str(output)]) == 2
    assert 'decimal comma' in capsys.readouterr().err and not output.exists()


def test_a_row_with_fewer_cells_than_the_header_is_refused(tmp_path):
    path = tmp_path / 'short.csv'
    path.write_text('mass_kg,voltage_v,note\n1,0.1,a\n2,0.2\n')
    with pytest.raises(CalibrationDataError, match=r'short.csv:3: 2 cells.*header has 3'):
        read_measurements(str(path))


@pytest.mark.parametrize('header', ['mass_kg,voltage_v', 'Mass [kg],Voltage [V]', 'MASS_KG,voltage_V',
                                    'mass (kg), voltage (V)', 'Mass,Voltage', 'voltage_V,mass_kg,note'])
def test_header_case_and_unit_suffixes(tmp_path, header):
    path = tmp_path / 'units.csv'
    rows = TABLE3_ROWS if 'note' not in header else [','.join([*r.split(',')[::-1], 'x']) for r in TABLE3_ROWS]
    path.write_text('\n'.join([header, *rows]) + '\n')
    masses, voltages = read_measurements(str(path))
    assert fit_calibration(masses, voltages).calibration.gain == pytest.approx(67.3999, abs=5e-5)


@pytest.mark.parametrize('header, message', [
    ('Mass (g),voltage_v', r"column 'Mass \(g\)' is in g; give mass in kg"),
    ('mass_kg,voltage_mV', r"column 'voltage_mV' is in mv; give voltage in v"),
    ('mass_kg,mass_kg,voltage_v', 'two mass columns'),
])
def test_header_with_another_unit_is_refused_not_scaled(tmp_path, header, message):
    path = tmp_path / 'units.csv'
    path.write_text(f'{header}\n1,0.1\n2,0.2\n')
    with pytest.raises(CalibrationDataError, match=message):
        read_measurements(str(path))


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    """Excel's "CSV UTF-8" starts with a BOM."""
    path = tmp_path / 'excel.csv'
    path.write_bytes(b'\xef\xbb\xbf' + '\r\n'.join(['mass_kg,voltage_v', *TABLE3_ROWS]).encode() + b'\r\n')
    masses, _ = read_measurements(str(path))
    assert masses.size == len(TABLE3_ROWS)


def test_a_file_that_is_not_utf8_names_the_line(tmp_path, capsys):
    path = tmp_path / 'latin1.csv'
    path.write_bytes('mass_kg,voltage_v\n1,0.1\n2,0.2 # Gewicht geprüft\n'.encode('latin-1'))
    assert calibrate_main([str(path)]) == 2
    err = capsys.readouterr().err
    assert 'latin1.csv:3: not UTF-8' in err and 'Traceback' not in err, err


def test_an_output_that_is_a_directory_is_refused(tmp_path, capsys):
    assert calibrate_main([TABLE3, '--output', str(tmp_path)]) == 2
    assert 'is a directory' in capsys.readouterr().err


def run_on_small_disk(tmp_path, script: str) -> subprocess.CompletedProcess:
    """``script`` in a mount namespace of its own with ``$disk`` a 64 kB tmpfs (root only)."""
    if os.geteuid() != 0 or not shutil.which('unshare'):
        pytest.skip('needs root for a tmpfs in a mount namespace')
    disk = tmp_path / 'disk'
    disk.mkdir()
    return subprocess.run(['unshare', '-m', 'bash', '-c', f'mount -t tmpfs -o size=64k tmpfs {disk} && '
                           f'disk={disk}; {script}'], capture_output=True, text=True, timeout=120)


def test_a_read_only_output_is_named_without_a_traceback(tmp_path):
    result = run_on_small_disk(tmp_path, 'mount -o remount,ro $disk && '
                                         f'force_sensor_calibrate {TABLE3} --output $disk/cal.yaml')
    assert result.returncode == 2, result.stdout + result.stderr
    assert 'cannot write: Read-only file system' in result.stderr and 'Traceback' not in result.stderr, \
        result.stderr


def test_a_full_disk_keeps_the_old_file_and_leaves_no_partial_one(tmp_path):
    """The YAML is written to a temporary file and renamed: a full disk leaves the previous
    calibration as it was (never a 0-byte or cut file) and no temporary file behind."""
    big = tmp_path / 'big.csv'
    big.write_text('mass_kg,voltage_v\n' + ''.join(f'{1 + i % 7 * 0.5},{0.01 * (i % 7) + 1e-7 * i}\n'
                                                   for i in range(20)))
    result = run_on_small_disk(tmp_path, (
        f'force_sensor_calibrate {TABLE3} --output $disk/cal.yaml >/dev/null && cp $disk/cal.yaml $disk/../before '
        '&& (head -c 1M /dev/zero > $disk/filler || true) && '
        # the comment line names the source: a longer one than the free bytes left
        f'force_sensor_calibrate {big} --output $disk/cal.yaml; code=$?; '
        'cmp $disk/cal.yaml $disk/../before && echo SAME; ls -a $disk; exit $code'))
    output = result.stdout + result.stderr
    assert result.returncode == 2, output
    assert 'cannot write: No space left on device' in result.stderr and 'Traceback' not in output, output
    assert 'SAME' in result.stdout, output
    assert sorted(result.stdout.split('SAME', 1)[1].split()) == ['.', '..', 'cal.yaml', 'filler'], output


def test_a_million_rows_are_summarised_not_printed(tmp_path):
    rng = np.random.default_rng(1)
    masses = np.repeat(np.arange(1, 8) * 0.5, 1_000_000 // 7 + 1)[:1_000_000]
    voltages = (masses * 9.806 - 4.0161) / 67.3999 + rng.normal(0.0, 0.01, masses.size)
    report = format_report(fit_calibration(masses, voltages), 'big.csv')
    assert len(report) < 2000, len(report)
    assert '1000000 measurements at 7 masses (one row per mass)' in report and ' 142858 ' in report
    distinct = format_report(fit_calibration(masses + rng.uniform(0, 1e-3, masses.size), voltages), 'big.csv')
    assert len(distinct) < 2000 and 'the 10 largest residuals' in distinct, distinct


def test_the_cli_summarises_a_large_file(tmp_path, capsys):
    path = tmp_path / 'many.csv'
    path.write_text('mass_kg,voltage_v\n' + ''.join(f'{m},{(m * 9.806 - 4.0161) / 67.3999 + 1e-4 * (i % 3)}\n'
                                                   for i in range(5000) for m in [0.5 * (1 + i % 7)]))
    assert calibrate_main([str(path)]) == 0
    printed = capsys.readouterr().out
    assert '5000 measurements at 7 masses' in printed and printed.count('\n') < 20, printed
