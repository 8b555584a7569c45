"""One range per simulator parameter: the sim node, SimConfig and a scenario refuse alike (no ROS).

The ranges live in ``sim_node.model.SIM_PARAMETER_RANGES``; the node declared its own copy once
(``wheelbase_m: 25`` passed a scenario and was refused by the node).
"""

from __future__ import annotations

import math

import pytest

from adp_tracker.core.settings import FieldSpec
from adp_tracker.runs.scenario import VEHICLE_KEYS, ScenarioError, build_scenario
from sim_node.model import SIM_PARAMETER_DEFAULTS, SIM_PARAMETER_RANGES, sim_config_from_params
from sim_node.params import PARAMS

BY_NAME = {p.name: p for p in PARAMS}
ROBOT = {sim_key: key for key, (sim_key, _) in VEHICLE_KEYS.items()}


def outside(spec: FieldSpec, default: object) -> list[float]:
    """The values just beyond each finite bound of ``spec`` (the bound itself if exclusive)."""
    out: list[float] = []
    step = (lambda b, d: b + d) if isinstance(default, int) else math.nextafter
    if spec.min_value is not None and math.isfinite(spec.min_value):
        out.append(spec.min_value if spec.min_exclusive else step(spec.min_value, -math.inf))
    if spec.max_value is not None and math.isfinite(spec.max_value):
        out.append(step(spec.max_value, math.inf))
    if spec.finite:
        out.append(math.inf)
    return [int(v) if isinstance(default, int) and math.isfinite(v) else v for v in out]


def test_the_node_declares_every_simulator_parameter_with_its_range():
    assert set(SIM_PARAMETER_RANGES) == set(SIM_PARAMETER_DEFAULTS) <= set(BY_NAME)
    for name, spec in SIM_PARAMETER_RANGES.items():
        param = BY_NAME[name]
        assert param.default == SIM_PARAMETER_DEFAULTS[name], name
        assert (param.min_value, param.max_value, param.min_exclusive, param.finite,
                param.choices) == (spec.min_value, spec.max_value, spec.min_exclusive,
                                   spec.finite, spec.choices), name


@pytest.mark.parametrize('name', sorted(n for n, spec in SIM_PARAMETER_RANGES.items()
                                        if outside(spec, SIM_PARAMETER_DEFAULTS[n])))
def test_a_value_out_of_range_is_refused_everywhere_naming_the_parameter(name):
    spec, default = SIM_PARAMETER_RANGES[name], SIM_PARAMETER_DEFAULTS[name]
    section, key = ('vehicle', ROBOT[name]) if name in ROBOT else ('sim', name)
    for bad in outside(spec, default):
        if isinstance(default, int) and not math.isfinite(bad):
            continue  # an integer parameter cannot hold inf
        with pytest.raises(ValueError, match=f'^{name}: must be'):
            BY_NAME[name].check(bad)                            # the sim node
        with pytest.raises(ValueError, match=f'^{name}: must be'):
            sim_config_from_params({**SIM_PARAMETER_DEFAULTS, name: bad})   # the simulator
        with pytest.raises(ScenarioError, match=rf'^{section}\.{key}: must be'):
            build_scenario({section: {key: bad}})               # a scenario (batch, demo)


def test_a_robot_the_simulator_cannot_run_is_refused_by_the_scenario():
    # once valid for the scenario loader (batch ran it) and refused by the sim node only
    with pytest.raises(ScenarioError, match=r'^vehicle\.wheelbase_m: must be in \[0\.05, 20\]'):
        build_scenario({'vehicle': {'wheelbase_m': 25.0}})
    assert build_scenario({'vehicle': {'wheelbase_m': 20}}).sim_config().wheelbase_m == 20.0
