"""Which topics of a bag hold the state, path, commands and steering: named, or found by type.

A field bag names its topics its own way (``/odometry/filtered``, ``/plan``, ``/ackermann_cmd``,
a joint called ``front_steer``). :class:`TopicMapping` is what the user names (``analyze
--odom TOPIC`` …); :func:`resolve_topics` fills in the rest from the bag's topic types,
preferring the usual names (this package's own first), and says what it chose and why
(:meth:`TopicChoice.describe`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Final

from adp_tracker.bag.errors import BagError, BagWarning, WarningCode
from adp_tracker.core import interfaces as itf

__all__ = ['CMD_TYPES', 'JOINT_TYPES', 'ODOM_TYPES', 'PATH_TYPES', 'PREFERRED_NAMES',
           'TF_TOPICS', 'TF_TYPE', 'ResolvedTopics', 'TopicChoice', 'TopicMapping',
           'joint_choice', 'resolve_topics']

ODOM_TYPES: Final = ('nav_msgs/msg/Odometry',)
PATH_TYPES: Final = ('nav_msgs/msg/Path',)
CMD_TYPES: Final = ('geometry_msgs/msg/Twist', 'geometry_msgs/msg/TwistStamped',
                    'ackermann_msgs/msg/AckermannDriveStamped',
                    'ackermann_msgs/msg/AckermannDrive')
JOINT_TYPES: Final = ('sensor_msgs/msg/JointState',)
ARRAY_TYPE: Final = 'std_msgs/msg/Float64MultiArray'
TF_TYPE: Final = 'tf2_msgs/msg/TFMessage'
TF_TOPICS: Final = ('tf', 'tf_static')

#: names tried first, in order, for a role not named by the user (then any topic of the type)
PREFERRED_NAMES: Final[dict[str, tuple[str, ...]]] = {
    'state': (itf.TOPIC_GROUND_TRUTH, 'odometry/filtered', itf.TOPIC_ODOM),
    'path': (itf.TOPIC_REFERENCE_PATH, 'plan'),
    'cmd': (itf.TOPIC_CMD_VEL, 'ackermann_cmd'),
    'joints': (itf.TOPIC_JOINT_STATES,),
}
_ROLE_TYPES: Final = {'state': ODOM_TYPES, 'path': PATH_TYPES, 'cmd': CMD_TYPES,
                      'joints': JOINT_TYPES}
_ROLE_TITLES: Final = {'state': 'odometry', 'path': 'path', 'cmd': 'commands',
                       'joints': 'joint states'}
_ROLE_OPTIONS: Final = {'state': '--odom', 'path': '--path', 'cmd': '--cmd',
                        'joints': '--joints'}
_ROLE_HINTS: Final = {'state': 'odom', 'path': 'plan', 'cmd': 'cmd', 'joints': 'joint'}


@dataclass(frozen=True)
class TopicMapping:
    """What the user named; ``None`` = found by type (see :func:`resolve_topics`).

    ``pose_from_tf`` = (parent frame, child frame): the state is that transform from /tf
    (and /tf_static) instead of an odometry topic. ``steer_joint``: the joint of the joint
    states that is the steering angle δ.
    """

    odom: str | None = None
    path: str | None = None
    cmd: str | None = None
    joints: str | None = None
    steer_joint: str | None = None
    pose_from_tf: tuple[str, str] | None = None

    def __post_init__(self) -> None:
        for name in ('odom', 'path', 'cmd', 'joints', 'steer_joint'):
            value = getattr(self, name)
            if value is not None and not value.strip('/ '):
                raise ValueError(f'{name}: an empty name, give a topic or leave it out')
        if self.pose_from_tf is not None:
            frames = tuple(f.strip('/ ') for f in self.pose_from_tf)
            if len(frames) != 2 or not all(frames) or frames[0] == frames[1]:
                raise ValueError(f'pose_from_tf: need two different frames (PARENT CHILD), '
                                 f'got {self.pose_from_tf}')
            object.__setattr__(self, 'pose_from_tf', frames)
        if self.pose_from_tf is not None and self.odom is not None:
            raise ValueError('odom and pose_from_tf both name the state: give one of them')


@dataclass(frozen=True)
class TopicChoice:
    """The topic chosen for one role (``None``: none in the bag) and how it was found."""

    role: str
    topic: str | None
    msgtype: str = ''
    how: str = ''                      # 'named', 'by name' or 'by type'
    others: tuple[str, ...] = ()       # other topics of a fitting type, not used

    def describe(self) -> str:
        """One line for the report, e.g. ``odometry: /odom (nav_msgs/msg/Odometry, by type)``."""
        title = _ROLE_TITLES[self.role]
        if self.topic is None:
            return f'{title}: none in the bag'
        also = f'; also in the bag: {", ".join("/" + o for o in self.others)} (choose with ' \
               f'{_ROLE_OPTIONS[self.role]})' if self.others else ''
        return f'{title}: /{self.topic} ({self.msgtype}, {self.how}{also})'


@dataclass(frozen=True)
class ResolvedTopics:
    """The topics :func:`~adp_tracker.bag.read_run` reads, and the warnings met choosing."""

    state: TopicChoice
    path: TopicChoice
    cmd: TopicChoice
    joints: TopicChoice
    slip: str | None
    weights: str | None
    tf: tuple[str, ...]                           # /tf topics read (pose from tf)
    pose_from_tf: tuple[str, str] | None          # None: state from ``state``
    steer_joint: str | None
    warnings: tuple[BagWarning, ...] = field(default=())

    @property
    def ground_truth(self) -> bool:
        """The state topic is this package's ground truth (``ground_truth/odom``)."""
        return self.state.topic is not None and _matches(self.state.topic,
                                                         itf.TOPIC_GROUND_TRUTH)

    def to_read(self) -> list[str]:
        """Every topic to read."""
        chosen = [c.topic for c in (self.state, self.path, self.cmd, self.joints)]
        names = [*chosen, self.slip, self.weights, *self.tf]
        return [n for n in names if n is not None]

    def notes(self) -> list[str]:
        """What was chosen, one line per role (the /tf chain is said once it is known)."""
        state = [] if self.pose_from_tf is not None else [self.state.describe()]
        return [*state, self.path.describe(), self.cmd.describe(), self.joints.describe()]


