"""Controllers of one's own: ``controller: "module:Class"`` in the batch runner and the node."""

from __future__ import annotations

from pathlib import Path

import pytest

from adp_tracker.batch import evaluate
from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.scenario import ScenarioError, load_scenario

CONFIG = Path(__file__).resolve().parents[1] / 'config'
PLUGIN = 'plugin_controller:HeadingPursuit'


def test_a_plugin_runs_in_the_batch_runner():
    scenario = load_scenario([CONFIG / 'vineyard.yaml'], {
        'controller.controller': PLUGIN, 'duration_s': 30.0, 'sim.slip_amplitude': 0.0})
    result = evaluate(scenario)
    # it is the plugin that ran: no critic weights, and it tracks the first row (< 5 cm)
    assert result.run is not None and result.run.weights.size == 0
    window = result.metrics['windows'].get('tracking', result.metrics)
    assert window['errors']['cross_track']['rmse'] < 0.05
    assert not result.lost


@pytest.mark.parametrize('name, reason', [
    ('no_such_module_xyz:Thing', 'cannot import'),
    ('plugin_controller:Missing', 'has no class'),
    ('adp_tracker.angles:TWO_PI', 'has no class'),
    ('adp_tracker.vehicle:VehicleConfig', 'does not implement TrackingController'),
])
def test_a_plugin_that_cannot_be_used_is_refused_with_the_reason(name, reason):
    with pytest.raises(ValueError, match=reason):
        ControllerConfig(controller=name)
    with pytest.raises(ScenarioError, match=reason):
        load_scenario([CONFIG / 'vineyard.yaml'], {'controller.controller': name})


def test_make_controller_builds_the_plugin_with_the_config():
    config = ControllerConfig.from_mapping({'controller': PLUGIN, 'model.wheelbase_m': 1.1})
    controller = make_controller(config)
    assert type(controller).__name__ == 'HeadingPursuit'
    assert controller.model.wheelbase_m == 1.1
