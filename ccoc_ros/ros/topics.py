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
The one table of the nodes' topics: name, message type, QoS, publishers, subscribers, logging.

Every publisher and subscription of ``planner_node`` and ``sim_node`` is created from a
:class:`Topic` of :data:`TOPICS` by :func:`create_publisher` and :func:`create_subscription`;
no other module of :mod:`ccoc_ros.ros` spells a topic name.

Names follow the ROS conventions (ros2/demos, nav2): a node creates its entities with the
*relative* names of the table (``deputy/odom``, ``planner/path``, ...), which resolve in the
default root namespace to the absolute names users see (``/deputy/odom``, ``/planner/path``);
``/clock`` and ``/diagnostics`` are absolute, as everywhere in ROS. Users rename a topic with a
standard remapping rule, given to every node that uses the topic, e.g.
``--ros-args -r deputy/odom:=/chaser/odom``; ``-r __ns:=/sat1`` moves the relative ones. rcl
applies the rules when it creates an entity, so the nodes never resolve a name by hand: the
resolved name of an entity is read back from it (``publisher.topic_name``), and that is the
name the simulator logs it under.

The ``*_topic`` parameters of earlier versions are retired in favour of remapping (see
:func:`retired_parameters`).

The nodes' own services are records of :data:`SERVICES` (created by :func:`create_service`),
so that their names are spelled here too. Each ``create_*`` function takes the node (whose
remapping rules apply) and the table entry, and returns the rclpy entity, which tells the name
it resolved to (``topic_name``, ``srv_name``). rclpy's built-in entities are not in the tables:
``/parameter_events``, the parameter services and, for the managed (lifecycle) nodes, the
lifecycle services (``~/change_state``, ``~/get_state``, ...) and the ``~/transition_event``
publisher.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from ccoc_ros.errors import ConfigError
from ccoc_ros.ros.common import CLOCK_QOS, LATCHED, Param, RELIABLE
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry, Path
from rclpy.lifecycle import LifecycleNodeMixin
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.time_source import CLOCK_TOPIC
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

#: The node names (``Node.get_name()``) of the two nodes, as the table refers to them.
PLANNER = 'planner'
SIM = 'sim'

#: QoS profiles by the names the table uses (defined in :mod:`ccoc_ros.ros.common`).
QOS: dict[str, QoSProfile] = {'reliable': RELIABLE, 'latched': LATCHED, 'clock': CLOCK_QOS}


@dataclass(frozen=True)
class Topic:
    """
    One topic of the nodes.

    Parameters
    ----------
    key : str
        Stable identifier used in code and in the log's metadata (``state``, ``path``, ...).
    name : str
        The name the entities are created with: relative (resolved in the node's namespace,
        remappable) or absolute for the ROS-wide ``/clock`` and ``/diagnostics``.
    msg_type : type
        Generated message class.
    qos : str
        Key of :data:`QOS`: ``reliable``, ``latched`` or ``clock``.
    publishers : tuple of str
        The nodes that publish it (:data:`PLANNER`, :data:`SIM`; both for ``/diagnostics``).
    subscribers : tuple of str
        The nodes of this package that subscribe to it (a node that publishes a topic may
        subscribe to it too: the simulator logs everything on ``/diagnostics``, its own
        statuses included).
    logged : bool
        Whether the simulator writes it to its MCAP log (subscribing to it if another node
        publishes it).
    description : str
        One line for the documentation.
    retired_parameter : str
        The ``*_topic`` parameter that used to name it ('' for none).

    """

    key: str
    name: str
    msg_type: type
    qos: str
    publishers: tuple[str, ...]
    subscribers: tuple[str, ...]
    logged: bool
    description: str
    retired_parameter: str = ''

    @property
    def profile(self) -> QoSProfile:
        """Return the QoS profile the entities are created with."""
        return QOS[self.qos]

    @property
    def default(self) -> str:
        """Return the absolute name in the root namespace without remapping (what users see)."""
        return self.name if self.name.startswith('/') else '/' + self.name

    @property
    def type_name(self) -> str:
        """Return the ROS type name, e.g. ``nav_msgs/msg/Odometry``."""
        module = self.msg_type.__module__.split('.')[0]
        return f'{module}/msg/{self.msg_type.__name__}'


STATE = Topic('state', 'deputy/odom', Odometry, 'reliable', (SIM,), (PLANNER,), True,
              "Deputy state x(k) in the chief's Hill frame, stamped t = k T (sim time)",
              'state_topic')
COMMAND = Topic('command', 'deputy/cmd_dv', Vector3Stamped, 'reliable', (PLANNER,), (SIM,),
                True, 'Delta-v command u(k), m/s, stamped with its state (logged as received)',
                'command_topic')
PATH = Topic('path', 'planner/path', Path, 'reliable', (PLANNER,), (SIM,), True,
             'Predicted mean trajectory of the plan in force', 'path_topic')
TARGETS = Topic('targets', 'planner/targets', MarkerArray, 'latched', (PLANNER,), (), False,
                'Target sets (cone and docking box) for RViz and Foxglove', 'markers_topic')
DIAGNOSTICS = Topic('diagnostics', '/diagnostics', DiagnosticArray, 'reliable', (PLANNER, SIM),
                    (SIM,), True, 'Planner: solver status, certificate, risk spent, rejected '
                    'states; simulator: its log, lifecycle state and step')
CLOCK = Topic('clock', CLOCK_TOPIC, Clock, 'clock', (SIM,), (PLANNER,), True,
              'Simulated time t = k T (the planner follows it with use_sim_time)')
