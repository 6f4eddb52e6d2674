"""REP-2004-level package hygiene, checked statically on every package in src/.

* one LICENSE (Apache-2.0) named by every package.xml and setup.py, installed with the package;
* a CHANGELOG.rst per package (the catkin_generate_changelog convention), installed too;
* every module a package imports (its code, its launch files, the executables its launch files start)
  is an exec_depend, every module its tests import an exec_ or test_depend, under a rosdep key that
  exists in rosdistro (checked there for the keys below) or a workspace package;
* package.xml and setup.py agree on name, version, license and maintainer.
"""
from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.parent for p in (ROOT / 'src').glob('*/package.xml'))

# Python module -> rosdep key (each key checked in rosdistro's rosdep/python.yaml; None = a pip pin with
# no rosdep key, documented in the package.xml and docs/packaging.md).
THIRD_PARTY = {
    'numpy': 'python3-numpy', 'yaml': 'python3-yaml', 'matplotlib': 'python3-matplotlib',
    'can': 'python3-can', 'msgpack': 'python3-msgpack', 'pybullet': 'python3-pybullet-pip',
    'pybullet_utils': 'python3-pybullet-pip', 'rosbags': 'python3-rosbags-pip',
    'mcap': 'mcap-ros2-support', 'mcap_ros2': 'mcap-ros2-support', 'pytest': 'python3-pytest',
    'websockets': 'python3-websockets', 'scipy': 'python3-scipy', 'tqdm': 'python3-tqdm',
    'psutil': 'python3-psutil', 'foxglove': None, 'distributed': None,
}
# ROS packages whose Python module has the package's name.
ROS = {'rclpy', 'launch', 'launch_ros', 'ament_index_python', 'builtin_interfaces', 'rcl_interfaces',
       'std_msgs', 'std_srvs', 'sensor_msgs', 'geometry_msgs', 'nav_msgs', 'rosgraph_msgs',
       'diagnostic_msgs', 'tf2_msgs'}
WORKSPACE = {p.name for p in PACKAGES}


def _imports(files) -> set[str]:
    modules = set()
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.Import):
                modules |= {alias.name.split('.')[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules.add(node.module.split('.')[0])
    return modules


def _launch_packages(package: Path) -> set[str]:
    """Packages whose executables the launch files start (Node(package=...), literal or listed)."""
    names = set()
    for path in (package / 'launch').glob('*.py'):
        names |= set(re.findall(r"'([a-z_]+)'", path.read_text())) & WORKSPACE
    return names


def _keys(module: str) -> set[str] | None:
    """rosdep keys that satisfy ``module``; None: not a dependency (stdlib, the package itself)."""
    if module in sys.stdlib_module_names or module in ('test', 'conftest'):
        return None
    if module in WORKSPACE or module in ROS:
        return {module}
    if module in THIRD_PARTY:
        key = THIRD_PARTY[module]
        return None if key is None else {key}
    return {f'<unknown module {module}: add it to THIRD_PARTY with its rosdep key>'}


def _manifest(package: Path) -> ElementTree.Element:
    return ElementTree.parse(package / 'package.xml').getroot()


def _depends(root, *tags) -> set[str]:
    return {e.text.strip() for tag in tags for e in root.iter(tag)}


@pytest.mark.parametrize('package', PACKAGES, ids=lambda p: p.name)
def test_license_changelog_and_metadata(package):
    root = _manifest(package)
    assert (ROOT / 'LICENSE').read_text().lstrip().startswith('Apache License')
    license_element = root.find('license')
    assert license_element.text == 'Apache-2.0' and license_element.get('file') == 'LICENSE'
    assert (package / 'LICENSE').resolve() == (ROOT / 'LICENSE').resolve(), 'one LICENSE, linked'
    changelog = (package / 'CHANGELOG.rst').read_text()
    assert changelog.splitlines()[1] == f'Changelog for package {package.name}'
    setup = (package / 'setup.py').read_text()
    assert "license='Apache-2.0'" in setup and "license_files=['LICENSE']" in setup
    assert "'package.xml', 'LICENSE', 'CHANGELOG.rst'" in setup, 'installed into share/<package>'
    assert f"package_name = '{package.name}'" in setup and root.find('name').text == package.name
    assert f"version='{root.find('version').text}'" in setup
    maintainer = root.find('maintainer')
    assert f"maintainer_email='{maintainer.get('email')}'" in setup
    assert f"maintainer='{maintainer.text}'" in setup


@pytest.mark.parametrize('package', PACKAGES, ids=lambda p: p.name)
def test_every_import_is_a_dependency(package):
    root = _manifest(package)
    run = _depends(root, 'exec_depend', 'depend')
    test = run | _depends(root, 'test_depend')
    code = [p for p in (package / package.name).rglob('*.py')] + list((package / 'launch').glob('*.py'))
    needed = set()
    for module in _imports(code) - {package.name}:
        keys = _keys(module)
        if keys is not None:
            needed |= keys
    needed |= _launch_packages(package) - {package.name}
    assert needed - run == set(), f'{package.name}: missing exec_depend {sorted(needed - run)}'
    test_needed = set()
    helpers = {p.stem for p in (package / 'test').glob('*.py')}
    for module in _imports((package / 'test').glob('*.py')) - {package.name} - helpers:
        keys = _keys(module)
        if keys is not None:
            test_needed |= keys
    assert test_needed - test == set(), f'{package.name}: missing test_depend {sorted(test_needed - test)}'
    # Keys rosdep cannot resolve: 'pybullet' was one (the key is python3-pybullet-pip).
    known = set(WORKSPACE) | ROS | {k for k in THIRD_PARTY.values() if k}
    assert (test - known) == set(), f'{package.name}: unknown rosdep keys'
