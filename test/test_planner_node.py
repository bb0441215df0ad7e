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

"""planner_node over real rclpy and Fast DDS: closed loop, bad messages, parameters."""

import math
import os

from ccoc_ros.ros.common import LATCHED, RELIABLE, to_stamp
from ccoc_ros.ros.planner_node import PlannerNode
from ccoc_ros.ros.sim_node import SimNode
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from lifecycle_msgs.msg import Transition
from nav_msgs.msg import Odometry, Path
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger
from support.ros import call_service, LifecycleClient, spin_until
from visualization_msgs.msg import MarkerArray


class Probe:
    """A test node that plays the simulator's part by hand and records what comes back."""

    def __init__(self, ctx):
        self.node = rclpy.create_node('probe', context=ctx)
        self.state = self.node.create_publisher(Odometry, '/deputy/odom', RELIABLE)
        self.clock = self.node.create_publisher(Clock, '/clock', 10)
        self.commands, self.diagnostics, self.paths, self.markers = [], [], [], []
        self.clients = {}
        self.node.create_subscription(Vector3Stamped, '/deputy/cmd_dv', self.commands.append,
                                      RELIABLE)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append,
                                      RELIABLE)
        self.node.create_subscription(Path, '/planner/path', self.paths.append, RELIABLE)
        self.node.create_subscription(MarkerArray, '/planner/targets', self.markers.append,
                                      LATCHED)

    def call(self, ex, name, srv_type, request, attempts=1, timeout=60.0):
        """Call one of the planner's services over DDS and return the response."""
        return call_service(ex, self.node, self.clients, name, srv_type, request, attempts,
                            timeout)

    def lifecycle(self, ex):
        """Ask /planner/get_state for the planner's state label."""
        return LifecycleClient(self.node, '/planner', self.clients).state(ex)

    def transition(self, ex, transition_id):
        """Request a transition through /planner/change_state; return its success."""
        return LifecycleClient(self.node, '/planner', self.clients).transition(ex, transition_id)

    def reset(self, ex):
        """Ask for a new episode through /planner/reset, a std_srvs/Trigger."""
        return self.call(ex, '/planner/reset', Trigger, Trigger.Request())

    def last_diagnostic(self):
        """Return the values (with level and message) of the planner's last diagnostic."""
        status = [d for d in self.diagnostics if d.status[0].name == 'ccoc_ros/planner'][-1]
        values = {kv.key: kv.value for kv in status.status[0].values}
        return {**values, 'message': status.status[0].message,
                'level': int.from_bytes(status.status[0].level, 'little')}

    def send(self, t, x, frame='chief_hill', clock=None):
        self.clock.publish(Clock(clock=to_stamp(t if clock is None else clock)))
        msg = Odometry()
        msg.header.stamp = to_stamp(t)
        msg.header.frame_id = frame
        p, v = msg.pose.pose.position, msg.twist.twist.linear
        p.x, p.y, p.z, v.x, v.y, v.z = (float(a) for a in x)
        self.state.publish(msg)


@pytest.fixture
def setup(ros_context):
    planner = PlannerNode(context=ros_context,
                          parameter_overrides=[Parameter('use_sim_time', value=True)])
    probe = Probe(ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(planner)
    ex.add_node(probe.node)
    assert spin_until(ex, lambda: probe.state.get_subscription_count() > 0
                      and probe.node.count_publishers('/deputy/cmd_dv') > 0
                      and len(probe.markers) > 0)
    yield planner, probe, ex
    ex.shutdown()
    planner.destroy_node()
    probe.node.destroy_node()


def test_both_nodes_in_one_process_dock(ros_context, tmp_path):
    planner = PlannerNode(context=ros_context,
                          parameter_overrides=[Parameter('use_sim_time', value=True)])
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter('log_file', value=str(tmp_path / 'log.mcap'))])
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(planner)
    ex.add_node(sim)
    assert spin_until(ex, lambda: sim.finished, timeout=60)
    res = sim.results[0]
    assert res['success'] and res['docked'] and all(res['constraints_held'])
    assert planner.decisions == 5 and planner.rejected == {}
    assert all(s['latency_ms'] is not None and not s['timed_out'] for s in res['per_step'])
    # the simulator applied what the planner sent: every transition is the model's
    check = planner.planner.model_check.status()
    assert check.verdict.value == 'ok' and check.steps >= 4 and check.residual < 1e-3
    ex.shutdown()
    planner.destroy_node()
    sim.destroy_node()


