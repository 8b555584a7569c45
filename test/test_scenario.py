"""Scenario files: defaults, overrides, and bad files that name the field (no ROS)."""

import math
from pathlib import Path

import pytest

from adp_tracker.runs.scenario import ScenarioError, build_scenario, load_scenario, parse_set

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def write(tmp_path, text, name='s.yaml'):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_shipped_scenarios_load_with_the_issue_values():
    vineyard = load_scenario([CONFIG / 'vineyard.yaml'])
    # long enough to finish (the schedule ends at 162.8 s); the slip window stays [20, 140] s
    assert vineyard.duration_s == 170.0 and vineyard.n_steps == 8500
    sim = vineyard.sim_config()
    assert sim.limits.steer_max_rad == 0.6 and sim.limits.steer_rate_max_rad_s == 1.0
    assert (sim.limits.speed_min_m_s, sim.limits.speed_max_m_s) == (0.0, 1.0)
    assert sim.slip.model == 'lateral' and sim.slip.amplitude == 0.2
    assert (sim.slip.start_s, sim.slip.stop_s) == (20.0, 140.0)
    assert sim.noise_position_m == 0.01
    assert sim.noise_heading_rad == pytest.approx(math.radians(0.2))
    assert sim.initial_state == pytest.approx((-0.8, -1.2, 4 * math.pi / 9, 0.0))
    assert vineyard.controller_config().controller == 'robust_adp'
    paper = load_scenario([CONFIG / 'paper.yaml'])
    psim = paper.sim_config()
    assert psim.limits.unlimited and psim.noise_position_m == 0.0
    assert psim.slip.model == 'paper' and psim.slip.amplitude == 0.5
    assert paper.controller_config().controller == 'paper_adp'


def test_defaults_equal_vineyard_yaml():
    # the nodes' defaults are the vineyard.yaml values, so an empty scenario is the default run
    defaults = build_scenario({}).as_dict()
    vineyard = load_scenario([CONFIG / 'vineyard.yaml']).as_dict()
    defaults.pop('analysis')
    assert vineyard.pop('analysis') == {'windows': {'tracking': [10.0, 140.0]}}
    assert defaults == vineyard


def test_overrides_second_file_and_set(tmp_path):
    second = write(tmp_path, 'scenario:\n  sim:\n    slip_amplitude: 0.3\n  duration_s: 30\n')
    s = load_scenario([CONFIG / 'vineyard.yaml', second],
                      parse_set(['path.row_length_m=15.0', 'controller.controller=stanley']))
    assert s.sim['slip_amplitude'] == 0.3 and s.duration_s == 30.0
    assert s.vineyard_config().row_length_m == 15.0
    assert s.controller_config().controller == 'stanley'
    assert s.sim['noise_position_m'] == 0.01  # untouched keys keep the first file's value
    assert s.with_overrides({'sim.slip_amplitude': 0.1}).sim['slip_amplitude'] == 0.1


