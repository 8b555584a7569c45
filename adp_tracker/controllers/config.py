"""The controllers' configuration: one frozen, validated tree of sections (ROS-free).

Dotted names address every setting (``critic.eta``, ``model.limits.steer_max_rad``); they are
the controller node's parameter names and the keys of a scenario's ``controller:`` section.
:meth:`ControllerConfig.from_mapping` reads nested mappings, dotted keys or a mix;
:meth:`ControllerConfig.to_parameters` gives the dotted names back. :data:`PARAMETER_SPECS`
describes each (unit, range, choices).

Empty lists / 'default' mean "the formulation's default" (paper: Eq. 29; robust: see
``robust_adp.ROBUST_Q_DIAG`` / ``ROBUST_R_DIAG`` and the Riccati warm start).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
import math
from types import MappingProxyType

import numpy as np

from adp_tracker.controllers.approach import ApproachSettings
from adp_tracker.controllers.baseline_settings import (
    SLIP_COMPENSATIONS,
    LqrISettings,
    MpcSettings,
    RppSettings,
)
from adp_tracker.controllers.critic import BOUND_MODES, NORMALIZATIONS
from adp_tracker.controllers.learning import LearningSettings
from adp_tracker.controllers.learning_guard import LearningGuardSettings
from adp_tracker.controllers.plugins import (
    PLUGIN_PATTERN,
    PluginSettings,
    is_plugin,
    load_plugin,
    settings_class,
)
from adp_tracker.controllers.preview import PreviewSettings
from adp_tracker.controllers.slip_observer import OBSERVER_FRAMES
from adp_tracker.controllers.state_estimator import EstimatorSettings
from adp_tracker.core.settings import (
    SPEC_KEY,
    CheckedSection,
    ConfigSection,
    FieldSpec,
    SettingValue,
    check_fields,
    coerce,
    dotted_items,
    flatten,
    leaf_fields,
    rebuild,
    setting,
)
from adp_tracker.core.vehicle import VehicleConfig

__all__ = ['ADP_CONTROLLERS', 'CONTROLLERS', 'FILTER_INITS', 'PARAMETER_SPECS', 'WARM_STARTS',
           'POLICY_INPUT_MATRICES', 'SETTING_DEFAULTS', 'SLIP_COMPENSATIONS', 'ControllerConfig',
           'CriticSettings', 'FinishSettings', 'GeometricSettings', 'LqrISettings',
           'MpcSettings', 'PaperSettings', 'ParameterSpec', 'ParameterValue', 'PluginSettings',
           'PreviewSettings', 'PurePursuitSettings', 'RobustSettings', 'RppSettings',
           'StanleySettings', 'dotted_parameters', 'plugin_parameter_specs', 'setting_defaults']

CONTROLLERS = ('robust_adp', 'paper_adp', 'frozen_adp', 'pure_pursuit', 'stanley', 'mpc',
               'lqr_i', 'rpp')
ADP_CONTROLLERS = ('robust_adp', 'paper_adp', 'frozen_adp')
FILTER_INITS = ('default', 'paper', 'zero')
#: robust_adp's critic warm starts (docs/controller.md, "Learning guard"): the Riccati solution,
#: it scaled by critic.warm_start_scale, the Riccati solution of a wrong model (design speed
#: and wheelbase critic.warm_start_*), all zero, the identity (diagonal weights 1)
WARM_STARTS = ('riccati', 'scaled', 'wrong_model', 'zero', 'identity')
POLICY_INPUT_MATRICES = ('crab', 'exact')

#: a setting as a ROS parameter value (lists of numbers instead of tuples)
ParameterValue = bool | int | float | str | list[float]


@dataclass(frozen=True)
class CriticSettings(CheckedSection):
    """The critic V̂ = Ŵᵀφ(e) and its adaptive law (paper Eq. 13–24, 29) as the ADP use it."""

    q_diag: tuple[float, ...] = setting(
        (), 'state weights Q (diagonal, 4 entries; [] = formulation default)', '-',
        min_value=0.0, lengths=(0, 4))
    r_diag: tuple[float, ...] = setting(
        (), 'input weights R (diagonal, 2 entries; [] = formulation default)', '-',
        min_value=0.0, min_exclusive=True, lengths=(0, 2))
    gamma: float = setting(0.5, 'discount rate γ of the value function (Eq. 6, 16)', '1/s',
                           min_value=0.0, finite=True)
    attenuation: float = setting(
        0.0, 'H∞ attenuation level of the worst-case disturbance (Eq. 11/15; 0 = gamma)', '-',
        min_value=0.0, finite=True)
    eta: float = setting(100.0, 'forgetting rate η of the filtered regressors E, O (Eq. 19-20)',
                         '1/s', min_value=0.0, finite=True)
    xi: float = setting(50.0, 'learning gain ξ of the weight law (Eq. 24)', '-', min_value=0.0,
                        finite=True)
    w0: tuple[float, ...] = setting(
        (), 'initial critic weights Ŵ(0), 10 entries ([] = formulation default)', '-',
        lengths=(0, 10))
    filter_init: str = setting(
        'default', "initial filters E(0), O(0): default = the formulation's, paper = I and 1 "
        '(Eq. 29), zero', choices=FILTER_INITS)
    bound_mode: str = setting('zero', 'uncertainty-bound term γ_z²(e) of Eq. 17',
                              choices=BOUND_MODES)
    bound_coeff: float = setting(0.0, 'coefficient of the bound term (constant or ·‖e‖²)', '-',
                                 min_value=0.0, finite=True)
    weight_norm_max: float = setting(
        1.0e4, 'critic weights above this norm are reset to the warm start', '-',
        min_value=0.0, min_exclusive=True)
    adaptation_enabled: bool = setting(True, 'learn online (false = frozen critic)')
    adapt_when_saturated: bool = setting(False, 'robust: learn also on saturated steps')
    require_positive_definite: bool = setting(
        True, 'robust: skip updates that would make V̂ indefinite')
    adapt_error_norm_max: float = setting(
        math.inf, 'robust: learn only while ‖e‖ is below this (the compact set Ω)', '-',
        min_value=0.0, min_exclusive=True)
    normalization: str = setting('none', 'divide A, B by ‖e‖² + floor² (error_norm) or not',
                                 choices=NORMALIZATIONS)
    normalization_floor_m: float = setting(0.01, 'floor of the error normalization', 'm',
                                           min_value=0.0, min_exclusive=True)
    warm_start: str = setting(
        'riccati', 'robust: the critic warm start when w0 is [] (riccati, scaled = riccati x '
        'warm_start_scale, wrong_model = riccati of warm_start_design_speed_m_s and '
        'warm_start_wheelbase_m, zero, identity)', choices=WARM_STARTS)
    warm_start_scale: float = setting(1.0, 'robust: factor of the scaled warm start', '-',
                                      min_value=0.0, min_exclusive=True, finite=True)
    warm_start_design_speed_m_s: float = setting(
        1.0, 'robust: design speed of the wrong_model warm start', 'm/s', min_value=0.0,
        min_exclusive=True, finite=True)
    warm_start_wheelbase_m: float = setting(
        1.2, 'robust: wheelbase of the wrong_model warm start', 'm', min_value=0.0,
        min_exclusive=True, finite=True)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.w0 and np.linalg.norm(self.w0) > self.weight_norm_max:
            raise ValueError('w0: norm is above weight_norm_max')
        if self.w0 and self.warm_start != 'riccati':
            raise ValueError(f'warm_start: {self.warm_start!r} and an explicit w0 both name '
                             'the warm start; give one')


@dataclass(frozen=True)
class RobustSettings(CheckedSection):
    """The robust formulation: warm start, slip observer, policy input matrix, turn margin."""

    design_speed_m_s: float = setting(
        0.5, 'speed of the linearization used for the Riccati warm start (before a path, or '
        'always with design_speed_from_path false)', 'm/s', min_value=0.0, min_exclusive=True)
    design_speed_from_path: bool = setting(
        True, "robust: the Riccati warm start (riccati, scaled) at the path's top sustained "
        'speed (the 95th percentile of its schedule speed over time) instead of '
        'design_speed_m_s')
    design_for_crab: bool = setting(
        True, 'robust: the Riccati warm start (riccati, scaled) linearized at the crab angle '
        'the slip estimate asks for, designed again as the crab changes (false: at no crab, '
        'the design before 2026-12-25; docs/controller.md)')
    design_crab_rate_rad_s: float = setting(
        0.3, 'robust: how fast the crab of design_for_crab follows the feed-forward crab',
        'rad/s', min_value=0.0, min_exclusive=True, finite=True)
    design_crab_lever: float = setting(
        0.5, "robust: share of the speed's lever across the path, sin(crab), that "
        'design_for_crab assumes (1: a slip velocity that does not change with the speed, '
        '0: a slip angle, whose slip grows with the speed)', '-', min_value=0.0,
        max_value=1.0)
    design_lever_from_slip: bool = setting(
        True, 'robust: design_crab_lever times the share of the lateral slip that is no slip '
        "angle, told by the observer's yaw slip (a rear-axle slip angle β turns the robot by "
        'tan β / L per metre, a slip velocity not at all; false: design_crab_lever as given)')
    slip_compensation: str = setting(
        'observer', 'online slip estimate feeding the crab angle and speed',
        choices=SLIP_COMPENSATIONS)
    slip_observer_bandwidth_rad_s: float = setting(
        4.0, 'bandwidth of the position (velocity slip) observer; faster where the declared '
        'odometry noise (estimator.*) allows, up to slip_observer_bandwidth_max_rad_s',
        'rad/s', min_value=0.0, finite=True)
    slip_observer_bandwidth_max_rad_s: float = setting(
        16.0, 'top bandwidth of the position observer, with a perfect odometry (at most '
        '1/(2 T) at the control period T; below slip_observer_bandwidth_rad_s: no effect)',
        'rad/s', min_value=0.0, finite=True)
    steer_observer_bandwidth_rad_s: float = setting(
        5.0, 'bandwidth of the steering (steering-rate slip) observer', 'rad/s', min_value=0.0,
        finite=True)
    slip_max_m_s: float = setting(1.0, 'largest velocity slip the observer estimates', 'm/s',
                                  min_value=0.0, finite=True)
    policy_input_matrix: str = setting(
        'exact', 'input matrix g of the policy: at the heading error (exact) or at e_ψ (crab)',
        choices=POLICY_INPUT_MATRICES)
    turn_steer_margin: float = setting(
        0.85, "share of the steering limit the observer option's slip feed-forward (pure "
        'pursuit, Stanley, rpp, lqr_i, mpc) may take in a turn; robust_adp derives its own '
        '(turn_headroom_share)', '-', min_value=0.0, max_value=1.0, min_exclusive=True)
    turn_headroom_share: float = setting(
        0.75, "share of a turn's steering headroom (steering limit minus the path's own "
        'steering) the slip feed-forward may take on the path', '-', min_value=0.0,
        max_value=1.0)
    turn_headroom_share_off_path: float = setting(
        0.5, 'the same share at turn_headroom_off_path_m off the path and beyond (linear in '
        'between; a value above turn_headroom_share acts as turn_headroom_share): the '
        'feedback gets steering back to close the error', '-', min_value=0.0, max_value=1.0)
    turn_headroom_off_path_m: float = setting(
        0.2, 'distance to the path at which the feed-forward takes turn_headroom_share_off_path',
        'm', min_value=0.0, min_exclusive=True, finite=True)
    slip_frame: str = setting('body', 'frame the velocity slip is held constant in: body or '
                              'world', choices=OBSERVER_FRAMES)
    onset_from_estimator: bool = setting(
        True, 'robust: while the pose estimator detects a slip change, the slip observer takes '
        "the estimator's faster lateral-slip estimate (slip onsets)")


@dataclass(frozen=True)
class PaperSettings(CheckedSection):
    """The paper's formulation (``paper_adp``)."""

    apply_limits: bool = setting(False, 'apply the actuator limits (model.limits) to paper_adp')