def test_command_path_markers_and_diagnostics(setup, gamma):
    planner, probe, ex = setup
    probe.send(0.0, gamma.x0)
    assert spin_until(ex, lambda: probe.commands and probe.paths and any(
        d.status[0].level == DiagnosticStatus.OK for d in probe.diagnostics))
    cmd = probe.commands[0]
    assert cmd.header.frame_id == 'chief_hill' and cmd.header.stamp.sec == 0
    u = np.array([cmd.vector.x, cmd.vector.y, cmd.vector.z])
    assert gamma.inputs.contains(u) and np.linalg.norm(u) > 0
    assert len(probe.paths[0].poses) == 6
    assert probe.markers[0].markers and len(probe.markers[0].markers) == 5
    ok = [d for d in probe.diagnostics if d.status[0].level == DiagnosticStatus.OK][-1].status[0]
    values = {kv.key: kv.value for kv in ok.values}
    assert values['certified'] == 'true' and float(values['solve_time_ms']) > 0
    assert float(values['risk_remaining']) == pytest.approx(0.15)
    for key in ('status', 'cost', 'iterations', 'risk_spent', 'messages_rejected'):
        assert key in values
    assert values['certificate'] == 'vp' and values['samples'] == ''


def test_deadline_misses_are_in_the_diagnostics(setup, gamma):
    planner, probe, ex = setup

    def decide(k):
        """Send the state of step ``k`` the last plan predicts; return the diagnostic."""
        seen = len(probe.diagnostics)
        probe.send(k * gamma.period, gamma.x0 if k == 0 else planner.last.predicted[1])
        assert spin_until(ex, lambda: len(probe.commands) == k + 1
                          and len(probe.diagnostics) > seen)
        return probe.last_diagnostic()

    assert planner.planner.deadline.deadline is None            # no deadline by default
    # An absurdly large deadline: no re-plan misses it.
    assert planner.set_parameters([Parameter('solve_deadline', value=3600.0)])[0].successful
    values = decide(0)
    assert (values['deadline'], values['deadline_misses'], values['last_overrun'],
            values['worst_overrun']) == ('3600', '0', '', '')
    # An absurdly small one: every re-plan from now on misses it, the plans are still flown.
    assert planner.set_parameters([Parameter('solve_deadline', value=1e-6)])[0].successful
    decide(1)
    values = decide(2)
    assert values['deadline'] == '1e-06' and values['deadline_misses'] == '2'
    assert values['certified'] == 'true'
    overrun = float(values['last_overrun'])
    assert overrun == pytest.approx(float(values['solve_time_ms']) * 1e-3 - 1e-6, abs=1e-6)
    assert 0 < overrun <= float(values['worst_overrun'])
    # 0 as a parameter: no deadline (the misses so far, since configure, are kept).
    assert planner.set_parameters([Parameter('solve_deadline', value=0.0)])[0].successful
    values = decide(3)
    assert (values['deadline'], values['deadline_misses']) == ('', '2')
    assert float(values['last_overrun']) == pytest.approx(overrun)


@pytest.mark.parametrize('value', [-1.0, 3601.0, 'soon'])
def test_a_bad_solve_deadline_parameter_is_refused(ros_context, value):
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    with pytest.raises((InvalidParameterTypeException, InvalidParameterValueException)) as err:
        PlannerNode(context=ros_context, parameter_overrides=[
            Parameter('solve_deadline', value=value), Parameter('autostart', value=False)])
    assert 'solve_deadline' in str(err.value) and '\n' not in str(err.value)
    node = PlannerNode(context=ros_context, parameter_overrides=[
        Parameter('autostart', value=False)])
    result = node.set_parameters([Parameter('solve_deadline', value=value)])[0]
    assert not result.successful and result.reason
    assert node.values['solve_deadline'] == 0.0
    node.destroy_node()


