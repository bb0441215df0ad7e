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

"""sim_node over real rclpy: saturation, timeouts, bad commands, real-time mode, episodes."""

from ccoc_ros.closed_loop.simulator import Simulator
from ccoc_ros.closed_loop.streams import episode_streams
from ccoc_ros.model.scenario_file import load_scenario
from ccoc_ros.ros.common import RELIABLE
from ccoc_ros.ros.sim_node import SimNode
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from mcap.reader import make_reader
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from support.ros import LifecycleClient, spin_until


class FakePlanner:
    """Answers every state with a fixed command (or with a chosen bad message)."""

    def __init__(self, ctx, command, frame='chief_hill', stamp_offset=0.0):
        self.node = rclpy.create_node('fake_planner', context=ctx)
        self.pub = self.node.create_publisher(Vector3Stamped, '/deputy/cmd_dv', RELIABLE)
        self.states, self.clocks = [], []
        self.command, self.frame, self.offset = command, frame, stamp_offset
        self.until = None              # answer only the states stamped before this (s)
        self.node.create_subscription(Odometry, '/deputy/odom', self.on_state, RELIABLE)
        self.node.create_subscription(Clock, '/clock', self.clocks.append, 10)
        self.diagnostics = []          # the simulator's statuses, (level, message, values)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics,
                                      RELIABLE)
        self.simulation = []           # the messages of its 'sim_node: simulation' statuses

    def on_diagnostics(self, msg):
        for st in msg.status:
            if st.name == 'sim_node: log':
                self.diagnostics.append((int.from_bytes(st.level, 'little'), st.message,
                                         {kv.key: kv.value for kv in st.values}))
            elif st.name == 'sim_node: simulation':
                self.simulation.append(st.message)

    def on_state(self, msg):
        self.states.append(msg)
        if self.command is None or (self.until is not None
                                    and msg.header.stamp.sec >= self.until):
            return
        cmd = Vector3Stamped()
        cmd.header.stamp = msg.header.stamp
        cmd.header.stamp.sec += int(self.offset)
        cmd.header.frame_id = self.frame
        cmd.vector.x, cmd.vector.y, cmd.vector.z = (float(v) for v in self.command)
        self.pub.publish(cmd)


def fly(ctx, overrides, **fake):
    overrides = {'log_file': 'none', **overrides}
    sim = SimNode(context=ctx, parameter_overrides=[Parameter(k, value=v)
                                                    for k, v in overrides.items()])
    planner = FakePlanner(ctx, **fake)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(sim)
    ex.add_node(planner.node)
    assert spin_until(ex, lambda: sim.finished, timeout=60)
    ex.shutdown()
    sim.destroy_node()
    planner.node.destroy_node()
    return sim, planner


def test_saturates_and_publishes_clock_and_states(ros_context):
    sim, planner = fly(ros_context, {}, command=[0.5, 0.0, -0.3])
    steps = sim.results[0]['per_step']
    assert len(steps) == 5 and all(s['saturated'] for s in steps)
    assert all(s['applied'] == [0.1, 0.0, -0.1] for s in steps)
    stamps = [m.header.stamp.sec for m in planner.states]
    assert stamps == [0, 60, 120, 180, 240]
    assert [c.clock.sec for c in planner.clocks][:5] == stamps
    odom = planner.states[0]
    assert odom.header.frame_id == 'chief_hill' and odom.child_frame_id == 'deputy'
    assert odom.pose.pose.position.x == 11.0 and odom.twist.twist.linear.x == 0.0


@pytest.mark.parametrize('fake', [{'command': None}, {'command': [0.01, 0, 0], 'frame': 'map'},
                                  {'command': [0.01, 0, 0], 'stamp_offset': 7.0}])
def test_missing_or_bad_commands_coast_with_zero(ros_context, fake):
    sim, _ = fly(ros_context, {'command_timeout': 0.05, 'startup_timeout': 0.5}, **fake)
    steps = sim.results[0]['per_step']
    assert all(s['timed_out'] and s['applied'] == [0.0, 0.0, 0.0] for s in steps)
    assert sim.results[0]['commands_ignored'] == (0 if fake['command'] is None else 5)


