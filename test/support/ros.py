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


"""ROS helpers of the tests: spin until, the team's shared fixtures, services over DDS."""

import os
from pathlib import Path
import time

import pytest


def shared_fixture(*parts):
    """
    Path of a file of the team's ``shared/`` folder (beside the repository, as CI lays it out).

    ``CCOC_SHARED_DIR`` overrides the location; without the folder the test is skipped.
    """
    root = Path(os.environ.get('CCOC_SHARED_DIR',
                               Path(__file__).resolve().parents[3] / 'shared'))
    path = root.joinpath(*parts)
    if not path.exists():
        pytest.skip(f'{path} is not here (the shared/ folder lies beside the repository in CI)')
    return path


def spin_until(executor, predicate, timeout=20.0):
    """Spin ``executor`` until ``predicate()`` is true or ``timeout`` seconds pass."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.02)
    return predicate()


def call_service(ex, node, clients, name, srv_type, request, attempts=1, timeout=60.0):
    """
    Return the response of a service called over DDS from ``node``.

    ``clients`` caches one client per service name; an unanswered request is asked again up
    to ``attempts`` times (harmless for queries only).
    """
    client = clients.get(name)
    if client is None:
        client = clients[name] = node.create_client(srv_type, name)
    assert spin_until(ex, client.service_is_ready, timeout=60)
    for _ in range(attempts):
        future = client.call_async(request)
        if spin_until(ex, future.done, timeout=timeout):
            return future.result()
        client.remove_pending_request(future)
    raise AssertionError(f'no answer from {name}')


class LifecycleClient:
    """Drive a managed node through ``<prefix>/get_state`` and ``<prefix>/change_state``."""

    def __init__(self, node, prefix, clients=None):
        self.node, self.prefix = node, prefix
        self.clients = {} if clients is None else clients

    def state(self, ex):
        """
        Ask for the node's state label.

        Asked again when unanswered within 3 s (harmless for a query): the first request to a
        node in another process may leave before that process has matched this client.
        """
        from lifecycle_msgs.srv import GetState
        return call_service(ex, self.node, self.clients, f'{self.prefix}/get_state', GetState,
                            GetState.Request(), attempts=10, timeout=3.0).current_state.label

    def transition(self, ex, transition_id):
        """Ask for a transition, once (a second request would be another transition)."""
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState
        request = ChangeState.Request(transition=Transition(id=transition_id))
        return call_service(ex, self.node, self.clients, f'{self.prefix}/change_state',
                            ChangeState, request).success