def test_a_sampled_plan_says_what_certifies_it(setup, gamma):
    planner, probe, ex = setup
    ok = planner.set_parameters([Parameter('method', value='sampled')])[0]
    assert ok.successful, ok.reason
    probe.send(0.0, gamma.x0)
    assert spin_until(ex, lambda: any(
        d.status[0].level == DiagnosticStatus.OK for d in probe.diagnostics), timeout=60)
    ok = [d for d in probe.diagnostics if d.status[0].level == DiagnosticStatus.OK][-1].status[0]
    values = {kv.key: kv.value for kv in ok.values}
    assert values['certificate'] == 'sampled' and float(values['confidence']) == 0.999999
    assert int(values['samples']) == 20000 and 0 < int(values['violations']) < 20000
    assert float(values['risk_bound']) <= 0.15
    bad = planner.set_parameters([Parameter('samples', value=5)])[0]
    assert not bad.successful and 'samples' in bad.reason


@pytest.mark.parametrize('case,why', [
    ('nan', 'non_finite'), ('frame', 'frame'), ('stale', 'stale'), ('final', 'after_final_step'),
    ('off_step', 'stamp'), ('out_of_order', 'out_of_order'), ('far', 'envelope'),
    ('fast', 'envelope')])
def test_bad_states_are_rejected_and_counted(setup, gamma, case, why):
    planner, probe, ex = setup
    x = gamma.x0.copy()
    if case == 'nan':
        x[1] = math.nan
        probe.send(0.0, x)
    elif case == 'frame':
        probe.send(0.0, x, frame='map')
    elif case == 'stale':
        probe.send(60.0, x, clock=600.0)        # 540 s old by the node's (sim) clock
    elif case == 'final':
        probe.send(300.0, x)
    elif case == 'off_step':
        probe.send(30.0, x)
    elif case in ('far', 'fast'):
        x[0 if case == 'far' else 4] = 1e300       # finite, but no state of this scenario
        probe.send(0.0, x)
    else:
        probe.send(120.0, gamma.mean_trajectory(np.zeros((5, 3)))[2])
        assert spin_until(ex, lambda: len(probe.commands) == 1)
        probe.send(60.0, x)
    assert spin_until(ex, lambda: planner.rejected.get(why, 0) == 1)
    expected = 1 if case == 'out_of_order' else 0
    spin_until(ex, lambda: False, timeout=0.3)
    assert len(probe.commands) == expected
    # The node is alive and still plans from a good state.
    if case == 'out_of_order':
        probe.send(180.0, gamma.mean_trajectory(np.zeros((5, 3)))[3])
    else:
        probe.send(0.0, gamma.x0, clock=0.0)
    assert spin_until(ex, lambda: len(probe.commands) == expected + 1)
    last = [d for d in probe.diagnostics if d.status[0].name == 'ccoc_ros/planner'][-1]
    assert {kv.key: kv.value for kv in last.status[0].values}[f'rejected_{why}'] == '1'


