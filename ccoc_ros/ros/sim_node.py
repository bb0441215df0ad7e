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
ROS 2 simulator node: CWH (or any scenario) dynamics with a freshly sampled ``B(k)`` per step.

Publishes the deputy state as ``nav_msgs/Odometry`` stamped with the simulated time
``t_k = k T`` and ``/clock`` (``rosgraph_msgs/Clock``) so that other nodes can run with
``use_sim_time``; consumes ``geometry_msgs/Vector3Stamped`` delta-v commands (m/s, Hill frame),
saturating one outside the admissible set (with a warning). ``lockstep`` (default) waits for
the command stamped with each state, ``realtime`` advances every ``T / real_time_factor``
seconds. At the end of the horizon it reports per step which half-spaces held, writes the
result file and exits (or starts the next of ``episodes``). Topic names, types and QoS come
from :mod:`ccoc_ros.ros.topics`; the MCAP log records every logged topic of the table under
the name its entity resolved to (give both nodes the same remapping rules). ``doc/ros.md``
documents the node: its lifecycle, the log's health on ``/diagnostics``, signals.

Logging never stops the flight: a failing medium is one ERROR, and the flight goes on without
logging (the log keeps every step flushed before). A result file that cannot be written is one
ERROR too, and exit status 1. SIGINT and SIGTERM end the process as ``shutdown`` does: the log
is finalised and the result file written (an episode cut short under ``unfinished``).

The node is a managed (lifecycle) node, as the planner is. *Unconfigured*: parameters and the
``/diagnostics`` publisher only. ``configure`` loads the scenario, creates the topic entities
(lifecycle publishers) and opens the log: *inactive*, nothing is stepped or published but
diagnostics. ``activate`` starts (or resumes) stepping; ``deactivate`` pauses at the step in
flight (the log stays open; a lockstep state is sent again on resuming); ``cleanup`` and
``shutdown`` finalise the log and write the result file (an episode cut short under
``unfinished``), then release what ``configure`` made; after ``shutdown`` the process exits.
With ``autostart`` (default) it configures and activates itself at start-up.

