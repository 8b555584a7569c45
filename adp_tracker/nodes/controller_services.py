"""The `controller` node's critic services: ``~/reset_critic`` and ``~/set_adaptation``.

A controller without a critic answers ``success: false`` and says the call does nothing.
"""

from __future__ import annotations

from collections.abc import Callable
import threading
from typing import Any

from std_srvs.srv import SetBool, Trigger

from adp_tracker.controllers import ControllerConfig, TrackingController
from adp_tracker.ros.workers import ThrottledLog

__all__ = ['CriticServices']


class CriticServices:
    """Mixin of :class:`~adp_tracker.nodes.controller.ControllerNode`: the service handlers.

    Uses the node's ``_lock``, ``controller``, ``config`` and ``_log``.
    """

    _lock: threading.RLock
    config: ControllerConfig
    _log: ThrottledLog

    @property
    def controller(self) -> TrackingController:
        """The node's controller."""
        raise NotImplementedError

    def _critic_call(self, response: Any, what: str, action: Callable[[], str]) -> Any:
        """Answer a critic service: ``action()``'s message, or that it does nothing."""
        with self._lock:
            response.success = bool(self.controller.weight_labels)
            response.message = action() if response.success else (
                f'{self.config.controller} has no critic: {what} does nothing')
        self._log('info' if response.success else 'warning', what, response.message)
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        def reset() -> str:
            self.controller.reset()
            return f'{self.config.controller}: critic reset to its warm start'
        return self._critic_call(response, 'reset_critic', reset)

    def _on_set_adaptation(self, request: SetBool.Request, response: SetBool.Response
                           ) -> SetBool.Response:
        def adapt() -> str:
            self.controller.set_adaptation(bool(request.data))
            return 'adaptation ' + ('resumed' if request.data else 'frozen')
        return self._critic_call(response, 'set_adaptation', adapt)
