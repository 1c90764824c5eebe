from glob import glob

from setuptools import find_packages, setup

package_name = 'snake_servo_driver'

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
    description='Servo driver of the snake robot: JointState targets to servo commands on a serial port, for two boards, the Cytron SC16A (its serial protocol) and ROBOTIS Dynamixel X servos (Protocol 2.0 through dynamixel_sdk, e.g. on a U2D2), with a simulator of each on a pseudo-terminal.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'servo_driver = snake_servo_driver.node:main',
            'board_sim = snake_servo_driver.sim.sc16a_sim:main',
            'dxl_sim = snake_servo_driver.sim.dynamixel_sim:main',
        ],
    },
)