This module is the ROS plumbing of pieces without ROS: :mod:`ccoc_ros.closed_loop.simulator`
(the numerics), :mod:`~ccoc_ros.closed_loop.lockstep` (the pacing), the log
(:mod:`~ccoc_ros.logs.failsoft`) and the result file (:mod:`~ccoc_ros.closed_loop.result_file`).
"""

from __future__ import annotations

from functools import partial
import json
import os
from pathlib import Path
import sys
import time
from typing import Any, cast

from ccoc_ros.closed_loop.lockstep import Action, Pacer, Pacing, SimMode
from ccoc_ros.closed_loop.result_file import (
    episode_record, held_lines, ResultFile, step_records)
from ccoc_ros.closed_loop.simulator import Simulator
from ccoc_ros.closed_loop.streams import episode_streams
from ccoc_ros.closed_loop.world import WorldFault
from ccoc_ros.errors import ConfigError, DimensionError
from ccoc_ros.logs.failsoft import FailSoftLog
from ccoc_ros.logs.split import SplitPolicy
from ccoc_ros.model.problem import Scenario
from ccoc_ros.model.scenario_file import load_scenario, resolve_scenario_path
from ccoc_ros.ros import messages, status, topics
from ccoc_ros.ros.common import (
    check_hill_frame, from_stamp, Lifecycle, Param, ReasonThrottle, run, to_stamp)
from ccoc_ros.ros.managed import ManagedNode
from ccoc_ros.validation import parse_enum
from geometry_msgs.msg import Vector3Stamped
import numpy as np
from rosgraph_msgs.msg import Clock

PARAMS = [
    Param('scenario', 'paper_gamma', 'Scenario YAML path or shipped name', read_only=True),
    Param('seed', 0, 'Seed of the B(k) draws: episode e draws from SeedSequence(seed, '
          'spawn_key=(e, 0)), as episode e of ccoc closed-loop and ccoc campaign do', 0,
          2 ** 31 - 1, read_only=True),
    Param('initial_state', [0.0], 'Initial state override (n numbers); [0.0] for the '
          "scenario's", read_only=True),
    Param('mode', 'lockstep', 'lockstep or realtime (SimMode)', read_only=True),
    Param('plant', 'cwh', "What is flown: cwh (the planner's model) or basilisk (chief and "
          'deputy integrated by Basilisk; the same draws of B(k))', read_only=True),
    Param('fault_efficiency', 1.0, 'World fault: every multiplier of B(k) scaled (0.9: the '
          'thrusters deliver 10% less); 1: none', read_only=True),
    Param('fault_variance', 1.0, 'World fault: the variance of the multipliers about their mean '
          'scaled; 1: none', read_only=True),
    Param('fault_stuck_axis', -1, 'World fault: this input column delivers nothing; -1: none',
          read_only=True),
    Param('fault_family', 'model', 'World fault: the law of the multipliers, model (none), '
          'uniform or two_point (the same mean and variance)', read_only=True),
    Param('fault_step', 0, 'World fault: the first step (0-based) it acts on', read_only=True),
    Param('real_time_factor', 10.0, 'Simulated seconds per wall second in realtime mode',
          0.001, 1e6, read_only=True),
    Param('command_timeout', 5.0, 'Lockstep: coast with zero input after this many wall '
          'seconds without a command', 0.01, 3600.0),
    Param('resend_interval', 0.5, 'Lockstep: publish the state again after this many wall s '
          'without a command', 0.01, 3600.0),
    Param('startup_timeout', 30.0, 'Wait this long (wall s) for a state subscriber and a '
          'command publisher before the first state', 0.0, 3600.0),
    Param('startup_settle', 0.5, 'Wall s to wait after both topics matched before the first '
          'state', 0.0, 60.0),
    Param('drain_time', 0.3, 'Wall s to keep logging after the last step', 0.0, 60.0),
    Param('episodes', 1, 'Episodes to fly before exiting', 1, 1_000_000, read_only=True),
    Param('exit_on_done', True, 'Exit when the episodes are flown', read_only=True),
    Param('frame_id', 'chief_hill', "The chief's Hill frame", read_only=True),
    Param('child_frame_id', 'deputy', 'Frame of the deputy body', read_only=True),
    Param('result_file', '', 'Write the episode results as JSON here; empty for none',
          read_only=True),
    Param('log_file', '', 'MCAP log of the run (rosbag2 format); empty: runs/sim-<time>.mcap, '
          '"none": no log', read_only=True),
    Param('max_bag_size', 0, "Split the log (rosbag2's --max-bag-size): start the next file "
          'of a bag directory <log_file without .mcap>/<name>_<k>.mcap when one reaches this '
          'many bytes; 0: one file', 0, 2 ** 62, read_only=True),
    Param('max_bag_duration', 0.0, "Split the log (rosbag2's --max-bag-duration): start the "
          'next file when one spans this many seconds of log time; 0: no limit', 0.0, 1e9,
          read_only=True),
    Param('autostart', True, 'Configure and activate at start-up; false: stay unconfigured '
          'until told through the lifecycle services (change_state)', read_only=True),
    *topics.retired_parameters(topics.SIM),
]


#: The node's attributes that hold what configure makes (reset by cleanup).
_ENTITIES = ('timer', 'cmd_sub', 'state_pub', 'clock_pub', 'applied_pub', 'final_pub', 'xi_pub',
             'truth_pub')


def _entities(node: Any, on_command: Any, on_logged: Any,
              log_on: bool) -> tuple[dict[str, Any], dict[str, Any]]:
    """
    Create the simulator's publishers and subscriptions from the topic table.

    Every entity under its relative name: rcl applies the remapping rules at creation, and the
    entity tells the name it resolved to (the name it is logged as). What the simulator
    publishes goes out only while it is active (lifecycle publishers).

    Parameters
    ----------
    node : SimNode
        The node.
    on_command : callable
        Callback of the command subscription.
    on_logged : callable
        ``on_logged(key, msg)``: callback of the planner's logged topics (subscribed only
        with ``log_on``: the planner's plan and diagnostics go into the same log).
    log_on : bool
        Whether the run is logged.

    Returns
    -------
    pubs, subs : dict
        Table key -> entity.

    """
    pubs = {t.key: topics.create_publisher(node, t, managed=True)
            for t in topics.published_by(topics.SIM) if t is not topics.DIAGNOSTICS}
    subs = {topics.COMMAND.key: topics.create_subscription(node, topics.COMMAND, on_command)}
    for t in topics.subscribed_by(topics.SIM):
        if t.key not in subs and t.logged and log_on:
            subs[t.key] = topics.create_subscription(node, t, partial(on_logged, t.key))
    return pubs, subs


def _simulator(values: dict[str, Any]) -> tuple[Simulator, np.ndarray | None]:
    """
    Build the simulator the parameters describe, and the initial state they override.

    Parameters
    ----------
    values : dict
        The node's parameters (``scenario``, ``initial_state``, ``seed``, ``plant``, the
        ``fault_*`` ones).

    Returns
    -------
    simulator : Simulator
    x0 : ndarray, shape (n,), or None
        The override (None: the scenario's own initial state).

    Raises
    ------
    ConfigError
        A scenario or a value that is not valid (a frame other than the chief's Hill frame,
        an initial state of the wrong size, a fault out of range).

    """
    scenario = load_scenario(values['scenario'])
    check_hill_frame(scenario)
    x0 = list(values['initial_state'])
    if x0 != [0.0] and len(x0) != scenario.n:
        raise DimensionError('initial_state', f'expected {scenario.n} numbers, got {len(x0)}')
    fault = WorldFault(efficiency=values['fault_efficiency'], variance=values['fault_variance'],
                       stuck_axis=values['fault_stuck_axis'], family=values['fault_family'],
                       step=values['fault_step'])
    return (Simulator(scenario, values['seed'], plant=values['plant'], fault=fault),
            None if x0 == [0.0] else np.array(x0, dtype=float))


def _log_metadata(values: dict[str, Any], names: dict[str, str], fault: str) -> dict[str, Any]:
    """Return the ``ccoc_ros`` record of the log: the scenario (its text), seed, mode, topics."""
    source = resolve_scenario_path(values['scenario']).read_text()
    return {'scenario': values['scenario'], 'scenario_source': source, 'seed': values['seed'],
            'mode': values['mode'], 'plant': values['plant'], 'fault': fault,
            'topics': json.dumps(names, sort_keys=True)}


def _read_command(msg: Vector3Stamped, frame_id: str) -> tuple[Any, Any]:
    """Read a command as ``(u, stamp s)``, or say why it is ignored: ``(reason, why)``."""
    try:
        u = np.array([msg.vector.x, msg.vector.y, msg.vector.z], dtype=float)
        t = from_stamp(msg.header.stamp)
    except Exception as exc:   # never crash on a malformed message
        return 'malformed', f'malformed: {exc}'
    if msg.header.frame_id != frame_id:
        return 'frame', f'in frame {msg.header.frame_id!r}, expected {frame_id!r}'
    return u, t


class SimNode(ManagedNode):
    """
    Thin adapter around :class:`Simulator` with a lockstep or real-time clock.

    A managed (lifecycle) node (its states: the module's documentation), constructed as
    :class:`ManagedNode` says.
    """

    os_error_field = 'log_file'

    def __init__(self, **kwargs) -> None:
        super().__init__(topics.SIM, PARAMS, **kwargs)
        self.mode = SimMode.LOCKSTEP           # set from the parameter by configure
        self._sim: Simulator | None = None
        self.x0: np.ndarray | None = None
        # What configure makes and cleanup destroys (None while unconfigured).
        self.state_pub = self.clock_pub = self.applied_pub = self.final_pub = cast(Any, None)
        self.xi_pub = self.truth_pub = self.cmd_sub = self.timer = cast(Any, None)
        self._subs: dict[str, Any] = {}
        logger = self.get_logger()
        #: The MCAP log (open from configure to cleanup or shutdown).
        self.log = FailSoftLog(logger.error, logger.info, changed=self._report)
        #: The JSON result file (after an episode when due, the last one, and on winding up).
        self.result_file = ResultFile(self.values['result_file'], logger.error, logger.info)
        self.results: list[dict] = []
        self._ignore_throttle = ReasonThrottle(logger.warn)
        # The log's health and the lifecycle state are reported in every state.
        self.diag_pub = topics.create_publisher(self, topics.DIAGNOSTICS)
        self.topic_names: dict[str, str] = {topics.DIAGNOSTICS.key: self.diag_pub.topic_name}
        self.received: dict[str, int] = {}
        self._forget()
        self.start('sim')
        if not self.values['autostart']:
            self._report()

    def _forget(self) -> None:
        """Start the flight afresh: no episode flown, nothing waited for."""
        self.episode, self.results, self._ignored = 0, [], 0
        v = self.values
        self.pacer = Pacer(Pacing(self.mode is SimMode.LOCKSTEP, v['command_timeout'],
                                  v['resend_interval'], v['startup_timeout'],
                                  v['startup_settle'], v['drain_time']))

    @property
    def scenario(self) -> Scenario:
        """Return the scenario that ``configure`` loaded (the simulator's)."""
        return self.sim.scenario

    @property
    def sim(self) -> Simulator:
        """Return the simulator (made by ``configure``)."""
        if self._sim is None:
            raise RuntimeError(f'sim_node is {self.lifecycle}: no simulator')
        return self._sim

    @property
    def exit_status(self) -> int:
        """Return the process's exit status: 1 while the result file could not be written."""
        return self.result_file.exit_status

    @property
    def finished(self) -> bool:
        """Tell whether the process may end: episodes flown with ``exit_on_done``, or shut down."""
        return (self.pacer.flown and self.values['exit_on_done']) or self.shut_down

    # -- lifecycle --------------------------------------------------------------------------
    def _recover(self) -> None:
        """Finalise the log and the result file, then release what configure made."""
        self.close()
        self._release()

    def _configured(self) -> bool:
        return self._sim is not None

    def _configure(self) -> None:
        if self.get_parameter('use_sim_time').value:
            raise ConfigError('use_sim_time', 'the simulator is the source of /clock: run it '
                              'with use_sim_time false')
        self.mode = parse_enum(SimMode, self.values['mode'], 'mode')
        self._sim, self.x0 = _simulator(self.values)
        scenario = self._sim.scenario
        self._forget()
        pubs, self._subs = _entities(self, self._on_command, self._log_received,
                                     self.values['log_file'] != 'none')
        self.state_pub, self.clock_pub = pubs[topics.STATE.key], pubs[topics.CLOCK.key]
        self.applied_pub, self.final_pub = pubs[topics.APPLIED.key], pubs[topics.FINAL_STATE.key]
        self.xi_pub, self.truth_pub = pubs[topics.MULTIPLIERS.key], pubs[topics.TRUTH.key]
        self.cmd_sub = self._subs[topics.COMMAND.key]
        self.topic_names = {topics.DIAGNOSTICS.key: self.diag_pub.topic_name,
                            **{key: e.topic_name for key, e in {**pubs, **self._subs}.items()}}
        self.received = dict.fromkeys(self._subs, 0)
        self._open_log()
        self.sim.reset(self.x0, seed=episode_streams(self.values['seed'], self.episode))
        period = (scenario.period / self.values['real_time_factor']
                  if self.mode is SimMode.REALTIME else 0.002)
        self.timer = self.create_timer(period, self._tick)

    def _release(self) -> None:
        """Destroy what configure made (safe on a partial configure)."""
        made = [getattr(self, name) for name in _ENTITIES if name != 'cmd_sub']  # in _subs
        self._destroy(*made, *self._subs.values())
        for name in _ENTITIES:
            setattr(self, name, None)
        self._subs = {}
        self._sim = None

    def _activated(self) -> None:
        """Start stepping and publishing the state, or resume at the step in flight."""
        v = self.values
        self.get_logger().info(
            f'sim resumed at step {self.sim.k} of episode {self.episode}' if self.pacer.start()
            else f'sim ready: {self.scenario.name}, {v["mode"]}, seed {v["seed"]}, plant '
            f'{v["plant"]}, fault {self.sim.fault.describe()}')
        self._report()

    def _deactivated(self) -> None:
        """Pause at the step in flight: nothing is stepped or published; the log stays open."""
        self.pacer.pause()
        self.get_logger().info(f'sim deactivated: paused at step {self.sim.k} of episode '
                               f'{self.episode}; the log stays open')
        self._report()

    def close(self) -> None:
        """Finalise the log, then write the result file (with ``unfinished``); safe twice."""
        self.log.close()
        if self._sim is not None:
            self._write_results(ResultFile.unfinished(
                self.episode, self.values['seed'], self.sim.k, self.sim.done, self._per_step()))

    # -- logging ----------------------------------------------------------------------------
    def _open_log(self) -> None:
        name = self.values['log_file']
        if name == 'none':
            self.log.reset()
            return
        path = Path(name or f'runs/sim-{time.strftime("%Y%m%d-%H%M%S")}-{os.getpid()}.mcap')
        # An existing file, a bad path: configuration errors; a failing medium: no log.
        self.log.open(path, [(self.topic_names[t.key], t.msg_type, t.profile)
                             for t in topics.TOPICS if t.logged and t.key in self.topic_names],
                      _log_metadata(self.values, self.topic_names, self.sim.fault.describe()),
                      SplitPolicy(self.values['max_bag_size'],
                                  float(self.values['max_bag_duration'])))

    def _log(self, key: str, msg, sim_time: float | None = None) -> None:
        """Write a message of the table topic ``key`` under the name its entity resolved to."""
        if self.log.active:
            self.log.write(self.topic_names[key], msg, sim_time)

    def _log_received(self, key: str, msg) -> None:
        # Its own statuses come back on /diagnostics: logged, not counted as the planner's.
        if key != topics.DIAGNOSTICS.key or not all(
                st.hardware_id == topics.SIM for st in msg.status):
            self.received[key] += 1
        self._log(key, msg)

    def _report(self, failure: str | None = None) -> None:
        """Say the log's health and the simulation's state (and a failure) (:mod:`.status`)."""
        if self.context.ok():   # else a signal shut the context down: the process is ending
            self._publish(self.diag_pub, status.sim_diagnostics(self, failure))

    def _out(self, pub: Any, key: str, msg: Any, t: float) -> None:
        """Publish ``msg`` (simulated time ``t``) and log it under the table topic ``key``."""
        self._publish(pub, msg)
        self._log(key, msg, t)

    def _publish(self, pub: Any, msg: Any) -> None:
        """Publish, unless a signal shut the context down meanwhile (the step goes on)."""
        try:
            pub.publish(msg)
        except Exception:
            # rclpy's signal handler shuts the context down at once, even mid-step: finish it.
            if self.context.ok():
                raise

    def _check_logged(self) -> None:
        """Warn when the planner's topics never arrived although its commands did."""
        missing = [self.topic_names[k] for k, n in self.received.items() if n == 0]
        if self.log.active and self.received.get(topics.COMMAND.key) and missing:
            self.get_logger().warn(f'nothing received on {", ".join(missing)}, so not logged: '
                                   'if the planner publishes them, give both nodes the same '
                                   'remapping rules (--ros-args -r ...)')

    # -- commands ---------------------------------------------------------------------------
    def _on_command(self, msg: Vector3Stamped) -> None:
        self.received[topics.COMMAND.key] += 1
        self._log(topics.COMMAND.key, msg)
        read = _read_command(msg, self.values['frame_id'])
        if isinstance(read[0], str):
            self._ignore(*read)
            return
        u, t = read
        expected = self.sim.k * self.scenario.period
        if not self.pacer.accept(u, t, expected, self.scenario.period):
            self._ignore('stamp', f'stamped {t:.3f} s, waiting for {expected:.3f} s')
        elif not np.all(np.isfinite(u)):
            self.get_logger().warn('non-finite command: applying zero on those axes',
                                   throttle_duration_sec=5.0)

    def _ignore(self, reason: str, why: str) -> None:
        """Count an ignored command; warn at most every 5 s for each ``reason``."""
        self._ignored += 1
        self._ignore_throttle.warn(reason, f'command ignored: {why}')

    # -- stepping ---------------------------------------------------------------------------
    def _publish_state(self, resend: bool = False) -> None:
        t = self.sim.k * self.scenario.period
        clock = Clock(clock=to_stamp(t))
        self._out(self.clock_pub, topics.CLOCK.key, clock, t)
        msg = messages.odometry(t, self.sim.x, self.values['frame_id'],
                                self.values['child_frame_id'])
        self.pacer.sent(resend)
        self._out(self.state_pub, topics.STATE.key, msg, t)
        if not resend:
            self._publish_truth(t)

    def _publish_truth(self, t: float) -> None:
        """Publish and log the plant's inertial states (a plant that has them)."""
        truth = self.sim.truth()
        if truth is not None:
            msg = messages.inertial_truth(truth.chief, truth.deputy)
            self._out(self.truth_pub, topics.TRUTH.key, msg, t)

    def _tick(self) -> None:
        if self.lifecycle is not Lifecycle.ACTIVE:
            return                  # paused (inactive): nothing is stepped or published
        # both directions matched (not merely known): first state and command go at once
        decision = self.pacer.next_action(lambda: self.state_pub.get_subscription_count() > 0
                                          and self.cmd_sub.get_publisher_count() > 0)
        if decision.action is Action.DRAINED:
            self._check_logged()
            self.timer.cancel()
            self._report()
        elif decision.action in (Action.SEND, Action.RESEND):
            self._publish_state(resend=decision.action is Action.RESEND)
        elif decision.action is Action.STEP:
            self._step(decision.timed_out, decision.waited)

    def _step(self, timed_out: bool, waited: float) -> None:
        if timed_out:
            self.get_logger().warn(f'step {self.sim.k}: no command after {waited:.2f} s, '
                                   'coasting with zero input', throttle_duration_sec=2.0)
        command = self.pacer.command
        rec = self.sim.make_step(np.zeros(self.scenario.m) if command is None else command)
        self.pacer.stepped(timed_out)
        t = rec.step * self.scenario.period
        applied = messages.vector3(to_stamp(t), rec.applied, self.values['frame_id'])
        xi = messages.multipliers(rec.step, rec.xi)
        self._out(self.applied_pub, topics.APPLIED.key, applied, t)
        self._out(self.xi_pub, topics.MULTIPLIERS.key, xi, t)
        self.log.keep_step()              # this step is on disk before the next one starts
        self._report()
        if rec.saturated:
            self.get_logger().warn(f'step {rec.step}: command {rec.requested.tolist()} saturated '
                                   f'to {rec.applied.tolist()}')
        if self.sim.done:
            self._finish_episode()
        else:
            self._publish_state()

    def _finish_episode(self) -> None:
        res = self.sim.result()
        t = self.sim.k * self.scenario.period
        # x(N): not for the planner, for the log and viewers.
        final = messages.odometry(t, self.sim.x, self.values['frame_id'],
                                  self.values['child_frame_id'])
        self._out(self.final_pub, topics.FINAL_STATE.key, final, t)
        self._publish_truth(t)
        self.log.flush()
        steps = self._per_step()
        self.results.append(episode_record(self.episode, self.values['seed'], res,
                                           self._ignored, steps))
        for line in held_lines(self.episode, steps, res):
            self.get_logger().info(line)
        self.episode += 1
        last = self.episode >= self.values['episodes']
        if last or self.result_file.due():
            self._write_results()
        if last:
            # Keep listening a moment so that the planner's path and diagnostics of the last
            # step, published just after its command, reach the log too.
            self.pacer.drain()
            return
        self.sim.reset(self.x0, seed=episode_streams(self.values['seed'], self.episode))
        self.pacer.next_episode()

    def _per_step(self) -> list[dict]:
        """Return the records of the episode's steps so far, as the result file has them."""
        return step_records(self.sim.records, self.pacer.latency_ms, self.pacer.timed_out)

    def _write_results(self, unfinished: dict | None = None) -> None:
        self.result_file.write(self.scenario.name, self.results, self.log.record(), unfinished)


def main(args=None) -> int:
    """Console entry point ``sim_node``."""
    return run(SimNode, args, done=lambda node: bool(getattr(node, 'finished')))


if __name__ == '__main__':
    sys.exit(main())
