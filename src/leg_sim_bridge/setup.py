from setuptools import find_packages, setup

package_name = 'leg_sim_bridge'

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
    description='PyBullet drop rig of the single-leg bench and its ROS 2 bridge node',
    license='Apache-2.0',
    license_files=['LICENSE'],
    tests_require=['pytest'],
    entry_points={'console_scripts': [
        'leg_sim_bridge = leg_sim_bridge.bridge_node:main',
        'leg_sim_render = leg_sim_bridge.render:main',
        'leg_sim_urdf = leg_sim_bridge.urdf:main',
    ]},
)