def test_realtime_mode_and_several_episodes(ros_context, tmp_path):
    out = tmp_path / 'episodes.json'
    sim, planner = fly(ros_context, {'mode': 'realtime', 'real_time_factor': 3000.0,
                                     'episodes': 2, 'seed': 4, 'result_file': str(out)},
                       command=[0.0, 0.0, 0.0])
    assert [r['episode'] for r in sim.results] == [0, 1]
    assert [r['seed'] for r in sim.results] == [4, 4]
    first = [s['multipliers'] for s in sim.results[0]['per_step']]
    second = [s['multipliers'] for s in sim.results[1]['per_step']]
    assert not np.allclose(first, second)                   # fresh B(k) draws per episode
    # The draws of episode e are those of episode e of a campaign (or closed loop) of seed 4.
    scenario = load_scenario('paper_gamma')
    for e, drawn in enumerate((first, second)):
        reference = Simulator(scenario, episode_streams(4, e))
        expected = [reference.make_step(np.zeros(scenario.m)).xi for _ in drawn]
        np.testing.assert_array_equal(drawn, expected)
    import json
    assert len(json.loads(out.read_text())['episodes']) == 2


def test_initial_state_override_and_bad_values(ros_context):
    from ccoc_ros import ConfigError
    sim, planner = fly(ros_context, {'initial_state': [9.0, 1.0, 2.0, 0.0, 0.0, 0.0]},
                       command=[0.0, 0.0, 0.0])
    assert sim.results[0]['per_step'][0]['state'] == [9.0, 1.0, 2.0, 0.0, 0.0, 0.0]
    with pytest.raises(ConfigError, match='initial_state'):
        SimNode(context=ros_context, parameter_overrides=[
            Parameter('initial_state', value=[1.0, 2.0])])
    with pytest.raises(ConfigError, match='mode'):
        SimNode(context=ros_context, parameter_overrides=[Parameter('mode', value='warp')])


def test_sim_refuses_sim_time(ros_context):
    from ccoc_ros import ConfigError
    with pytest.raises(ConfigError, match='use_sim_time'):
        SimNode(context=ros_context, parameter_overrides=[Parameter('use_sim_time', value=True),
                                                          Parameter('log_file', value='none')])


def test_report_of_a_noisy_run_uses_the_logged_states(ros_context, tmp_path):
    import yaml

    from ccoc_ros.tools.paper import paper_config
    from ccoc_ros.tools.report import load_run
    cfg = paper_config('gamma')
    cfg['process_noise'] = {'covariance': (np.eye(6) * 1e-6).tolist()}
    scenario = tmp_path / 'noisy.yaml'
    scenario.write_text(yaml.safe_dump(cfg))
    log = tmp_path / 'log.mcap'
    sim, _ = fly(ros_context, {'scenario': str(scenario), 'log_file': str(log)},
                 command=[-0.01, 0.0, -0.01])
    episode = sim.results[0]
    run = load_run(log)
    assert [all(h) for h in run.held] == episode['constraints_held']
    np.testing.assert_allclose(run.states[-1], episode['per_step'][-1]['next_state'])
    np.testing.assert_allclose(run.states[1], episode['per_step'][0]['next_state'])
    assert 0 < run.audit_error < 0.01          # the noise, and nothing else


