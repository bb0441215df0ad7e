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
Monte Carlo campaigns of the closed loop on dask.distributed.

Owns campaigns: the campaign file and its sweep grid (:mod:`.config`), chunks of episodes and
the worker task that flies them (:mod:`.chunks`), the output folder that saves them and makes a
resume possible (:mod:`.store`), the summary (:mod:`.summary`), the figures (:mod:`.figures`)
and the run on a LocalCluster or a running scheduler (:mod:`.runner`). Episodes are flown by
:func:`ccoc_ros.closed_loop.episode.fly_episode`, the loop ``ccoc closed-loop`` flies in one
process. It may import :mod:`ccoc_ros.closed_loop` and the layers below it, dask, pyarrow and
(inside functions) matplotlib; never ROS or mcap.
"""

from __future__ import annotations

from ccoc_ros.lazy import lazy_exports

_EXPORTS = {
    'Campaign': 'ccoc_ros.campaign.config',
    'Cell': 'ccoc_ros.campaign.config',
    'load_campaign': 'ccoc_ros.campaign.config',
    'parse_campaign': 'ccoc_ros.campaign.config',
    'run_campaign': 'ccoc_ros.campaign.runner',
    'CampaignRun': 'ccoc_ros.campaign.runner',
    'read_episodes': 'ccoc_ros.campaign.store',
    'read_timings': 'ccoc_ros.campaign.store',
}

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
