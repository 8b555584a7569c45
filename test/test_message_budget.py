"""The message budget per control step (issue 26): every publish of the demo's four nodes.

Counts each `Publisher.publish` of an in-process, demo-like run (the demo's nodes and
recorder defaults on a short vineyard scenario): at most 6 messages per control step, /tf and
/clock included. Also the rate gate of the monitoring topics and the recorder's topic sets.
"""

from __future__ import annotations

from collections import Counter
import math

import pytest

from adp_tracker.ros.rate_gate import RateGate

SHORT = {'duration_s': 6.0, 'sim': {'slip_start_s': 2.0, 'slip_stop_s': 4.0}}


def test_the_rate_gate_publishes_once_per_grid_cell_and_restarts():
    gate = RateGate(10.0)
    stamps = [k * 0.02 for k in range(51)]  # 50 Hz for 1 s
    due = [t for t in stamps if gate.due(t)]
    assert len(due) == 11 and due[0] == 0.0 and due[-1] == pytest.approx(1.0)
    assert not gate.due(1.0)  # a repeated stamp (a lockstep republish) is not due again
    assert gate.due(0.0)      # time went back: a restart starts over
    full = RateGate(0.0)
    assert all(full.due(t) for t in stamps)
    with pytest.raises(ValueError, match='monitor_rate_hz'):
        RateGate(-1.0)
    with pytest.raises(ValueError, match='monitor_rate_hz'):
        RateGate(math.nan)


def test_nanosecond_stamps_land_on_the_grid():
    gate = RateGate(10.0)
    # stamps through sec/nanosec: up to 0.5 ns off the exact grid time
    due = [k for k in range(200) if gate.due(round(k * 0.02 * 1e9) * 1e-9)]
    assert due == list(range(0, 200, 5))


def test_recorder_default_is_what_the_analysis_reads_and_all_is_the_full_set():
    from adp_tracker.nodes.recorder import DEFAULT_TOPICS, FULL_TOPICS, parse_topics
    assert 'cross_track_error' not in DEFAULT_TOPICS
    assert 'critic_convergence' not in DEFAULT_TOPICS
    # path following's reference point (reference_s_m) is read from it (at monitor_rate_hz)
    assert 'tracking_error' in DEFAULT_TOPICS
    assert {'ground_truth/odom', 'cmd_vel', 'joint_states', 'reference_path', 'slip_state',
            'critic_weights'} <= set(DEFAULT_TOPICS)
    full = parse_topics(['all'])
    assert set(full) == set(FULL_TOPICS) and 'tracking_error' in full
    assert set(parse_topics(['all', 'odom'])) == set(FULL_TOPICS)


def _publishes(monkeypatch: pytest.MonkeyPatch) -> Counter[str]:
    from rclpy.publisher import Publisher
    counts: Counter[str] = Counter()
    original = Publisher.publish

    def counting(self: Publisher, msg: object) -> None:
        counts[self.topic_name] += 1
        original(self, msg)

    monkeypatch.setattr(Publisher, 'publish', counting)
    return counts


def test_the_demo_publishes_at_most_six_messages_per_control_step(
        ros_context, tmp_path, monkeypatch):
    from adp_tracker.bag import read_run
    from adp_tracker.runs.demo import run_ros
    from adp_tracker.runs.scenario import build_scenario

    counts = _publishes(monkeypatch)
    scenario = build_scenario(SHORT)
    run_ros(scenario, tmp_path / 'bag', context=ros_context, progress=False)
    # /parameter_events: the parameter declarations at start, not per step (~200 in all)
    per_step = sum(n for t, n in counts.items() if t != '/parameter_events') / scenario.n_steps
    # on the code before issue 26: 10-11 per step (every monitoring topic every step, /tf)
    assert per_step <= 6.0, (per_step, dict(counts))
    # nobody subscribes to /tf (where tf2_msgs is installed), the cross-track error and the
    # convergence in the demo: never built; tracking_error (recorded) at 10 Hz
    assert '/tf' not in counts, dict(counts)
    assert not any(t.endswith(('cross_track_error', 'critic_convergence'))
                   for t in counts), dict(counts)
    assert counts['/tracking_error'] <= scenario.n_steps // 5 + 1, dict(counts)
    # the analysis still gets what it reads: weights at 10 Hz, exact slip on/off times
    run = read_run(tmp_path / 'bag', split=False)
    assert not run.missing
    assert 0.9 * 10 * SHORT['duration_s'] <= run.weights_t_s.size <= 10 * SHORT['duration_s'] + 2
    (on, off), = run.slip_intervals()
    assert on == pytest.approx(2.0, abs=1e-9) and off == pytest.approx(4.0, abs=1e-9)


def test_full_rate_on_request_publishes_every_step(ros_context, tmp_path, monkeypatch):
    from adp_tracker.bag import read_run
    from adp_tracker.runs.demo import run_ros
    from adp_tracker.runs.scenario import build_scenario

    counts = _publishes(monkeypatch)
    scenario = build_scenario({**SHORT, 'duration_s': 2.0})
    run_ros(scenario, tmp_path / 'bag', context=ros_context, progress=False,
            monitor_rate_hz=0.0, record_topics=('all',))
    assert counts['/tracking_error'] >= scenario.n_steps
    assert counts['/critic_weights'] >= scenario.n_steps
    run = read_run(tmp_path / 'bag', split=False)
    assert run.weights_t_s.size >= scenario.n_steps


@pytest.mark.parametrize('node', ['controller', 'sim'])
def test_monitor_rate_is_declared_with_unit_and_range(ros_context, node):
    from rclpy.exceptions import ParameterException
    from rclpy.parameter import Parameter

    from adp_tracker.nodes.controller import ControllerNode
    from sim_node.sim import SimNode

    cls = ControllerNode if node == 'controller' else SimNode
    ok = cls(context=ros_context, parameter_overrides=[Parameter('monitor_rate_hz', value=0.0)])
    try:
        descriptor = ok.describe_parameter('monitor_rate_hz')
        assert '[Hz]' in descriptor.description or 'Hz' in descriptor.description
        assert descriptor.read_only
    finally:
        ok.destroy_node()
    with pytest.raises((ValueError, ParameterException), match='monitor_rate_hz'):
        cls(context=ros_context, parameter_overrides=[Parameter('monitor_rate_hz', value=-1.0)])
