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
The simulator's pacing without ROS: what it waits for, when a step may advance, and resends.

:class:`Pacer` is the clock of the simulator node's steps. Before the first state it waits until
the planner is there (both topics matched, plus ``startup_settle``; at most
``startup_timeout``). In lockstep it then publishes a state, waits for the command stamped with
that state's time, sends the state again every ``resend_interval`` while none has come, and
coasts with zero input after ``command_timeout``; in real time every tick advances with the
command received (zero if none). After the last episode it drains for ``drain_time`` so that
the planner's last messages reach the log. A pause (``deactivate``) stops its clocks: the
waits go on by the time paused. Times are wall seconds of a monotonic clock, which a test
passes in.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import time
from typing import Callable

import numpy as np


class SimMode(enum.Enum):
    """How the simulator paces its steps."""

    LOCKSTEP = 'lockstep'
    """Publish the state, wait for the command stamped with it (or a timeout), then step."""

    REALTIME = 'realtime'
    """Step every period of wall time with the last command received."""


class Action(enum.Enum):
    """What the simulator does on a tick, as :meth:`Pacer.next_action` decides."""

    WAIT = 'wait'
    """Nothing yet (the planner, a command or the drain is waited for)."""

    SEND = 'send'
    """Publish the state of the step (the first time)."""

    RESEND = 'resend'
    """Publish the state of the step again (no command has come for it)."""

    STEP = 'step'
    """Apply the command (zero when ``Decision.timed_out``) and advance one period."""

    DRAINED = 'drained'
    """The episodes are flown and the drain is over (said once)."""


@dataclass(frozen=True)
class Decision:
    """
    The action of a tick, with how long the state waited for its command.

    Attributes
    ----------
    action : Action
    timed_out : bool
        For :attr:`Action.STEP`: no command came (lockstep: for ``command_timeout``).
    waited : float
        Wall seconds since the state of the step was first published.

    """

    action: Action
    timed_out: bool = False
    waited: float = 0.0


@dataclass(frozen=True)
class Pacing:
    """
    The pacing parameters of the simulator node (wall seconds).

    Attributes
    ----------
    lockstep : bool
        Lockstep (wait for the command of each state) or real time (the tick is the step).
    command_timeout : float
        Lockstep: coast with zero input after this long without a command, s.
    resend_interval : float
        Lockstep: send the state again after this long without a command, s.
    startup_timeout : float
        Wait at most this long for the planner before the first state, s.
    startup_settle : float
        Wait this long after both topics matched before the first state, s.
    drain_time : float
        Keep listening this long after the last step, s.

    """

    lockstep: bool = True
    command_timeout: float = 5.0
    resend_interval: float = 0.5
    startup_timeout: float = 30.0
    startup_settle: float = 0.5
    drain_time: float = 0.3


