"""Node helpers off the hot path: throttled logs and a latest-item worker thread."""

from __future__ import annotations

from collections.abc import Callable
import math
import threading
import time
from typing import Any, Generic, Protocol, TypeVar

__all__ = ['LatestWorker', 'ThrottledLog']

_T = TypeVar('_T')


class _Logger(Protocol):
    def info(self, message: str) -> Any: ...
    def warning(self, message: str) -> Any: ...
    def error(self, message: str) -> Any: ...


class ThrottledLog:
    """Log a message per ``key`` at most once every ``period_s`` of wall time.

    The next message logged for a key says how many were suppressed since the last one, so a
    warning raised every control step shows up every few seconds with its count.
    """

    def __init__(self, logger: _Logger, period_s: float = 5.0) -> None:
        self._logger = logger
        self._period_s = period_s
        self._lock = threading.Lock()
        self._last: dict[str, tuple[float, int]] = {}  # key -> (wall time, suppressed)

    def __call__(self, level: str, key: str, message: str) -> bool:
        """Log ``message`` at ``level`` (info, warning, error) unless throttled; True if logged."""
        now = time.monotonic()
        with self._lock:
            last, suppressed = self._last.get(key, (-math.inf, 0))
            if now - last < self._period_s:
                self._last[key] = (last, suppressed + 1)
                return False
            self._last[key] = (now, 0)
        if suppressed:
            message += f' ({suppressed} more like it in the last {now - last:.0f} s)'
        # one call site per severity: rclpy refuses a call site whose severity changes
        if level == 'error':
            self._logger.error(message)
        elif level == 'warning':
            self._logger.warning(message)
        else:
            self._logger.info(message)
        return True


class LatestWorker(Generic[_T]):
    """Runs ``job(item)`` in a background thread, on the latest submitted item only.

    An item submitted while the job runs waits; a newer one replaces it. ``job`` must not
    raise: an exception is passed to ``on_error`` and the next item is processed.
    """

    def __init__(self, job: Callable[[_T], None], on_error: Callable[[Exception], None],
                 name: str = 'worker') -> None:
        self._job, self._on_error, self._name = job, on_error, name
        self._lock = threading.Lock()
        self._pending: list[_T] = []
        self._thread: threading.Thread | None = None  # alive while there is work
        self._stopped = False

    def submit(self, item: _T) -> None:
        """Run the job on ``item`` soon, unless a newer item comes first."""
        with self._lock:
            if self._stopped:
                return
            self._pending[:] = [item]
            if self._thread is None:
                self._thread = threading.Thread(target=self._drain, name=self._name,
                                                daemon=True)
                self._thread.start()

    @property
    def idle(self) -> bool:
        """Nothing pending and the job not running."""
        with self._lock:
            return self._thread is None

    def stop(self, timeout_s: float = 5.0) -> None:
        """Drop what is pending; wait up to ``timeout_s`` for a running job to finish."""
        with self._lock:
            self._stopped = True
            self._pending.clear()
            thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout_s)

    def _drain(self) -> None:
        while True:
            with self._lock:
                if not self._pending:
                    self._thread = None
                    return
                item = self._pending.pop()
            try:
                self._job(item)
            except Exception as exc:  # noqa: BLE001  # the worker must outlive a bad item
                self._on_error(exc)