@pytest.mark.parametrize('room', [0, 3000, 21000, None])
def test_a_log_on_a_full_disk_is_one_error_and_the_flight_goes_on(ros_context, tmp_path,
                                                                  monkeypatch, capfd, room):
    from ccoc_ros.logs import writer as writer_module
    from ccoc_ros.logs.reader import read_messages
    from ccoc_ros.tools.report import load_run
    from support.disk import Disk
    import json

    monkeypatch.setattr(writer_module, 'os', Disk(room))     # None: room enough
    log, out = tmp_path / 'log.mcap', tmp_path / 'result.json'
    sim, planner = fly(ros_context, {'log_file': str(log), 'result_file': str(out)},
                       command=[0.01, 0.0, 0.0])
    err = capfd.readouterr().err
    assert 'Traceback' not in err and sim.exit_status == 0
    assert sim.results[0]['steps'] == 5 and len(sim.results[0]['per_step']) == 5
    result = json.loads(out.read_text())
    assert result['episodes'][0]['steps'] == 5 and result['log']['file'] == str(log)
    errors = [line for line in err.splitlines() if '[ERROR]' in line]
    kept = sim.log.steps
    # The log's health reached the other node over DDS after every step.
    levels = [d[0] for d in planner.diagnostics]
    last = planner.diagnostics[-1]
    assert len(planner.diagnostics) >= 5 and last[2]['steps_kept'] == str(kept)
    assert last[2]['file'] == str(log) and last[2]['step'] == '5'
    if room is None:
        assert errors == [] and result['log']['error'] is None and kept == 5
        assert set(levels) == {DiagnosticStatus.OK[0]} and last[1] == 'logging: 5 steps kept'
        return
    assert last[0] == DiagnosticStatus.ERROR[0] and last[2]['error'] == sim.log.error
    steps = f'{kept} step{"" if kept == 1 else "s"}'
    assert last[1] == f'logging failed: {sim.log.error}; {steps} kept'
    assert 'No space left on device' in last[1]
    assert len(errors) == 1 and 'No space left on device; logging stopped' in errors[0]
    assert result['log']['error'] == sim.log.error and result['log']['steps'] == kept < 5
    assert ('it holds no step' in errors[0]) == (kept == 0)
    assert (kept > 0) == (room > 20000)            # the first chunk holds the schemas: ~19 kB
    applied = [m for m in read_messages(log) if m.topic == '/sim/cmd_applied']
    assert len(applied) == kept                     # every step flushed before the failure
    if kept:
        run = load_run(log)
        assert run.steps == kept
        np.testing.assert_allclose(run.applied, [s['applied'] for s in
                                                 sim.results[0]['per_step'][:kept]])


def test_a_result_file_that_cannot_be_written_is_one_error_and_exit_status_1(
        ros_context, tmp_path, capfd):
    (tmp_path / 'file').write_text('')
    sim, _ = fly(ros_context, {'result_file': str(tmp_path / 'file' / 'result.json'),
                               'episodes': 2, 'mode': 'realtime', 'real_time_factor': 3000.0},
                 command=[0.0, 0.0, 0.0])
    err = capfd.readouterr().err
    errors = [line for line in err.splitlines() if '[ERROR]' in line]
    assert len(errors) == 1 and 'cannot write the result file' in errors[0]
    assert 'exit with status 1' in errors[0] and 'Traceback' not in err
    assert [r['steps'] for r in sim.results] == [5, 5] and sim.exit_status == 1


def test_ignored_commands_are_throttled_per_reason(ros_context, capfd):
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter('log_file', value='none')])
    try:
        def command(frame='chief_hill', sec=99):
            msg = Vector3Stamped()
            msg.header.frame_id, msg.header.stamp.sec = frame, sec
            return msg

        sim._on_command(command(frame='map'))           # wrong frame
        sim._on_command(command())                      # then a wrong stamp: its own line
        sim._on_command(command(frame='map'))           # the same reason again: throttled
        sim._on_command(command(frame='odom'))
        warned, since = sim._ignore_throttle.last['frame']
        assert since == 2
        sim._ignore_throttle.last['frame'] = (warned - 6.0, since)   # as if 6 s had passed
        sim._on_command(command(frame='map'))
        lines = [line for line in capfd.readouterr().err.splitlines() if 'ignored' in line]
    finally:
        sim.destroy_node()
    assert len(lines) == 3 and sim._ignored == 5
    assert "command ignored: in frame 'map', expected 'chief_hill'" in lines[0]
    assert 'command ignored: stamped 99.000 s, waiting for 0.000 s' in lines[1]
    assert lines[2].endswith("in frame 'map', expected 'chief_hill' (2 more like it in the "
                             'last 6 s)')


