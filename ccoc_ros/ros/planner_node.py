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
ROS 2 planner node: receding-horizon VP-ACS on the deputy's state.

Subscribes ``nav_msgs/Odometry`` (deputy position and velocity in the chief's Hill frame,
metres and m/s). For a state stamped at ``t = k T`` (sim time, ``T`` the scenario's period) it
re-solves over the remaining steps and publishes the first input as
``geometry_msgs/Vector3Stamped``: a velocity impulse in m/s (N s per kg) along the Hill axes
``x`` radial, ``y`` along-track, ``z`` cross-track, stamped with the state's stamp. It also
publishes the predicted mean trajectory (``nav_msgs/Path``), the target sets
(``visualization_msgs/MarkerArray``) and ``diagnostic_msgs/DiagnosticArray`` on
``/diagnostics``. The numerics are :class:`ccoc_ros.closed_loop.planner.RecedingHorizonPlanner`.
Topic names, types and QoS come from :mod:`ccoc_ros.ros.topics`; rename them by remapping.

A state is rejected (no command, counted in diagnostics as ``rejected_<reason>``) before it can
change anything: bad frame, NaN, outside the state envelope (``max_position``, ``max_speed``),
off-step, out-of-order, past the horizon or stale. ``~/reset`` (``std_srvs/Trigger``) starts a
new episode, as an accepted state stamped 0 after later ones does. The node is a managed
(lifecycle) node; ``autostart`` (default true) configures and activates it at start-up.

Run: ``ros2 run ccoc_ros planner_node --ros-args --params-file config/planner.yaml`` or
``python -m ccoc_ros.ros.planner_node --ros-args -p scenario:=paper_gamma
-r deputy/odom:=/chaser/odom``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path as FsPath
import sys
import time
from typing import Any, TextIO

from ccoc_ros.closed_loop.model_check import Verdict
from ccoc_ros.closed_loop.planner import (
    PlannerConfig, PlanStep, RecedingHorizonPlanner, StateEnvelope)
from ccoc_ros.errors import CcocError, ConfigError
from ccoc_ros.model.problem import Scenario
from ccoc_ros.model.scenario_file import load_scenario
from ccoc_ros.ros import messages, status, topics
from ccoc_ros.ros.common import (
    check_hill_frame, config_from_params, from_stamp, Lifecycle, Param, ReasonThrottle, run,
    setting_params)
from ccoc_ros.ros.managed import ManagedNode
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from std_srvs.srv import Trigger

PARAMS = [
    Param('scenario', 'paper_gamma', 'Scenario YAML path or shipped name (structural)',
          read_only=True),
    *setting_params(PlannerConfig),
    Param('max_state_age', 90.0, 'Reject states older than this on the node clock, s; 0 off',
          0.0, 1e6),
    Param('max_position', 0.0, 'Reject states farther than this from the chief, m; 0: '
          "10 x the scenario's initial distance + 1000 m", 0.0, 1e12),
    Param('max_speed', 0.0, 'Reject states faster than this relative to the chief, m/s; 0: '
          "10 x (the scenario's initial speed + the speed its inputs can add) + 1 m/s",
          0.0, 1e9),
    Param('frame_id', 'chief_hill', "The chief's Hill frame of states and commands",
          read_only=True),
    Param('report_file', '', 'Append one JSON line per decision to this file; empty for none',
          read_only=True),
    Param('autostart', True, 'Configure and activate at start-up; false: stay unconfigured '
          'until told through the lifecycle services (change_state)', read_only=True),
    *topics.retired_parameters(topics.PLANNER),
]
_CONFIG_PARAMS = tuple(p.name for p in setting_params(PlannerConfig))
# Checks of the input that can change at run time.
_CHECK_PARAMS = ('max_state_age', 'max_position', 'max_speed')


#: What the diagnostics say after configure, cleanup and shutdown.
_NOT_COMMANDING = {Lifecycle.INACTIVE: 'inactive: configured, not commanding',
                   Lifecycle.UNCONFIGURED: 'unconfigured: not commanding',
                   Lifecycle.FINALIZED: 'shut down: not commanding'}


def _config(values: dict) -> PlannerConfig:
    config: PlannerConfig = config_from_params(PlannerConfig, values)
    return config


def _envelope(scenario, values: dict) -> StateEnvelope:
    """Build the state envelope of the parameters (0: derived from the scenario)."""
    return StateEnvelope.of(scenario, max_position=values['max_position'] or None,
                            max_speed=values['max_speed'] or None)


class PlannerNode(ManagedNode):
    """
    Thin adapter from Odometry to :meth:`RecedingHorizonPlanner.make_step` and back.

    A managed (lifecycle) node, as nav2's servers are. *Unconfigured*: parameters, the
    diagnostics publisher and the ``~/reset`` service only. ``configure`` loads and compiles
    the scenario, opens the report file, creates the command and path publishers (lifecycle
    publishers), the target-set markers (latched, published at once) and the state
    subscription: *inactive*, states are answered by diagnostics only, never by a command.
    ``activate`` starts answering states; ``deactivate`` stops commanding and says so in
    diagnostics (the episode's risk books are kept); ``cleanup`` releases everything
    ``configure`` made; ``shutdown`` ends the node (its process exits). With ``autostart``
    (default) the node configures and activates itself at start-up, as before. Constructed as
    :class:`ManagedNode` says.
    """

    os_error_field = 'report_file'

    def __init__(self, **kwargs) -> None:
        super().__init__(topics.PLANNER, PARAMS, **kwargs)
        # What configure makes (None while unconfigured).
        self.scenario: Scenario | None = None
        self.config: PlannerConfig | None = None
        self.envelope: StateEnvelope | None = None
        self.planner: RecedingHorizonPlanner | None = None
        self.compile_s = 0.0
        self.cmd_pub: Any = None
        self.path_pub: Any = None
        self.marker_pub: Any = None
        self.state_sub: Any = None
        self._report_file: TextIO | None = None
        self._reject_throttle = ReasonThrottle(self.get_logger().warn)
        self._model_throttle = ReasonThrottle(self.get_logger().warn)
        self._forget()
        self.add_on_set_parameters_callback(self._on_set)
        # Every entity from the tables, under its relative name: rcl applies the remapping
        # rules. Diagnostics and the reset service serve every state (they say which).
        self.diag_pub = topics.create_publisher(self, topics.DIAGNOSTICS)
        self.reset_srv = topics.create_service(self, topics.RESET, self._on_reset)
        self.start('planner')

    def _forget(self) -> None:
        """Reset the counters and the episode (a freshly configured planner)."""
        self.rejected: dict[str, int] = {}
        self.ignored = 0
        self.decisions = 0
        self.last: PlanStep | None = None
        self._last_stamp = -math.inf
        self._last_command: Vector3Stamped | None = None
        self._x = np.zeros(6)

    @property
    def finished(self) -> bool:
        """Tell whether the node was shut down (a moment ago, so the service could answer)."""
        return self.shut_down

    # -- lifecycle --------------------------------------------------------------------------
    def _report(self, failure: str | None = None) -> None:
        """Say a configure (or transition) failure, or the state a transition ended in."""
        self._publish_diagnostics(*((DiagnosticStatus.ERROR, failure) if failure is not None
                                    else (DiagnosticStatus.WARN, _NOT_COMMANDING[self.lifecycle])))

    def _configure(self) -> None:
        scenario = load_scenario(self.values['scenario'])
        check_hill_frame(scenario)
        config = _config(self.values)
        envelope = _envelope(scenario, self.values)
        start = time.perf_counter()
        planner = RecedingHorizonPlanner(scenario, config)   # compiles now
        self.compile_s = time.perf_counter() - start
        self.scenario, self.config, self.envelope, self.planner = (scenario, config, envelope,
                                                                   planner)
        self._forget()
        self._report_file = (FsPath(self.values['report_file']).open('a')
                             if self.values['report_file'] else None)
        # Commands and plans go out only while active (lifecycle publishers); the target sets
        # describe the scenario and are latched for viewers as soon as it is loaded.
        self.cmd_pub = topics.create_publisher(self, topics.COMMAND, managed=True)
        self.path_pub = topics.create_publisher(self, topics.PATH, managed=True)
        self.marker_pub = topics.create_publisher(self, topics.TARGETS)
        self.state_sub = topics.create_subscription(self, topics.STATE, self._on_state)
        from ccoc_ros.ros.markers import target_markers   # line-of-sight cone, final box
        self.marker_pub.publish(target_markers(scenario, self.values['frame_id']))
        if self.values['max_state_age'] > 0 and not self.get_parameter('use_sim_time').value:
            self.get_logger().warn('use_sim_time is false: state stamps (simulated time) are '
                                   'compared with the wall clock by max_state_age')

    def _release(self) -> None:
        """Destroy what configure made (safe on a partial configure)."""
        self._destroy(self.state_sub, self.cmd_pub, self.path_pub, self.marker_pub)
        self.state_sub = self.cmd_pub = self.path_pub = self.marker_pub = None
        self.close()
        self.scenario = self.config = self.envelope = self.planner = None

    def _configured(self) -> bool:
        return self.planner is not None and self.envelope is not None

    def _activated(self) -> None:
        """Start answering states (the lifecycle publishers are enabled)."""
        assert self.planner is not None and self.envelope is not None
        scenario, config = self.planner.scenario, self.planner.config
        self.get_logger().info(
            f'planner ready: {scenario.name}, N={scenario.horizon}, '
            f'{config.method.value}/{config.allocation.value}, '
            f'alpha={self.planner.alpha:g}, envelope |p| <= {self.envelope.max_position:.6g} m, '
            f'|v| <= {self.envelope.max_speed:.6g} m/s, compiled in {self.compile_s * 1e3:.0f} ms')
        if not self._starting:
            self._publish_diagnostics(DiagnosticStatus.OK, 'active: answering states')

    def _deactivated(self) -> None:
        """Stop commanding (the lifecycle publishers are disabled); keep the risk books."""
        self.get_logger().info('planner deactivated: not commanding')
        self._publish_diagnostics(DiagnosticStatus.WARN, 'deactivated: not commanding')

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """``~/reset``: start a new episode (as a state stamped 0 after later ones does)."""
        if self.planner is None:
            response.success = False
            response.message = f'{self.lifecycle}: nothing to reset (configure the planner)'
            return response
        spent, alpha = self.planner.risk_spent, self.planner.alpha
        check = self.planner.model_check.status()
        self._new_episode()
        self.planner.reset_model_check()
        response.success = True
        response.message = (f'new episode: risk books cleared ({spent:.6g} of alpha {alpha:g} '
                            f'had been spent); model check restarted (it said: '
                            f'{check.describe()})')
        self.get_logger().info(response.message)
        self._publish_diagnostics(DiagnosticStatus.OK, 'reset: new episode')
        return response

    # -- parameters -------------------------------------------------------------------------
    def _on_set(self, params) -> SetParametersResult:
        values = dict(self.values)
        for p in params:
            if p.name in _CONFIG_PARAMS or p.name in _CHECK_PARAMS:
                values[p.name] = p.value
            elif p.name == 'use_sim_time':
                continue
            elif p.name in self.values:
                return SetParametersResult(successful=False, reason=(
                    f'{p.name} is structural (it shapes the compiled problem or the topics): '
                    'restart the node to change it'))
        try:
            config = _config(values)
            if self.planner is None:      # unconfigured: configure checks against the scenario
                StateEnvelope(values['max_position'] or 1.0, values['max_speed'] or 1.0)
                envelope = None
            else:
                envelope = _envelope(self.planner.scenario, values)
                self.planner.reconfigure(config)      # keeps the episode's risk accounting
        except (CcocError, ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.values = values
        if self.planner is not None:
            self.config = config
            self.envelope = envelope
        return SetParametersResult(successful=True)

    # -- input checks -----------------------------------------------------------------------
    def _reject(self, why: str, detail: str) -> None:
        self.rejected[why] = self.rejected.get(why, 0) + 1
        # Throttled for each reason: a stale state right after a bad frame gets its own line.
        self._reject_throttle.warn(why, f'state rejected ({why}): {detail}')
        self._publish_diagnostics(DiagnosticStatus.WARN, f'state rejected: {why}')

    def _step_of(self, msg: Odometry, scenario: Scenario, envelope: StateEnvelope) -> int | None:
        if msg.header.frame_id != self.values['frame_id']:
            self._reject('frame', f'frame_id {msg.header.frame_id!r}, expected '
                         f'{self.values["frame_id"]!r}')
            return None
        p, v = msg.pose.pose.position, msg.twist.twist.linear
        x = np.array([p.x, p.y, p.z, v.x, v.y, v.z], dtype=float)
        if not np.all(np.isfinite(x)):
            self._reject('non_finite', 'position or velocity is NaN or Inf')
            return None
        outside = envelope.violation(x)
        if outside:
            self._reject('envelope', f'{outside} (outside the state envelope)')
            return None
        t = from_stamp(msg.header.stamp)
        period = scenario.period
        k = int(round(t / period))
        if abs(t - k * period) > 1e-3 * period:
            self._reject('stamp', f'stamp {t:.3f} s is not on a step (period {period:g} s)')
            return None
        if k == scenario.horizon and self.planner is not None:
            self.planner.observe(k, x)          # the last transition is tested all the same
        if k >= scenario.horizon or k < 0:
            self._reject('after_final_step', f'stamp {t:.3f} s is step {k}, the horizon has '
                         f'{scenario.horizon} steps')
            return None
        if t == self._last_stamp and self._last_command is not None and np.array_equal(x, self._x):
            return -1                                   # the same state again: answer again
        # Every check comes before any change: a rejected state leaves the planner as it was
        # (a stale state stamped 0 must not wipe the risk books of the episode in flight).
        new_episode = k == 0 and t <= self._last_stamp
        if t <= self._last_stamp and not new_episode:
            self._reject('out_of_order', f'stamp {t:.3f} s is not after {self._last_stamp:.3f} s')
            return None
        age = self.values['max_state_age']
        now = self.get_clock().now().nanoseconds * 1e-9
        if age > 0.0 and now - t > age:
            self._reject('stale', f'state is {now - t:.1f} s old (max_state_age {age:g} s)')
            return None
        if new_episode:
            self._new_episode()                         # accepted: a new episode starts
        self._last_stamp = t
        self._x = x
        return k

    def _new_episode(self) -> None:
        """Forget the episode: risk books, last certified plan, last state and command."""
        if self.planner is not None:
            self.planner.reset()
        self.last = None
        self._last_stamp = -math.inf
        self._last_command = None

    # -- the work ---------------------------------------------------------------------------
    def _on_state(self, msg: Odometry) -> None:
        planner, envelope = self.planner, self.envelope
        if self.lifecycle is not Lifecycle.ACTIVE or planner is None or envelope is None:
            # Not active: no command, no change to the episode; say so.
            self.ignored += 1
            self.get_logger().warn(f'{self.lifecycle}: state ignored, not commanding',
                                   throttle_duration_sec=5.0)
            self._publish_diagnostics(DiagnosticStatus.WARN,
                                      f'{self.lifecycle}: not commanding (state ignored)')
            return
        try:
            k = self._step_of(msg, planner.scenario, envelope)
        except Exception as exc:   # never let a malformed message kill the node
            self._reject('malformed', str(exc))
            return
        if k is None:
            return
        if k == -1:
            self.cmd_pub.publish(self._last_command)     # the simulator re-sent its state
            return
        step = planner.make_step(k, self._x)
        self.last = step
        self.decisions += 1
        cmd = messages.vector3(msg.header.stamp, step.command, self.values['frame_id'])
        self.cmd_pub.publish(cmd)
        self._last_command = cmd
        if step.predicted is not None:
            self.path_pub.publish(messages.path(step.predicted, msg.header.stamp,
                                                planner.scenario.period, self.values['frame_id']))
        level = DiagnosticStatus.OK if step.certified else DiagnosticStatus.ERROR
        message = ('certified plan' if step.certified
                   else f'fallback {step.fallback.value}: {step.reason}')
        if step.certified and planner.history_lost:
            level, message = DiagnosticStatus.WARN, 'certified plan; earlier steps uncertified'
        if step.books_exceeded > 0.0:
            level = max(level, DiagnosticStatus.WARN)
            message += (f'; closed-loop bound exceeded: the books pass alpha by '
                        f'{step.books_exceeded:.3g} once step {k + 1} is flown')
        if step.widened:
            message += f'; {step.widened}'
        checked = step.model_check
        if checked.verdict is not Verdict.OK and checked.verdict is not Verdict.OFF:
            # a certificate resting on a model the innovations refute (or put in doubt)
            level = max(level, DiagnosticStatus.WARN)
            message += f'; {checked.describe()}'
            if checked.verdict is Verdict.REJECTED:
                self._model_throttle.warn('rejected', f'step {k}: {checked.describe()}')
        self._publish_diagnostics(level, message)
        if not step.certified:
            self.get_logger().error(f'step {k}: {message}', throttle_duration_sec=5.0)
        if self._report_file is not None:
            sol = step.solution
            self._report_file.write(json.dumps({
                'step': k, 'certified': step.certified, 'fallback': step.fallback.value,
                'command': step.command.tolist(), 'solve_time_ms': step.solve_time_s * 1e3,
                'iterations': None if sol is None else sol.iterations,
                'cost': None if sol is None or not sol.ok else sol.cost,
                'risk_budget': step.risk_budget, 'risk_spent': step.risk_spent,
                'risk_planned': step.risk_planned, 'risk_booked': step.risk_booked,
                'booked_on': step.certificate, 'books_exceeded': step.books_exceeded,
                'reason': step.reason, 'widened': step.widened,
                **step.model_check.to_dict()}) + '\n')
            self._report_file.flush()

    # -- messages ---------------------------------------------------------------------------
    def _publish_diagnostics(self, level: int, message: str) -> None:
        values = status.planner_values(self.last, self.planner, self.rejected, self.lifecycle,
                                       self.ignored)
        self.diag_pub.publish(messages.diagnostics(
            self.get_clock().now().to_msg(), 'planner',
            [(status.PLANNER_STATUS, level, message, values)]))

    def close(self) -> None:
        """Close the report file (flushed after every decision); safe to call twice."""
        if self._report_file is not None:
            self._report_file.close()
            self._report_file = None


def main(args=None) -> int:
    """Console entry point ``planner_node``."""
    return run(PlannerNode, args, done=lambda node: bool(getattr(node, 'finished')))


if __name__ == '__main__':
    sys.exit(main())


__all__ = ['PlannerNode', 'main', 'ConfigError']
