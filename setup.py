"""ament_python packaging for adp_tracker (layout as in ros2/demos and ros2/examples)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'adp_tracker'

setup(
    name=PACKAGE,
    version='0.1.0',
    # every package folder below adp_tracker/ (bag, path, controllers, ...) and sim_node
    packages=find_packages(include=[PACKAGE, PACKAGE + '.*', 'sim_node']),
    package_data={PACKAGE: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', sorted(glob('config/*.yaml') + glob('config/*.csv'))),
        ('share/' + PACKAGE + '/launch', sorted(glob('launch/*.launch.py'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='adp_tracker developers',
    maintainer_email='dev@adp-tracker.invalid',
    description='Online-learning critic (ADP, H-infinity) path tracking for Ackermann robots.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim = sim_node.sim:main',
            'reference = adp_tracker.reference_node:main',
            'controller = adp_tracker.controller_node:main',
            'recorder = adp_tracker.recorder_node:main',
            'analyze = adp_tracker.analysis:main',
            'demo = adp_tracker.demo:main',
            'batch = adp_tracker.batch_cli:main',
            'replay = adp_tracker.replay:main',
        ],
    },
)