def test_rejected_states_are_throttled_per_reason(setup, gamma, capfd):
    # One throttle for all reasons hid a second, different reason right after a first.
    planner, probe, ex = setup
    capfd.readouterr()
    x = gamma.x0.copy()
    nan = x.copy()
    nan[1] = math.nan
    probe.send(0.0, x, frame='map')                 # a bad frame
    assert spin_until(ex, lambda: planner.rejected.get('frame') == 1)
    probe.send(0.0, nan)                            # then a NaN: a line of its own
    assert spin_until(ex, lambda: planner.rejected.get('non_finite') == 1)
    probe.send(0.0, x, frame='odom')                # a bad frame again: held back
    probe.send(0.0, x, frame='map')
    assert spin_until(ex, lambda: planner.rejected.get('frame') == 3)
    warned, held = planner._reject_throttle.last['frame']
    assert held == 2
    planner._reject_throttle.last['frame'] = (warned - 6.0, held)     # as if 6 s had passed
    probe.send(0.0, x, frame='map')
    assert spin_until(ex, lambda: planner.rejected.get('frame') == 4)
    lines = [line for line in capfd.readouterr().err.splitlines() if 'state rejected' in line]
    assert len(lines) == 3, lines
    assert "state rejected (frame): frame_id 'map', expected 'chief_hill'" in lines[0]
    assert 'state rejected (non_finite): position or velocity is NaN or Inf' in lines[1]
    assert lines[2].endswith("frame_id 'map', expected 'chief_hill' (2 more like it in the "
                             'last 6 s)')
    assert not probe.commands and planner.decisions == 0


def test_repeated_and_restarted_states(setup, gamma):
    planner, probe, ex = setup
    probe.send(0.0, gamma.x0)
    assert spin_until(ex, lambda: len(probe.commands) == 1)
    probe.send(0.0, gamma.x0)                     # the simulator asking again: same answer
    assert spin_until(ex, lambda: len(probe.commands) == 2)
    assert probe.commands[1].vector == probe.commands[0].vector and planner.decisions == 1
    probe.send(0.0, gamma.x0 + 0.1)               # a new episode from another state
    assert spin_until(ex, lambda: len(probe.commands) == 3)
    assert planner.decisions == 2 and planner.rejected == {}


def _fly(probe, ex, scenario, steps):
    """Send the states of ``steps`` steps (each from the last command); return the states."""
    xs = [scenario.x0]
    for k in range(steps):
        count = len(probe.commands)
        probe.send(k * scenario.period, xs[-1])
        assert spin_until(ex, lambda: len(probe.commands) == count + 1)
        xs.append(scenario.tail(k).a[0] @ xs[-1]
                  + scenario.tail(k).model.mean_matrix()[0]
                  @ np.array([getattr(probe.commands[-1].vector, a) for a in 'xyz']))
    return xs


def test_a_rejected_state_stamped_0_keeps_the_risk_books(setup, gamma):
    # A stale state stamped 0 is rejected: it must not start a new episode first (finding 2).
    planner, probe, ex = setup
    xs = _fly(probe, ex, gamma, 2)
    spent = planner.planner.risk_spent
    assert spent > 0.0 and planner.decisions == 2
    probe.send(0.0, gamma.x0 + 0.5, clock=600.0)        # 600 s old by the node's clock
    assert spin_until(ex, lambda: planner.rejected.get('stale', 0) == 1)
    assert planner.planner.risk_spent == spent and planner.decisions == 2
    probe.send(2 * gamma.period, xs[2])                  # the episode goes on
    assert spin_until(ex, lambda: len(probe.commands) == 3)
    assert planner.decisions == 3 and planner.planner.risk_spent >= spent
    assert not planner.planner.history_lost and planner.last.certified
    assert planner.last.risk_budget == pytest.approx(0.15 - planner.planner.risk_spent)


@pytest.mark.parametrize('case', ['out_of_order', 'frame', 'non_finite', 'off_step'])
def test_no_rejected_state_changes_the_planner(setup, gamma, case):
    planner, probe, ex = setup
    xs = _fly(probe, ex, gamma, 2)
    before = (planner.planner.risk_spent, planner.decisions, planner._last_stamp,
              planner._x.copy(), planner.last)
    t, x, frame = {'out_of_order': (gamma.period, xs[1] + 1.0, 'chief_hill'),  # step 1 again
                   'frame': (0.0, gamma.x0 + 1.0, 'map'),
                   'non_finite': (0.0, [math.inf, 0, 0, 0, 0, 0], 'chief_hill'),
                   'off_step': (30.0, gamma.x0, 'chief_hill')}[case]
    why = {'off_step': 'stamp'}.get(case, case)
    probe.send(t, x, frame=frame)
    assert spin_until(ex, lambda: planner.rejected.get(why, 0) == 1)
    after = (planner.planner.risk_spent, planner.decisions, planner._last_stamp,
             planner._x.copy(), planner.last)
    assert after[:3] == before[:3] and np.array_equal(after[3], before[3])
    assert after[4] is before[4] and len(probe.commands) == 2


