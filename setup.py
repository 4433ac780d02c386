"""ament_python style setup for the imp_ros package."""
import os

from setuptools import find_packages, setup

package_name = 'imp_ros'
here = os.path.dirname(os.path.abspath(__file__))


def config_data_files():
    """Everything under config/ (recursively) to share/imp_ros/config/..."""
    entries = []
    for dirpath, dirnames, filenames in os.walk(os.path.join(here, 'config')):
        dirnames.sort()
        files = sorted(
            os.path.relpath(os.path.join(dirpath, f), here)
            for f in filenames
            if not f.startswith('.') and not f.endswith(('.pyc', '~'))
        )
        if files:
            rel = os.path.relpath(dirpath, here)
            entries.append((os.path.join('share', package_name, rel), files))
    return entries


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        *config_data_files(),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='imp_ros maintainers',
    maintainer_email='imp@example.com',
    description='The imp_ros node graph: fake hardware, controller, planner and recorder.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'imp_fake_hardware = imp_ros.nodes.fake_hardware:main',
            'imp_controller = imp_ros.nodes.controller:main',
            'imp_planner = imp_ros.nodes.planner:main',
            'imp_recorder = imp_ros.nodes.recorder:main',
            'imp_driver_bridge = imp_ros.nodes.driver_bridge:main',
            'imp_understanding = imp_ros.nodes.understanding:main',
            'imp_replay = imp_ros.nodes.replay:main',
        ],
    },
)
