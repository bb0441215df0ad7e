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
The simulator's result file without ROS: its records, the atomic JSON write, a failed write.

:class:`ResultFile` writes the episodes flown so far (and an episode cut short, under
``unfinished``) to one JSON file, replacing it whole through a temporary file. A write that
fails (a full disk, say) is said once as an error, and the process is to exit with status 1
unless a later write succeeds; the flight goes on. :func:`step_records` and
:func:`episode_record` build what the file holds from the simulator's
:class:`~ccoc_ros.closed_loop.simulator.StepRecord` objects.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
import time
from typing import Any, Callable, Sequence

from ccoc_ros.closed_loop.simulator import EpisodeResult, StepRecord


def step_records(records: Sequence[StepRecord], latency_ms: Sequence[float | None],
                 timed_out: Sequence[bool]) -> list[dict[str, Any]]:
    """
    Return the records of an episode's steps, as the result file has them.

    Parameters
    ----------
    records : sequence of StepRecord
        The steps flown (``Simulator.records``).
    latency_ms : sequence of float or None
        Per step: ms from the state to its first command (None: none came).
    timed_out : sequence of bool
        Per step: it coasted without a command.

    Returns
    -------
    list of dict
        One per step: ``step``, ``state`` (n,), ``requested`` and ``applied`` (m,, m/s),
        ``saturated``, ``timed_out``, ``multipliers`` (p,), ``next_state`` (n,), ``held``
        and ``latency_ms``.

    """
    return [{'step': rec.step, 'state': rec.state.tolist(),
             'requested': rec.requested.tolist(), 'applied': rec.applied.tolist(),
             'saturated': rec.saturated, 'timed_out': late, 'multipliers': rec.xi.tolist(),
             'next_state': rec.next_state.tolist(), 'held': rec.held.tolist(),
             'latency_ms': lat}
            for rec, lat, late in zip(records, latency_ms, timed_out)]


def episode_record(episode: int, seed: int, result: EpisodeResult, commands_ignored: int,
                   per_step: list[dict[str, Any]]) -> dict[str, Any]:
    """
    Return the record of an episode flown to its end.

    Parameters
    ----------
    episode, seed : int
        The episode's index and the simulator's seed.
    result : EpisodeResult
        ``Simulator.result()``.
    commands_ignored : int
        Commands ignored so far.
    per_step : list of dict
        :func:`step_records` of the episode.

    Returns
    -------
    dict

    """
    return {'episode': episode, 'seed': seed, 'success': result.success,
            'docked': result.docked, 'steps': result.steps, 'cost': result.cost,
            'constraints_held': result.constraints_held, 'commands_ignored': commands_ignored,
            'per_step': per_step}


def held_lines(episode: int, per_step: list[dict[str, Any]],
               result: EpisodeResult | None = None) -> list[str]:
    """
    Say per step of an episode which half-spaces held, one line a step (then the episode's).

    Parameters
    ----------
    episode : int
        Its index.
    per_step : list of dict
        :func:`step_records` of the episode.
    result : EpisodeResult, optional
        Its outcome: one more line, ``episode e: success=... docked=... cost=...``.

    Returns
    -------
    list of str
        ``episode e step k+1: all half-spaces held`` or ``... half-spaces [i, ...] violated``.

    """
    lines = []
    for s in per_step:
        broken = [i for i, h in enumerate(s['held']) if not h]
        held = f'half-spaces {broken} violated' if broken else 'all half-spaces held'
        lines.append(f'episode {episode} step {s["step"] + 1}: {held}')
    if result is not None:
        lines.append(f'episode {episode}: success={result.success} docked={result.docked} '
                     f'cost={result.cost:.6e}')
    return lines