# -- the managed lifecycle, driven through the standard services from another node ----------

class Manager(LifecycleClient):
    """Another node that drives the simulator through /sim/change_state and /sim/get_state."""

    def __init__(self, node):
        super().__init__(node, '/sim')


def _simulation_status(planner):
    """Return the message of the last 'sim_node: simulation' status the fake planner heard."""
    return planner.simulation[-1] if planner.simulation else None


def _wait(ex, seconds):
    spin_until(ex, lambda: False, timeout=seconds)


def test_sim_lifecycle_transitions(ros_context, tmp_path):
    from ccoc_ros.logs.reader import read_messages
    from ccoc_ros.tools.report import load_run
    from lifecycle_msgs.msg import Transition
    import json
    log, out = tmp_path / 'log.mcap', tmp_path / 'result.json'
    # Lockstep, and a planner that answers only the states it is allowed to: the simulator
    # then waits at a known step (sending its state again every resend_interval), whatever
    # the load of the machine.
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter('autostart', value=False), Parameter('log_file', value=str(log)),
        Parameter('result_file', value=str(out)), Parameter('startup_settle', value=0.2),
        Parameter('command_timeout', value=3600.0), Parameter('resend_interval', value=0.2)])
    planner = FakePlanner(ros_context, command=[0.0, 0.0, 0.0])
    manager = Manager(planner.node)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(sim)
    ex.add_node(planner.node)

    def states_at(stamp):
        return sum(m.header.stamp.sec == stamp for m in planner.states)

    try:
        # Unconfigured: no scenario, no log, no state publisher; bad transitions refused.
        assert manager.state(ex) == 'unconfigured'
        assert sim.state_pub is None and not log.exists()
        for bad in (Transition.TRANSITION_ACTIVATE, Transition.TRANSITION_DEACTIVATE,
                    Transition.TRANSITION_CLEANUP, 99):
            assert not manager.transition(ex, bad)
            assert manager.state(ex) == 'unconfigured'
        assert planner.node.count_publishers('/deputy/odom') == 0
        # configure: scenario loaded, log open; inactive, nothing stepped or published.
        assert manager.transition(ex, Transition.TRANSITION_CONFIGURE)
        assert manager.state(ex) == 'inactive' and log.exists()
        assert spin_until(ex, lambda: planner.node.count_publishers('/deputy/odom') == 1
                          and planner.pub.get_subscription_count() == 1)
        _wait(ex, 1.0)                    # > resend_interval: an active sim would have sent
        assert not planner.states and not planner.clocks and sim.sim.k == 0
        assert _simulation_status(planner) == 'inactive: configured, not stepping'
        # activate: it flies steps 0 and 1, then waits for a command for step 2.
        planner.until = 120
        assert manager.transition(ex, Transition.TRANSITION_ACTIVATE)
        assert spin_until(ex, lambda: states_at(120) >= 2, timeout=60)     # sent again
        assert sim.sim.k == 2
        assert not manager.transition(ex, Transition.TRANSITION_CLEANUP)  # not while active
        assert manager.state(ex) == 'active'
        # deactivate: paused at the step in flight, says so, publishes no state.
        assert manager.transition(ex, Transition.TRANSITION_DEACTIVATE)
        assert manager.state(ex) == 'inactive'
        assert spin_until(ex, lambda: _simulation_status(planner) == (
            'inactive: paused at step 2 of episode 0 (the log stays open)'))
        _wait(ex, 0.5)                    # what was sent before the pause has arrived
        states, clocks = len(planner.states), len(planner.clocks)
        _wait(ex, 1.5)                    # an active sim would have sent its state again
        assert (sim.sim.k, len(planner.states), len(planner.clocks)) == (2, states, clocks)
        assert sim.log.bag is not None and planner.diagnostics[-1][0] == DiagnosticStatus.OK[0]
        # activate again: the episode goes on from that step (the state is sent again).
        planner.until = 180
        assert manager.transition(ex, Transition.TRANSITION_ACTIVATE)
        assert spin_until(ex, lambda: states_at(180) >= 2, timeout=60)
        assert sim.sim.k == 3
        assert manager.transition(ex, Transition.TRANSITION_DEACTIVATE)
        # cleanup mid-episode: the log finalised, the steps flown kept in the result file.
        assert manager.transition(ex, Transition.TRANSITION_CLEANUP)
        assert manager.state(ex) == 'unconfigured'
        assert sim.log.bag is None and sim.state_pub is None and sim.cmd_sub is None
        assert spin_until(ex, lambda: _simulation_status(planner)
                          == 'unconfigured: not simulating')
        assert spin_until(ex, lambda: planner.node.count_publishers('/deputy/odom') == 0)
        assert planner.diagnostics[-1][1] == 'log closed: 3 steps kept'
        # configure again: the log file of the first run is not overwritten; refused.
        assert not manager.transition(ex, Transition.TRANSITION_CONFIGURE)
        assert manager.state(ex) == 'unconfigured'
        assert spin_until(ex, lambda: 'exists; refusing to overwrite it' in (
            _simulation_status(planner) or ''))
        # shutdown from unconfigured: the node is done.
        assert manager.transition(ex, Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
        assert manager.state(ex) == 'finalized'
        assert spin_until(ex, lambda: sim.finished, timeout=5)
    finally:
        ex.shutdown()
        sim.destroy_node()
        planner.node.destroy_node()
    result = json.loads(out.read_text())
    assert result['episodes'] == [] and result['log'] == {'file': str(log), 'error': None,
                                                          'steps': 3}
    unfinished = result['unfinished']
    assert unfinished['steps'] == 3
    assert [s['step'] for s in unfinished['per_step']] == [0, 1, 2]
    with open(log, 'rb') as f:                      # finalised: summary and statistics
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count > 0
    messages = list(read_messages(log))
    assert summary.statistics.message_count == len(messages)
    assert sum(m.topic == '/sim/cmd_applied' for m in messages) == 3
    run = load_run(log)
    assert run.steps == 3
    np.testing.assert_allclose(run.states[1], unfinished['per_step'][0]['next_state'])


def test_with_exit_on_done_false_a_flown_sim_stays_up_and_says_so(ros_context):
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter('exit_on_done', value=False), Parameter('log_file', value='none'),
        Parameter('startup_settle', value=0.2), Parameter('drain_time', value=0.1)])
    planner = FakePlanner(ros_context, command=[0.0, 0.0, 0.0])
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(sim)
    ex.add_node(planner.node)
    try:
        assert spin_until(ex, lambda: sim.timer.is_canceled(), timeout=60)   # drained
        assert spin_until(ex, lambda: len(planner.simulation) >= 2
                          and planner.simulation[-1] == 'active: episodes flown')
        _wait(ex, 0.3)
        assert not sim.finished and len(sim.results) == 1
        assert planner.simulation[-1] == 'active: episodes flown'
    finally:
        ex.shutdown()
        sim.destroy_node()
        planner.node.destroy_node()


