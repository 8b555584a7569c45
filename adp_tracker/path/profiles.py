"""Time profiles s(t) of a reference path (ROS-free): speed knots or pose stamps.

Both answer (:class:`TimeProfile`): s [m] and v = ds/dt [m/s] at a time t [s] inside the
schedule, and the first arrival time at an arc length.
"""

from __future__ import annotations

import bisect
import math
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

__all__ = ['SpeedProfile', 'StampProfile', 'TimeProfile']


class TimeProfile(Protocol):
    """What :class:`~adp_tracker.path.ReferencePath` needs of a time profile."""

    @property
    def t_start(self) -> float:
        """When the schedule starts [s]."""
        ...

    @property
    def t_end(self) -> float:
        """When the schedule ends [s]."""
        ...

    def at(self, t: float) -> tuple[float, float]:
        """(s, v) at time t inside [t_start, t_end)."""
        ...

    def time_of(self, s: float) -> tuple[float, float]:
        """(t, v) at the first arrival at arc length s."""
        ...


class _KnotProfile:
    """Knots t_k [s], s_k [m], v_k [m/s]; :meth:`time_of` outside the knots, the rest per kind."""

    t: list[float]
    s: list[float]
    v: list[float]

    def time_of(self, s: float) -> tuple[float, float]:
        """(t, v) at the first arrival at arc length s."""
        if s <= self.s[0]:
            return self.t[0], self.v[0]
        k = bisect.bisect_left(self.s, s) - 1
        if k >= len(self.s) - 1:
            return self.t[-1], 0.0
        return self._time_in(k, s)

    def _time_in(self, k: int, s: float) -> tuple[float, float]:
        """(t, v) at the first arrival at s inside knot interval k."""
        raise NotImplementedError


