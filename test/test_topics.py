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

"""The topic table: every entity of both nodes comes from it, defaults, remapping, logging."""

import ast
from contextlib import contextmanager
import json
import os
from pathlib import Path
import re

from ccoc_ros import ConfigError
# The one import of the log reader in the topic tests: re-point it here when bag.py moves.
from ccoc_ros.logs.reader import read_messages, read_metadata
from ccoc_ros.ros import topics
from ccoc_ros.ros.planner_node import PlannerNode
from ccoc_ros.ros.sim_node import SimNode
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.time_source import CLOCK_TOPIC
from support.ros import spin_until

ROOT = Path(__file__).resolve().parents[1]
# The names users see (README, earlier versions): the table must resolve to exactly these.
DOCUMENTED = {'state': '/deputy/odom', 'command': '/deputy/cmd_dv', 'path': '/planner/path',
              'targets': '/planner/targets', 'diagnostics': '/diagnostics', 'clock': '/clock',
              'applied': '/sim/cmd_applied', 'multipliers': '/sim/b_multipliers',
              'final_state': '/sim/final_state', 'truth': '/sim/inertial_truth'}
BUILT_IN = {'/parameter_events'}            # rclpy's own publisher on every node
# rcl's publisher of a lifecycle node's transitions (~/transition_event), and rclpy's services:
# the parameter services of every node and the lifecycle services of a managed one.
LIFECYCLE_EVENTS = 'transition_event'
BUILT_IN_SERVICES = {'describe_parameters', 'get_parameters', 'get_parameter_types',
                     'list_parameters', 'set_parameters', 'set_parameters_atomically',
                     'get_type_description', 'change_state', 'get_state',
                     'get_available_states', 'get_available_transitions',
                     'get_transition_graph'}
SIM_TIME = [Parameter('use_sim_time', value=True)]


@contextmanager
def context(*ros_args):
    """Yield an rclpy Context whose global arguments are ``--ros-args *ros_args``."""
    ctx = Context()
    rclpy.init(context=ctx, args=['--ros-args', *ros_args] if ros_args else [])
    try:
        yield ctx
    finally:
        ctx.try_shutdown()


def entities(node):
    """Return the resolved names of a node's publishers and subscriptions (not rclpy's)."""
    return ({p.topic_name for p in node.publishers} - BUILT_IN,
            {s.topic_name for s in node.subscriptions})


def expected(node_name, names, sim_time=False):
    """Return the names the table says ``node_name`` publishes and subscribes to."""
    subs = set(topics.subscribed_by(node_name))
    if sim_time:
        subs.add(topics.CLOCK)                # rclpy's time source, under the table's name
    return ({names[t.key] for t in topics.published_by(node_name)},
            {names[t.key] for t in subs})


def fly(ctx, tmp_path, **sim_params):
    """Fly one lockstep episode with both nodes in ``ctx``; return (planner names, sim, log)."""
    log = tmp_path / 'log.mcap'
    planner = PlannerNode(context=ctx, parameter_overrides=SIM_TIME)
    sim = SimNode(context=ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in {'log_file': str(log), **sim_params}.items()])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(planner)
    ex.add_node(sim)
    try:
        assert spin_until(ex, lambda: sim.finished, timeout=60)
        published = entities(planner)[0]
    finally:
        ex.shutdown()
        planner.destroy_node()
        sim.destroy_node()
    return published, sim, log


def logged(log):
    """Return the logged topic names with their message counts."""
    counts = {}
    for m in read_messages(log):
        counts[m.topic] = counts.get(m.topic, 0) + 1
    return counts


