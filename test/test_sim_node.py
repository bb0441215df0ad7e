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

from ccoc_ros.ros.common import RELIABLE
from ccoc_ros.ros.sim_node import SimNode
from conftest import spin_until
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock


class FakePlanner:
    """Answers every state with a fixed command (or with a chosen bad message)."""

    def __init__(self, ctx, command, frame='chief_hill', stamp_offset=0.0):
        self.node = rclpy.create_node('fake_planner', context=ctx)
        self.pub = self.node.create_publisher(Vector3Stamped, '/deputy/cmd_dv', RELIABLE)
        self.states, self.clocks = [], []
        self.command, self.frame, self.offset = command, frame, stamp_offset
        self.node.create_subscription(Odometry, '/deputy/odom', self.on_state, RELIABLE)
        self.node.create_subscription(Clock, '/clock', self.clocks.append, 10)
        self.diagnostics = []          # the simulator's statuses, (level, message, values)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics,
                                      RELIABLE)

    def on_diagnostics(self, msg):
        for st in msg.status:
            if st.name == 'sim_node: log':
                self.diagnostics.append((int.from_bytes(st.level, 'little'), st.message,
                                         {kv.key: kv.value for kv in st.values}))

    def on_state(self, msg):
        self.states.append(msg)
        if self.command is None:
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
    assert [r['seed'] for r in sim.results] == [4, 5]
    first = [s['multipliers'] for s in sim.results[0]['per_step']]
    second = [s['multipliers'] for s in sim.results[1]['per_step']]
    assert not np.allclose(first, second)                   # fresh B(k) draws per episode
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
    from test_logs_failures import Disk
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
    kept = sim._steps_logged
    # The log's health reached the other node over DDS after every step.
    levels = [d[0] for d in planner.diagnostics]
    last = planner.diagnostics[-1]
    assert len(planner.diagnostics) >= 5 and last[2]['steps_kept'] == str(kept)
    assert last[2]['file'] == str(log) and last[2]['step'] == '5'
    if room is None:
        assert errors == [] and result['log']['error'] is None and kept == 5
        assert set(levels) == {DiagnosticStatus.OK[0]} and last[1] == 'logging: 5 steps kept'
        return
    assert last[0] == DiagnosticStatus.ERROR[0] and last[2]['error'] == sim.log_error
    steps = f'{kept} step{"" if kept == 1 else "s"}'
    assert last[1] == f'logging failed: {sim.log_error}; {steps} kept'
    assert 'No space left on device' in last[1]
    assert len(errors) == 1 and 'No space left on device; logging stopped' in errors[0]
    assert result['log']['error'] == sim.log_error and result['log']['steps'] == kept < 5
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