def test_the_parameter_file_lists_every_parameter_with_its_default():
    from pathlib import Path

    from ccoc_ros.ros.sim_node import PARAMS
    from ccoc_ros.ros.topics import retired_parameters, SIM
    from ccoc_ros.yaml_reader import load_yaml_file
    listed = load_yaml_file(Path(__file__).resolve().parents[1] / 'config' / 'sim.yaml')
    retired = {p.name for p in retired_parameters(SIM)}
    assert listed['sim']['ros__parameters'] == {p.name: p.default for p in PARAMS
                                                if p.name not in retired}


def test_a_failed_sim_configure_stays_unconfigured(ros_context, tmp_path):
    from lifecycle_msgs.msg import Transition
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter('autostart', value=False), Parameter('scenario', value='nowhere.yaml'),
        Parameter('log_file', value=str(tmp_path / 'log.mcap'))])
    planner = FakePlanner(ros_context, command=None)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(sim)
    ex.add_node(planner.node)
    try:
        manager = Manager(planner.node)
        assert manager.state(ex) == 'unconfigured'
        assert spin_until(ex, lambda: planner.node.count_publishers('/diagnostics') > 0)
        assert not manager.transition(ex, Transition.TRANSITION_CONFIGURE)
        assert manager.state(ex) == 'unconfigured' and sim.state_pub is None
        assert spin_until(ex, lambda: planner.simulation
                          and 'no scenario file' in planner.simulation[-1])
        assert not (tmp_path / 'log.mcap').exists()
    finally:
        ex.shutdown()
        sim.destroy_node()
        planner.node.destroy_node()


