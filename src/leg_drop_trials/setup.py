import os
import subprocess
from glob import glob

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py

package_name = 'leg_drop_trials'


class build_py_with_revision(build_py):
    """Stamps the package with the git revision it is built from (trial_metadata.installed_revision):
    a recorder started outside the source tree still records which code ran."""

    def run(self):
        super().run()
        try:
            result = subprocess.run(['git', 'describe', '--always', '--dirty', '--abbrev=12'],
                                    cwd=os.path.dirname(os.path.abspath(__file__)), capture_output=True,
                                    text=True, timeout=10)
            revision = result.stdout.strip() if result.returncode == 0 else ''
        except (OSError, subprocess.SubprocessError):
            revision = ''
        with open(os.path.join(self.build_lib, package_name, 'install_revision.txt'), 'w') as stream:
            stream.write((revision or 'unknown') + '\n')

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'LICENSE', 'CHANGELOG.rst']),
        ('share/' + package_name + '/launch', sorted(glob('launch/*.launch.py'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    cmdclass={'build_py': build_py_with_revision},
    maintainer='Leg buffer maintainers',
    maintainer_email='maintainers@leg-buffer.invalid',
    description='Drop trials: recorder, main job, analysis and report',
    license='Apache-2.0',
    license_files=['LICENSE'],
    tests_require=['pytest'],
    entry_points={'console_scripts': [
        'trial_recorder = leg_drop_trials.recorder_node:main',
        'trial_bag_recover = leg_drop_trials.recovery:main',
        'trial_report = leg_drop_trials.report_cli:main',
        'drop_trial = leg_drop_trials.drop_trial:main',
        'leg_drop = leg_drop_trials.leg_drop:main',
    ]},
)