def _matches(topic: str, name: str) -> bool:
    """``topic`` is ``name`` or ``<namespace>/name``."""
    return topic == name or topic.endswith('/' + name)


def _find(types: Mapping[str, str], name: str) -> str | None:
    """The bag topic called ``name``: exact, else the unique ``<ns>/name``."""
    if name in types:
        return name
    hits = [t for t in types if t.endswith('/' + name)]
    return hits[0] if len(hits) == 1 else None


def _named(role: str, name: str, types: Mapping[str, str]) -> TopicChoice:
    """The topic the user named for ``role``; BagError if absent or of an unusable type."""
    wanted = _ROLE_TYPES[role]
    topic = _find(types, name.strip('/ '))
    if topic is None:
        fitting = sorted(t for t, ty in types.items() if ty in wanted)
        raise BagError(f'{_ROLE_OPTIONS[role]} {name}: no such topic in the bag (topics of '
                       f'type {" or ".join(wanted)}: '
                       f'{", ".join("/" + t for t in fitting) or "none"})')
    if types[topic] not in wanted:
        raise BagError(f'{_ROLE_OPTIONS[role]} {name}: type {types[topic]}, expected '
                       f'{" or ".join(wanted)}')
    return TopicChoice(role, topic, types[topic], 'named')


def _by_type(role: str, types: Mapping[str, str], counts: Mapping[str, int],
             warnings: list[BagWarning]) -> TopicChoice:
    """The preferred name of ``role`` if present, else the likeliest topic of its type."""
    wanted = _ROLE_TYPES[role]
    fitting = [t for t, ty in types.items() if ty in wanted and counts.get(t, 1) > 0]
    for name in PREFERRED_NAMES[role]:
        for topic, msgtype in types.items():
            if _matches(topic, name) and msgtype not in wanted:
                warnings.append(BagWarning(WarningCode.WRONG_TYPE, (
                    f'topic {topic}: type {msgtype}, expected {", ".join(wanted)}; ignored')))
    for name in PREFERRED_NAMES[role]:
        hits = [t for t in fitting if _matches(t, name)]
        if len(hits) == 1:
            others = tuple(sorted(t for t in fitting if t != hits[0]))
            return TopicChoice(role, hits[0], types[hits[0]], 'by name', others)
    if not fitting:
        return TopicChoice(role, None)
    hint = _ROLE_HINTS[role]
    fitting.sort(key=lambda t: (hint not in t, -counts.get(t, 0), t))
    return TopicChoice(role, fitting[0], types[fitting[0]], 'by type', tuple(sorted(fitting[1:])))


