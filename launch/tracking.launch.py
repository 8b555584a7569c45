"""The whole loop: `ros2 launch adp_tracker tracking.launch.py [namespace:=robot1] ...`.

Starts the reference, the controller, the recorder (only with ``record:=true``; ``bag:=DIR``
is its bag directory, default: its params file's, where '' = a timestamped name) and the
simulator, each with its params file (``<node>_params:=FILE``; default: config/<node>.yaml
next to this launch file, i.e. the installed share/adp_tracker/config when launched from the
package). ``scenario:=FILE`` (a scenario, e.g. config/vineyard.yaml) sets the sim's,
controller's and reference's parameters as the demo does, on top of the params files;
``controller:=``, ``command_type:=`` then override (both '' = as configured). `ros2 launch
adp_tracker tracking.launch.py --show-args` lists every argument.

Fleets (docs/fleets.md): ``namespace:=robot1`` moves every node and topic under /robot1
(/clock, /tf and /diagnostics stay global); ``frame_prefix`` (``auto`` = ``robot1/``) prefixes
the frames (robot1/odom → robot1/base_link); the params files, written for one robot, still
apply. One /clock for all robots: one launch with ``clock:=publish clock_followers:=N`` (its
simulator owns /clock and holds at t = 0 until N followers are up), N launches with
``clock:=follow`` (their simulators step to that clock). ``lockstep:=true`` on all of them runs
the fleet in lockstep (controllers per odometry stamp; sim_node/clock_follow.py: no deadlock).

The simulator always runs with ``use_sim_time`` false; the other nodes get
``use_sim_time:=true`` (the default). Start order: processes start concurrently, so the
simulator holds at t = 0 (``start_min_subscribers``) until `odom` has as many subscribers as
the nodes that need it (controller, + recorder when recording) and the command topic a
publisher: no state is published before the loop and the bag listen. Not covered: the latched
reference path reaches the controller when those two discover each other, which on a loaded
machine can be a DDS announcement period (~3 s) after the simulator started; the controller
commands zero until then and the robot starts behind the time-stamped reference.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from adp_tracker.ros.launch_params import (
    argument_parameters,
    file_parameters,
    frame_prefix,
    scenario_parameters,
)

__all__ = ['generate_launch_description', 'launch_nodes', 'node_parameters']

PACKAGE = 'adp_tracker'
#: the nodes in launch order (the simulator last)
NODES = ('reference', 'controller', 'recorder', 'sim')
CONFIG_DIR = Path(__file__).resolve().parent.parent / 'config'
COMMAND_TYPES = ('twist_stamped', 'twist', 'ackermann')


def node_parameters(name: str, record: bool, use_sim_time: bool, bag: str) -> dict[str, object]:
    """The parameters the launch sets on node ``name`` on top of its params file."""
    if name == 'sim':
        return {'use_sim_time': False, 'start_min_subscribers': 2 if record else 1}
    if name == 'recorder' and bag:
        return {'use_sim_time': use_sim_time, 'bag_path': bag}
    return {'use_sim_time': use_sim_time}


def _is_true(context: LaunchContext, name: str) -> bool:
    # the argument's choices already refused anything but true/false
    return LaunchConfiguration(name).perform(context) == 'true'


def launch_nodes(context: LaunchContext) -> list[Node]:
    """The node actions for the launch arguments in ``context``."""
    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context)

    record = _is_true(context, 'record')
    use_sim_time = _is_true(context, 'use_sim_time')
    namespace = arg('namespace').strip('/')
    arguments = {name: arg(name) for name in ('controller', 'command_type', 'clock',
                                              'clock_followers', 'lockstep')}
    arguments['frame_prefix'] = frame_prefix(namespace, arg('frame_prefix'))
    scenario = scenario_parameters(arg('scenario')) if arg('scenario') else {}
    nodes = []
    for name in NODES:
        if name == 'recorder' and not record:
            continue
        params_file = arg(f'{name}_params')
        # rcl gives a section `sim:` to /sim only: namespaced, the file is read here
        base: list[Any] = [file_parameters(params_file, name, namespace) if namespace
                           else params_file]
        extra = {**scenario.get(name, {}), **argument_parameters(name, arguments),
                 **node_parameters(name, record, use_sim_time, arg('bag'))}
        nodes.append(Node(package=PACKAGE, executable=name, name=name, output='screen',
                          namespace=namespace or None, parameters=[*base, extra]))
    return nodes


def generate_launch_description() -> LaunchDescription:
    """Launch arguments, then the nodes (built once the arguments are known)."""
    arguments = [
        DeclareLaunchArgument('namespace', default_value='',
                              description="every node and topic under this namespace (a "
                                          "fleet's robot1; '' = none)"),
        DeclareLaunchArgument('frame_prefix', default_value='auto',
                              description="prefix of every frame (robot1/odom ...); auto = "
                                          "'<namespace>/' ('' without a namespace)"),
        DeclareLaunchArgument('controller', default_value='',
                              description="the tracking controller: robust_adp, paper_adp, "
                                          'frozen_adp, pure_pursuit, stanley, mpc, lqr_i, rpp '
                                          "or a plugin module:Class ('' = the params file's)"),
        DeclareLaunchArgument('command_type', default_value='',
                              choices=['', *COMMAND_TYPES],
                              description="the command message of controller, sim and "
                                          "recorder ('' = the params files')"),
        DeclareLaunchArgument('scenario', default_value='',
                              description='a scenario file (config/vineyard.yaml ...): its '
                                          'path, vehicle, sim and controller sections as the '
                                          "nodes' parameters ('' = the params files only)"),
        DeclareLaunchArgument('clock', default_value='publish', choices=['publish', 'follow'],
                              description="publish: this launch's simulator owns /clock; "
                                          "follow: it steps to another launch's /clock"),
        DeclareLaunchArgument('clock_followers', default_value='0',
                              description='clock:=publish: how many launches follow its /clock '
                                          '(held at t = 0 until they are up)'),
        DeclareLaunchArgument('lockstep', default_value='false', choices=['true', 'false'],
                              description='lockstep (deterministic; the whole fleet when every '
                                          'launch sets it): the sim waits for each command, '
                                          'the controller answers each odometry stamp'),
        DeclareLaunchArgument('record', default_value='false', choices=['true', 'false'],
                              description='also run the recorder (MCAP bag)'),
        DeclareLaunchArgument('bag', default_value='',
                              description="the recorder's bag directory ('' = bag_path of "
                                          "the recorder's params file, whose '' = "
                                          'adp_run_YYYYmmdd_HHMMSS)'),
        DeclareLaunchArgument('use_sim_time', default_value='true', choices=['true', 'false'],
                              description='sim time for reference, controller and recorder '
                                          '(the simulator owns /clock and never uses it)'),
    ] + [DeclareLaunchArgument(f'{name}_params', default_value=str(CONFIG_DIR / f'{name}.yaml'),
                               description=f'params file of the {name} node')
         for name in NODES]
    return LaunchDescription([*arguments, OpaqueFunction(function=launch_nodes)])
