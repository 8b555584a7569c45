"""Scenario files: one YAML describes a whole run (path, simulator, controller, length).

ROS-free. The same :class:`Scenario` drives the batch runner and the ROS demo, so both run the
same experiment. File layout (every section optional; omitted keys take the defaults, which
are the `vineyard.yaml` values)::

    scenario:
      name: vineyard
      duration_s: 170.0
      control_rate_hz: 50.0        # control and odometry rate
      unbounded_commands: false    # true: no command limits (the paper's method; never a robot)
      tracking_mode: auto          # time | path (following) | auto (time for a stamped path)
      path:        {<VineyardConfig fields>, spacing_m: 0.05,
                    waypoints_file: FILE | bag: BAG [bag_topic: TOPIC],  # or a path of one's own
                    waypoints_noise_m: 0.0}                # > 0: smoothed within that noise
      vehicle:     {wheelbase_m, steer_max_rad, steer_rate_max_rad_s, speed_min_m_s,
                    speed_max_m_s, accel_max_m_s2}   # the robot: simulator AND controller model
      sim:         {<sim node parameters: slip_*, noise_*, initial_*, ...>}
      controller:  {<ControllerConfig settings, nested or dotted = controller node params>}
      analysis:    {windows: {name: [t0_s, t1_s]}}

Unknown keys, wrong types and bad values raise :class:`ScenarioError` naming the field. Every
value is checked as a node parameter is (:mod:`adp_tracker.core.settings`; the simulator's
ranges, ``sim_node.config.SIM_PARAMETER_RANGES``, hold ``vehicle`` too), then the sections'
configurations check the rules between values.

The ``vehicle`` section is the one description of the robot: the simulator runs it and the
controller's internal model (``controller.model.*``) defaults to it. A deliberate model
mismatch is written as ``controller.model.wheelbase_m: 0.9`` (or ``model.limits.*``) and is
reported by :attr:`Scenario.model_mismatch` (demo and batch print it).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields
import difflib
from pathlib import Path
from typing import Any

import yaml

from adp_tracker.controllers import (
    PARAMETER_SPECS,
    SETTING_DEFAULTS,
    ControllerConfig,
    dotted_parameters,
    setting_defaults,
)
from adp_tracker.controllers.plugins import is_plugin
from adp_tracker.core.settings import FieldSpec, check_value, coerce
from adp_tracker.core.vehicle import ActuatorLimits, VehicleConfig
from adp_tracker.path import ReferencePath, VineyardConfig
from adp_tracker.path.source import reference_from_settings
from sim_node.model import (
    SIM_PARAMETER_DEFAULTS,
    SIM_PARAMETER_RANGES,
    SimConfig,
    physics_step_problem,
    sim_config_from_params,
)
from sim_node.slip import format_slip_profile, parse_slip_profile

__all__ = ['PATH_EXTRA_DEFAULTS', 'TOP_DEFAULTS', 'VEHICLE_KEYS', 'Scenario', 'ScenarioError',
           'build_scenario', 'default_scenario_file', 'dotted_to_nested', 'load_scenario',
           'merge', 'parse_set', 'read_yaml', 'section_defaults', 'vehicle_defaults']

#: every runner reads these; ``unbounded_commands``: no command limits (the paper's method,
#: never on a robot); ``tracking_mode``: the controller's (auto: time for a stamped path)
TOP_DEFAULTS: dict[str, Any] = {'name': 'vineyard', 'duration_s': 170.0,
                                'control_rate_hz': 50.0, 'unbounded_commands': False,
                                'tracking_mode': 'auto'}
#: besides the vineyard fields: the pose spacing of the published path, and a path of one's
#: own instead of the generator — a waypoints file (CSV/YAML, optional stamps) or the last
#: nav_msgs/Path of a rosbag2 bag (paths relative to the scenario file that names them)
PATH_EXTRA_DEFAULTS: dict[str, Any] = {'spacing_m': 0.05, 'waypoints_file': '', 'bag': '',
                                       'bag_topic': '', 'waypoints_noise_m': 0.0}
#: vehicle key -> (the sim parameter it sets, the controller model setting it defaults)
VEHICLE_KEYS: dict[str, tuple[str, str]] = {
    'wheelbase_m': ('wheelbase_m', 'model.wheelbase_m'),
    'steer_max_rad': ('steer_max_rad', 'model.limits.steer_max_rad'),
    'steer_rate_max_rad_s': ('steer_rate_max_rad_s', 'model.limits.steer_rate_max_rad_s'),
    'speed_min_m_s': ('speed_min_m_s', 'model.limits.speed_min_m_s'),
    'speed_max_m_s': ('speed_max_m_s', 'model.limits.speed_max_m_s'),
    'accel_max_m_s2': ('accel_max_m_s2', 'model.limits.accel_max_m_s2'),
}
_MODEL_KEYS = frozenset(model for _, model in VEHICLE_KEYS.values())
#: any value of the default's kind (a number: not NaN)
_ANY = FieldSpec('')
#: the allowed values of the keys no configuration checks on its own
_SPECS: dict[str, FieldSpec] = {
    'duration_s': FieldSpec('run length', 's', 0.0, None, min_exclusive=True, finite=True),
    'control_rate_hz': FieldSpec('control and odometry rate', 'Hz', 0.0, 10000.0,
                                 min_exclusive=True),
    'path.spacing_m': FieldSpec('pose spacing of the published path', 'm', 0.0, None,
                                min_exclusive=True, finite=True),
    'path.waypoints_noise_m': FieldSpec("the waypoints' position noise (> 0: smoothed within "
                                        'it)', 'm', 0.0, 1.0),
    'tracking_mode': FieldSpec('the reference on the clock or waiting for the robot',
                               choices=('auto', 'time', 'path')),
}


class ScenarioError(ValueError):
    """A scenario file or override that cannot be used; the message names the field."""


def vehicle_defaults() -> dict[str, Any]:
    """The ``vehicle`` section's keys with their defaults (the simulator's defaults)."""
    return {key: SIM_PARAMETER_DEFAULTS[sim_key] for key, (sim_key, _) in VEHICLE_KEYS.items()}


def section_defaults() -> dict[str, dict[str, Any]]:
    """Every section's keys with their defaults (``sim`` without the vehicle's keys)."""
    sim_vehicle = {sim_key for sim_key, _ in VEHICLE_KEYS.values()}
    return {
        'path': {**{f.name: f.default for f in fields(VineyardConfig)}, **PATH_EXTRA_DEFAULTS},
        'vehicle': vehicle_defaults(),
        'sim': {k: v for k, v in SIM_PARAMETER_DEFAULTS.items() if k not in sim_vehicle},
        'controller': dict(SETTING_DEFAULTS),
    }


def _spec(section: str, key: str) -> FieldSpec:
    """The allowed values of the scenario key ``section.key`` ('' section: a top-level key)."""
    if section == 'sim':
        return SIM_PARAMETER_RANGES.get(key, _ANY)
    if section == 'vehicle':  # the robot the simulator runs
        return SIM_PARAMETER_RANGES[VEHICLE_KEYS[key][0]]
    if section == 'controller':
        spec = PARAMETER_SPECS.get(key)
        return spec.field_spec if spec is not None else _ANY
    return _SPECS.get(f'{section}.{key}' if section else key, _ANY)


def _known_like(key: str, known: Iterable[str]) -> str:
    """What the user may have meant by ``key``: the keys of its group, else close ones."""
    group, dot, _ = key.rpartition('.')
    like = sorted(k for k in known if dot and k.startswith(group + '.'))
    if not like and group == 'plugin':
        return 'plugin.* keys are the settings of a plugin controller'
    if not like:
        like = difflib.get_close_matches(key, list(known), n=5, cutoff=0.6)
    listed = f'known here: {", ".join(like)}; ' if like else ''
    return f'{listed}--list-keys lists every key'


def _controller_defaults(given: Mapping[str, Any]) -> dict[str, Any]:
    """The controller section's keys with their defaults: a plugin's ``plugin.*`` included."""
    name = given.get('controller', SETTING_DEFAULTS['controller'])
    if not isinstance(name, str) or not is_plugin(name):
        return dict(SETTING_DEFAULTS)
    try:
        return setting_defaults(ControllerConfig(controller=name))
    except ValueError as exc:
        raise ScenarioError(f'controller.{exc}') from None


def _value(where: str, value: Any, default: Any, spec: FieldSpec) -> Any:
    """``value`` as the kind of ``default``, within ``spec``; ScenarioError naming ``where``."""
    try:
        value = coerce(where, value, default)
        check_value(where, value, default, spec)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    return value


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: run length, rates and each module's configuration."""

    name: str = 'vineyard'
    duration_s: float = 170.0
    control_rate_hz: float = 50.0
    #: the governor publishes without limits (see :data:`TOP_DEFAULTS`)
    unbounded_commands: bool = False
    tracking_mode: str = 'auto'
    path: Mapping[str, Any] = field(default_factory=dict)
    vehicle: Mapping[str, float] = field(default_factory=dict)
    #: every sim node parameter, the vehicle's (wheelbase, limits) included
    sim: Mapping[str, Any] = field(default_factory=dict)
    #: every controller setting (dotted names), ``model.*`` included
    controller: Mapping[str, Any] = field(default_factory=dict)
    windows: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    source: str = '<defaults>'
    #: the ``controller.model.*`` settings the scenario gave explicitly (a deliberate mismatch)
    controller_model: Mapping[str, Any] = field(default_factory=dict)

    @property
    def model_mismatch(self) -> dict[str, tuple[float, float]]:
        """Vehicle keys where the controller's model differs: key → (robot, model) values."""
        return {key: (self.vehicle[key], self.controller[model])
                for key, (_, model) in VEHICLE_KEYS.items()
                if self.controller[model] != self.vehicle[key]}

    def mismatch_text(self) -> str:
        """One line naming each deliberate model mismatch ('' when the model is the robot)."""
        return ', '.join(f'controller.{VEHICLE_KEYS[k][1]} = {m:g} (robot: vehicle.{k} = {r:g})'
                         for k, (r, m) in self.model_mismatch.items())

    @property
    def period_s(self) -> float:
        """Control (= odometry) period [s]."""
        return 1.0 / self.control_rate_hz

    @property
    def n_steps(self) -> int:
        """Number of control periods in the run."""
        return int(round(self.duration_s * self.control_rate_hz))

    def vineyard_config(self) -> VineyardConfig:
        """The reference path's configuration."""
        return VineyardConfig(**{k: v for k, v in self.path.items()
                                 if k not in PATH_EXTRA_DEFAULTS})

    def reference(self) -> ReferencePath:
        """The reference path (generator, waypoints file or bag) for the robot's wheelbase."""
        return reference_from_settings(self.path, self.vehicle['wheelbase_m'])

    def vehicle_config(self) -> VehicleConfig:
        """The robot (wheelbase and actuator limits) that the simulator runs."""
        v = self.vehicle
        return VehicleConfig(v['wheelbase_m'], ActuatorLimits(
            v['steer_max_rad'], v['steer_rate_max_rad_s'], v['speed_min_m_s'],
            v['speed_max_m_s'], v['accel_max_m_s2']))

    def sim_config(self) -> SimConfig:
        """The simulator's configuration."""
        return sim_config_from_params(self.sim)

    def controller_config(self) -> ControllerConfig:
        """The controller's configuration."""
        return ControllerConfig.from_mapping(self.controller)

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A copy with dotted-key overrides applied (``sim.slip_amplitude`` → value)."""
        return build_scenario(merge(self.as_dict(), dotted_to_nested(overrides)), self.source)

    def as_dict(self) -> dict[str, Any]:
        """The scenario as the nested mapping a file holds (all keys, defaults filled in)."""
        return {
            'name': self.name, 'duration_s': self.duration_s,
            'control_rate_hz': self.control_rate_hz,
            'unbounded_commands': self.unbounded_commands, 'tracking_mode': self.tracking_mode,
            'path': dict(self.path), 'vehicle': dict(self.vehicle),
            'sim': {k: v for k, v in self.sim.items() if k not in section_defaults()['vehicle']},
            'controller': {k: list(v) if isinstance(v, tuple) else v
                           for k, v in self.controller.items()
                           if k not in _MODEL_KEYS or k in self.controller_model},
            'analysis': {'windows': {k: list(v) for k, v in self.windows.items()}},
        }


def merge(base: Mapping[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    """Recursive dict merge: ``extra`` wins; nested mappings are merged, not replaced."""
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def dotted_to_nested(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """{'sim.slip_amplitude': 0.3} → {'sim': {'slip_amplitude': 0.3}}."""
    out: dict[str, Any] = {}
    for key, value in overrides.items():
        parts = key.split('.')
        node = out
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ScenarioError(f'{key}: {part} is not a section')
        node[parts[-1]] = value
    return out


def parse_set(items: Sequence[str]) -> dict[str, Any]:
    """``--set sim.slip_amplitude=0.3`` strings → {dotted key: YAML-parsed value}."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition('=')
        if not sep or not key.strip():
            raise ScenarioError(f'--set {item!r}: expected SECTION.KEY=VALUE')
        try:
            out[key.strip()] = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ScenarioError(f'--set {item!r}: value is not YAML: {exc}') from exc
    return out


