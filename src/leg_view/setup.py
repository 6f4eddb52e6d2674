from setuptools import find_packages, setup

package_name = 'leg_view'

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
    description='Live view of the leg: Foxglove WebSocket server, robot model and TF, topic tools',
    license='Apache-2.0',
    license_files=['LICENSE'],
    tests_require=['pytest'],
    entry_points={'console_scripts': [
        'leg_foxglove = leg_view.foxglove_node:main',
        'leg_state_publisher = leg_view.state_publisher_node:main',
        'leg_echo = leg_view.topic_tools:echo_main',
        'leg_hz = leg_view.topic_tools:hz_main',
        'leg_view_bag = leg_view.bag_view:console_main',
    ]},
)
