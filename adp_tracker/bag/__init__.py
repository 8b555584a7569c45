"""rosbag2 bags: the recorder's writer and the offline reading (ROS-free: no rclpy here).

- :mod:`~adp_tracker.bag.writer`: :class:`BagWriter`, incremental and crash-tolerant, on the
  public ``mcap`` Writer, plus the rosbag2 ``metadata.yaml`` (:mod:`~adp_tracker.bag.metadata`).
- :mod:`~adp_tracker.bag.reader`: :func:`read_raw` / :func:`iter_messages` (rosbags' Reader and
  mcap's reader for finished sqlite3/MCAP bags, a record-by-record scan,
  :mod:`~adp_tracker.bag.scan`, for the rest).
- :mod:`~adp_tracker.bag.run_reader`: :func:`read_runs` / :func:`read_run`, a bag → ``RunData``
  per run, with topics named or found by type (:mod:`~adp_tracker.bag.topics`), the pose
  from /tf (:mod:`~adp_tracker.bag.tf`), restarts split (:mod:`~adp_tracker.bag.restarts`)
  and the fast CDR field extraction of :mod:`~adp_tracker.bag.cdr`.
- :mod:`~adp_tracker.bag.errors`: :class:`BagError` and the structured :class:`BagWarning`
  (a :class:`WarningCode` each; ``--strict`` refuses :data:`DAMAGE_CODES`).
"""

from adp_tracker.bag.cdr import typestore
from adp_tracker.bag.errors import DAMAGE_CODES, BagError, BagWarning, WarningCode
from adp_tracker.bag.metadata import ROSBAG_VERSION, make_qos, topic_qos
from adp_tracker.bag.reader import RawBag, iter_messages, read_raw
from adp_tracker.bag.restarts import DEFAULT_MAX_SPEED_M_S, Restart, RunSplit
from adp_tracker.bag.run_reader import BagRuns, read_run, read_runs
from adp_tracker.bag.topics import TopicMapping
from adp_tracker.bag.writer import DEFAULT_CHUNK_SIZE_BYTES, DEFAULT_FLUSH_PERIOD_S, BagWriter

__all__ = [
    'DAMAGE_CODES', 'DEFAULT_CHUNK_SIZE_BYTES', 'DEFAULT_FLUSH_PERIOD_S',
    'DEFAULT_MAX_SPEED_M_S', 'ROSBAG_VERSION', 'BagError', 'BagRuns', 'BagWarning', 'BagWriter',
    'RawBag', 'Restart', 'RunSplit', 'TopicMapping', 'WarningCode', 'iter_messages', 'make_qos',
    'read_raw', 'read_run', 'read_runs', 'topic_qos', 'typestore',
]
