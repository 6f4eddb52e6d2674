"""The plain tools (no rclpy node): a bad argument is a usage error naming it, exit code 2, never a
traceback; leg_sim_render stops on SIGINT even when started with SIGINT ignored (a background job of a
script), and refuses a drop height the rig's spec does not allow (1e9 m rendered for 14 min).
"""
from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest

MALFORMED = 'leg_sim_bridge:\n  ros__parameters:\n    drop: [1,\n'


def run(*command, timeout=120):
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize('arguments, message', [
    (['--drop-height', '1e9'], "parameter 'drop.height' = 1000000000.0 is invalid: above the maximum (allowed: in [0, 2] m)"),
    (['--drop-height', '-0.1'], "'drop.height' = -0.1 is invalid: below the minimum"),
    (['--drop-height', 'nan'], "argument --drop-height: expected a number finite, got 'nan'"),
    (['--frames', '0'], 'argument --frames: expected 1..64 frames, got 0'),
    (['--duration', '-1'], "argument --duration: expected a number within [0.001, 10], got '-1'"),
    (['--duration', '1e9'], "argument --duration: expected a number within [0.001, 10], got '1e9'"),
    (['--knee-velocity', '1e9'], "--knee-velocity 1e+09 is beyond the knee's joints.velocity_limit 20 rad/s"),
    (['--params-file', 'PARAMS'], 'line 4, column 1: not valid YAML'),
    (['--params-file', 'MISSING'], 'cannot read params file'),
    (['-o', 'NOFOLDER'], 'its folder does not exist'),
], ids=['drop_height_1e9', 'drop_height_negative', 'drop_height_nan', 'frames_0', 'duration_negative',
        'duration_huge', 'knee_velocity_huge', 'params_file_malformed', 'params_file_missing', 'output_folder'])
def test_leg_sim_render_bad_arguments_are_usage_errors(tmp_path, arguments, message):
    (tmp_path / 'bad.yaml').write_text(MALFORMED)
    substitute = {'PARAMS': str(tmp_path / 'bad.yaml'), 'MISSING': str(tmp_path / 'missing.yaml'),
                  'NOFOLDER': str(tmp_path / 'no' / 'strip.png')}
    output = [] if '-o' in arguments else ['-o', str(tmp_path / 'strip.png')]
    result = run('leg_sim_render', *[substitute.get(a, a) for a in arguments], *output, timeout=120)
    assert result.returncode == 2, result.stdout + result.stderr
    assert message in result.stderr and 'Traceback' not in result.stderr, result.stderr
    assert not (tmp_path / 'strip.png').exists()


@pytest.mark.parametrize('delay', [0.1, 0.3, 0.6])
def test_leg_sim_render_stops_on_sigint_even_when_started_with_it_ignored(tmp_path, delay):
    """A background job of a non-interactive script inherits SIGINT ignored: the tool installs its own
    handler, stops between two steps, writes no half picture and exits 130 -- also when the signal lands
    in library code. A fresh matplotlib config folder makes matplotlib build its font cache (as on a new
    machine: CI) inside ``try/except Exception`` blocks; a handler that raised there was swallowed and the
    render exited 0 (seen in CI; 2 of 4 runs here at 0.3 s)."""
    strip = tmp_path / 'out' / 'strip.png'
    strip.parent.mkdir()
    environment = dict(os.environ, MPLCONFIGDIR=str(tmp_path / 'matplotlib'))
    process = subprocess.Popen(['leg_sim_render', '--duration', '10', '--frames', '64', '-o', str(strip)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=environment,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        assert 'rendering' in process.stdout.readline()       # the rig is up, the steps begin
        time.sleep(delay)
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 130, err
    assert 'stopped by SIGINT' in err and 'Traceback' not in err, err
    assert not list(strip.parent.iterdir())                   # nothing written, no temporary file


@pytest.mark.parametrize('arguments, message', [
    (['--params-file', 'PARAMS'], 'line 4, column 1: not valid YAML'),
    (['--params-file', 'MISSING'], 'cannot read params file'),
    (['-o', 'NOFOLDER'], 'cannot write -o'),
    (['--bogus'], 'unrecognized arguments: --bogus'),
], ids=['params_file_malformed', 'params_file_missing', 'output_folder', 'unknown_option'])
def test_leg_sim_urdf_bad_arguments_are_usage_errors(tmp_path, arguments, message):
    (tmp_path / 'bad.yaml').write_text(MALFORMED)
    substitute = {'PARAMS': str(tmp_path / 'bad.yaml'), 'MISSING': str(tmp_path / 'missing.yaml'),
                  'NOFOLDER': str(tmp_path / 'no' / 'rig.urdf')}
    result = run('leg_sim_urdf', *[substitute.get(a, a) for a in arguments])
    assert result.returncode == 2, result.stdout + result.stderr
    assert message in result.stderr and 'Traceback' not in result.stderr, result.stderr


@pytest.mark.parametrize('arguments, message', [
    (['--duration', '-5'], "argument --duration: expected a finite number >= 0, got '-5'"),
    (['--duration', 'nan'], "argument --duration: expected a finite number >= 0, got 'nan'"),
    (['--error-frames', '-1'], "argument --error-frames: expected a finite number >= 0, got '-1'"),
    (['--control', 'MISSING'], 'no such file or FIFO'),
    (['--ros-args', '-p', 'bus.channel'], "-p 'bus.channel': expected NAME:=VALUE"),
    (['--ros-args', '--params-file'], '--params-file at the end of the ROS arguments'),
    (['-p', '=3'], "-p '=3': expected NAME=VALUE"),
    (['-p', 'joints.names=[hip_joint,hip_joint]'], "'hip_joint' repeated"),
    (['--params-file', 'PARAMS'], 'line 4, column 1: not valid YAML'),
], ids=['duration_negative', 'duration_nan', 'error_frames_negative', 'control_missing', 'ros_p_no_value',
        'ros_params_file_no_file', 'p_no_name', 'joint_names_twice', 'params_file_malformed'])
def test_can_motor_emulator_bad_arguments_are_refused(tmp_path, arguments, message):
    (tmp_path / 'bad.yaml').write_text(MALFORMED.replace('leg_sim_bridge', 'can_motor_driver'))
    substitute = {'PARAMS': str(tmp_path / 'bad.yaml'), 'MISSING': str(tmp_path / 'missing')}
    # a bus that cannot open here (no CAN in this kernel): an argument that got through would say so, rc 1
    result = run('can_motor_emulator', *[substitute.get(a, a) for a in arguments], timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert message in result.stderr and 'Traceback' not in result.stderr, result.stderr
