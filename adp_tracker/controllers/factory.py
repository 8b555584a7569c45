"""``make_controller``: the controller a configuration names (ROS-free)."""

from __future__ import annotations

from adp_tracker.controllers.api import TrackingController
from adp_tracker.controllers.config import ControllerConfig
from adp_tracker.controllers.lqr_i import LqrIController
from adp_tracker.controllers.paper_adp import PaperAdpController
from adp_tracker.controllers.plugins import is_plugin, make_plugin
from adp_tracker.controllers.pure_pursuit import PurePursuitController
from adp_tracker.controllers.robust_adp import RobustAdpController
from adp_tracker.controllers.rpp import RegulatedPurePursuitController
from adp_tracker.controllers.stanley import StanleyController

__all__ = ['make_controller']


def make_controller(config: ControllerConfig | None = None) -> TrackingController:
    """The controller named by ``config.controller`` (default: ``robust_adp``), configured.

    ``package.module:ClassName`` builds a plugin (:mod:`adp_tracker.controllers.plugins`).
    """
    config = config or ControllerConfig()
    name = config.controller
    if name == 'paper_adp':
        return PaperAdpController(config)
    if name in ('robust_adp', 'frozen_adp'):
        return RobustAdpController(config)
    if name == 'pure_pursuit':
        return PurePursuitController(config)
    if name == 'stanley':
        return StanleyController(config)
    if name == 'rpp':
        return RegulatedPurePursuitController(config)
    if name == 'lqr_i':
        return LqrIController(config)
    if name == 'mpc':   # imported here: it needs the optional solver package (osqp)
        from adp_tracker.controllers.mpc import MpcController
        return MpcController(config)
    if is_plugin(name):
        return make_plugin(config)
    raise ValueError(f'controller: {name!r} is not one of the controllers')  # config refuses it
