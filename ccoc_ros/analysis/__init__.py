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
Validation of plans: Monte Carlo, unimodality, shared statistics.

Owns the checks of a plan against the true random model: joint-constraint Monte Carlo with a
Clopper-Pearson interval (:mod:`.montecarlo`), Hartigan's dip test of every ``G_ki x(k)``
(:mod:`.unimodality`), and the statistics every summary uses (:mod:`.stats`: median/max
summaries, Clopper-Pearson), and the
sample-average optimum that measures how far a plan is from the cheapest the draws admit
(:mod:`.headroom`, scipy's SLSQP). It may import :mod:`ccoc_ros.model`, :mod:`ccoc_ros.errors` and
:mod:`ccoc_ros.validation`, plus numpy, scipy and diptest; never ROS, mcap or matplotlib.
"""
