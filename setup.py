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
            'reference = adp_tracker.nodes.reference:main',
            'controller = adp_tracker.nodes.controller:main',
            'recorder = adp_tracker.nodes.recorder:main',
            'analyze = adp_tracker.analysis.report:main',
            'demo = adp_tracker.runs.demo:main',
            'batch = adp_tracker.runs.batch_cli:main',
            'replay = adp_tracker.runs.replay:main',
        ],
    },
)
