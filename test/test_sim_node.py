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
