"""The one exception of the path package (ROS-free)."""

from __future__ import annotations

__all__ = ['PathError']


class PathError(ValueError):
    """A path that cannot be built or used (empty, NaN, stamps going backwards, cusps...)."""
