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
What the nodes say on ``/diagnostics``: the statuses' levels, messages and key-value pairs.

The nodes publish them (:func:`ccoc_ros.ros.messages.diagnostics`); the keys are documented in
``doc/ros.md``. Values are strings, '' where there is nothing to say.
"""

from __future__ import annotations

from typing import Any, TYPE_CHECKING

from ccoc_ros.closed_loop.lockstep import Pacer
from ccoc_ros.logs.failsoft import FailSoftLog
from ccoc_ros.ros import messages, topics
from ccoc_ros.ros.common import Lifecycle, to_stamp
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np

if TYPE_CHECKING:       # the simulator node reports through here and needs no planner
    from ccoc_ros.closed_loop.planner import PlanStep, RecedingHorizonPlanner

#: Names of the simulator's statuses: its log, and its lifecycle and step.
LOG_STATUS = 'sim_node: log'
SIM_STATUS = 'sim_node: simulation'
#: Name of the planner's status.
PLANNER_STATUS = 'ccoc_ros/planner'


def sim_diagnostics(node: Any, failure: str | None = None) -> DiagnosticArray:
    """
    Return the simulator node's ``/diagnostics`` message: :func:`sim_statuses` of its state.

    Parameters
    ----------
    node : SimNode
        The simulator node (configured or not).
    failure : str, optional
        A failure to report (ERROR).

    Returns
    -------
    DiagnosticArray
        Stamped with the simulated time of the step in flight (configured), else the node's
        clock.

    """
    configured = node._sim is not None
    idle = ('not logging (log_file none)' if node.values['log_file'] == 'none'
            else f'{node.lifecycle}: no log open')
    statuses = sim_statuses(node.lifecycle, node.log, idle, node.pacer,
                            (node.episode, node.sim.k if configured else None),
                            len(node.results), node.values['mode'], node._ignored, failure)
    stamp = (to_stamp(node.sim.k * node.scenario.period) if configured
             else node.get_clock().now().to_msg())
    return messages.diagnostics(stamp, topics.SIM, statuses)


def sim_statuses(lifecycle: Lifecycle, log: FailSoftLog, log_idle: str, pacer: Pacer,
                 where: tuple[int, int | None], flown: int, mode: str, ignored: int,
                 failure: str | None = None) -> list[tuple[str, Any, str, dict[str, str]]]:
    """
    Return the simulator's two statuses: the health of its log, the state of the simulation.

    ``sim_node: log`` is OK, or ERROR from a failure of the log on (with the reason and the
    number of steps kept); ``sim_node: simulation`` is OK while active (stepping), WARN
    otherwise (saying why nothing is stepped), ERROR with ``failure``.

    Parameters
    ----------
    lifecycle : Lifecycle
        The node's state.
    log : FailSoftLog
        Its log.
    log_idle : str
        The log's message when no log was opened.
    pacer : Pacer
        Its pacing (paused, draining, flown).
    where : (int, int or None)
        The episode, and the step in flight (None while unconfigured).
    flown : int
        Episodes flown.
    mode : str
        ``lockstep`` or ``realtime``.
    ignored : int
        Commands ignored.
    failure : str, optional
        A failure to say (ERROR).

    Returns
    -------
    list of (str, level, str, dict)
        Name, level, message and values of each status.

    """
    failed, message = log.status(log_idle)
    episode, k = where
    step = '' if k is None else str(k)
    at = f'step {step} of episode {episode}'
    log_values = {'file': '' if log.path is None else str(log.path),
                  'steps_kept': str(log.steps), 'error': log.error or '',
                  'episode': str(episode), 'step': step}
    if failure is not None:
        sim_level, sim_message = DiagnosticStatus.ERROR, failure
    elif lifecycle is Lifecycle.ACTIVE:
        sim_level, sim_message = DiagnosticStatus.OK, (
            'active: episodes flown' if pacer.flown or pacer.draining
            else f'active: stepping ({at})')
    elif lifecycle is Lifecycle.INACTIVE:
        sim_level, sim_message = DiagnosticStatus.WARN, (
            f'inactive: paused at {at} (the log stays open)'
            if pacer.paused else 'inactive: configured, not stepping')
    elif lifecycle is Lifecycle.FINALIZED:
        sim_level, sim_message = DiagnosticStatus.WARN, 'shut down: not simulating'
    else:
        sim_level, sim_message = DiagnosticStatus.WARN, 'unconfigured: not simulating'
    sim_values = {'lifecycle': lifecycle.value, 'episode': str(episode), 'step': step,
                  'episodes_flown': str(flown), 'mode': mode, 'commands_ignored': str(ignored)}
    return [(LOG_STATUS, DiagnosticStatus.ERROR if failed else DiagnosticStatus.OK, message,
             log_values),
            (SIM_STATUS, sim_level, sim_message, sim_values)]


def planner_values(step: PlanStep | None, planner: RecedingHorizonPlanner | None,
                   rejected: dict[str, int], lifecycle: Lifecycle,
                   ignored: int) -> dict[str, str]:
    """
    Return the values of the planner's status: the last decision, the risk books, the input.

    Parameters
    ----------
    step : PlanStep or None
        The last decision (None: none yet).
    planner : RecedingHorizonPlanner or None
        The planner (None while unconfigured).
    rejected : dict
        States rejected, by reason.
    lifecycle : Lifecycle
        The node's state.
    ignored : int
        States ignored while not active.

    Returns
    -------
    dict
        Key -> value (``status``, ``certified``, ``fallback``, ``cost``, ..., ``lower_bound``,
        ``gap``, ..., ``deadline``,
        ``deadline_misses``, ``last_overrun``, ``worst_overrun``, ..., ``lifecycle``,
        ``states_ignored``, and the model check's now: ``model_check`` (ok, suspect,
        rejected, off), ``model_statistic`` and ``model_threshold`` (nats), ``model_steps``
        (the transitions it rests on), ``model_rejected_after``, ``model_cause``).

    """
    sol = None if step is None else step.solution
    book = None if planner is None else planner.deadline
    return {
        'status': 'none' if sol is None else sol.status.value,
        'certified': str(bool(step is not None and step.certified)).lower(),
        'fallback': 'none' if step is None else step.fallback.value,
        'cost': '' if sol is None or not sol.ok else f'{sol.cost:.6e}',
        'iterations': '' if sol is None else str(sol.iterations),
        'least_risk': '' if sol is None or not np.isfinite(sol.least_risk)
        else f'{sol.least_risk:.6g}',
        'certificate': '' if sol is None else sol.certificate_name or '',
        'risk_bound': '' if sol is None or not sol.ok else f'{sol.risk_bound:.6g}',
        # a sound lower bound on the global optimum, when the plan was bounded (lower_bound)
        'lower_bound': '' if sol is None or not np.isfinite(sol.lower_bound)
        else f'{sol.lower_bound:.6e}',
        'gap': '' if sol is None or not np.isfinite(sol.gap) else f'{sol.gap:.6g}',
        **{key: '' if sol is None or key not in sol.extra else f'{sol.extra[key]:.10g}'
           for key in ('confidence', 'samples', 'violations')},
        'solve_time_ms': '' if step is None else f'{step.solve_time_s * 1e3:.3f}',
        # Deadline misses since configure, s ('' without a deadline or before the first miss).
        'deadline': '' if book is None or book.deadline is None else f'{book.deadline:.6g}',
        'deadline_misses': '' if book is None else str(book.misses),
        'last_overrun': '' if book is None or book.last_overrun is None
        else f'{book.last_overrun:.6g}',
        'worst_overrun': '' if book is None or book.worst_overrun is None
        else f'{book.worst_overrun:.6g}',
        'risk_spent': '' if planner is None else f'{planner.risk_spent:.6g}',
        'risk_remaining': '' if planner is None
        else f'{planner.alpha - planner.risk_spent:.6g}',
        'risk_planned': '' if step is None else f'{step.risk_planned:.6g}',
        # the books (closed_loop/books.py): what the step commanded spends once flown, on
        # what, and how far the books pass alpha (0: within)
        'risk_booked': '' if step is None or not np.isfinite(step.risk_booked)
        else f'{step.risk_booked:.6g}',
        'booked_on': '' if step is None else step.certificate,
        'books_exceeded': '' if step is None else f'{step.books_exceeded:.6g}',
        'books_exceeded_step': '' if planner is None else str(planner.books_exceeded_step),
        'step': '' if step is None else str(step.step),
        'messages_rejected': str(sum(rejected.values())),
        **{f'rejected_{k}': str(v) for k, v in sorted(rejected.items())},
        'lifecycle': lifecycle.value,
        'states_ignored': str(ignored),
        **model_values(planner),
    }


def model_values(planner: RecedingHorizonPlanner | None) -> dict[str, str]:
    """
    Return the model check's values of the planner's status (its state now).

    Parameters
    ----------
    planner : RecedingHorizonPlanner or None
        The planner (None while unconfigured: every value '').

    Returns
    -------
    dict

    """
    keys = ('model_check', 'model_statistic', 'model_threshold', 'model_steps',
            'model_rejected_after', 'model_cause')
    if planner is None:
        return dict.fromkeys(keys, '')
    check = planner.model_check.status()
    values = check.to_dict()
    return {key: (f'{values[key]:.6g}' if isinstance(values[key], float)
                  else str(values[key])) for key in keys}
