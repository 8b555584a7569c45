"""Message helpers: labelled arrays, and nav_msgs/Path decoding from CDR bytes."""

from __future__ import annotations

from collections.abc import Sequence

from nav_msgs.msg import Path
import numpy as np
from numpy.typing import NDArray
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from adp_tracker.core.plain_cdr import DECODE_ERRORS, path_from_cdr
from adp_tracker.ros.msgconv import path_to_arrays

__all__ = ['labelled_array', 'path_arrays_from_cdr']

def labelled_array(labels: Sequence[str], values: Sequence[float]) -> Float64MultiArray:
    """A Float64MultiArray whose single dimension's label lists the entries' names."""
    msg = Float64MultiArray()
    n = len(values)
    msg.layout.dim = [MultiArrayDimension(label=','.join(labels), size=n, stride=n)]
    msg.data = [float(v) for v in values]
    return msg


def path_arrays_from_cdr(data: bytes) -> tuple[str, dict[str, NDArray[np.float64]]]:
    """(header frame_id, arrays ``t_s, x_m, y_m, yaw_rad``) of a serialized `nav_msgs/Path`.

    The same values as :func:`adp_tracker.ros.msgconv.path_to_arrays` of the deserialized message,
    read straight from the CDR bytes (:func:`adp_tracker.core.plain_cdr.path_from_cdr`: numpy, no
    Python object per pose) in the usual layout; anything else goes through rclpy's
    deserialization. ValueError if the bytes are no Path.
    """
    try:
        return path_from_cdr(data)
    except DECODE_ERRORS:
        pass
    try:
        msg = deserialize_message(data, Path)
    except Exception as exc:  # noqa: BLE001  # rclpy raises assorted types on bad bytes
        raise ValueError(f'not a nav_msgs/Path: {exc}') from None
    return str(msg.header.frame_id), path_to_arrays(msg)
