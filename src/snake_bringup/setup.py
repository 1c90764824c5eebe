from glob import glob

from setuptools import find_packages, setup

package_name = 'snake_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*')),
        ('share/' + package_name + '/launch', glob('launch/*')),
        ('share/' + package_name + '/urdf', glob('urdf/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Snake robot developers',
    maintainer_email='dev@snake-robotics.example',
    description='Bring-up of the snake robot graph: starts, watches and stops the nodes (simulated or real board), records the run, and holds the configuration, launch files and robot model.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'snake_bringup = snake_bringup.bringup:main',
        ],
    },
)