def build_scenario(data: Mapping[str, Any], source: str = '<dict>') -> Scenario:
    """Validate a nested mapping (a file's ``scenario:`` content) into a Scenario."""
    if not isinstance(data, Mapping):
        raise ScenarioError(f'{source}: the scenario must be a mapping, got {type(data).__name__}')
    known_top = set(TOP_DEFAULTS) | {'path', 'vehicle', 'sim', 'controller', 'analysis'}
    unknown = sorted(set(data) - known_top)
    if unknown:
        raise ScenarioError(f'{source}: unknown key(s) {", ".join(unknown)} '
                            f'(known: {", ".join(sorted(known_top))})')
    top = {k: _value(k, data.get(k, d), d, _spec('', k)) for k, d in TOP_DEFAULTS.items()}
    given_sections = _given_sections(data)
    explicit_model = {k: v for k, v in given_sections['controller'].items() if k in _MODEL_KEYS}
    sections: dict[str, dict[str, Any]] = {}
    for name, defaults in section_defaults().items():
        given = given_sections[name]
        if name == 'controller':  # the model defaults to the vehicle; a plugin's settings
            defaults = {**_controller_defaults(given),
                        **{model: sections['vehicle'][key]
                           for key, (_, model) in VEHICLE_KEYS.items()}}
        unknown = sorted(set(given) - set(defaults))
        if unknown:
            robot = {sim_key: key for key, (sim_key, _) in VEHICLE_KEYS.items()}
            if name == 'sim' and unknown[0] in robot:  # the robot is described once
                raise ScenarioError(f'sim.{unknown[0]}: unknown key in section sim (the robot '
                                    f'is vehicle.{robot[unknown[0]]})')
            raise ScenarioError(f'{name}.{unknown[0]}: unknown key in section {name} '
                                f'({_known_like(unknown[0], defaults)})')
        if name == 'sim' and 'slip_profile' in given:
            given = {**given, 'slip_profile': _slip_profile(given['slip_profile'])}
        sections[name] = {k: _value(f'{name}.{k}', given.get(k, d), d, _spec(name, k))
                          for k, d in defaults.items()}
    windows = _windows(data.get('analysis') or {})
    vehicle = sections['vehicle']
    sim = {**sections['sim'], **{sim_key: vehicle[key]
                                 for key, (sim_key, _) in VEHICLE_KEYS.items()}}
    scenario = Scenario(name=top['name'], duration_s=top['duration_s'],
                        control_rate_hz=top['control_rate_hz'],
                        unbounded_commands=top['unbounded_commands'],
                        tracking_mode=top['tracking_mode'], path=sections['path'],
                        vehicle=vehicle, sim=sim, controller=sections['controller'],
                        windows=windows, source=source,
                        controller_model={k: sections['controller'][k] for k in explicit_model})
    for section, build in (('vehicle', scenario.vehicle_config),
                           ('path', scenario.vineyard_config), ('path', scenario.reference),
                           ('sim', scenario.sim_config),
                           ('controller', scenario.controller_config)):
        try:
            build()
        except ValueError as exc:
            raise ScenarioError(f'{section}.{exc}') from exc
    if problem := physics_step_problem(scenario.sim['physics_dt_s'], scenario.period_s,
                                       'the control period 1/control_rate_hz'):
        raise ScenarioError(f'sim.{problem}')
    return scenario


