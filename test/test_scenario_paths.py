"""Paths of one's own in scenarios: a waypoints file and a bag's Path, batch = demo (1e-6)."""

from __future__ import annotations

import math
from pathlib import Path

from bag_messages import path_msg
import numpy as np
import pytest
from recorded_paths import recorded_sine, write_csv

from adp_tracker.bag import BagWriter
from adp_tracker.path import PathError, VineyardConfig, vineyard_path
from adp_tracker.path.source import bag_path_arrays
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import ScenarioError, load_scenario

CONFIG = Path(__file__).resolve().parents[1] / 'config'
SHORT = {'duration_s': 16.0, 'sim.slip_start_s': 6.0, 'sim.slip_stop_s': 16.0}


def assert_same_metrics(ros: dict, batch: dict) -> None:
    for window in ('whole', 'before_slip', 'during_slip'):
        for name, values in batch['windows'][window]['errors'].items():
            for metric, expected in values.items():
                got = ros['windows'][window]['errors'][name][metric]
                if isinstance(expected, float) and math.isfinite(expected):
                    assert got == pytest.approx(expected, rel=1e-6, abs=1e-9), \
                        (window, name, metric)


def curved_bag(tmp_path: Path) -> Path:
    """A bag holding one stamped nav_msgs/Path: a 3-row vineyard with 4 m turns."""
    ref = vineyard_path(VineyardConfig(n_rows=3, row_length_m=6.0, row_spacing_m=4.0,
                                       turn_diameter_m=4.0, start_x_m=0.5), wheelbase_m=0.8)
    bag = tmp_path / 'plan_bag'
    with BagWriter(bag) as writer:
        writer.add_topic('/plan', 'nav_msgs/msg/Path')
        writer.write_msg('/plan', 1, path_msg(0.0, ref.to_arrays(0.1)))
    return bag


def test_the_shipped_example_fields_load_and_run():
    for name in ('headland.yaml', 'orchard.yaml'):
        scenario = load_scenario([CONFIG / 'vineyard.yaml', CONFIG / name], SHORT)
        assert Path(scenario.path['waypoints_file']).is_file()  # resolved next to the file
        ref = scenario.reference()
        assert ref.length_m > 40.0
        result = evaluate(scenario)
        assert result.metrics['windows']['during_slip']['errors']['cross_track']['rmse'] < 0.1


def test_a_bag_path_is_the_last_path_of_the_bag(tmp_path):
    bag = curved_bag(tmp_path)
    arrays = bag_path_arrays(str(bag))
    assert set(arrays) == {'t_s', 'x_m', 'y_m', 'yaw_rad'} and arrays['x_m'][0] == 0.5
    scenario = load_scenario([CONFIG / 'vineyard.yaml'], {'path.bag': str(bag), **SHORT})
    assert scenario.reference().length_m == pytest.approx(
        3 * 6.0 + 2 * math.pi * 2.0, abs=0.05)
    with pytest.raises(ScenarioError, match='nav_msgs/Path topic named /nope'):
        load_scenario([CONFIG / 'vineyard.yaml'], {'path.bag': str(bag),
                                                  'path.bag_topic': '/nope'})
    with pytest.raises(PathError, match='path.bag'):
        bag_path_arrays(str(tmp_path / 'missing'))


def test_bad_waypoints_are_refused_naming_the_field(tmp_path):
    with pytest.raises(ScenarioError, match='path.waypoints file not found'):
        load_scenario([CONFIG / 'vineyard.yaml'], {'path.waypoints_file': 'nope.csv'})
    one = tmp_path / 'one.csv'
    one.write_text('x_m,y_m\n0,0\n')
    with pytest.raises(ScenarioError, match='path'):
        load_scenario([CONFIG / 'vineyard.yaml'], {'path.waypoints_file': str(one)})


