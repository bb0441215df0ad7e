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

"""Shared fixtures: the paper's scenarios, and a private rclpy context per test."""

import os
import random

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


# Modules whose tests start processes, clusters, DDS participants, linters or long Monte Carlo
# runs: marked ``slow``, so ``make test-fast`` (-m "not slow") keeps the edit loop short while
# ``make test`` (CI) runs everything.
SLOW_MODULES = frozenset({
    'test_benchmarks', 'test_campaign', 'test_docs', 'test_campaign_bench', 'test_campaign_faults',
    'test_campaign_figures', 'test_campaign_folder', 'test_campaign_scheduler', 'test_cli',
    'test_envelope', 'test_flake8', 'test_layers', 'test_logs_failures', 'test_malformed_fuzz',
    'test_mypy', 'test_node_processes', 'test_pep257', 'test_planner_node', 'test_replay',
    'test_report', 'test_sim_disk_full', 'test_sim_node', 'test_topics',
})


# The longest modules (seconds of test time on this 2-core machine, most first). They are
# collected first, so that the xdist workers, which take whole files in collection order, start
# on them and end on short ones (longest first: neither worker is left with a long file at the
# end while the other idles). Only the order changes; every test still runs.
LONGEST_FIRST = (
    'test_node_processes', 'test_campaign_faults', 'test_cli', 'test_input_files', 'test_prove',
    'test_campaign', 'test_campaign_folder', 'test_report', 'test_campaign_config', 'test_mypy',
    'test_relaxation', 'test_sim_disk_full', 'test_envelope', 'test_campaign_scheduler',
    'test_replay', 'test_newton_kernels', 'test_sim_node', 'test_layers', 'test_planner_node',
    'test_sampled', 'test_logs_reader',
)


def _module(item) -> str:
    return item.module.__name__.rsplit('.', 1)[-1] if item.module is not None else ''


def pytest_collection_modifyitems(config, items):
    """Mark the tests of :data:`SLOW_MODULES` ``slow``; put :data:`LONGEST_FIRST` first."""
    for item in items:
        if _module(item) in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(_module(item), len(rank)))    # stable: files keep order