def _array_topic(name: str, types: Mapping[str, str], warnings: list[BagWarning]) -> str | None:
    topic = _find(types, name)
    if topic is not None and types[topic] != ARRAY_TYPE:
        warnings.append(BagWarning(WarningCode.WRONG_TYPE, (
            f'topic {topic}: type {types[topic]}, expected {ARRAY_TYPE}; ignored')))
        return None
    return topic


def resolve_topics(types: Mapping[str, str], counts: Mapping[str, int],
                   mapping: TopicMapping | None = None) -> ResolvedTopics:
    """Choose the topics of each role from the bag's ``types`` (names without '/') and counts.

    Named topics must exist and have a fitting type (BagError otherwise). Unnamed roles take
    the first preferred name present (:data:`PREFERRED_NAMES`), else the topic of a fitting
    type whose name hints at the role, then the one with most messages. Without any
    odometry topic the state comes from /tf (``map`` → ``base_link``, else ``odom`` →
    ``base_link``, decided when the transforms are read).
    """
    mapping = mapping or TopicMapping()
    warnings: list[BagWarning] = []
    choices = {}
    for role, named in (('state', mapping.odom), ('path', mapping.path), ('cmd', mapping.cmd),
                        ('joints', mapping.joints)):
        if role == 'state' and mapping.pose_from_tf is not None:
            choices[role] = TopicChoice(role, None)
        elif named is not None:
            choices[role] = _named(role, named, types)
        else:
            choices[role] = _by_type(role, types, counts, warnings)
    found = (_find(types, name) for name in TF_TOPICS)
    tf = tuple(t for t in found if t is not None and types[t] == TF_TYPE)
    pose_from_tf = mapping.pose_from_tf
    if pose_from_tf is None and choices['state'].topic is None and tf:
        pose_from_tf = ('', itf.BASE_FRAME)  # parent decided from the transforms present
    if pose_from_tf is not None and not tf:
        raise BagError('--pose-from-tf: the bag has no /tf or /tf_static topic of type '
                       f'{TF_TYPE}')
    return ResolvedTopics(
        state=choices['state'], path=choices['path'], cmd=choices['cmd'],
        joints=choices['joints'],
        slip=_array_topic(itf.TOPIC_SLIP_STATE, types, warnings),
        weights=_array_topic(itf.TOPIC_CRITIC_WEIGHTS, types, warnings),
        tf=tf if pose_from_tf is not None else (), pose_from_tf=pose_from_tf,
        steer_joint=mapping.steer_joint, warnings=tuple(warnings))


def joint_choice(names: Sequence[str], named: str | None) -> tuple[str | None, str]:
    """The steering joint among ``names`` and why: (name or None, explanation).

    ``named`` must be among them. Otherwise ``steering_joint``, else the one joint whose name
    contains 'steer', else a message's only joint; None when none fits.
    """
    if named is not None:
        if named in names:
            return named, f'steering joint: {named} (named)'
        return None, (f'steering joint: {named} is not among the joints '
                      f'{", ".join(names) or "(unnamed)"}; δ unknown')
    if itf.STEERING_JOINT in names:
        return itf.STEERING_JOINT, f'steering joint: {itf.STEERING_JOINT}'
    steer = [n for n in names if 'steer' in n.lower()]
    if len(steer) == 1:
        return steer[0], f'steering joint: {steer[0]} (the joint named *steer*)'
    if len(names) == 1:
        return names[0], f'steering joint: {names[0]} (the only joint)'
    if not names:
        return itf.STEERING_JOINT, 'steering joint: the first position (joints unnamed)'
    return None, (f'steering joint: none of {", ".join(names)} is recognisable; δ unknown '
                  '(name it with --steer-joint)')