def _given_sections(data: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Each section as given (controller names dotted)."""
    given: dict[str, dict[str, Any]] = {}
    for name in section_defaults():
        value = data.get(name) or {}
        if not isinstance(value, Mapping):
            raise ScenarioError(f'{name}: must be a mapping, got {value!r}')
        given[name] = dict(value)
    given['controller'] = dotted_parameters(given['controller'])  # nested or dotted → dotted
    return given


def _slip_profile(value: Any) -> str:
    """``sim.slip_profile`` (a YAML list of segments or the node's string) → the string.

    ScenarioError naming the segment and field when a segment is bad.
    """
    try:
        return format_slip_profile(parse_slip_profile(value))
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f'sim.{exc}') from exc



def _windows(analysis: Any) -> dict[str, tuple[float, float]]:
    if not isinstance(analysis, Mapping):
        raise ScenarioError(f'analysis: must be a mapping, got {analysis!r}')
    unknown = sorted(set(analysis) - {'windows'})
    if unknown:
        raise ScenarioError(f'analysis.{unknown[0]}: unknown key (known: windows)')
    out = {}
    for name, value in (analysis.get('windows') or {}).items():
        if (not isinstance(value, Sequence) or len(value) != 2
                or not all(isinstance(v, int | float) for v in value) or value[1] <= value[0]):
            raise ScenarioError(f'analysis.windows.{name}: expected [t0_s, t1_s] with '
                                f't1_s > t0_s, got {value!r}')
        out[str(name)] = (float(value[0]), float(value[1]))
    return out


def read_yaml(file_path: str | Path) -> dict[str, Any]:
    """The ``scenario:`` mapping of a YAML file (ScenarioError if missing or malformed)."""
    p = Path(file_path)
    if not p.is_file():
        raise ScenarioError(f'{p}: scenario file not found')
    try:
        doc = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise ScenarioError(f'{p}: not valid YAML: {exc}') from exc
    if not isinstance(doc, Mapping) or 'scenario' not in doc:
        raise ScenarioError(f'{p}: expected a top-level "scenario:" mapping')
    unknown = sorted(set(doc) - {'scenario'})
    if unknown:
        raise ScenarioError(f'{p}: unknown top-level key(s) {", ".join(unknown)}')
    body = doc['scenario'] or {}
    if not isinstance(body, Mapping):
        raise ScenarioError(f'{p}: the scenario must be a mapping, got {type(body).__name__}')
    return dict(body)


def _resolve_files(body: dict[str, Any], base: Path) -> dict[str, Any]:
    """A file's relative ``path.waypoints_file`` / ``path.bag`` made relative to its folder."""
    section = body.get('path')
    if isinstance(section, Mapping):
        section = dict(section)
        for key in ('waypoints_file', 'bag'):
            value = section.get(key)
            if isinstance(value, str) and value and not Path(value).is_absolute():
                section[key] = str(base / value)
        body = {**body, 'path': section}
    return body


def load_scenario(files: Sequence[str | Path], overrides: Mapping[str, Any] | None = None
                  ) -> Scenario:
    """Load one or more scenario files (later ones override) and dotted-key overrides."""
    data: dict[str, Any] = {}
    for file_path in files:
        data = merge(data, _resolve_files(read_yaml(file_path), Path(file_path).parent))
    if overrides:
        data = merge(data, dotted_to_nested(overrides))
    return build_scenario(data, ' + '.join(str(f) for f in files) or '<defaults>')


def default_scenario_file(name: str = 'vineyard.yaml') -> Path:
    """A scenario shipped in config/ (source tree or the installed share directory)."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parent / 'config' / name,
                      here.parents[3] / 'share' / 'adp_tracker' / 'config' / name
                      if len(here.parents) > 3 else None):
        if candidate is not None and candidate.is_file():
            return candidate
    try:
        from ament_index_python.packages import get_package_share_directory
        candidate = Path(get_package_share_directory('adp_tracker')) / 'config' / name
        if candidate.is_file():
            return candidate
    except (ImportError, LookupError):
        pass
    raise ScenarioError(f'{name}: not found in config/ or the installed share directory')
