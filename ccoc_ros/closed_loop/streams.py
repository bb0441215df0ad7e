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
The random streams of one episode, keyed by the campaign seed and the episode index alone.

The same episode flies the same way in any process and in any order: the simulator node, the
in-process :func:`~ccoc_ros.closed_loop.episode.closed_loop` and a campaign's workers all seed
from here. A module of its own (numpy only), so that the simulator node does not import the
planner's solvers to seed its draws.
"""

import numpy as np

#: ``spawn_key`` suffix of each random stream of an episode (``(episode, suffix)``).
SIMULATOR_STREAM = 0
DISPERSION_STREAM = 1
BOOKS_STREAM = 2


def episode_streams(seed: int, episode: int) -> np.random.SeedSequence:
    """
    Seed of the simulator's draws (``B(k)``, process noise) for one episode.

    Parameters
    ----------
    seed : int
        Campaign seed (>= 0).
    episode : int
        Episode index (>= 0).

    Returns
    -------
    numpy.random.SeedSequence
        ``SeedSequence(seed, spawn_key=(episode, 0))``; the initial-state dispersion uses
        ``spawn_key=(episode, 1)`` (:meth:`Dispersion.sample`).

    """
    return np.random.SeedSequence(seed, spawn_key=(episode, SIMULATOR_STREAM))