APPLIED = Topic('applied', 'sim/cmd_applied', Vector3Stamped, 'reliable', (SIM,), (), True,
                'Command applied after saturation')
MULTIPLIERS = Topic('multipliers', 'sim/b_multipliers', Float64MultiArray, 'reliable', (SIM,),
                    (), True, 'Sampled coordinates of B(k), label step_<k>')
FINAL_STATE = Topic('final_state', 'sim/final_state', Odometry, 'reliable', (SIM,), (), True,
                    'Final state x(N) of an episode')
TRUTH = Topic('truth', 'sim/inertial_truth', Float64MultiArray, 'reliable', (SIM,), (), True,
              'Basilisk plant only: inertial position and velocity of chief and deputy '
              '(m, m/s; rows chief, deputy) at every state')

#: The table, in the order of the documentation.
TOPICS: tuple[Topic, ...] = (STATE, COMMAND, PATH, TARGETS, DIAGNOSTICS, CLOCK, APPLIED,
                             MULTIPLIERS, FINAL_STATE, TRUTH)


def by_key(key: str) -> Topic:
    """Return the topic of a key (``KeyError`` for an unknown one)."""
    for topic in TOPICS:
        if topic.key == key:
            return topic
    raise KeyError(key)


def published_by(node_name: str) -> tuple[Topic, ...]:
    """Return the topics a node publishes."""
    return tuple(t for t in TOPICS if node_name in t.publishers)


def subscribed_by(node_name: str) -> tuple[Topic, ...]:
    """
    Return the topics a node subscribes to itself.

    The planner's ``/clock`` subscription is rclpy's time source (``use_sim_time``), which
    uses the same name, so it is not among them.
    """
    return tuple(t for t in TOPICS if node_name in t.subscribers and t is not CLOCK)


@dataclass(frozen=True)
class Service:
    """
    One service of the nodes (not rclpy's built-in ones).

    Parameters
    ----------
    key : str
        Stable identifier used in code.
    name : str
        The name the service is created with (``~/`` for the node's private namespace).
    srv_type : type
        Generated service class.
    server : str
        The node that serves it (:data:`PLANNER` or :data:`SIM`).
    description : str
        One line for the documentation.

    """

    key: str
    name: str
    srv_type: type
    server: str
    description: str

    @property
    def type_name(self) -> str:
        """Return the ROS type name, e.g. ``std_srvs/srv/Trigger``."""
        module = self.srv_type.__module__.split('.')[0]
        return f'{module}/srv/{self.srv_type.__name__}'


RESET = Service('reset', '~/reset', Trigger, PLANNER,
                'Start a new episode: forget the risk spent, the plan in force and the last state')

#: The services, in the order of the documentation.
SERVICES: tuple[Service, ...] = (RESET,)


def create_publisher(node: Node, topic: Topic, managed: bool = False) -> Any:
    """
    Create the publisher of a table topic on ``node``.

    ``managed`` makes it a lifecycle publisher (``node`` is an ``rclpy.lifecycle.LifecycleNode``),
    which publishes only while the node is active.
    """
    if managed:
        if not isinstance(node, LifecycleNodeMixin):
            raise TypeError(f'a managed publisher needs a lifecycle node, not {type(node)}')
        return node.create_lifecycle_publisher(topic.msg_type, topic.name, topic.profile)
    return node.create_publisher(topic.msg_type, topic.name, topic.profile)


def create_service(node: Node, service: Service, callback: Callable[[Any, Any], Any]) -> Any:
    """Create the server of a table service on ``node``: ``callback(request, response)``."""
    return node.create_service(service.srv_type, service.name, callback)


def create_subscription(node: Node, topic: Topic, callback: Callable[[Any], None]) -> Any:
    """Create a subscription to a table topic on ``node``: ``callback(message)``."""
    return node.create_subscription(topic.msg_type, topic.name, callback, topic.profile)


def retired_parameters(node_name: str) -> list[Param]:
    """
    List the retired ``*_topic`` parameters a node still declares.

    They stay declared so that parameter files of earlier versions (which set them to the
    defaults) still load; :func:`check_retired` refuses any other value.

    Parameters
    ----------
    node_name : str
        :data:`PLANNER` or :data:`SIM`.

    Returns
    -------
    list of Param

    """
    return [Param(t.retired_parameter, '',
                  f'Retired: rename {t.default} with --ros-args -r {t.name}:=NAME '
                  "(only '' or the default are accepted)", read_only=True)
            for t in published_by(node_name) + subscribed_by(node_name) if t.retired_parameter]


def check_retired(node: Node, values: dict[str, Any], node_name: str) -> None:
    """
    Refuse a retired ``*_topic`` parameter set to anything but '' or its default name.

    Parameters
    ----------
    node : Node
        For the warning about a default value (ignored, as the topic resolves there anyway).
    values : dict
        The declared parameter values.
    node_name : str
        :data:`PLANNER` or :data:`SIM`.

    Raises
    ------
    ConfigError
        With the remapping rule to use instead.

    """
    for p in retired_parameters(node_name):
        value = values.get(p.name, '')
        if value == '':
            continue
        topic = next(t for t in TOPICS if t.retired_parameter == p.name)
        if value != topic.default:
            raise ConfigError(p.name, f'topic parameters are retired: rename the topic with '
                              f'--ros-args -r {topic.name}:={value} (for every node that '
                              'uses it)')
        node.get_logger().warn(f'{p.name} is retired and ignored (remove it from the '
                               f'parameters): {topic.default} is the default name; rename '
                               f'with --ros-args -r {topic.name}:=NAME')