@pytest.mark.parametrize('kind', ['waypoints', 'bag'])
def test_a_path_of_ones_own_gives_the_same_metrics_in_batch_and_demo(kind, ros_context,
                                                                      tmp_path):
    from adp_tracker.runs.demo import run_demo
    if kind == 'waypoints':
        scenario = load_scenario([CONFIG / 'vineyard.yaml', CONFIG / 'orchard.yaml'], SHORT)
    else:
        scenario = load_scenario([CONFIG / 'vineyard.yaml'], {
            'path.bag': str(curved_bag(tmp_path)), 'sim.initial_x_m': 0.0,
            'sim.initial_y_m': -0.5, **SHORT})
    metrics = run_demo(scenario, tmp_path / 'out', plots=False, context=ros_context,
                       progress=False)
    batch = evaluate(scenario).metrics
    assert_same_metrics(metrics, batch)
    assert np.isfinite(batch['windows']['during_slip']['errors']['cross_track']['rmse'])


def test_a_surveyed_waypoints_file_with_near_repeats_is_tracked(tmp_path):
    # 200 points of a sine at random x, some 0.08 mm apart, rounded to 0.1 mm: the spline
    # through all of them had curvature spikes of 225 1/m and robust_adp was lost (mpc 4.6 cm)
    x = np.sort(np.random.default_rng(3).uniform(0.0, 8.0, 200))
    csv = tmp_path / 'survey.csv'
    csv.write_text('x_m,y_m\n' + ''.join(f'{a:.4f},{0.5 * math.sin(a):.4f}\n' for a in x))
    scenario = load_scenario([CONFIG / 'vineyard.yaml'], {
        'path.waypoints_file': str(csv), 'path.speed_m_s': 0.3, 'duration_s': 40.0,
        'sim.initial_x_m': float(x[0]) - 0.3, 'sim.initial_y_m': 0.2,
        'sim.initial_heading_rad': 0.3, 'sim.slip_start_s': 5.0, 'sim.slip_stop_s': 40.0,
        'analysis.windows.tracking': [0.0, 40.0]})
    result = evaluate(scenario, stop_when_lost=True)
    assert not result.lost
    assert result.row()['cross_track_rmse_m'] < 0.04
    assert any('merged' in w for w in scenario.reference().warnings)   # the reference's build


def test_a_recorded_drive_is_tracked_once_its_noise_is_declared(tmp_path):
    # a sine logged every 5 cm with 2 cm of noise: interpolated it is refused (a cusp); with
    # path.waypoints_noise_m the spline smooths within that noise and robust_adp tracks it
    csv = write_csv(tmp_path / 'drive.csv', recorded_sine(0.02))
    x = np.arange(0.0, 12.0, 0.05)
    base = {'path.waypoints_file': str(csv), 'path.speed_m_s': 0.5, 'duration_s': 32.0,
            'sim.initial_x_m': 0.0, 'sim.initial_y_m': 0.0, 'sim.initial_heading_rad': 0.46,
            'sim.slip_start_s': 5.0, 'sim.slip_stop_s': 32.0,
            'analysis.windows.tracking': [5.0, 32.0]}
    with pytest.raises((ScenarioError, PathError), match='cusps'):
        evaluate(load_scenario([CONFIG / 'vineyard.yaml'], base))
    scenario = load_scenario([CONFIG / 'vineyard.yaml'], {**base, 'path.waypoints_noise_m': 0.02})
    result = evaluate(scenario, stop_when_lost=True)
    assert not result.lost
    # as well as on the noise-free sine (2.90 cm against 3.04; mpc 2.37 against 2.65)
    exact = tmp_path / 'exact.csv'
    exact.write_text('x_m,y_m\n' + ''.join(f'{a:.4f},{0.5 * math.sin(a):.4f}\n' for a in x))
    reference = evaluate(load_scenario([CONFIG / 'vineyard.yaml'],
                                       {**base, 'path.waypoints_file': str(exact)}))
    assert result.row()['cross_track_rmse_m'] < reference.row()['cross_track_rmse_m'] + 0.005
    with pytest.raises(ScenarioError, match='waypoints_noise_m'):
        load_scenario([CONFIG / 'vineyard.yaml'], {**base, 'path.waypoints_noise_m': -0.1})
