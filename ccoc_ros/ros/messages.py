# Copyright 2026 ccoc_ros developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.


"""
The nodes' messages, built from arrays: states, commands, multipliers, paths and diagnostics.

Both nodes carry the deputy's state ``(x, y, z, xdot, ydot, zdot)`` (m, m/s, the chief's Hill
frame) in ``nav_msgs/Odometry`` and a delta-v (m/s) in ``geometry_msgs/Vector3Stamped``; the
target-set markers are :mod:`ccoc_ros.ros.markers`.
"""

from __future__ import annotations

from typing import Any, Iterable

from builtin_interfaces.msg import Time as TimeMsg
from ccoc_ros.ros.common import from_stamp, to_stamp
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path
import numpy as np
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension


def _header(stamp: TimeMsg, frame_id: str) -> Header:
    return Header(stamp=stamp, frame_id=frame_id)


def odometry(t: float, x: np.ndarray, frame_id: str, child_frame_id: str) -> Odometry:
    """
    Build the Odometry of a state.

    Parameters
    ----------
    t : float
        Its stamp, s (sim time).
    x : ndarray, shape (6,)
        Position (m) and velocity (m/s) in the Hill frame.
    frame_id : str
        The chief's Hill frame.
    child_frame_id : str
        The deputy's body frame.

    Returns
    -------
    Odometry

    """
    msg = Odometry(header=_header(to_stamp(t), frame_id), child_frame_id=child_frame_id)
    p, v = msg.pose.pose.position, msg.twist.twist.linear
    p.x, p.y, p.z = float(x[0]), float(x[1]), float(x[2])
    msg.pose.pose.orientation.w = 1.0
    v.x, v.y, v.z = float(x[3]), float(x[4]), float(x[5])
    return msg


def vector3(stamp: TimeMsg, u: np.ndarray, frame_id: str) -> Vector3Stamped:
    """
    Build a stamped delta-v.

    Parameters
    ----------
    stamp : builtin_interfaces/Time
        Its stamp (the state's).
    u : ndarray, shape (3,)
        The delta-v, m/s along the Hill axes.
    frame_id : str
        The chief's Hill frame.

    Returns
    -------
    Vector3Stamped

    """
    msg = Vector3Stamped(header=_header(stamp, frame_id))
    msg.vector.x, msg.vector.y, msg.vector.z = (float(v) for v in u)
    return msg


def multipliers(step: int, xi: np.ndarray) -> Float64MultiArray:
    """
    Build the message of a step's sampled coordinates of ``B(k)``, labelled ``step_<k>``.

    Parameters
    ----------
    step : int
        The step ``k``.
    xi : ndarray, shape (p,)
        The coordinates.

    Returns
    -------
    Float64MultiArray

    """
    msg = Float64MultiArray(data=[float(v) for v in xi])
    msg.layout.dim = [MultiArrayDimension(label=f'step_{step}', size=len(xi), stride=len(xi))]
    return msg


def inertial_truth(chief: np.ndarray, deputy: np.ndarray) -> Float64MultiArray:
    """
    Build the message of the plant's inertial states: rows chief and deputy.

    Parameters
    ----------
    chief, deputy : ndarray, shape (6,)
        Position (m) and velocity (m/s) in the central body's inertial frame.

    Returns
    -------
    Float64MultiArray
        2 x 6, row-major; dimensions labelled ``chief,deputy`` and ``x,y,z,vx,vy,vz``.

    """
    msg = Float64MultiArray(data=[float(v) for v in np.r_[chief, deputy]])
    msg.layout.dim = [MultiArrayDimension(label='chief,deputy', size=2, stride=12),
                      MultiArrayDimension(label='x,y,z,vx,vy,vz', size=6, stride=6)]
    return msg


def path(predicted: np.ndarray, stamp: TimeMsg, period: float, frame_id: str) -> Path:
    """
    Build the Path of a predicted mean trajectory, one pose a step.

    Parameters
    ----------
    predicted : ndarray, shape (j, 6)
        The predicted states from the one stamped ``stamp`` on (m, m/s).
    stamp : builtin_interfaces/Time
        Stamp of the first.
    period : float
        The period ``T``, s.
    frame_id : str
        The chief's Hill frame, of the path and of every pose.

    Returns
    -------
    Path

    """
    out = Path(header=_header(stamp, frame_id))
    base = from_stamp(stamp)
    for j, x in enumerate(predicted):
        pose = PoseStamped(header=_header(to_stamp(base + j * period), frame_id))
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (
            float(x[0]), float(x[1]), float(x[2]))
        pose.pose.orientation.w = 1.0
        out.poses.append(pose)
    return out


def diagnostics(stamp: TimeMsg, hardware_id: str,
                statuses: Iterable[tuple[str, Any, str, dict[str, str]]]) -> DiagnosticArray:
    """
    Build a DiagnosticArray.

    Parameters
    ----------
    stamp : builtin_interfaces/Time
        Its stamp.
    hardware_id : str
        The node's (``planner``, ``sim``).
    statuses : iterable of (str, level, str, dict)
        Name, level (``DiagnosticStatus.OK``, ...), message and key-value pairs of each status.

    Returns
    -------
    DiagnosticArray

    """
    arr = DiagnosticArray(header=Header(stamp=stamp))
    for name, level, message, values in statuses:
        arr.status.append(DiagnosticStatus(
            level=level, name=name, message=message, hardware_id=hardware_id,
            values=[KeyValue(key=k, value=v) for k, v in values.items()]))
    return arr
