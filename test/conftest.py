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

"""Shared fixtures: the paper's scenarios, a private rclpy context per test, one demo run."""

import fcntl
import json
import os
from pathlib import Path
import random
import shutil

from ccoc_ros import load_scenario
import pytest

# DDS stays on this machine, on a domain of its own (make test sets one; pytest run directly
# gets a random one). Under pytest-xdist (make test runs two workers) each worker takes the
# next domain after the run's, so the nodes of one worker never discover the other's.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ.pop('ROS_LOCALHOST_ONLY', None)
os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randrange(1, 100)))


def worker_domain(run_domain: int, worker: str | None) -> int:
    """
    Give the ROS domain of an xdist worker (``gw0``, ``gw1``, ...): the run's, offset by its index.

    Domains stay in 1..100, the range whose DDS ports need no configuration.
    """
    if not worker or not worker.startswith('gw'):
        return run_domain
    return (run_domain - 1 + int(worker[2:])) % 100 + 1


os.environ['ROS_DOMAIN_ID'] = str(worker_domain(int(os.environ['ROS_DOMAIN_ID']),
                                                os.environ.get('PYTEST_XDIST_WORKER')))


@pytest.fixture(scope='session')
def gamma():
    return load_scenario('paper_gamma')


@pytest.fixture(scope='session')
def beta():
    return load_scenario('paper_beta')


@pytest.fixture
def ros_context():
    """Give the test a fresh rclpy Context (no signal handlers), shut down afterwards."""
    rclpy = pytest.importorskip('rclpy')
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    ctx.try_shutdown()


@pytest.fixture(scope='session')
def demo_run(tmp_path_factory):
    """
    Give one closed-loop demo (two node processes over DDS) of the whole suite, to read only.

    The xdist workers share it: the first to ask flies it under a lock in the run's common
    temporary folder, the others wait and read it (a failed run is flown again by the next).

    Returns
    -------
    tuple
        The demo's folder, its ``summary.json`` and its episode record.

    """
    pytest.importorskip('rclpy')
    from ccoc_ros.tools.demo import run_demo
    base = tmp_path_factory.getbasetemp()
    shared = base.parent if os.environ.get('PYTEST_XDIST_WORKER') else base
    out = shared / 'demo-paper_gamma'
    with open(shared / 'demo-paper_gamma.lock', 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (out / 'episode.json').exists() or not (out / 'summary.json').exists():
            shutil.rmtree(out, ignore_errors=True)
            out.mkdir()
            run_demo('paper_gamma', out, quiet=True, domain=int(os.environ['ROS_DOMAIN_ID']))
    summary = json.loads((out / 'summary.json').read_text())
    return out, summary, json.loads((out / 'episode.json').read_text())['episodes'][0]


# Modules whose tests start processes, clusters, DDS participants, linters or long Monte Carlo
# runs: marked ``slow``, so ``make test-fast`` (-m "not slow") keeps the edit loop short while
# ``make test`` (CI) runs everything.
SLOW_MODULES = frozenset({
    'test_benchmarks', 'test_campaign', 'test_docs', 'test_campaign_bench', 'test_campaign_faults',
    'test_campaign_figures', 'test_campaign_folder', 'test_campaign_scheduler', 'test_cli',
    'test_envelope', 'test_flake8', 'test_layers', 'test_logs_failures', 'test_logs_split',
    'test_malformed_fuzz', 'test_mypy', 'test_node_processes', 'test_pep257', 'test_planner_node',
    'test_replay', 'test_report', 'test_sim_disk_full', 'test_sim_node', 'test_topics',
})


# Tests of other modules that start processes, DDS participants, clusters or long proofs
# (module -> test function names): ``slow`` too, each still run by ``make test``. The rest of
# their modules (unit tests of the same code) stays in ``make test-fast``.
SLOW_TESTS = {
    'test_newton_kernels': (
        'test_a_read_only_install_moves_the_kernel_cache_to_the_temporary_folder',
        'test_no_writable_folder_at_all_runs_the_numpy_phases_with_one_warning'),
    'test_plants': ('test_a_basilisk_episode_over_dds_logs_the_inertial_truth',
                    'test_a_basilisk_plant_reaches_for_no_network_and_spawns_nothing'),
    'test_prove': ('test_gamma_is_proven_to_the_issue_gap_below_ipopts_plan',
                   'test_a_wide_state_without_a_plan_is_proven_infeasible_and_ipopt_finds_none',
                   'test_the_search_for_a_plan_never_calls_a_feasible_state_infeasible',
                   'test_the_search_closes_what_the_root_leaves',
                   'test_a_short_horizon_is_proven_below_every_random_allocation'),
    'test_relaxation': ('test_tightening_only_raises_the_bound',),
    'test_widen': ('test_the_bounds_cover_the_law_at_their_confidence',),
    'test_sampled': ('test_hostile_recorded_draws_files_get_one_line_and_exit_2',),
    'test_world': ('test_the_closed_loop_flags_and_the_campaign_key',),
    'test_planner': ('test_the_first_plan_is_bounded_from_below_when_asked',),
    'test_model_check': ('test_a_campaign_reports_the_check_per_cell',),
    'test_logs_writer': ('test_rosbag2_layout', 'test_independent_reader_rosbags'),
    'test_logs_reader': ('test_interrupted_run_leaves_a_valid_file',
                         'test_hard_killed_run_is_readable_up_to_its_last_chunk'),
    'test_logs_recover': ('test_a_killed_log_is_recovered_for_the_mcap_library_and_rosbags',),
    'test_input_files': ('test_the_console_script_refuses_as_main_does',
                         'test_a_node_refuses_a_bad_scenario_parameter_in_one_line'),
}

for _name, _tests in SLOW_TESTS.items():       # a renamed test must not leave the list silently
    _text = (Path(__file__).parent / f'{_name}.py').read_text()
    _missing = [t for t in _tests if f'def {t}(' not in _text]
    assert not _missing, f'SLOW_TESTS names tests {_name} does not define: {_missing}'


# The longest modules (seconds of test time on this 2-core machine, most first). They are
# collected first, so that the xdist workers, which take whole files in collection order, start
# on them and end on short ones (longest first: neither worker is left with a long file at the
# end while the other idles). Only the order changes; every test still runs.
LONGEST_FIRST = (
    'test_node_processes', 'test_campaign_faults', 'test_prove', 'test_campaign',
    'test_campaign_folder', 'test_widen', 'test_relaxation', 'test_logs_split',
    'test_sim_disk_full', 'test_report', 'test_envelope', 'test_replay', 'test_sampled',
    'test_campaign_bench', 'test_newton_kernels', 'test_plants', 'test_logs_reader', 'test_mypy',
    'test_sim_node', 'test_layers', 'test_model_check', 'test_planner_node', 'test_logs_writer',
)


def _module(item) -> str:
    return item.module.__name__.rsplit('.', 1)[-1] if item.module is not None else ''


def pytest_collection_modifyitems(config, items):
    """Mark :data:`SLOW_MODULES` and :data:`SLOW_TESTS` slow; put :data:`LONGEST_FIRST` first."""
    for item in items:
        name = getattr(item, 'originalname', item.name)
        if _module(item) in SLOW_MODULES or name in SLOW_TESTS.get(_module(item), ()):
            item.add_marker(pytest.mark.slow)
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(_module(item), len(rank)))    # stable: files keep order
