from setuptools import find_packages, setup

package_name = 'leg_buffer_control'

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
    description='Landing buffer control: kinematics, velocity planning, contact detection, buffer_controller node',
    license='Apache-2.0',
    license_files=['LICENSE'],
    tests_require=['pytest'],
    entry_points={'console_scripts': [
        'buffer_controller = leg_buffer_control.buffer_controller_node:main',
    ]},
)
