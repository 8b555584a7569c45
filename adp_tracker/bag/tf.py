"""The robot's pose from /tf: PARENT → CHILD composed along the transform tree (planar).

Field bags often carry the pose only as transforms (``map → odom`` from localization,
``odom → base_link`` from odometry, or ``map → base_link`` directly). :func:`find_chain`
finds the edges linking two frames (through their common ancestor, inverting edges walked
upwards); :func:`compose` evaluates the chain at the samples of its busiest dynamic edge
(the *driver*): other dynamic edges are interpolated linearly there (held after their last
sample; samples before their first are dropped, as tf refuses to extrapolate), static ones
(/tf_static) are constant. Only x, y and yaw are used (the robot moves in the plane). A
fleet's frames carry a prefix (``robot1/odom`` → ``robot1/base_link``, the simulator's
``frame_prefix``): a frame named without it is found behind the one prefix the bag has.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
import math

import numpy as np

from adp_tracker.bag.cdr import TransformRow
from adp_tracker.bag.errors import BagError
from adp_tracker.ros import msgconv

__all__ = ['Edge', 'PoseSamples', 'TfChain', 'collect_edges', 'compose', 'find_chain',
           'prefixed_frame']

Edge = tuple[str, str]
"""(parent frame, child frame)."""


@dataclass(frozen=True)
class PoseSamples:
    """Planar poses (one edge's transforms, or odometry) in reading order, with their origin."""

    t_s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    seq: np.ndarray      # reading position of the /tf message carrying each sample
    log_ns: np.ndarray   # its log time [ns]
    static: bool

    def select(self, keep: np.ndarray) -> PoseSamples:
        """The samples where ``keep`` is True (a static edge keeps all)."""
        if self.static:
            return self
        return PoseSamples(self.t_s[keep], self.x[keep], self.y[keep], self.yaw[keep],
                           self.seq[keep], self.log_ns[keep], False)


def collect_edges(tf: Iterable[tuple[int, int, list[TransformRow]]],
                  static: Iterable[tuple[int, int, list[TransformRow]]] = ()
                  ) -> dict[Edge, PoseSamples]:
    """Every edge of ``tf`` and ``tf_static`` messages ``(seq, log ns, transforms)``."""
    rows: dict[tuple[Edge, bool], list[tuple[float, float, float, float, int, int]]] = {}
    for is_static, messages in ((False, tf), (True, static)):
        for seq, log_ns, transforms in messages:
            for stamp_ns, parent, child, x, y, yaw in transforms:
                rows.setdefault(((parent, child), is_static), []).append(
                    (msgconv.ns_to_s(stamp_ns), x, y, yaw, seq, log_ns))
    out: dict[Edge, PoseSamples] = {}
    for (edge, is_static), samples in rows.items():
        if edge in out:  # on /tf and /tf_static: the moving one counts
            continue
        arr = np.array([s[:4] for s in samples], dtype=float)
        ints = np.array([s[4:] for s in samples], dtype=np.int64)
        out[edge] = PoseSamples(arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3], ints[:, 0],
                                ints[:, 1], is_static)
    return out


@dataclass(frozen=True)
class TfChain:
    """The edges from ``parent`` to ``child``: (edge, +1 forward / -1 inverted), in order."""

    parent: str
    child: str
    steps: tuple[tuple[Edge, int], ...]
    driver: Edge

    def describe(self) -> str:
        """E.g. ``map → odom → base_link``."""
        frames = [self.parent]
        for (p, c), sign in self.steps:
            frames.append(c if sign > 0 else p)
        return ' → '.join(frames)


def _ancestors(frame: str, parent_of: Mapping[str, str]) -> list[str]:
    out = [frame]
    while out[-1] in parent_of and parent_of[out[-1]] not in out:
        out.append(parent_of[out[-1]])
    return out


def prefixed_frame(frames: Iterable[str], name: str) -> str:
    """``name`` if among ``frames``, else the one ``<prefix>/name`` (a fleet's robot1/odom).

    ``name`` itself when neither is there (the chain search then names the frames); BagError
    when several robots' frames are (``--pose-from-tf`` chooses).
    """
    frames = sorted(frames)
    if name in frames:
        return name
    hits = [f for f in frames if f.endswith('/' + name)]
    if len(hits) > 1:
        raise BagError(f'/tf holds {name} of several robots ({", ".join(hits)}): choose one '
                       f'with --pose-from-tf PARENT CHILD (e.g. --pose-from-tf '
                       f'{hits[0][:-len(name)]}odom {hits[0]})')
    return hits[0] if hits else name