def test_the_table_is_consistent():
    keys = [t.key for t in topics.TOPICS]
    assert sorted(keys) == sorted(DOCUMENTED) and len(set(keys)) == len(keys)
    assert len({t.name for t in topics.TOPICS}) == len(keys)
    for t in topics.TOPICS:
        assert topics.by_key(t.key) is t
        nodes = {topics.PLANNER, topics.SIM}
        assert t.publishers and set(t.publishers) <= nodes
        assert len(set(t.publishers)) == len(t.publishers)
        # A node subscribes to what another node publishes (and may publish it too).
        assert set(t.subscribers) <= nodes
        assert all(set(t.publishers) - {s} for s in t.subscribers), t
        assert t.profile is topics.QOS[t.qos]
        assert t.default == DOCUMENTED[t.key]
        # Relative names, except the two that are ROS-wide by convention.
        assert t.name.startswith('/') == (t.key in ('clock', 'diagnostics')), t
        assert t.type_name.count('/') == 2 and t.description
        # The simulator's log holds what it publishes and everything it subscribes to.
        if topics.SIM in t.publishers or topics.SIM in t.subscribers:
            assert t.logged, t
    # Both nodes report on /diagnostics; every other topic has one publisher.
    assert [t.key for t in topics.TOPICS if len(t.publishers) > 1] == ['diagnostics']
    assert topics.DIAGNOSTICS in topics.published_by(topics.PLANNER)
    assert topics.DIAGNOSTICS in topics.published_by(topics.SIM)
    assert topics.CLOCK.name == CLOCK_TOPIC          # the name rclpy's time source uses
    with pytest.raises(KeyError):
        topics.by_key('nope')


def test_defaults_resolve_to_the_documented_names(ros_context):
    node = rclpy.create_node('planner', context=ros_context)
    try:
        for t in topics.TOPICS:
            assert node.resolve_topic_name(t.name) == DOCUMENTED[t.key] == t.default
    finally:
        node.destroy_node()


def test_every_entity_of_both_nodes_comes_from_the_table(ros_context, tmp_path):
    planner = PlannerNode(context=ros_context, parameter_overrides=SIM_TIME)
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter('log_file', value=str(tmp_path / 'log.mcap'))])
    try:
        assert entities(planner) == expected(topics.PLANNER, DOCUMENTED, sim_time=True)
        assert entities(sim) == expected(topics.SIM, DOCUMENTED)
        assert sim.topic_names == {k: DOCUMENTED[k] for k in sim.topic_names}
    finally:
        planner.destroy_node()
        sim.destroy_node()
    # Without a log the simulator subscribes to the commands only.
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter('log_file', value='none')])
    try:
        assert entities(sim) == (expected(topics.SIM, DOCUMENTED)[0], {'/deputy/cmd_dv'})
    finally:
        sim.destroy_node()


def test_every_service_of_the_planner_comes_from_the_table(ros_context):
    planner = PlannerNode(context=ros_context, parameter_overrides=SIM_TIME)
    try:
        names = {planner.resolve_service_name(s.srv_name) for s in planner.services}
        own = {n for n in names if n.rsplit('/', 1)[-1] not in BUILT_IN_SERVICES}
        assert own == {planner.resolve_service_name(s.name)
                       for s in topics.SERVICES if s.server == topics.PLANNER}
        assert own == {'/planner/reset'}
        assert {'/planner/change_state', '/planner/get_state'} <= names - own
    finally:
        planner.destroy_node()
    for s in topics.SERVICES:
        assert s.type_name.count('/') == 2 and s.description
        assert s.server in (topics.PLANNER, topics.SIM) and s.name.startswith('~/')


