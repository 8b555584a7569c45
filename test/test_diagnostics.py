"""`/diagnostics`: the reusable helper, and the simulator's own status."""

from conftest import spin_until
import pytest

pytest.importorskip('diagnostic_msgs')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from adp_tracker.ros.diagnostics import (  # noqa: E402
    DIAGNOSTICS_QOS,
    ERROR,
    OK,
    WARN,
    DiagnosticsPublisher,
    Status,
    format_value,
)
from sim_node.sim import SimNode  # noqa: E402

SIM_KEYS = {'sim_time_s', 'real_time_factor_target', 'real_time_factor_achieved', 'slip_model',
            'slip_active', 'slip_amplitude', 'lockstep', 'lockstep_waits', 'lockstep_timeouts',
            'diverged', 'diverged_at_s', 'command_type', 'commands_received',
            'commands_ignored_non_finite', 'commands_stale', 'published_steps', 'noise_model',
            'tf'}


def test_status_message():
    assert [format_value(v) for v in (True, False, 0.1 + 0.2, 3, 'x', None)] == [
        'true', 'false', '0.3', '3', 'x', '']
    msg = Status('sim: simulator', WARN, 'slow', {'rtf': 0.5, 'ok': False}, 'hw').to_msg()
    assert msg.level == DiagnosticStatus.WARN and msg.name == 'sim: simulator'
    assert (msg.message, msg.hardware_id) == ('slow', 'hw')
    assert [(kv.key, kv.value) for kv in msg.values] == [('rtf', '0.5'), ('ok', 'false')]
    assert Status('a').to_msg().level == DiagnosticStatus.OK
    with pytest.raises(ValueError, match='level'):
        Status('a', level=7)


class Listener:
    def __init__(self, ros_context, executor):
        import rclpy
        self.node = rclpy.create_node('listener', context=ros_context)
        executor.add_node(self.node)
        self.arrays: list[DiagnosticArray] = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.arrays.append,
                                      DIAGNOSTICS_QOS)

    def statuses(self, name):
        return [s for a in self.arrays for s in a.status if s.name == name]


def test_publisher_reports_on_a_wall_timer(ros_context, executor):
    import rclpy
    node = rclpy.create_node('worker', context=ros_context)
    executor.add_node(node)
    calls = []

    def collect():
        calls.append(1)
        return [Status('worker: loop', OK, 'fine', {'calls': len(calls)})]
    diagnostics = DiagnosticsPublisher(node, collect, period_s=0.05)
    listener = Listener(ros_context, executor)
    # no /clock anywhere: a node-clock timer under sim time would never fire, this one does
    assert spin_until(executor, lambda: len(listener.statuses('worker: loop')) >= 3, 10.0)
    status = listener.statuses('worker: loop')[-1]
    assert status.level == DiagnosticStatus.OK and status.message == 'fine'
    assert diagnostics.published >= 3
    diagnostics.destroy()
    with pytest.raises(ValueError, match='period_s'):
        DiagnosticsPublisher(node, collect, period_s=-1.0)


def sim_node(ros_context, executor, **params):
    values = dict(real_time_factor=0.0, lockstep=True, slip_model='lateral', slip_start_s=0.2,
                  initial_x_m=0.0, initial_y_m=0.0, initial_heading_rad=0.0,
                  initial_steer_rad=0.0, diagnostics_period_s=0.05)
    overrides = [Parameter(k, value=v) for k, v in {**values, **params}.items()]
    node = SimNode(context=ros_context, parameter_overrides=overrides)
    executor.add_node(node)
    return node


def test_sim_reports_its_health(ros_context, executor):
    from conftest import Driver
    sim = sim_node(ros_context, executor, duration_s=0.5)
    Driver(ros_context, executor, command=(0.5, 0.0))
    listener = Listener(ros_context, executor)
    # one at once when the run finishes, then one per period (wall time: sim time holds)
    assert spin_until(executor, lambda: sum(
        s.message == 'finished' for s in listener.statuses('sim: simulator')) >= 2, 20.0)
    assert sim.finished
    status = [s for s in listener.statuses('sim: simulator') if s.message == 'finished'][0]
    values = {kv.key: kv.value for kv in status.values}
    assert set(values) == SIM_KEYS
    assert status.level == DiagnosticStatus.OK and status.message == 'finished'
    assert values['sim_time_s'] == '0.5' and values['lockstep'] == 'true'
    assert values['slip_active'] == 'true' and values['slip_amplitude'] == '0.2'
    assert values['diverged'] == 'false' and values['published_steps'] == '26'
    # stamped with sim time (the simulator's clock is what the run's topics are stamped with)
    assert listener.arrays[-1].header.stamp.sec == 0


def test_sim_reports_divergence_as_an_error(ros_context, executor):
    from conftest import Driver
    sim = sim_node(ros_context, executor, divergence_limit_m=1.0, slip_model='none')
    Driver(ros_context, executor, command=(1.0, 0.0))
    listener = Listener(ros_context, executor)
    assert spin_until(executor, lambda: sim.diverged_at_s is not None and any(
        s.level == DiagnosticStatus.ERROR for s in listener.statuses('sim: simulator')), 20.0)
    status = [s for s in listener.statuses('sim: simulator') if s.level == bytes([ERROR])][0]
    assert status.message.startswith('diverged at t = ')
    assert {kv.key: kv.value for kv in status.values}['diverged'] == 'true'
