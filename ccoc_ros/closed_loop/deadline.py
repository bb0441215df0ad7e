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
Deadline accounting of the re-plans: how many took longer than ``solve_deadline``, and by how much.

A *deadline miss* is a re-plan (one :meth:`RecedingHorizonPlanner.make_step
<ccoc_ros.closed_loop.planner.RecedingHorizonPlanner.make_step>`, whatever its outcome) whose
wall time exceeds the deadline. A miss changes nothing: the plan is still used; it is counted
so that users see it (the planner node's diagnostics, the campaign's timing table). The
solver's own budget is another setting (``time_limit``): it stops the iterations, the deadline
only measures.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class DeadlineBook:
    """
    The deadline misses of a planner since it was made (not reset with the episode).

    Attributes
    ----------
    deadline : float or None
        The deadline in force, s (None: no deadline, nothing is a miss).
    solves : int
        Re-plans recorded.
    misses : int
        Re-plans whose wall time exceeded the deadline in force at the time.
    last_overrun : float or None
        By how much the last miss exceeded its deadline, s (None: no miss yet).
    worst_overrun : float or None
        The largest overrun, s (None: no miss yet).

    """

    deadline: float | None = None
    solves: int = 0
    misses: int = 0
    last_overrun: float | None = None
    worst_overrun: float | None = None

    def record(self, elapsed: float) -> float:
        """
        Account one re-plan.

        Parameters
        ----------
        elapsed : float
            Its wall time, s.

        Returns
        -------
        float
            Its overrun, s: ``elapsed - deadline`` for a miss, 0 otherwise.

        """
        self.solves += 1
        if self.deadline is None or not elapsed > self.deadline:
            return 0.0
        overrun = float(elapsed - self.deadline)
        self.misses += 1
        self.last_overrun = overrun
        if self.worst_overrun is None or overrun > self.worst_overrun:
            self.worst_overrun = overrun
        return overrun