def test_the_state_envelope_is_a_parameter(setup, gamma):
    planner, probe, ex = setup
    derived = planner.envelope
    assert derived.max_position == pytest.approx(10 * np.linalg.norm(gamma.x0[:3]) + 1000)
    assert 1.0 < derived.max_speed < 100.0
    far = [60.0, 0.0, 25.0, 0.0, 0.0, 0.0]        # 65 m away: inside the derived envelope
    assert planner.set_parameters([Parameter('max_position', value=50.0)])[0].successful
    probe.send(0.0, far)
    assert spin_until(ex, lambda: planner.rejected.get('envelope', 0) == 1)
    assert planner.decisions == 0 and not probe.commands
    for bad in (-1.0, math.nan, math.inf):
        assert not planner.set_parameters([Parameter('max_speed', value=bad)])[0].successful
    assert planner.envelope.max_position == 50.0 and planner.envelope.max_speed == \
        derived.max_speed
    assert planner.set_parameters([Parameter('max_position', value=0.0)])[0].successful
    assert planner.envelope == derived                  # 0: derived from the scenario again
    probe.send(0.0, far)
    assert spin_until(ex, lambda: planner.decisions == 1)


def test_infeasible_state_gives_zero_thrust_and_error(setup):
    planner, probe, ex = setup
    probe.send(0.0, [60.0, 0.0, 25.0, 0.0, 0.0, 0.0])
    assert spin_until(ex, lambda: probe.commands and any(
        d.status[0].level == DiagnosticStatus.ERROR for d in probe.diagnostics))
    cmd = probe.commands[0].vector
    assert (cmd.x, cmd.y, cmd.z) == (0.0, 0.0, 0.0)
    errors = [d for d in probe.diagnostics if d.status[0].level == DiagnosticStatus.ERROR]
    err = errors[0].status[0]
    assert 'zero' in err.message and 'infeasible' in err.message
    assert {kv.key: kv.value for kv in err.values}['certified'] == 'false'


def test_parameter_overrides_and_refused_changes(ros_context):
    node = PlannerNode(context=ros_context, parameter_overrides=[
        Parameter('method', value='cantelli'), Parameter('allocation', value='paper'),
        Parameter('alpha', value=0.1)])
    assert node.config.method.value == 'cantelli' and node.config.allocation.value == 'paper'
    assert node.planner.alpha == 0.1
    refused = {
        'scenario': Parameter('scenario', value='paper_beta'),
        'frame_id': Parameter('frame_id', value='map'),
        'alpha': Parameter('alpha', value=1.5),
        'allocation': Parameter('allocation', value='greedy'),
        'method': Parameter('method', value='scenario'),
    }
    for name, param in refused.items():
        result = node.set_parameters([param])[0]
        assert not result.successful, name
        assert result.reason, name
    assert 'read-only' in node.set_parameters([refused['scenario']])[0].reason or \
        'structural' in node.set_parameters([refused['scenario']])[0].reason
    assert node.set_parameters([Parameter('method', value='vp')])[0].successful
    assert node.set_parameters([Parameter('alpha', value=0.15)])[0].successful
    assert node.config.method.value == 'vp' and node.planner.alpha == 0.15
    assert node.set_parameters([Parameter('alpha', value=0.5)])[0].successful   # any alpha < 1
    vp_refused = node.set_parameters([Parameter('alpha', value=1.5)])[0]
    assert not vp_refused.successful and 'alpha' in vp_refused.reason
    node.destroy_node()


