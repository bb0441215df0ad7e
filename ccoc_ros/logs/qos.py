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
QoS profiles as rosbag2 records them: the ``offered_qos_profiles`` YAML, both ways.

:func:`qos_yaml` writes a profile into a channel's metadata (a YAML list of one profile with
integer policies and ``sec``/``nsec`` durations) and :func:`qos_from_yaml` rebuilds a profile
from it for replay, accepting rosbag2's own recordings too (policy names as well as numbers;
what it cannot use gives the default, reliable and volatile). It reads the YAML with the
package's safe reader (:func:`ccoc_ros.yaml_reader.parse_yaml`: bounded size, nesting and
aliases), so odd metadata in a log given to replay is the default profile, never a crash. rclpy
is imported only inside :func:`qos_from_yaml`, which builds a ``QoSProfile``.
"""

from __future__ import annotations

from typing import Any, TYPE_CHECKING

from ccoc_ros.errors import ConfigError
from ccoc_ros.yaml_reader import parse_yaml
import yaml

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile


def qos_yaml(qos: QoSProfile) -> str:
    """
    Write the ``offered_qos_profiles`` metadata (rosbag2's YAML list of one profile).

    Parameters
    ----------
    qos : QoSProfile
        The profile a topic is offered with.

    Returns
    -------
    str

    """
    def duration(d: Any) -> dict[str, int]:
        ns = d.nanoseconds
        return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}

    profile = {'history': int(qos.history), 'depth': int(qos.depth),
               'reliability': int(qos.reliability), 'durability': int(qos.durability),
               'deadline': duration(qos.deadline), 'lifespan': duration(qos.lifespan),
               'liveliness': int(qos.liveliness),
               'liveliness_lease_duration': duration(qos.liveliness_lease_duration),
               'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions)}
    return yaml.safe_dump([profile], sort_keys=False)


def qos_from_yaml(text: str, depth: int) -> QoSProfile:
    """
    Rebuild the recorded QoS (first offered profile) with at least ``depth`` history.

    Parameters
    ----------
    text : str
        ``offered_qos_profiles`` channel metadata (empty: reliable, volatile).
    depth : int
        Smallest history depth.

    Returns
    -------
    QoSProfile

    """
    from rclpy.duration import Duration
    from rclpy.qos import (
        DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy)

    profile = QoSProfile(depth=max(depth, 1), history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
    try:        # the package's safe reader: bounded nesting, size and aliases
        data = parse_yaml(text, 'offered_qos_profiles') if text else None
    except ConfigError:
        data = None
    rec = data[0] if isinstance(data, list) and data else None
    if not isinstance(rec, dict):
        return profile    # nothing recorded, or not rosbag2's list of profiles

    def policy(enum, value, default):
        try:
            return enum(int(value)) if isinstance(value, int) else enum[str(value).upper()]
        except (KeyError, ValueError):
            return default

    def number(value) -> int:
        try:
            return int(value or 0)
        except (TypeError, ValueError):
            return 0

    reliability = policy(ReliabilityPolicy, rec.get('reliability'), ReliabilityPolicy.RELIABLE)
    if reliability not in (ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT):
        reliability = ReliabilityPolicy.RELIABLE
    durability = policy(DurabilityPolicy, rec.get('durability'), DurabilityPolicy.VOLATILE)
    if durability not in (DurabilityPolicy.VOLATILE, DurabilityPolicy.TRANSIENT_LOCAL):
        durability = DurabilityPolicy.VOLATILE
    profile.reliability, profile.durability = reliability, durability
    liveliness = policy(LivelinessPolicy, rec.get('liveliness'), LivelinessPolicy.SYSTEM_DEFAULT)
    if liveliness in (LivelinessPolicy.AUTOMATIC, LivelinessPolicy.MANUAL_BY_TOPIC):
        profile.liveliness = liveliness
    profile.depth = max(depth, number(rec.get('depth')), 1)
    lifespan = rec.get('lifespan')
    lifespan = lifespan if isinstance(lifespan, dict) else {}
    ns = number(lifespan.get('sec')) * 1_000_000_000 + number(lifespan.get('nsec'))
    if 0 < ns < 9_000_000_000_000_000_000:
        profile.lifespan = Duration(nanoseconds=ns)
    return profile
