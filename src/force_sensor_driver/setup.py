from setuptools import find_packages, setup

package_name = 'force_sensor_driver'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'LICENSE', 'CHANGELOG.rst']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Leg buffer maintainers',
    maintainer_email='maintainers@leg-buffer.invalid',
    description='Foot load-cell calibration and voltage to force driver',
    license='Apache-2.0',
    license_files=['LICENSE'],
    tests_require=['pytest'],
    entry_points={'console_scripts': [
        'force_sensor_driver = force_sensor_driver.driver_node:main',
        'force_sensor_calibrate = force_sensor_driver.calibrate_cli:main',
    ]},
)