def find_chain(edges: Mapping[Edge, PoseSamples], parent: str, child: str) -> TfChain:
    """The chain of ``edges`` from ``parent`` to ``child``; BagError naming the frames if none.

    ``parent`` '' = ``map`` if it links to ``child``, else ``odom``. A frame not in the bag is
    looked for behind a prefix (``base_link`` → the one ``robot1/base_link``; the parent
    guesses then behind the child's prefix: ``robot1/map``, ``robot1/odom``).
    """
    parent_of: dict[str, str] = {}
    for (p, c), _ in sorted(edges.items(), key=lambda e: e[1].t_s.size):
        parent_of[c] = p  # a frame with two parents: the busier edge wins
    frames = sorted({f for edge in edges for f in edge})
    child = prefixed_frame(parent_of, child)   # among the frames that have a parent
    prefix = child[:child.rindex('/') + 1] if '/' in child else ''
    if parent:
        parent = prefixed_frame(frames, parent)
    else:
        for guess in (f'{prefix}map', f'{prefix}odom', 'map', 'odom'):
            if guess in frames and guess in _ancestors(child, parent_of):
                parent = guess
                break
        else:
            raise BagError(f'no odometry topic, and /tf links neither map nor odom to {child} '
                           f'(frames: {", ".join(frames)}); use --pose-from-tf PARENT CHILD')
    up_child, up_parent = _ancestors(child, parent_of), _ancestors(parent, parent_of)
    common = next((f for f in up_child if f in up_parent), None)
    if child not in frames or parent not in frames or common is None:
        raise BagError(f'/tf has no transform chain {parent} → {child} (frames: '
                       f'{", ".join(frames) or "none"})')
    steps: list[tuple[Edge, int]] = []
    for f in up_parent[:up_parent.index(common)]:
        steps.append(((parent_of[f], f), -1))
    for f in reversed(up_child[:up_child.index(common)]):
        steps.append(((parent_of[f], f), +1))
    dynamic = [edge for edge, _ in steps if not edges[edge].static]
    if not dynamic:
        raise BagError(f'/tf: {parent} → {child} is static (only /tf_static): no motion')
    driver = max(dynamic, key=lambda e: edges[e].t_s.size)
    return TfChain(parent, child, tuple(steps), driver)


def _at(samples: PoseSamples, t_s: np.ndarray) -> tuple[np.ndarray, ...]:
    """x, y, yaw of an edge at ``t_s`` (static: constant; NaN before its first sample)."""
    if samples.static:
        return tuple(np.full(t_s.size, v[-1]) for v in (samples.x, samples.y, samples.yaw))
    order = np.argsort(samples.t_s, kind='stable')
    t, yaw = samples.t_s[order], np.unwrap(samples.yaw[order])
    out = [np.interp(t_s, t, v) for v in (samples.x[order], samples.y[order], yaw)]
    early = t_s < t[0]
    for v in out:
        v[early] = math.nan
    return tuple(out)


def compose(chain: TfChain, edges: Mapping[Edge, PoseSamples]) -> tuple[PoseSamples, int]:
    """The pose ``chain.parent`` → ``chain.child`` at the driver's samples (in their order).

    Returns the pose as :class:`PoseSamples` (the driver's stamps, seq and log times; yaw
    not wrapped) and the number of driver samples dropped because another edge had no
    transform yet. One forward edge gives its own values unchanged.
    """
    drv = edges[chain.driver]
    t = drv.t_s
    x, y, th = np.zeros(t.size), np.zeros(t.size), np.zeros(t.size)
    for edge, sign in chain.steps:
        ex, ey, eth = (drv.x, drv.y, drv.yaw) if edge == chain.driver else _at(edges[edge], t)
        if sign < 0:  # the inverse transform
            c, s = np.cos(eth), np.sin(eth)
            ex, ey, eth = -c * ex - s * ey, s * ex - c * ey, -eth
        c, s = np.cos(th), np.sin(th)
        x, y, th = x + c * ex - s * ey, y + s * ex + c * ey, th + eth
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(th)
    pose = PoseSamples(t[ok], x[ok], y[ok], th[ok], drv.seq[ok], drv.log_ns[ok], False)
    return pose, int(np.sum(~ok))