class Pacer:
    """
    When the simulator publishes a state, steps, resends and is done; what came for each step.

    Parameters
    ----------
    pacing : Pacing
        The parameters.
    clock : callable
        Monotonic wall seconds (default ``time.monotonic``; a test passes its own).

    """

    def __init__(self, pacing: Pacing, clock: Callable[[], float] = time.monotonic) -> None:
        self.pacing = pacing
        self.clock = clock
        self.forget()

    def forget(self) -> None:
        """Start the flight afresh: no state published, nothing waited for, not paused."""
        now = self.clock()
        #: The command received for the step in flight (None: none yet), m/s, shape (m,).
        self.command: np.ndarray | None = None
        #: Per step of the episode: ms from the state to its first command (None: none came).
        self.latency_ms: list[float | None] = []
        #: Per step of the episode: whether it coasted without a command.
        self.timed_out: list[bool] = []
        #: A state is out and its step not yet taken.
        self.waiting = False
        #: Every episode flown and drained.
        self.flown = False
        self._begun = False             # a state was published since the flight began
        self._started = now
        self._published_at = 0.0
        self._resent_at = 0.0
        self._matched_at: float | None = None
        self._drain_until: float | None = None
        self._paused_at: float | None = None

    @property
    def paused(self) -> bool:
        """Tell whether the flight is on hold: :meth:`pause` called, :meth:`start` not since."""
        return self._paused_at is not None

    @property
    def draining(self) -> bool:
        """Tell whether the last step is taken and the drain not yet over."""
        return self._drain_until is not None

    def start(self) -> bool:
        """
        Start or resume the clocks (the node is activated).

        Returns
        -------
        bool
            True when a pause ended (the flight resumes), False at the start.

        """
        now = self.clock()
        if self._paused_at is None:
            self._started = now
            return False
        # The pause is no time the planner took: its clocks move on by it.
        paused, self._paused_at = now - self._paused_at, None
        self._published_at += paused
        self._resent_at = now - self.pacing.resend_interval      # send the state again
        if self._drain_until is not None:
            self._drain_until += paused
        self._started += paused                 # still waiting for the planner: the same
        return True

    def pause(self) -> None:
        """Stop the clocks at the step in flight (the node is deactivated)."""
        self._paused_at = self.clock()

    def sent(self, resend: bool = False) -> None:
        """
        Note that the state of the step in flight was published.

        Parameters
        ----------
        resend : bool
            The state was sent again: its command and latency so far are kept.

        """
        self._resent_at = self.clock()
        if not resend:
            self.command = None
            self.latency_ms.append(None)
            self._published_at = self._resent_at
        self.waiting = True
        self._begun = True

    def accept(self, u: np.ndarray, stamp: float, expected: float, period: float) -> bool:
        """
        Take a command if it is stamped with the state waited for.

        Parameters
        ----------
        u : ndarray, shape (m,)
            The delta-v, m/s.
        stamp : float
            Its stamp, s (sim time).
        expected : float
            The stamp of the state in flight, ``k T``, s.
        period : float
            The period ``T``, s (the tolerance is ``1e-6 max(1, T)``).

        Returns
        -------
        bool
            Whether it was taken (False: no state waits, or it is stamped for another).

        """
        if not self.waiting or abs(stamp - expected) > 1e-6 * max(1.0, period):
            return False
        if self.latency_ms[-1] is None:      # state published -> first command received
            self.latency_ms[-1] = (self.clock() - self._published_at) * 1e3
        self.command = u
        return True

    def next_action(self, matched: Callable[[], bool]) -> Decision:
        """
        Decide what a tick does.

        Parameters
        ----------
        matched : callable
            Tells whether the planner is there (the state has a subscriber and the command a
            publisher); asked only before the first state.

        Returns
        -------
        Decision

        """
        now = self.clock()
        if self._drain_until is not None:
            if now < self._drain_until:
                return Decision(Action.WAIT)
            self._drain_until = None
            self.flown = True
            return Decision(Action.DRAINED)
        if self.flown or not self._ready(now, matched):
            return Decision(Action.WAIT)
        if not self.waiting:
            return Decision(Action.SEND)
        lockstep = self.pacing.lockstep
        waited = now - self._published_at
        timed_out = self.command is None and (not lockstep or waited > self.pacing.command_timeout)
        if lockstep and self.command is None and not timed_out:
            # A command lost to discovery or a restarting planner: ask again (the planner
            # answers a repeated state with its command for it).
            if now - self._resent_at > self.pacing.resend_interval:
                return Decision(Action.RESEND, waited=waited)
            return Decision(Action.WAIT, waited=waited)
        return Decision(Action.STEP, timed_out=timed_out, waited=waited)

    def stepped(self, timed_out: bool) -> None:
        """
        Note that the step in flight was taken (no state waits until the next is sent).

        Parameters
        ----------
        timed_out : bool
            It coasted without a command.

        """
        self.timed_out.append(bool(timed_out))
        self.waiting = False

    def next_episode(self) -> None:
        """Start the records of a new episode (the flight goes on)."""
        self.latency_ms, self.timed_out = [], []

    def drain(self) -> None:
        """Start the drain after the last step of the last episode."""
        self._drain_until = self.clock() + self.pacing.drain_time

    def _ready(self, now: float, matched: Callable[[], bool]) -> bool:
        """Before the first state: wait (up to startup_timeout) until the planner is there."""
        if self._begun:
            return True
        # Both directions matched (not merely known in the graph): the first state and the
        # first command are then delivered at once, not after a DDS resend.
        if self._matched_at is None and matched():
            self._matched_at = now
        # Discovery is not symmetric: the planner's writer may learn of our reader a little
        # later than we learn of it (measured: the first command then takes ~150 ms).
        settled = (self._matched_at is not None
                   and now - self._matched_at >= self.pacing.startup_settle)
        return settled or now - self._started > self.pacing.startup_timeout