def test_a_managed_sim_process(tmp_path):
    # The process as ros2 run starts it, with autostart false, driven from this process:
    # configured, then shut down before flying: its log is finalised, its result file written.
    from lifecycle_msgs.msg import Transition
    from support.processes import start, stop, wait_for_line
    import json
    log, out = tmp_path / 'log.mcap', tmp_path / 'result.json'
    proc = start('sim_node', 'autostart:=false', f'log_file:={log}', f'result_file:={out}')
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('manager', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        wait_for_line(proc, 'sim unconfigured')
        manager = Manager(node)
        assert manager.state(ex) == 'unconfigured'
        assert manager.transition(ex, Transition.TRANSITION_CONFIGURE)
        assert manager.state(ex) == 'inactive'
        assert manager.transition(ex, Transition.TRANSITION_INACTIVE_SHUTDOWN)
        assert proc.wait(20) == 0                     # finalized: the process ends by itself
    finally:
        if proc.poll() is None:
            stop(proc)
        ex.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
    assert json.loads(out.read_text())['log'] == {'file': str(log), 'error': None, 'steps': 0}
    with open(log, 'rb') as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and {c.topic for c in summary.channels.values()} >= {
        '/deputy/odom', '/deputy/cmd_dv', '/sim/cmd_applied'}


def test_a_world_fault_flies_over_dds_and_the_record_holds_the_worlds_multipliers(ros_context,
                                                                                  tmp_path):
    """
    ``fault_efficiency`` 0.9 from step 2: the same draws as the nominal run, then 0.9 x.

    The logs tell the two worlds apart: the model check run on each logged transition (as
    ``ccoc replan`` and ``ccoc report`` do) passes the nominal log and rejects the faulty one
    at the first faulty transition.
    """
    from ccoc_ros.tools.report import load_run, model_check_log
    logs = tmp_path / 'nominal.mcap', tmp_path / 'faulty.mcap'
    nominal, _ = fly(ros_context, {'scenario': 'paper_beta', 'seed': 4,
                                   'log_file': str(logs[0])}, command=[0.01, 0.02, -0.01])
    faulty, _ = fly(ros_context, {'scenario': 'paper_beta', 'seed': 4, 'fault_efficiency': 0.9,
                                  'fault_step': 2, 'log_file': str(logs[1])},
                    command=[0.01, 0.02, -0.01])
    xi = [np.array(s['multipliers']) for s in nominal.results[0]['per_step']]
    xf = [np.array(s['multipliers']) for s in faulty.results[0]['per_step']]
    assert all(np.array_equal(a, b) for a, b in zip(xi[:2], xf[:2]))
    assert all(np.allclose(b, 0.9 * a, rtol=1e-15) for a, b in zip(xi[2:], xf[2:]))
    ok, bad = (model_check_log(load_run(log))[-1] for log in logs)
    assert ok.verdict.value == 'ok' and ok.steps == 5 and ok.observations == 15
    assert bad.verdict.value == 'rejected' and bad.rejected_after == 3
    assert bad.cause == 'mean low'