def test_remapping_moves_every_entity_and_namespaces_move_relative_names():
    moved = {t.key: f'/moved/{t.key}' for t in topics.TOPICS}
    rules = [a for t in topics.TOPICS for a in ('-r', f'{t.name}:={moved[t.key]}')]
    ns = f'/remap_test_{os.getpid()}'     # nodes of this test only, whatever else is around
    with context('-r', f'__ns:={ns}', *rules) as ctx:
        planner = PlannerNode(context=ctx, parameter_overrides=SIM_TIME)
        sim = SimNode(context=ctx, parameter_overrides=[Parameter('log_file', value='none')])
        probe = rclpy.create_node('probe', context=ctx)
        try:
            assert entities(planner) == expected(topics.PLANNER, moved, sim_time=True)
            assert entities(sim)[0] == expected(topics.SIM, moved)[0]
            assert entities(sim)[1] == {moved['command']}
            # The ROS graph shows both nodes on the new names only.

            def graph():
                names = set()
                for node in (topics.PLANNER, topics.SIM):
                    try:
                        for query in (probe.get_publisher_names_and_types_by_node,
                                      probe.get_subscriber_names_and_types_by_node):
                            names |= {n for n, _ in query(node, ns)}
                    except Exception:        # not discovered yet
                        pass
                return names - BUILT_IN - {'/rosout', f'{ns}/planner/{LIFECYCLE_EVENTS}',
                                           f'{ns}/sim/{LIFECYCLE_EVENTS}'}

            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(probe)
            assert spin_until(ex, lambda: graph() == set(moved.values())), graph()
            ex.shutdown()
        finally:
            for node in (planner, sim, probe):
                node.destroy_node()
    with context('-r', '__ns:=/sat1') as ctx:
        sim = SimNode(context=ctx, parameter_overrides=[Parameter('log_file', value='none')])
        try:
            assert sim.topic_names['state'] == '/sat1/deputy/odom'
            assert sim.topic_names['command'] == '/sat1/deputy/cmd_dv'
            assert sim.topic_names['clock'] == '/clock'
        finally:
            sim.destroy_node()


def test_a_remapped_path_is_logged_under_its_new_name(tmp_path):
    with context('-r', 'planner/path:=/my/path') as ctx:
        published, sim, log = fly(ctx, tmp_path)
    assert sim.results[0]['success'] and '/my/path' in published
    counts = logged(log)
    assert counts.get('/my/path', 0) >= 5 and '/planner/path' not in counts
    # >= 5: a state not answered within resend_interval is sent (and logged) again
    assert counts['/diagnostics'] >= 5 and counts['/deputy/odom'] >= 5
    names = json.loads(read_metadata(log, 'ccoc_ros')['topics'])
    assert names['path'] == '/my/path' and names['state'] == '/deputy/odom'


def test_a_path_remapped_for_the_planner_only_is_reported_missing(tmp_path, capfd):
    # A rule for one node only (node:from:=to): the simulator still flies, and says that the
    # plan never reached its log instead of dropping it silently.
    with context('-r', 'planner:planner/path:=/elsewhere') as ctx:
        published, sim, log = fly(ctx, tmp_path, drain_time=0.0)
    assert sim.results[0]['success'] and sim.received['path'] == 0 and '/elsewhere' in published
    assert '/planner/path' not in logged(log)
    err = capfd.readouterr().err
    assert 'nothing received on /planner/path' in err and '--ros-args -r' in err


def test_remapped_state_and_path_work_between_processes(tmp_path):
    # What the README tells users: the same rules for both processes.
    from support.processes import start, stop
    rules = ['deputy/odom:=/chaser/odom', 'planner/path:=/my/path']
    result, log = tmp_path / 'episode.json', tmp_path / 'log.mcap'
    sim = start('sim_node', f'result_file:={result}', f'log_file:={log}', remaps=rules)
    planner = start('planner_node', 'use_sim_time:=true', remaps=rules)
    try:
        assert sim.wait(120) == 0
    finally:
        codes = [stop(p) if p.poll() is None else p.returncode for p in (sim, planner)]
    assert codes == [0, 0]
    episode = json.loads(result.read_text())['episodes'][0]
    assert episode['success'] and not any(s['timed_out'] for s in episode['per_step'])
    counts = logged(log)
    assert counts['/chaser/odom'] >= 5 and counts.get('/my/path', 0) >= 5   # resends: >= 5
    assert '/deputy/odom' not in counts and '/planner/path' not in counts
    assert counts['/deputy/cmd_dv'] >= 5 and counts['/diagnostics'] >= 5


