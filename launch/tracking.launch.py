"""The whole loop: `ros2 launch adp_tracker tracking.launch.py [record:=true bag:=DIR]`.

Starts the reference, the controller, the recorder (only with ``record:=true``; ``bag:=DIR``
is its bag directory, default: its params file's, where '' = a timestamped name) and the
simulator, each with its params file (``<node>_params:=FILE``; default: config/<node>.yaml
next to this launch file, i.e. the installed share/adp_tracker/config when launched from the
package). The simulator owns ``/clock`` and always runs with ``use_sim_time`` false; the
other nodes get ``use_sim_time:=true`` (the default).

Start order: the simulator is listed last, but processes start concurrently, so the order
alone guarantees nothing. The simulator therefore holds at t = 0 (``start_min_subscribers``)
until `odom` has as many subscribers as the nodes that need it (controller, + recorder when
recording) and the command topic has a publisher: no state is published before the loop and
the bag listen, whatever the start-up timing or CPU load (a TimerAction would only guess a
delay, and ``autostart:=false`` + a `sim/start` call would need a process that waits for the
same condition). Not covered: the latched reference path reaches the controller when those
two discover each other, which on a loaded machine can be a DDS announcement period (~3 s)
after the simulator started; the controller commands zero until then and the robot starts
behind the time-stamped reference (it catches up well before the slip at 20 s).
"""

from __future__ import annotations

from pathlib import Path

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

__all__ = ['generate_launch_description', 'launch_nodes', 'node_parameters']

PACKAGE = 'adp_tracker'
#: the nodes in launch order (the simulator last)
NODES = ('reference', 'controller', 'recorder', 'sim')
CONFIG_DIR = Path(__file__).resolve().parent.parent / 'config'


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
    record = _is_true(context, 'record')
    use_sim_time = _is_true(context, 'use_sim_time')
    bag = LaunchConfiguration('bag').perform(context)
    return [Node(package=PACKAGE, executable=name, name=name, output='screen',
                 parameters=[LaunchConfiguration(f'{name}_params').perform(context),
                             node_parameters(name, record, use_sim_time, bag)])
            for name in NODES if name != 'recorder' or record]


def generate_launch_description() -> LaunchDescription:
    """Launch arguments, then the nodes (built once the arguments are known)."""
    arguments = [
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
