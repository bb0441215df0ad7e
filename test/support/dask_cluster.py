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
One running dask cluster a test module shares, for the campaigns it flies with ``--scheduler``.

A campaign run on its own LocalCluster pays for the cluster and its worker processes (an
interpreter and the package's imports each, ~3.5 s of CPU on a 2-core machine); the runs that do
not test the LocalCluster itself borrow these workers, as a campaign on a set of machines does.
"""

import contextlib


@contextlib.contextmanager
def shared_cluster(workers=2):
    """
    Run the campaign runner's own LocalCluster (its settings, its scratch folder) until closed.

    Parameters
    ----------
    workers : int
        Worker processes (single-threaded).

    Yields
    ------
    str
        The scheduler's address, ``tcp://127.0.0.1:PORT``.

    """
    from ccoc_ros.campaign.runner import _Cluster
    cluster = _Cluster(workers, None)
    try:
        yield cluster.cluster.scheduler_address
    finally:
        cluster.close()