class ResultFile:
    """
    The JSON result file of the simulator: after episodes, after the last one, on stopping.

    An episode's write is made as often as :meth:`due` says.

    Parameters
    ----------
    path : str or Path or None
        Where to write; None or '' for no file.
    error : callable
        Writes one error line (e.g. ``node.get_logger().error``).
    info : callable
        Writes one info line.

    """

    def __init__(self, path: str | Path | None, error: Callable[[str], Any],
                 info: Callable[[str], Any]) -> None:
        self.path = Path(path) if path else None
        self._error, self._info = error, info
        #: Why the last write failed (None: it did not, or there is no file).
        self.error: str | None = None
        # The text of each episode written so far, with the episode it is of: an episode's
        # record never changes once flown, so a run of E episodes serialises each once (the
        # whole file every episode took O(E^2): minutes for a 10^4-step run).
        self._texts: list[tuple[dict[str, Any], str]] = []
        self._written_at, self._took = -math.inf, 0.0

    def due(self) -> bool:
        """
        Tell whether an episode's write is due: the writes take at most 1/20 of the run.

        A file of many episodes takes long to write (8 MB, ~50 ms at 2000 paper episodes):
        after one, the next episode's write waits until 20 times as long has passed. The
        last episode and the ending (``close``) write in any case.
        """
        return time.monotonic() - self._written_at >= 20.0 * self._took

    @property
    def exit_status(self) -> int:
        """Return the process's exit status as far as the file goes: 1 while a write failed."""
        return 0 if self.error is None else 1

    @staticmethod
    def unfinished(episode: int, seed: int, steps: int, done: bool,
                   per_step: list[dict[str, Any]]) -> dict[str, Any] | None:
        """
        Return the record of an episode cut short, or None when there is none.

        Parameters
        ----------
        episode, seed : int
            The episode's index and the simulator's seed.
        steps : int
            Steps flown so far (``Simulator.k``).
        done : bool
            The episode reached its horizon.
        per_step : list of dict
            :func:`step_records` of the episode.

        Returns
        -------
        dict or None
            None when no step was flown or the episode is complete.

        """
        if steps == 0 or done:
            return None
        return {'episode': episode, 'seed': seed, 'steps': steps, 'per_step': per_step}

    def _dump(self, record: dict[str, Any]) -> str:
        """Return ``json.dumps(record, indent=1)``, each episode's text serialised only once."""
        episodes = record['episodes']
        kept = 0
        while (kept < min(len(self._texts), len(episodes))
               and self._texts[kept][0] is episodes[kept]):
            kept += 1
        del self._texts[kept:]
        self._texts += [(ep, '\n'.join('  ' + line for line in
                                       json.dumps(ep, indent=1).split('\n')))
                        for ep in episodes[kept:]]
        parts = []
        for key, value in record.items():
            if key == 'episodes' and episodes:
                text = '[\n' + ',\n'.join(t for _, t in self._texts) + '\n ]'
            else:
                text = '\n '.join(json.dumps(value, indent=1).split('\n'))
            parts.append(f' {json.dumps(key)}: {text}')
        return '{\n' + ',\n'.join(parts) + '\n}'

    def write(self, scenario: str, episodes: list[dict[str, Any]], log: dict[str, Any],
              unfinished: dict[str, Any] | None = None) -> bool:
        """
        Write the file whole: ``scenario``, ``episodes``, ``log`` and ``unfinished`` if any.

        Parameters
        ----------
        scenario : str
            The scenario's name.
        episodes : list of dict
            :func:`episode_record` of every episode flown.
        log : dict
            The log's ``file``, ``error`` and ``steps`` kept.
        unfinished : dict, optional
            :meth:`unfinished`, the episode cut short.

        Returns
        -------
        bool
            Whether the file was written (False too without a file).

        """
        if self.path is None:
            return False
        began = time.monotonic()
        path = self.path
        tmp = path.with_suffix(path.suffix + '.tmp')
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            record: dict[str, Any] = {'scenario': scenario, 'episodes': episodes, 'log': log}
            if unfinished is not None:
                record['unfinished'] = unfinished
            tmp.write_text(self._dump(record))
            tmp.replace(path)
        except OSError as exc:
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
            if self.error is None:
                self._error(f'cannot write the result file {path}: {exc.strerror or exc}; the '
                            'flight goes on, the simulator will exit with status 1')
            self.error = str(exc)
            return False
        if self.error is not None:
            self._info(f'result file {path} written after all')
            self.error = None
        self._written_at = time.monotonic()
        self._took = self._written_at - began
        return True
