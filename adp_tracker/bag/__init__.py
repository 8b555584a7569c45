"""rosbag2 (MCAP) bags of the recorder and the offline analysis (ROS-free: no rclpy here).

- :mod:`~adp_tracker.bag.writer`: :class:`BagWriter`, incremental and crash-tolerant, on the
  public ``mcap`` Writer, plus the rosbag2 ``metadata.yaml`` (:mod:`~adp_tracker.bag.metadata`).
- :mod:`~adp_tracker.bag.reader`: :func:`read_raw` / :func:`iter_messages` (rosbags' Reader for
  finished bags, a record-by-record scan, :mod:`~adp_tracker.bag.scan`, for the rest).
- :mod:`~adp_tracker.bag.run_reader`: :func:`read_run`, a bag → ``RunData``, with the fast CDR
  field extraction of :mod:`~adp_tracker.bag.cdr`.
- :mod:`~adp_tracker.bag.errors`: :class:`BagError` and the structured :class:`BagWarning`
  (a :class:`WarningCode` each; ``--strict`` refuses :data:`DAMAGE_CODES`).
"""

from adp_tracker.bag.cdr import typestore
from adp_tracker.bag.errors import DAMAGE_CODES, BagError, BagWarning, WarningCode
from adp_tracker.bag.metadata import ROSBAG_VERSION, make_qos, topic_qos
from adp_tracker.bag.reader import RawBag, iter_messages, read_raw
from adp_tracker.bag.run_reader import read_run
from adp_tracker.bag.writer import DEFAULT_CHUNK_SIZE_BYTES, DEFAULT_FLUSH_PERIOD_S, BagWriter

__all__ = [
    'DAMAGE_CODES', 'DEFAULT_CHUNK_SIZE_BYTES', 'DEFAULT_FLUSH_PERIOD_S', 'ROSBAG_VERSION',
    'BagError', 'BagWarning', 'BagWriter', 'RawBag', 'WarningCode', 'iter_messages',
    'make_qos', 'read_raw', 'read_run', 'topic_qos', 'typestore',
]
