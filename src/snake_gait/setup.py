from glob import glob

from setuptools import find_packages, setup

package_name = 'snake_gait'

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
    description='Gait planner of the snake robot: the narrow-space gait of Khan et al. (Table 1) with synchronised joint speeds (Tables 4-5), published as JointState targets.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'gait_planner = snake_gait.node:main',
            'drive_demo = snake_gait.drive_demo:main',
        ],
    },
)
