"""The full-ROS path: every package builds with colcon into the `ros2 run` layout and `colcon test` passes.

On a full Jazzy install users run `colcon build` and `ros2 run <pkg> <node>`; here there is no ros2cli,
so the test checks what `ros2 run` relies on: the ament index marker, share/<pkg>/package.xml and an
executable at lib/<pkg>/<node>, which it then starts with the workspace environment.
"""
from __future__ import annotations

import glob
import importlib.metadata
import os
import subprocess
import xml.etree.ElementTree as ET

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = sorted(os.path.basename(os.path.dirname(p)) for p in glob.glob(os.path.join(ROOT, 'src', '*', 'package.xml')))


def console_scripts(package: str) -> list[str]:
    return sorted(ep.name for ep in importlib.metadata.distribution(package).entry_points
                  if ep.group == 'console_scripts')


def test_package_manifests_are_format_3_ament_python():
    for package in PACKAGES:
        root = ET.parse(os.path.join(ROOT, 'src', package, 'package.xml')).getroot()
        assert root.get('format') == '3', package
        assert root.findtext('name') == package
        assert root.find('export/build_type').text == 'ament_python', package
        depends = {d.text for d in root.findall('exec_depend')}
        if console_scripts(package):
            assert 'rclpy' in depends or package == 'leg_common', package
        with open(os.path.join(ROOT, 'src', package, 'setup.cfg'), encoding='utf-8') as stream:
            assert f'script_dir=$base/lib/{package}' in stream.read(), package


def test_colcon_build_gives_the_ros2_run_layout_and_colcon_test_passes(tmp_path):
    build, install, log = tmp_path / 'build', tmp_path / 'install', tmp_path / 'log'
    colcon = ['colcon', '--log-base', str(log)]
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE='1')
    result = subprocess.run(colcon + ['build', '--symlink-install', '--base-paths', os.path.join(ROOT, 'src'),
                                      '--build-base', str(build), '--install-base', str(install)],
                            cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    assert f'Summary: {len(PACKAGES)} packages finished' in result.stdout

    site = os.path.join('lib', 'python3.11', 'site-packages')
    run_env = dict(env)
    run_env['AMENT_PREFIX_PATH'] = os.pathsep.join(
        [str(install / p) for p in PACKAGES] + [os.environ.get('AMENT_PREFIX_PATH', '')])
    run_env['PYTHONPATH'] = os.pathsep.join(
        [str(install / p / site) for p in PACKAGES] + [os.environ.get('PYTHONPATH', '')])
    for package in PACKAGES:
        prefix = install / package
        assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package).exists()
        assert (prefix / 'share' / package / 'package.xml').exists()
        for executable in console_scripts(package):
            path = prefix / 'lib' / package / executable
            assert path.exists() and os.access(path, os.X_OK), f'ros2 run {package} {executable}: {path}'
    assert (install / 'leg_common' / 'share' / 'leg_common' / 'config' / 'leg.yaml').exists()

    # What `ros2 run force_sensor_driver force_sensor_driver` would start, with the workspace's
    # packages first on the path: a bad parameter is refused with exit code 2 before any topic exists.
    executable = install / 'force_sensor_driver' / 'lib' / 'force_sensor_driver' / 'force_sensor_driver'
    started = subprocess.run([str(executable), '--ros-args', '-p', 'source:=bogus'], env=run_env,
                             capture_output=True, text=True, timeout=60)
    assert started.returncode == 2, started.stdout + started.stderr
    assert "parameter 'source'" in started.stderr

    tested = subprocess.run(colcon + ['test', '--base-paths', os.path.join(ROOT, 'src'),
                                      '--build-base', str(build), '--install-base', str(install),
                                      '--event-handlers', 'console_direct-'],
                            cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert tested.returncode == 0, tested.stdout[-4000:] + tested.stderr[-4000:]
    results = subprocess.run(colcon + ['test-result', '--test-result-base', str(build), '--verbose'],
                             cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert results.returncode == 0, results.stdout + results.stderr
    assert ' 0 errors, 0 failures' in results.stdout, results.stdout
