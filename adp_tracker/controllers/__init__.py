"""Tracking controllers behind one protocol, and their nested configuration (ROS-free).

- ``robust_adp`` (default), ``frozen_adp``: :mod:`~adp_tracker.controllers.robust_adp`
- ``paper_adp``: :mod:`~adp_tracker.controllers.paper_adp`
- ``pure_pursuit``, ``stanley``: :mod:`~adp_tracker.controllers.pure_pursuit`,
  :mod:`~adp_tracker.controllers.stanley` (``geometric.slip_compensation``: the slip
  observer's crab correction, off by default)
- ``rpp`` (regulated pure pursuit), ``lqr_i`` (LQR with integral action), ``mpc`` (LTV-MPC,
  OSQP; an optional dependency, imported when an ``mpc`` is made):
  :mod:`~adp_tracker.controllers.rpp`, :mod:`~adp_tracker.controllers.lqr_i`,
  :mod:`~adp_tracker.controllers.mpc` — the comparison of docs/comparison.md

``make_controller(ControllerConfig.from_mapping({...}))`` builds any of them; every controller
implements :class:`TrackingController`. A controller of one's own (``package.module:Class``)
subclasses :class:`ControllerBase` and declares its settings as a :class:`PluginSettings`
(:mod:`~adp_tracker.controllers.plugins`, docs/plugins.md). See docs/controller.md.
"""

from adp_tracker.controllers.api import (
    STATUS_FINISHED,
    STATUS_NO_PATH,
    STATUS_SATURATED,
    STATUS_SLIP_BEYOND_STEERING,
    STATUS_STALE_ODOMETRY,
    STATUS_TRACKING,
    STATUSES,
    ControlOutput,
    TrackingController,
)
from adp_tracker.controllers.base import ControllerBase
from adp_tracker.controllers.config import (
    ADP_CONTROLLERS,
    CONTROLLERS,
    PARAMETER_SPECS,
    SETTING_DEFAULTS,
    ControllerConfig,
    CriticSettings,
    FinishSettings,
    GeometricSettings,
    LqrISettings,
    MpcSettings,
    PaperSettings,
    ParameterSpec,
    ParameterValue,
    PluginSettings,
    PurePursuitSettings,
    RobustSettings,
    RppSettings,
    StanleySettings,
    dotted_parameters,
    plugin_parameter_specs,
    setting_defaults,
)
from adp_tracker.controllers.factory import make_controller
from adp_tracker.controllers.lqr_i import LqrIController
from adp_tracker.controllers.observed import CrabFeedForward, ObservedController, crab_feed_forward
from adp_tracker.controllers.paper_adp import PAPER_W0, PaperAdpController
from adp_tracker.controllers.pure_pursuit import PurePursuitController
from adp_tracker.controllers.robust_adp import RobustAdpController, riccati_warm_start
from adp_tracker.controllers.rpp import RegulatedPurePursuitController
from adp_tracker.controllers.stanley import StanleyController

__all__ = ['ADP_CONTROLLERS', 'CONTROLLERS', 'PAPER_W0', 'PARAMETER_SPECS', 'SETTING_DEFAULTS',
           'STATUSES', 'STATUS_FINISHED', 'STATUS_NO_PATH',
           'STATUS_SATURATED', 'STATUS_SLIP_BEYOND_STEERING', 'STATUS_STALE_ODOMETRY',
           'STATUS_TRACKING',
           'ControlOutput', 'ControllerBase', 'ControllerConfig', 'CrabFeedForward',
           'CriticSettings',
           'FinishSettings', 'GeometricSettings', 'LqrIController', 'LqrISettings',
           'MpcSettings', 'ObservedController', 'PaperAdpController', 'PaperSettings',
           'ParameterSpec', 'ParameterValue', 'PluginSettings', 'PurePursuitController',
           'PurePursuitSettings', 'RegulatedPurePursuitController',
           'RobustAdpController', 'RobustSettings', 'RppSettings', 'StanleyController',
           'StanleySettings', 'TrackingController', 'crab_feed_forward',
           'dotted_parameters', 'make_controller', 'plugin_parameter_specs',
           'riccati_warm_start', 'setting_defaults']
