from glob import glob

from setuptools import find_packages, setup

package_name = 'snake_kinematics'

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
    description='Kinematics of the snake robot: the four-bar equations of Khan et al. (eqs. 1-12), the body shape and its motion in the world.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'kinematics = snake_kinematics.node:main',
            'snake_urdf = snake_kinematics.robot_model:main',
        ],
    },
)