@dataclass(frozen=True)
class FinishSettings(CheckedSection):
    """End of the path: stop at its end once the schedule is over, or after a timeout."""

    tolerance_m: float = setting(0.1, 'finished within this of the path end', 'm',
                                 min_value=0.0, min_exclusive=True)
    timeout_s: float = setting(10.0, 'stop this long after the schedule ended if no progress '
                               '(paper_adp: anyway)', 's',
                               min_value=0.0, finite=True)


@dataclass(frozen=True)
class GeometricSettings(CheckedSection):
    """Shared by pure pursuit and Stanley: steering servo and schedule-keeping speed."""

    steer_gain_1_s: float = setting(5.0, 'steering servo gain k_δ: δ̇ = k_δ·(δ_des − δ)', '1/s',
                                    min_value=0.0, min_exclusive=True, finite=True)
    speed_gain_1_s: float = setting(0.5, 'along-track gain k_v: v = v_d − k_v·e_along', '1/s',
                                    min_value=0.0, finite=True)
    slip_compensation: str = setting(
        'none', "pure pursuit, Stanley, rpp: the slip observer's crab correction (observer) or "
        'the textbook law (none)', choices=SLIP_COMPENSATIONS)


@dataclass(frozen=True)
class PurePursuitSettings(CheckedSection):
    """Pure pursuit: look-ahead l_d = lookahead_m + lookahead_gain_s·v_d."""

    lookahead_m: float = setting(0.8, 'pure pursuit look-ahead distance', 'm', min_value=0.0,
                                 min_exclusive=True, finite=True)
    lookahead_gain_s: float = setting(0.0, 'look-ahead growth with the reference speed', 's',
                                      min_value=0.0, finite=True)


