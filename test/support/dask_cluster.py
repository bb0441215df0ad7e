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
import logging


@contextlib.contextmanager
def shared_cluster(folder, workers=2):
    """
    Run a scheduler in this process and ``workers`` single-threaded worker processes.

    Parameters
    ----------
    folder : path
        Scratch space of the scheduler and the workers.
    workers : int
        Worker processes.

    Yields
    ------
    str
        The scheduler's address, ``tcp://127.0.0.1:PORT``.

    """
    import dask
    from distributed import Client, LocalCluster
    with dask.config.set({'temporary-directory': str(folder),
                          'distributed.worker.profile.enabled': False,
                          'distributed.scheduler.http.routes': [],
                          'distributed.worker.http.routes': []}):
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          dashboard_address=None, host='127.0.0.1', local_directory=str(folder),
                          silence_logs=logging.CRITICAL,
                          scheduler_kwargs={'dashboard': False,
                                            'dashboard_address': '127.0.0.1:0'}) as cluster:
            with Client(cluster, set_as_default=False) as client:
                client.wait_for_workers(workers, timeout=120)
            yield cluster.scheduler_address