def test_retired_topic_parameters(tmp_path):
    # The parameter files of earlier versions set the topics to their defaults: still loaded.
    old = tmp_path / 'old.yaml'
    old.write_text('planner:\n  ros__parameters:\n    state_topic: /deputy/odom\n'
                   '    command_topic: /deputy/cmd_dv\n    path_topic: /planner/path\n'
                   '    markers_topic: /planner/targets\n'
                   'sim:\n  ros__parameters:\n    state_topic: /deputy/odom\n'
                   '    command_topic: /deputy/cmd_dv\n    log_file: none\n')
    with context('--params-file', str(old)) as ctx:
        planner = PlannerNode(context=ctx)
        sim = SimNode(context=ctx)
        try:
            assert entities(planner)[0] == expected(topics.PLANNER, DOCUMENTED)[0]
            assert sim.state_pub.topic_name == '/deputy/odom'
            assert planner.get_parameter('path_topic').value == '/planner/path'
            assert not planner.set_parameters([Parameter('path_topic', value='')])[0].successful
        finally:
            planner.destroy_node()
            sim.destroy_node()
    # Any other value is refused with the remapping rule to use instead.
    with context() as ctx:
        with pytest.raises(ConfigError, match=r'-r planner/path:=/my/path'):
            PlannerNode(context=ctx, parameter_overrides=[
                Parameter('path_topic', value='/my/path')])
        with pytest.raises(ConfigError, match=r'-r deputy/odom:=/chaser/odom'):
            SimNode(context=ctx, parameter_overrides=[
                Parameter('state_topic', value='/chaser/odom'),
                Parameter('log_file', value='none')])


def test_the_docs_show_the_table():
    from rclpy.qos import DurabilityPolicy

    def qos_text(p):
        text = p.reliability.name.lower().replace('_', ' ')
        if p.durability == DurabilityPolicy.TRANSIENT_LOCAL:
            text += ', transient local (latched)'
        return f'{text}, keep last {p.depth}'

    readme = (ROOT / 'doc' / 'ros.md').read_text()
    for srv in topics.SERVICES:
        row = (f'| `/{srv.server}/{srv.name[2:]}` | `{srv.name}` | `{srv.type_name}` | '
               f'{srv.server}_node |')
        assert row in readme, row
    for t in topics.TOPICS:
        publishers = ', '.join(f'{p}_node' for p in t.publishers)
        subscribers = ', '.join(f'{s}_node' for s in t.subscribers) or '—'
        row = (f'| `{t.default}` | `{t.name}` | `{t.type_name}` | {qos_text(t.profile)} | '
               f'{publishers} | {subscribers} | {"yes" if t.logged else "no"} |')
        assert row in readme, row


def test_the_docs_list_every_planner_diagnostics_key():
    from ccoc_ros.ros.common import Lifecycle
    from ccoc_ros.ros.status import planner_values
    readme = (ROOT / 'doc' / 'ros.md').read_text()
    keys = planner_values(None, None, {'stale': 1}, Lifecycle.UNCONFIGURED, 0)
    for key in keys:
        assert f'`{key.replace("stale", "<reason>")}`' in readme, key
    for key in ('deadline', 'deadline_misses', 'last_overrun', 'worst_overrun'):
        assert key in keys


def _string_constants(tree):
    """Yield the string constants of a module that are not docstrings."""
    docstrings = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                docstrings.add(id(body[0].value))
    for node in ast.walk(tree):
        if (isinstance(node, ast.Constant) and isinstance(node.value, str)
                and id(node) not in docstrings):
            yield node


def test_no_topic_name_is_spelled_outside_the_table():
    names = {t.name for t in topics.TOPICS} | {t.default for t in topics.TOPICS}
    offenders = []
    for path in sorted((ROOT / 'ccoc_ros' / 'ros').glob('*.py')):
        if path.name == 'topics.py':
            continue
        for const in _string_constants(ast.parse(path.read_text())):
            if const.value in names or re.fullmatch(r'~?/[\w/]+', const.value):
                offenders.append(f'{path.name}:{const.lineno}: {const.value!r}')
    assert not offenders
