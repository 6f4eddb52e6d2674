from setuptools import find_packages, setup

package_name = 'can_motor_driver'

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
    description='CAN motor driver (MIT mini-cheetah, ODrive CANSimple) and motor emulator',
    license='Apache-2.0',
    license_files=['LICENSE'],
    tests_require=['pytest'],
    entry_points={'console_scripts': [
        'can_motor_driver = can_motor_driver.driver_node:main',
        'can_motor_emulator = can_motor_driver.emulator:main',
    ]},
)