@dataclass(frozen=True)
class StanleySettings(CheckedSection):
    """Stanley on the front axle: δ = δ_d − k_ψ·ψ − atan(k·e_f / (k_soft + v))."""

    cross_track_gain_1_s: float = setting(2.0, 'Stanley cross-track gain k', '1/s',
                                          min_value=0.0, finite=True)
    softening_m_s: float = setting(0.1, 'Stanley softening speed k_soft', 'm/s',
                                   min_value=0.0, min_exclusive=True, finite=True)
    heading_gain: float = setting(1.0, 'Stanley heading gain k_ψ', '-', min_value=0.0,
                                  finite=True)
    curvature_feedforward: bool = setting(
        True, "track the reference vehicle's front-axle path with δ_d (false = textbook)")


@dataclass(frozen=True)
class ControllerConfig:
    """Configuration of every controller: which one runs, its model of the robot, the sections.

    ``model`` is the controller's internal model of the robot (wheelbase, actuator limits).
    """

    controller: str = setting('robust_adp', 'which controller runs (or a plugin: '
                              'package.module:ClassName)', choices=CONTROLLERS,
                              also_pattern=PLUGIN_PATTERN.pattern)
    model: VehicleConfig = field(default_factory=VehicleConfig)
    critic: CriticSettings = field(default_factory=CriticSettings)
    robust: RobustSettings = field(default_factory=RobustSettings)
    paper: PaperSettings = field(default_factory=PaperSettings)
    finish: FinishSettings = field(default_factory=FinishSettings)
    geometric: GeometricSettings = field(default_factory=GeometricSettings)
    pure_pursuit: PurePursuitSettings = field(default_factory=PurePursuitSettings)
    stanley: StanleySettings = field(default_factory=StanleySettings)
    rpp: RppSettings = field(default_factory=RppSettings)
    lqr_i: LqrISettings = field(default_factory=LqrISettings)
    mpc: MpcSettings = field(default_factory=MpcSettings)
    learning: LearningSettings = field(default_factory=LearningSettings)
    learning_guard: LearningGuardSettings = field(default_factory=LearningGuardSettings)
    preview: PreviewSettings = field(default_factory=PreviewSettings)
    approach: ApproachSettings = field(default_factory=ApproachSettings)
    estimator: EstimatorSettings = field(default_factory=EstimatorSettings)
    #: a plugin's own settings (``plugin.*``: its ``Settings`` class; none for a built-in)
    plugin: PluginSettings = field(default_factory=PluginSettings)

    def __post_init__(self) -> None:
        check_fields(self)  # first: a bad 'controller' is named before the sections' types
        expected = PluginSettings
        if is_plugin(self.controller):
            # a plugin that cannot be used is refused now
            expected = settings_class(load_plugin(self.controller))
        if type(self.plugin) is PluginSettings and expected is not PluginSettings:
            object.__setattr__(self, 'plugin', expected())  # the plugin's defaults
        elif type(self.plugin) is not expected:
            raise ValueError(f'plugin: the settings of {type(self.plugin).__name__} do not '
                             f'belong to controller {self.controller!r}')
        for section in fields(self):  # every section is of its declared class
            cls = section.default_factory
            if isinstance(cls, type) and not isinstance(getattr(self, section.name), cls):
                raise ValueError(f'{section.name}: must be a {cls.__name__}, got '
                                 f'{getattr(self, section.name)!r}')

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]) -> ControllerConfig:
        """Build from nested mappings, dotted keys or a mix (e.g. ROS parameters, YAML).

        The same setting given twice (nested and dotted, after merging files) takes the later
        value. Unknown names raise ValueError naming them; lists become tuples, ints are
        accepted for floats; a bad value raises ValueError starting with its dotted name
        (``critic.eta: ...``).
        """
        given = dotted_parameters(values)
        name = str(coerce('controller', given.get('controller', SETTING_DEFAULTS['controller']),
                          SETTING_DEFAULTS['controller']))
        base = cls(controller=name)  # with the plugin's settings, if it is one
        defaults = setting_defaults(base)
        unknown = sorted(set(given) - set(defaults))
        if unknown:
            hint = ''
            if any(k.startswith('plugin.') for k in unknown):
                own = sorted(k for k in defaults if k.startswith('plugin.'))
                hint = (f' ({name} has the settings {", ".join(own) or "(none)"})'
                        if is_plugin(name) else ' (plugin.* settings are a plugin\'s)')
            raise ValueError(f'unknown controller parameter(s): {", ".join(unknown)}{hint}')
        coerced = {key: coerce(key, value, defaults[key]) for key, value in given.items()}
        return rebuild(base, coerced)

    def to_parameters(self) -> dict[str, ParameterValue]:
        """Every setting as dotted name → value, tuples as lists (the node's parameters)."""
        return {name: list(value) if isinstance(value, tuple) else value
                for name, value in flatten(self).items()}


