from glob import glob

from setuptools import find_packages, setup

package_name = 'leg_drop_trials'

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
    ]},
)
