from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'leg_common'
here = os.path.dirname(os.path.abspath(__file__))
# The project's params files live in the top-level config/ (one place for users to edit); this package
# installs them into share/leg_common/config so every node finds them through the ament index.
config_dir = os.path.relpath(os.path.join(here, '..', '..', 'config'), here)


def config_files(pattern):
    return sorted(glob(os.path.join(config_dir, pattern)))


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'LICENSE', 'CHANGELOG.rst']),
        ('share/' + package_name + '/config', config_files('*.yaml')),
        ('share/' + package_name + '/config/calibration', config_files('calibration/*')),
        ('share/' + package_name + '/config/scenarios', config_files('scenarios/*.yaml')),
        ('share/' + package_name + '/config/dds', config_files('dds/*.xml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Leg buffer maintainers',
    maintainer_email='maintainers@leg-buffer.invalid',
    description='Shared pieces of the leg buffer node set',
    license='Apache-2.0',
    license_files=['LICENSE'],
    tests_require=['pytest'],
    entry_points={'console_scripts': []},
)