#: every dotted setting → its default (lists as tuples)
SETTING_DEFAULTS: Mapping[str, SettingValue] = MappingProxyType(flatten(ControllerConfig()))


def setting_defaults(config: ControllerConfig) -> dict[str, SettingValue]:
    """The dotted settings of ``config``'s controller with their defaults (a plugin's too)."""
    return {**SETTING_DEFAULTS, **{f'plugin.{key}': value
                                   for key, value in flatten(type(config.plugin)()).items()}}


def dotted_parameters(values: Mapping[str, object]) -> dict[str, object]:
    """``values`` (nested or dotted names) as dotted name → value, not validated.

    Unknown names are kept as given; a later entry wins.
    """
    out: dict[str, object] = {}
    for name, value in dotted_items(values):
        out.pop(name, None)  # a later spelling of the same setting wins (and moves last)
        out[name] = value
    return out


@dataclass(frozen=True)
class ParameterSpec:
    """One dotted setting as a parameter: default, description, unit, range, choices.

    ``from_value`` / ``to_value`` are the inclusive numeric bounds (None: unbounded) for
    ``ros2 param describe``; ``field_spec`` is the exact rule (e.g. strictly > 0) that the
    configuration and the node's parameter check (:mod:`adp_tracker.core.settings`).
    """

    name: str
    default: ParameterValue
    summary: str
    unit: str = ''
    from_value: float | None = None
    to_value: float | None = None
    choices: tuple[str, ...] = ()
    field_spec: FieldSpec = FieldSpec('')

    @property
    def description(self) -> str:
        """The summary with its unit: 'forgetting rate η ... [1/s]'."""
        return f'{self.summary} [{self.unit}]' if self.unit else self.summary


