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
Pieces shared by the ROS 2 nodes: parameter tables, stamps, QoS, throttled warnings, lifecycle.

Only the node modules import this; the numerical core stays free of ROS.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import signal
import sys
import time
from typing import Any, Callable, Sequence

from builtin_interfaces.msg import Time as TimeMsg
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Commands and states are few and must all arrive: reliable, and deep enough for a burst.
RELIABLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                      reliability=ReliabilityPolicy.RELIABLE)
# Target-set markers are static: late joiners (RViz, Foxglove) get the last message.
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
# /clock: rclpy's default profile (keep last 10, reliable); rclpy's time source subscribes to it
# best effort, which a reliable publisher serves.
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10)


class Lifecycle(enum.StrEnum):
    """The managed-node states both nodes report (rclpy's primary states, by label)."""

    UNCONFIGURED = 'unconfigured'
    INACTIVE = 'inactive'
    ACTIVE = 'active'
    FINALIZED = 'finalized'


@dataclass(frozen=True)
class Param:
    """
    One declared parameter: name, default, description and optional numeric range.

    Parameters
    ----------
    name : str
    default : bool, int, float or str
    description : str
    low, high : float, optional
        Inclusive range for numbers (set on the descriptor, enforced by rclpy).
    read_only : bool
        Structural parameters that cannot change while the node runs.

    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        """Build the rclpy descriptor."""
        desc = ParameterDescriptor(name=self.name, description=self.description,
                                   read_only=self.read_only)
        if self.low is not None or self.high is not None:
            # A range open on one side is closed there by the type's extreme.
            low = -sys.float_info.max if self.low is None else self.low
            high = sys.float_info.max if self.high is None else self.high
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                desc.integer_range = [IntegerRange(from_value=int(max(low, -2 ** 63)),
                                                   to_value=int(min(high, 2 ** 63 - 1)), step=1)]
            elif isinstance(self.default, float):
                desc.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                                to_value=float(high),
                                                                step=0.0)]
        return desc


def setting_params(settings_type: Any) -> list[Param]:
    """
    Declare the settings of a settings dataclass as ROS parameters (one table, no copies).

    Options become strings, numbers keep their type and range; an optional setting (None: the
    scenario's) is 0 as a parameter, so its range starts at 0. A setting that may not change
    at run time is read-only.

    Parameters
    ----------
    settings_type : type
        :class:`~ccoc_ros.closed_loop.settings.PlannerConfig` or a subclass.

    Returns
    -------
    list of Param

    """
    from ccoc_ros.closed_loop.settings import settings_of
    params = []
    for s in settings_of(settings_type):
        default = s.canonical(s.default)
        if default is None:
            default = 0 if s.kind is int else 0.0
        elif s.kind is float:
            default = float(default)
        low, high = (None, None) if s.is_option else (s.low, s.high)
        if s.optional and low is not None:
            low = min(low, 0)
        doc = s.describe() + ('; 0 for unset' if s.optional else '')
        params.append(Param(s.parameter, default, doc, low, high, read_only=not s.runtime))
    return params


def config_from_params(settings_type: Any, values: dict[str, Any]) -> Any:
    """
    Build the settings from parameter values (0 of an optional setting: unset).

    Parameters
    ----------
    settings_type : type
        The settings dataclass.
    values : dict
        Parameter name -> value.

    Returns
    -------
    PlannerConfig (or ``settings_type``)

    """
    from ccoc_ros.closed_loop.settings import settings_of
    kwargs = {}
    for s in settings_of(settings_type):
        value = values[s.parameter]
        kwargs[s.name] = None if s.optional and value == 0 else value
    return settings_type(**kwargs)


class ReasonThrottle:
    """
    Warn at most once every ``period`` seconds *for each reason*, counting what it held back.

    One throttle for all reasons (rclpy's ``throttle_duration_sec``) hides a second, different
    problem right after a first; here each reason has its own clock, and the next line of a
    reason says how many like it were held back since its last one.

    Parameters
    ----------
    warn : callable
        Writes one line, e.g. ``node.get_logger().warn``.
    period : float
        Seconds between two lines of the same reason.
    clock : callable
        Monotonic seconds (a test passes its own).

    """

    def __init__(self, warn: Callable[[str], Any], period: float = 5.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._warn = warn
        self.period = period
        self._clock = clock
        #: reason -> (time of its last line, lines held back since)
        self.last: dict[str, tuple[float, int]] = {}

    def warn(self, reason: str, text: str) -> bool:
        """
        Write ``text`` unless ``reason`` was written less than ``period`` seconds ago.

        Parameters
        ----------
        reason : str
            The kind of problem (its own throttle).
        text : str
            The line.

        Returns
        -------
        bool
            Whether the line was written.

        """
        now = self._clock()
        previous = self.last.get(reason)
        if previous is not None and now - previous[0] < self.period:
            self.last[reason] = (previous[0], previous[1] + 1)
            return False
        held = previous[1] if previous is not None else 0
        more = (f' ({held} more like it in the last {now - previous[0]:.0f} s)'
                if held and previous is not None else '')
        self.last[reason] = (now, 0)
        self._warn(text + more)
        return True


def autostart(node: Any, name: str) -> None:
    """
    Configure and activate a lifecycle node at start-up (its ``autostart`` parameter).

    While it runs ``node._starting`` is true, so the transitions leave the saying to the
    process (one line at exit); a failed transition raises what ``on_configure`` kept in
    ``node._failure``.

    Parameters
    ----------
    node : LifecycleNode
        The node, with ``_starting`` and ``_failure`` attributes.
    name : str
        Its short name for the message of a failure without a kept reason.

    Raises
    ------
    CcocError
        The kept reason of a failed ``configure``.
    RuntimeError
        A transition failed without one.

    """
    from rclpy.lifecycle import TransitionCallbackReturn
    node._starting = True
    try:
        for transition, trigger in (('configure', node.trigger_configure),
                                    ('activate', node.trigger_activate)):
            if trigger() != TransitionCallbackReturn.SUCCESS:
                failure = node._failure
                raise failure if failure is not None else RuntimeError(
                    f'{name}: the {transition} transition failed')
    finally:
        node._starting = False


def guard_change_state(node: Node) -> None:
    """
    Answer a transition the current state does not have with ``success: false``.

    rclpy 7.1 (Jazzy) raises out of a lifecycle node's ``change_state`` service callback
    instead, which ends the spin loop and so the node (ros2/rclpy#1209, fixed upstream by
    #1319). Call it in the constructor of a ``rclpy.lifecycle.LifecycleNode``.

    Parameters
    ----------
    node : Node
        The lifecycle node, its services created.

    """
    from lifecycle_msgs.srv import ChangeState
    logger = node.get_logger()
    for service in node.services:
        if service.srv_type is not ChangeState:
            continue
        inner = service.callback

        def change_state(request, response, inner=inner):
            try:
                return inner(request, response)
            except Exception as exc:     # the state machine is left as it was
                logger.warn(f'transition {request.transition.id} '
                            f'{request.transition.label!r} refused: {exc}')
                response.success = False
                return response

        service.callback = change_state


def check_hill_frame(scenario: Any) -> None:
    """
    Refuse a scenario that does not fit the nodes' messages (6 states, 3 inputs).

    The nodes carry ``(x, y, z, xdot, ydot, zdot)`` in Odometry and a 3-axis delta-v in
    Vector3Stamped.

    Parameters
    ----------
    scenario : Scenario
        The problem.

    Raises
    ------
    DimensionError

    """
    from ccoc_ros.errors import DimensionError
    if scenario.n != 6 or scenario.m != 3:
        raise DimensionError('scenario', f'the nodes need 6 states and 3 inputs (Hill frame), '
                             f'{scenario.name} has {scenario.n} and {scenario.m}')


def declare(node: Node, params: Sequence[Param]) -> dict[str, Any]:
    """
    Declare a table of parameters and return their values by name.

    Parameters
    ----------
    node : Node
        The node to declare them on.
    params : sequence of Param
        The table.

    Returns
    -------
    dict

    """
    for p in params:
        node.declare_parameter(p.name, p.default, p.descriptor())
    return {p.name: node.get_parameter(p.name).value for p in params}


def to_stamp(seconds: float) -> TimeMsg:
    """Convert seconds to a ``builtin_interfaces/Time``."""
    sec, nanosec = divmod(int(round(seconds * 1e9)), 1_000_000_000)
    return TimeMsg(sec=int(sec), nanosec=int(nanosec))


def from_stamp(stamp: TimeMsg) -> float:
    """Convert a ``builtin_interfaces/Time`` to seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def run(make_node: Callable[[], Node], args: Sequence[str] | None = None,
        done: Callable[[Node], bool] | None = None) -> int:
    """
    Entry point of a node process: spin until shutdown, exit 0 on SIGINT and SIGTERM.

    Once the spinning ends, SIGINT and SIGTERM are ignored for the rest of the process: the
    node is closed (a log finalised, a result file written) and the process ends.

    Parameters
    ----------
    make_node : callable
        Builds the node (after ``rclpy.init``).
    args : sequence of str, optional
        Command line (default ``sys.argv``), including ``--ros-args ...``.
    done : callable, optional
        ``done(node)`` ends the spin loop when it returns True (e.g. the episode is over).

    Returns
    -------
    int
        The process exit status: the node's ``exit_status`` (0 without one) once it is closed,
        also after SIGINT and SIGTERM; 2 for a bad parameter at start-up.

    """
    # rclpy's handlers for SIGINT and SIGTERM shut the context down; the loop below then ends
    # between callbacks, so a step (and a log record) is never cut in the middle. rclpy's SIGINT
    # handler calls the one it found too: Python's would raise KeyboardInterrupt wherever the
    # node is, so it is replaced by one that does nothing.
    signal.signal(signal.SIGINT, _do_nothing)
    rclpy.init(args=list(sys.argv if args is None else args))
    node = None
    status = 0
    try:
        # The executor first: a signal right after the node said it is ready must find it built.
        executor = SingleThreadedExecutor()
        node = make_node()
        executor.add_node(node)
        while rclpy.ok() and not (done is not None and done(node)):
            try:
                executor.spin_once(timeout_sec=0.05)
            except Exception:
                if rclpy.ok():
                    raise
                break       # a signal shut the context down while the executor was waiting
    except (KeyboardInterrupt, ExternalShutdownException):
        status = 0
    except Exception as exc:  # bad configuration: one line, non-zero status
        from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

        from ccoc_ros.errors import CcocError
        if not rclpy.ok():
            status = 0      # a signal shut the context down while the node was being set up
        elif isinstance(exc, (CcocError, InvalidParameterTypeException,
                              InvalidParameterValueException)):
            sys.stderr.write(f'{exc}\n')
            status = 2
        else:
            raise
    finally:
        # A second signal must not interrupt the log's finalisation.
        _ignore_signals()
        try:
            if node is not None:
                close = getattr(node, 'close', None)
                if close is not None:
                    close()
                node.destroy_node()
                if status == 0:     # read after close, which may write a file (and fail)
                    status = getattr(node, 'exit_status', 0)
            rclpy.try_shutdown()
        finally:
            # Nor kill the process on its way out (launch sends SIGTERM after SIGINT): rclpy's
            # shutdown puts back the handlers it found, and SIGTERM's default ends the process
            # with -15; the node is closed, so from here on both signals are ignored.
            _ignore_signals()
    return status


def _do_nothing(signum: int, frame: Any) -> None:
    """Handle a signal by doing nothing (rclpy's handler, which calls this one, does the work)."""


def _ignore_signals() -> None:
    """Ignore SIGINT and SIGTERM (the node is being closed, or closed)."""
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_IGN)
