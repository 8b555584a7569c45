"""Every node's parameters, declared in process: a type each, a range for every number.

What ``ros2 param list`` / ``ros2 param describe`` would show, read through the node's own API
(the ros2 CLI is not needed): no parameter of type 'not set', every INTEGER and DOUBLE with a
declared range, every list of numbers with its constraints. And an integer given for a double
parameter is taken as that double, at start-up and at runtime.
"""

from __future__ import annotations

import math

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from adp_tracker.controllers import PARAMETER_SPECS
from adp_tracker.nodes.controller import ControllerNode
from adp_tracker.nodes.controller_params import ALL_PARAMS
from adp_tracker.nodes.recorder import RecorderNode
from adp_tracker.nodes.reference import ReferenceNode
from sim_node.sim import SimNode

NODES = {'controller': ControllerNode, 'sim': SimNode, 'reference': ReferenceNode,
         'recorder': RecorderNode}
NUMBERS = (ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_DOUBLE)
LISTS = (ParameterType.PARAMETER_INTEGER_ARRAY, ParameterType.PARAMETER_DOUBLE_ARRAY)


def make(name, ros_context, tmp_path, **kwargs):
    """The node ``name`` on the test's context (the recorder writing into ``tmp_path``)."""
    overrides = list(kwargs.pop('parameter_overrides', ()))
    if name == 'recorder':
        overrides.append(Parameter('bag_path', value=str(tmp_path / 'bag')))
    return NODES[name](context=ros_context, parameter_overrides=overrides, **kwargs)


@pytest.mark.parametrize('name', sorted(NODES))
def test_every_parameter_has_a_type_and_every_number_a_range(ros_context, tmp_path, name):
    node = make(name, ros_context, tmp_path)
    try:
        names = sorted(node.list_parameters([], 0).names)
        assert len(names) > 5
        types = dict(zip(names, node.get_parameter_types(names), strict=True))
        descriptors = dict(zip(names, node.describe_parameters(names), strict=True))
        untyped = [n for n in names if ParameterType.PARAMETER_NOT_SET
                   in (types[n], descriptors[n].type)]
        assert untyped == []
        unranged = [n for n in names if types[n] in NUMBERS
                    and not (descriptors[n].floating_point_range or descriptors[n].integer_range)]
        assert unranged == []
        unconstrained = [n for n in names if types[n] in LISTS
                         and not descriptors[n].additional_constraints]
        assert unconstrained == []
        # a range says something: at least one finite bound (±inf both: no range at all)
        open_ended = [n for n in names if types[n] in NUMBERS and not any(
            math.isfinite(b.from_value) or math.isfinite(b.to_value)
            for b in (*descriptors[n].floating_point_range, *descriptors[n].integer_range))]
        assert open_ended == []
        for n in names:   # each default lies in its declared range
            desc, value = descriptors[n], node.get_parameter(n).value
            for bounds in (*desc.floating_point_range, *desc.integer_range):
                assert bounds.from_value <= value <= bounds.to_value, n
    finally:
        node.destroy_node()


def test_the_controller_declares_its_settings_and_own_parameters_only(ros_context):
    node = ControllerNode(context=ros_context)
    try:
        declared = set(node.list_parameters([], 0).names)
        own = {'use_sim_time', 'start_type_description_service'}
        assert declared - own == {p.name for p in ALL_PARAMS}
        assert set(PARAMETER_SPECS) <= declared
        # the speed limits show the range the governor holds them to (the robot can stop)
        speed = node.describe_parameter('model.limits.speed_min_m_s').floating_point_range[0]
        assert (speed.from_value, speed.to_value) == (-math.inf, 0.0)
        speed = node.describe_parameter('model.limits.speed_max_m_s').floating_point_range[0]
        assert (speed.from_value, speed.to_value) == (0.0, math.inf)
        assert node.get_parameter('critic.q_diag').type_ == Parameter.Type.DOUBLE_ARRAY
        assert node.get_parameter('critic.q_diag').value == []
    finally:
        node.destroy_node()


def test_an_integer_for_a_double_is_that_double(ros_context):
    node = ControllerNode(context=ros_context, cli_args=[
        '--ros-args', '-p', 'critic.eta:=20', '-p', 'critic.q_diag:=[1, 2, 3, 4]'],
        parameter_overrides=[Parameter('model.limits.speed_max_m_s', value=1),
                             Parameter('critic.w0', value=[])])
    try:
        assert node.get_parameter('critic.eta').type_ == Parameter.Type.DOUBLE
        assert node.get_parameter('critic.eta').value == 20.0
        assert node.config.critic.eta == 20.0 and node.config.critic.q_diag == (1, 2, 3, 4)
        assert node.get_parameter('critic.w0').type_ == Parameter.Type.DOUBLE_ARRAY
        # at runtime, the same
        assert node.set_parameters([Parameter('critic.xi', value=10)])[0].successful
        assert node.get_parameter('critic.xi').value == 10.0 and node.config.critic.xi == 10.0
        assert node.set_parameters([Parameter('critic.r_diag', value=[1, 2])])[0].successful
        assert node.config.critic.r_diag == (1.0, 2.0)
        assert node.set_parameters([Parameter('critic.r_diag', value=[])])[0].successful
        assert node.config.critic.r_diag == ()
        # not a number: refused, the value kept
        assert not node.set_parameters([Parameter('critic.xi', value='x')])[0].successful
        assert node.config.critic.xi == 10.0
    finally:
        node.destroy_node()
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter('slip_amplitude', value=0), Parameter('odom_rate_hz', value=100)])
    try:
        assert sim.sim.config.slip.amplitude == 0.0
        assert sim.get_parameter('odom_rate_hz').value == 100.0
    finally:
        sim.destroy_node()


@pytest.mark.parametrize('name, value, message', [
    ('critic.eta', 'fast', "critic.eta: must be a number, got 'fast'"),
    ('controller', 5, 'controller: must be a string, got 5'),
    ('critic.q_diag', ['a', 'b'], "critic.q_diag: must be a list of numbers, got ['a', 'b']"),
    ('control_rate_hz', True, 'control_rate_hz: must be a number, got True'),
    ('critic.adaptation_enabled', 1, 'critic.adaptation_enabled: must be true or false, got 1'),
])
def test_a_value_of_another_type_is_refused_in_one_line(ros_context, name, value, message):
    with pytest.raises(ValueError) as refused:
        ControllerNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])
    assert str(refused.value) == message



def test_a_whole_double_for_an_integer_is_that_integer_and_a_fraction_gets_a_hint(ros_context):
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter('start_min_subscribers', value=2.0)])
    try:
        assert sim.get_parameter('start_min_subscribers').value == 2
        assert sim.get_parameter('start_min_subscribers').type_ == Parameter.Type.INTEGER
        assert sim.set_parameters([Parameter('start_min_subscribers', value=3.0)])[0].successful
        assert sim.get_parameter('start_min_subscribers').value == 3
    finally:
        sim.destroy_node()
    with pytest.raises(ValueError) as refused:
        SimNode(context=ros_context, parameter_overrides=[
            Parameter('start_min_subscribers', value=2.5)])
    assert str(refused.value) == ('start_min_subscribers: must be a whole number (an integer '
                                  'parameter), got 2.5: write 2 or 3')