def test_bad_parameter_at_start_is_a_clear_error(ros_context):
    from ccoc_ros import ConfigError
    with pytest.raises(ConfigError, match='no scenario file'):
        PlannerNode(context=ros_context, parameter_overrides=[
            Parameter('scenario', value='nowhere.yaml')])


# -- the managed lifecycle, driven through the standard services from another node ----------

@pytest.fixture
def managed(ros_context):
    planner = PlannerNode(context=ros_context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('autostart', value=False)])
    probe = Probe(ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(planner)
    ex.add_node(probe.node)
    yield planner, probe, ex
    ex.shutdown()
    planner.destroy_node()
    probe.node.destroy_node()


def _wait(ex, seconds=0.3):
    spin_until(ex, lambda: False, timeout=seconds)


def test_lifecycle_transitions(managed, gamma):
    planner, probe, ex = managed
    # Unconfigured: nothing loaded, nothing to command with, no state subscription.
    assert probe.lifecycle(ex) == 'unconfigured'
    assert planner.planner is None and planner.cmd_pub is None and planner.state_sub is None
    assert not probe.transition(ex, Transition.TRANSITION_ACTIVATE)      # not from here
    assert probe.lifecycle(ex) == 'unconfigured'
    reply = probe.reset(ex)
    assert not reply.success and 'unconfigured' in reply.message
    # configure: scenario loaded and compiled; inactive states get diagnostics, no command.
    assert probe.transition(ex, Transition.TRANSITION_CONFIGURE)
    assert probe.lifecycle(ex) == 'inactive' and planner.planner is not None
    assert spin_until(ex, lambda: probe.state.get_subscription_count() > 0
                      and probe.node.count_publishers('/deputy/cmd_dv') > 0 and probe.markers)
    probe.send(0.0, gamma.x0)
    assert spin_until(ex, lambda: planner.ignored == 1)
    _wait(ex)
    assert not probe.commands and planner.decisions == 0
    diag = probe.last_diagnostic()
    assert diag['lifecycle'] == 'inactive' and 'not commanding' in diag['message']
    # activate: states are answered.
    assert probe.transition(ex, Transition.TRANSITION_ACTIVATE)
    assert probe.lifecycle(ex) == 'active'
    xs = _fly(probe, ex, gamma, 2)
    spent = planner.planner.risk_spent
    assert spent > 0 and planner.decisions == 2
    # deactivate: says so, and commands nothing, not even the answer to a repeated state.
    assert probe.transition(ex, Transition.TRANSITION_DEACTIVATE)
    assert probe.lifecycle(ex) == 'inactive'
    assert spin_until(ex, lambda: probe.diagnostics and probe.last_diagnostic()['message']
                      == 'deactivated: not commanding')
    assert probe.last_diagnostic()['lifecycle'] == 'inactive'
    probe.send(gamma.period, xs[1])                   # step 1 again: answered when active
    probe.send(2 * gamma.period, xs[2])
    assert spin_until(ex, lambda: planner.ignored == 3)
    _wait(ex, 0.5)
    assert len(probe.commands) == 2 and len(probe.paths) == 2 and planner.decisions == 2
    assert planner.planner.risk_spent == spent                           # the books are kept
    # activate again: the episode goes on where it was.
    assert probe.transition(ex, Transition.TRANSITION_ACTIVATE)
    probe.send(2 * gamma.period, xs[2])
    assert spin_until(ex, lambda: len(probe.commands) == 3)
    assert planner.last.step == 2 and planner.last.risk_spent >= spent
    assert not planner.planner.history_lost
    # cleanup: back to unconfigured, the entities configure made are gone.
    assert not probe.transition(ex, Transition.TRANSITION_CLEANUP)       # not while active
    assert probe.transition(ex, Transition.TRANSITION_DEACTIVATE)
    assert probe.transition(ex, Transition.TRANSITION_CLEANUP)
    assert probe.lifecycle(ex) == 'unconfigured'
    assert planner.planner is None and planner.cmd_pub is None and planner.state_sub is None
    assert spin_until(ex, lambda: probe.node.count_publishers('/deputy/cmd_dv') == 0)
    # configure again: a fresh planner.
    assert probe.transition(ex, Transition.TRANSITION_CONFIGURE)
    assert planner.decisions == 0 and planner.planner.risk_spent == 0.0
    # shutdown: finalized; the node then says it is finished (its process exits).
    assert probe.transition(ex, Transition.TRANSITION_INACTIVE_SHUTDOWN)
    assert probe.lifecycle(ex) == 'finalized'
    assert spin_until(ex, lambda: planner.finished, timeout=5)


def test_a_deactivated_planner_commands_nothing_to_the_simulator(ros_context, tmp_path):
    planner = PlannerNode(context=ros_context,
                          parameter_overrides=[Parameter('use_sim_time', value=True)])
    probe = Probe(ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(planner)
    ex.add_node(probe.node)
    try:
        assert probe.lifecycle(ex) == 'active'                           # autostart
        assert probe.transition(ex, Transition.TRANSITION_DEACTIVATE)
        sim = SimNode(context=ros_context, parameter_overrides=[
            Parameter('log_file', value='none'), Parameter('command_timeout', value=0.3),
            Parameter('resend_interval', value=0.1)])
        ex.add_node(sim)
        assert spin_until(ex, lambda: sim.finished, timeout=60)
        res = sim.results[0]
        assert sim.received['command'] == 0 and not probe.commands
        assert all(s['timed_out'] for s in res['per_step']) and res['steps'] == 5
        assert planner.decisions == 0 and planner.ignored >= 5
        assert 'not commanding' in probe.last_diagnostic()['message']
        ex.remove_node(sim)
        sim.destroy_node()
    finally:
        ex.shutdown()
        planner.destroy_node()
        probe.node.destroy_node()


def test_reset_service_starts_a_new_episode(setup, gamma):
    planner, probe, ex = setup
    probe.send(0.0, gamma.x0)
    assert spin_until(ex, lambda: len(probe.commands) == 1)
    probe.send(0.0, gamma.x0)                 # the same state again: the same answer
    assert spin_until(ex, lambda: len(probe.commands) == 2) and planner.decisions == 1
    reply = probe.reset(ex)
    assert reply.success and 'new episode' in reply.message
    probe.send(0.0, gamma.x0)                 # after a reset: planned again, from scratch
    assert spin_until(ex, lambda: len(probe.commands) == 3) and planner.decisions == 2
    xs = _fly(probe, ex, gamma, 2)            # step 0 again (the same answer), then step 1
    spent = planner.planner.risk_spent
    assert spent > 0 and planner.decisions == 3
    reply = probe.reset(ex)
    assert reply.success and f'{spent:.6g}' in reply.message
    assert planner.planner.risk_spent == 0.0 and planner.last is None
    assert spin_until(ex, lambda: probe.last_diagnostic()['message'] == 'reset: new episode')
    assert probe.last_diagnostic()['risk_spent'] == '0'
    # The next state joins a new episode mid-way: the full alpha, and a warning that the
    # steps before it are unaccounted for.
    probe.send(2 * gamma.period, xs[2])
    assert spin_until(ex, lambda: planner.decisions == 4)
    assert planner.last.risk_budget == pytest.approx(0.15) and planner.planner.history_lost


def test_a_destroyed_planner_leaves_the_graph(ros_context):
    # rclpy's lifecycle state machine holds the node: without destroying it too, the planner
    # stayed in the graph (with its services) until the process exited.
    # A namespace of its own: planners of earlier tests may linger in the DDS graph for a while.
    ns = f'/destroyed_{os.getpid()}'
    planner = PlannerNode(context=ros_context, namespace=ns, parameter_overrides=[
        Parameter('autostart', value=False)])
    probe = Probe(ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(probe.node)

    def planners():
        return [n for n, s in probe.node.get_node_names_and_namespaces()
                if n == 'planner' and s == ns]

    try:
        assert spin_until(ex, lambda: planners() and probe.node.count_services(
            f'{ns}/planner/get_state') == 1)
        planner.destroy_node()
        assert spin_until(ex, lambda: not planners() and probe.node.count_services(
            f'{ns}/planner/get_state') == 0, timeout=10)
    finally:
        ex.shutdown()
        probe.node.destroy_node()


def test_a_failed_configure_stays_unconfigured(ros_context):
    planner = PlannerNode(context=ros_context, parameter_overrides=[
        Parameter('scenario', value='nowhere.yaml'), Parameter('autostart', value=False)])
    probe = Probe(ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(planner)
    ex.add_node(probe.node)
    try:
        assert spin_until(ex, lambda: probe.node.count_publishers('/diagnostics') > 0)
        assert not probe.transition(ex, Transition.TRANSITION_CONFIGURE)
        assert probe.lifecycle(ex) == 'unconfigured' and planner.planner is None
        assert spin_until(ex, lambda: probe.diagnostics)
        diag = probe.last_diagnostic()
        assert diag['level'] == 2 and 'no scenario file' in diag['message']
        assert diag['lifecycle'] == 'unconfigured'
    finally:
        ex.shutdown()
        planner.destroy_node()
        probe.node.destroy_node()


def test_a_managed_planner_process(tmp_path):
    # The process as ros2 run starts it, with autostart false, driven from this process.
    from support.processes import start, stop, wait_for_line
    proc = start('planner_node', 'autostart:=false')
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    probe = Probe(ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(probe.node)
    try:
        wait_for_line(proc, 'planner unconfigured')
        assert probe.lifecycle(ex) == 'unconfigured'
        assert probe.transition(ex, Transition.TRANSITION_CONFIGURE)
        assert probe.transition(ex, Transition.TRANSITION_ACTIVATE)
        wait_for_line(proc, 'planner ready')
        assert probe.lifecycle(ex) == 'active'
        assert probe.transition(ex, Transition.TRANSITION_ACTIVE_SHUTDOWN)
        assert proc.wait(20) == 0                     # finalized: the process ends by itself
    finally:
        if proc.poll() is None:
            stop(proc)
        ex.shutdown()
        probe.node.destroy_node()
        ctx.try_shutdown()


def test_a_world_off_the_model_is_rejected_on_the_diagnostics(ros_context, beta):
    """The probe flies the commands at 0.8 x the mean multiplier: rejected, WARN, and reset."""
    planner = PlannerNode(context=ros_context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('scenario', value='paper_beta')])
    probe = Probe(ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(planner)
    ex.add_node(probe.node)
    try:
        assert spin_until(ex, lambda: probe.state.get_subscription_count() > 0
                          and len(probe.markers) > 0)
        probe.send(0.0, beta.x0)
        assert spin_until(ex, lambda: len(probe.commands) == 1 and any(
            d.status[0].message == 'certified plan' for d in probe.diagnostics))
        assert probe.last_diagnostic()['model_check'] == 'ok'
        c = probe.commands[-1].vector
        u = np.array([c.x, c.y, c.z])
        x1 = beta.a[0] @ beta.x0 + 0.8 * beta.model.mean_matrix()[0] @ u
        probe.send(beta.period, x1)
        assert spin_until(ex, lambda: len(probe.commands) == 2
                          and probe.last_diagnostic()['model_check'] == 'rejected')
        last = probe.last_diagnostic()
        assert last['model_check'] == 'rejected' and last['model_cause'] == 'mean low'
        assert last['level'] == 1 and 'model rejected' in last['message']    # WARN
        assert planner.last.model_rejected and planner.last.certified
        reply = probe.reset(ex)
        assert reply.success and 'model check restarted' in reply.message
        assert 'model rejected' in reply.message
        assert spin_until(ex, lambda: probe.last_diagnostic()['model_check'] == 'ok')
    finally:
        ex.shutdown()
        planner.destroy_node()
        probe.node.destroy_node()