#: what the ``model`` section's fields (adp_tracker.core.vehicle) mean, as a parameter
_MODEL_SPECS = {
    'model.wheelbase_m': FieldSpec('wheelbase L of the controller model', 'm', 0.0),
    'model.limits.steer_max_rad': FieldSpec(
        'steering angle limit |δ| of the controller model (.inf = none; < π/2)', 'rad', 0.0),
    'model.limits.steer_rate_max_rad_s': FieldSpec(
        'steering rate limit |δ̇| of the controller model (.inf = none)', 'rad/s', 0.0),
    'model.limits.speed_min_m_s': FieldSpec('lowest commanded speed (-.inf = none)', 'm/s'),
    'model.limits.speed_max_m_s': FieldSpec('highest commanded speed (.inf = none)', 'm/s'),
    'model.limits.accel_max_m_s2': FieldSpec(
        'largest speed-up of the command: |v| grows by at most this per second (braking toward '
        'zero is not limited; .inf = none); the governor enforces it', 'm/s^2', 0.0,
        min_exclusive=True),
}


def _parameter_specs(section: ConfigSection | None = None, prefix: str = ''
                     ) -> dict[str, ParameterSpec]:
    specs = {}
    for name, f, value in leaf_fields(ControllerConfig() if section is None else section,
                                      prefix):
        spec = f.metadata.get(SPEC_KEY, _MODEL_SPECS.get(name))
        if not isinstance(spec, FieldSpec):  # a new field in adp_tracker.core.vehicle: describe it
            raise RuntimeError(f'{name}: setting without a description in _MODEL_SPECS')
        default: ParameterValue = list(value) if isinstance(value, tuple) else value
        numeric = isinstance(value, float) and not isinstance(value, bool)
        specs[name] = ParameterSpec(
            name, default, spec.description, spec.unit,
            spec.min_value if numeric else None, spec.max_value if numeric else None,
            spec.choices, spec)
    return specs


#: every dotted setting → its :class:`ParameterSpec`, in declaration order
PARAMETER_SPECS: Mapping[str, ParameterSpec] = MappingProxyType(_parameter_specs())


def plugin_parameter_specs(controller: str) -> dict[str, ParameterSpec]:
    """The ``plugin.*`` settings of the controller named ``controller`` ({} for a built-in)."""
    if not is_plugin(controller):
        return {}
    return _parameter_specs(settings_class(load_plugin(controller))(), 'plugin.')