@pytest.mark.parametrize('text, match', [
    ('scenario:\n  sim:\n    slip_amplitud: 0.3\n', r'sim\.slip_amplitud: unknown key'),
    ('scenario:\n  sim:\n    slip_amplitude: lots\n',
     r"sim\.slip_amplitude: must be a number, got 'lots'"),
    ('scenario:\n  path:\n    n_rows: 2.5\n', r'path\.n_rows: must be an integer, got 2\.5'),
    ('scenario:\n  controller:\n    controller: no_such_controller\n', r'controller\.controller'),
    ('scenario:\n  sim:\n    slip_model: mud\n', r'sim\.slip_model'),
    ('scenario:\n  duration: 3\n', r'unknown key\(s\) duration'),
    ('scenario:\n  controller:\n    critic:\n      q_diag: [1.0, 2.0]\n',
     r'controller\.critic\.q_diag'),
    ('scenario:\n  controller:\n    q_diag: [1.0, 2.0]\n', r'controller\.q_diag: unknown key'),
    ('scenario:\n  sim:\n    physics_dt_s: 0.003\n', r'sim\.physics_dt_s'),
    ('scenario:\n  analysis:\n    windows:\n      late: [30.0, 10.0]\n',
     r'analysis\.windows\.late'),
    ('scenario: [1, 2]\n', 'must be a mapping'),
    ('other: {}\n', 'top-level "scenario:"'),
    ('scenario:\n  sim: {slip_amplitude: [0.2\n', 'not valid YAML'),
])
def test_bad_scenario_file_names_the_field(tmp_path, text, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario([write(tmp_path, text)])


@pytest.mark.parametrize('rate_hz', [30.0, 60.0, 7.0])
def test_a_rate_the_physics_step_does_not_divide_names_one_that_does(rate_hz):
    # 30 or 60 Hz with the default 1 ms RK4 step: the reason says which step would fit
    with pytest.raises(ScenarioError, match=r'sim\.physics_dt_s: .*e\.g\. physics_dt_s') as info:
        build_scenario({'control_rate_hz': rate_hz})
    step = float(str(info.value).split('e.g. physics_dt_s ')[1].split(' s')[0])
    assert 0.0 < step <= 0.001
    scenario = build_scenario({'control_rate_hz': rate_hz, 'sim': {'physics_dt_s': step}})
    assert scenario.sim_config().physics_dt_s == step


def test_missing_file_and_bad_set(tmp_path):
    with pytest.raises(ScenarioError, match='not found'):
        load_scenario([tmp_path / 'nope.yaml'])
    with pytest.raises(ScenarioError, match='SECTION.KEY=VALUE'):
        parse_set(['sim.slip_amplitude'])


# --- the vehicle section: one robot for the simulator and the controller's model -------------
def test_vehicle_feeds_the_simulator_and_the_controller_model():
    scenario = load_scenario([CONFIG / 'vineyard.yaml'], {'vehicle.wheelbase_m': 1.1,
                                                          'vehicle.steer_max_rad': 0.5})
    assert scenario.sim_config().wheelbase_m == 1.1
    assert scenario.sim_config().limits.steer_max_rad == 0.5
    model = scenario.controller_config().model
    assert model.wheelbase_m == 1.1 and model.limits.steer_max_rad == 0.5
    assert scenario.model_mismatch == {} and scenario.mismatch_text() == ''


@pytest.mark.parametrize('key', ['wheelbase_m', 'steer_max_rad', 'speed_max_m_s'])
def test_the_robot_is_not_a_sim_key(key):
    # `--set sim.wheelbase_m=1.2` once left the controller at 0.8, silently; the robot is
    # described once, in the vehicle section, and the refusal says so
    with pytest.raises(ScenarioError, match=rf'sim\.{key}: unknown key .*vehicle\.{key}'):
        load_scenario([CONFIG / 'vineyard.yaml'], {f'sim.{key}': 1.2})


def test_a_deliberate_model_mismatch_is_written_under_controller_model_and_reported():
    scenario = load_scenario([CONFIG / 'vineyard.yaml'], {'controller.model.wheelbase_m': 0.9})
    assert scenario.sim_config().wheelbase_m == 0.8
    assert scenario.controller_config().model.wheelbase_m == 0.9
    assert scenario.model_mismatch == {'wheelbase_m': (0.8, 0.9)}
    assert 'controller.model.wheelbase_m = 0.9 (robot: vehicle.wheelbase_m = 0.8)' \
        in scenario.mismatch_text()
    # the mismatch survives later overrides of the robot; without one the model follows
    moved = scenario.with_overrides({'vehicle.wheelbase_m': 1.0})
    assert moved.model_mismatch == {'wheelbase_m': (1.0, 0.9)}
    plain = load_scenario([CONFIG / 'vineyard.yaml']).with_overrides({'vehicle.wheelbase_m': 1.0})
    assert plain.controller['model.wheelbase_m'] == 1.0 and plain.model_mismatch == {}


@pytest.mark.parametrize('key, value', [('vehicle.wheelbase_m', 0.0),
                                        ('vehicle.steer_max_rad', 2.0),
                                        ('vehicle.speed_min_m_s', 5.0),
                                        ('vehicle.bogus', 1.0)])
def test_a_bad_vehicle_is_refused_naming_the_field(key, value):
    with pytest.raises(ScenarioError, match=key.split('.')[0]):
        load_scenario([CONFIG / 'vineyard.yaml'], {key: value})


def test_a_slip_profile_is_a_yaml_list_in_a_scenario(tmp_path):
    text = ('scenario:\n  sim:\n    slip_profile:\n'
            '      - {t0_s: 10.0, t1_s: 30.0, model: lateral, amplitude: 0.2, shape: ramp}\n'
            '      - {t0_s: 30.0, t1_s: 60.0, model: lateral, amplitude: 0.1, shape: sine,'
            ' period_s: 8.0}\n')
    scenario = load_scenario([CONFIG / 'vineyard.yaml', write(tmp_path, text)])
    slip = scenario.sim_config().slip
    assert slip.onset_s == 10.0 and len(slip.segments) == 2
    assert isinstance(scenario.sim['slip_profile'], str)  # what the sim node takes
    bad = text.replace('period_s: 8.0', 'period_s: 0.0')
    with pytest.raises(ScenarioError, match=r'sim\.slip_profile\[1\]\.period_s'):
        load_scenario([CONFIG / 'vineyard.yaml'], {}) and load_scenario(
            [CONFIG / 'vineyard.yaml', write(tmp_path, bad, 'bad.yaml')])