class SpeedProfile(_KnotProfile):
    """s(t) piecewise with constant acceleration between knots (t_k, s_k, v_k, a_k)."""

    def __init__(self, t: list[float], s: list[float], v: list[float], a: list[float]) -> None:
        self.t, self.s, self.v, self.a = t, s, v, a
        self.t_start, self.t_end = t[0], t[-1]

    @classmethod
    def from_speeds(cls, t_start: float, s_knots: list[float],
                    v_knots: list[float]) -> SpeedProfile:
        """Speed v_k at s_k, constant acceleration in between (v linear in t)."""
        t, a = [t_start], []
        for k in range(len(s_knots) - 1):
            ds = s_knots[k + 1] - s_knots[k]
            v0, v1 = v_knots[k], v_knots[k + 1]
            if abs(v1 - v0) < 1e-12:
                a.append(0.0)
                t.append(t[-1] + ds / v0)
            else:
                acc = (v1 * v1 - v0 * v0) / (2.0 * ds)
                a.append(acc)
                t.append(t[-1] + (v1 - v0) / acc)
        a.append(0.0)
        return cls(t, list(s_knots), list(v_knots), a)

    def at(self, t: float) -> tuple[float, float]:
        """(s, v) at time t inside [t_start, t_end)."""
        k = bisect.bisect_right(self.t, t) - 1
        tau = t - self.t[k]
        v, a = self.v[k], self.a[k]
        return self.s[k] + v * tau + 0.5 * a * tau * tau, v + a * tau

    def s_many(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """Arc lengths at times ``t`` (each in [t_start, t_end)): ``at(t)[0]`` each, exactly."""
        k = np.searchsorted(np.asarray(self.t), t, side='right') - 1
        tau = t - np.asarray(self.t)[k]
        v, a = np.asarray(self.v)[k], np.asarray(self.a)[k]
        return np.asarray(np.asarray(self.s)[k] + v * tau + 0.5 * a * tau * tau, dtype=np.float64)

    def _time_in(self, k: int, s: float) -> tuple[float, float]:
        ds = s - self.s[k]
        v, a = self.v[k], self.a[k]
        if a == 0.0:
            tau = ds / v if v > 0.0 else 0.0
        else:
            tau = (-v + math.sqrt(max(v * v + 2.0 * a * ds, 0.0))) / a
        return self.t[k] + tau, v + a * tau


class StampProfile(_KnotProfile):
    """s(t) through stamped poses: monotone cubic Hermite (Fritsch–Carlson knot speeds).

    Exact for constant speed, within ~1e-5 m of a constant-acceleration ramp sampled every
    5 cm, speed continuous; waits (repeated positions) stay waits.
    """

    def __init__(self, t: NDArray[np.float64], s: NDArray[np.float64]) -> None:
        dt = np.diff(t)
        m = np.diff(s) / dt
        d = np.empty(len(t))
        d[0], d[-1] = m[0], m[-1]
        if len(m) > 1:
            h0, h1, m0, m1 = dt[:-1], dt[1:], m[:-1], m[1:]
            w1, w2 = 2.0 * h1 + h0, h1 + 2.0 * h0
            with np.errstate(divide='ignore', invalid='ignore'):
                hm = (w1 + w2) / (w1 / m0 + w2 / m1)
            d[1:-1] = np.where((m0 > 0.0) & (m1 > 0.0), hm, 0.0)
        self.t: list[float] = t.tolist()
        self.s: list[float] = s.tolist()
        self.v: list[float] = d.tolist()
        self.t_start, self.t_end = self.t[0], self.t[-1]

    def _eval(self, k: int, tau: float) -> tuple[float, float]:
        h = self.t[k + 1] - self.t[k]
        u = tau / h
        u2, u3 = u * u, u * u * u
        s0, s1, v0, v1 = self.s[k], self.s[k + 1], self.v[k], self.v[k + 1]
        s = ((2 * u3 - 3 * u2 + 1) * s0 + (u3 - 2 * u2 + u) * h * v0
             + (-2 * u3 + 3 * u2) * s1 + (u3 - u2) * h * v1)
        v = ((6 * u2 - 6 * u) * (s0 - s1) / h + (3 * u2 - 4 * u + 1) * v0
             + (3 * u2 - 2 * u) * v1)
        return s, v

    def at(self, t: float) -> tuple[float, float]:
        """(s, v) at time t inside [t_start, t_end)."""
        ts = self.t
        k = bisect.bisect_right(ts, t) - 1
        k = len(ts) - 2 if k > len(ts) - 2 else k
        return self._eval(k, t - ts[k])

    def s_many(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """Arc lengths at the times ``t`` (each in [t_start, t_end)): ``at(t)[0]`` each, exactly.

        The Hermite form of :meth:`_eval`, term by term in the same order.
        """
        knots = np.asarray(self.t)
        k = np.minimum(np.searchsorted(knots, t, side='right') - 1, len(self.t) - 2)
        s_k, v_k = np.asarray(self.s), np.asarray(self.v)
        h = knots[k + 1] - knots[k]
        u = (t - knots[k]) / h
        u2, u3 = u * u, u * u * u
        s0, s1, v0, v1 = s_k[k], s_k[k + 1], v_k[k], v_k[k + 1]
        return np.asarray((2 * u3 - 3 * u2 + 1) * s0 + (u3 - 2 * u2 + u) * h * v0
                          + (-2 * u3 + 3 * u2) * s1 + (u3 - u2) * h * v1, dtype=np.float64)

    def _time_in(self, k: int, s: float) -> tuple[float, float]:
        h = self.t[k + 1] - self.t[k]
        lo, hi = 0.0, h
        tau = h * (s - self.s[k]) / (self.s[k + 1] - self.s[k])
        for _ in range(60):  # safeguarded Newton on the monotone cubic
            val, v = self._eval(k, tau)
            f = val - s
            if abs(f) < 1e-12:
                break
            if f > 0.0:
                hi = tau
            else:
                lo = tau
            nxt = tau - f / v if v > 0.0 else -1.0
            tau = nxt if lo < nxt < hi else 0.5 * (lo + hi)
        return self.t[k] + tau, self._eval(k, tau)[1]
