from glob import glob

from setuptools import find_packages, setup

package_name = 'snake_msgs_py'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Snake robot developers',
    maintainer_email='dev@snake-robotics.example',
    description='Shared ROS 2 contract of the snake robot stack (topics, joint names, QoS, units, message builders) and its message I/O: rosbag2-compatible MCAP recorder and bag review tool.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'recorder = snake_msgs_py.recorder.node:main',
            'snake_bag = snake_msgs_py.review.cli:main',
            'snake_container = snake_msgs_py.runtime.container:main',
        ],
    },
)
