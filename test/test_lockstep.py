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


"""The simulator's pacing without ROS, on a clock the test moves: waits, resends, timeouts."""

from ccoc_ros.closed_loop.lockstep import Action, Pacer, Pacing
import numpy as np
import pytest


class Clock:
    """A monotonic clock that moves only when told."""

    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


PACING = Pacing(lockstep=True, command_timeout=5.0, resend_interval=0.5, startup_timeout=30.0,
                startup_settle=0.5, drain_time=0.3)


def pacer(**changes):
    clock = Clock()
    return Pacer(Pacing(**{**PACING.__dict__, **changes}), clock), clock


def test_before_the_first_state_it_waits_for_the_planner_then_settles():
    p, clock = pacer()
    assert p.next_action(lambda: False).action is Action.WAIT
    clock.now += 10.0
    assert p.next_action(lambda: True).action is Action.WAIT        # matched, not settled
    clock.now += 0.49
    assert p.next_action(lambda: False).action is Action.WAIT       # asked once: it stays
    clock.now += 0.02
    assert p.next_action(lambda: False).action is Action.SEND


def test_without_a_planner_it_starts_after_startup_timeout():
    p, clock = pacer()
    clock.now += 30.0
    assert p.next_action(lambda: False).action is Action.WAIT
    clock.now += 0.01
    assert p.next_action(lambda: False).action is Action.SEND


def test_lockstep_waits_for_its_command_and_resends_the_state():
    p, clock = pacer(startup_timeout=0.0)
    clock.now += 0.01
    assert p.next_action(lambda: False).action is Action.SEND
    p.sent()
    assert p.waiting and p.latency_ms == [None] and p.command is None
    clock.now += 0.4
    assert p.next_action(lambda: False).action is Action.WAIT
    clock.now += 0.2
    decision = p.next_action(lambda: False)
    assert decision.action is Action.RESEND and decision.waited == pytest.approx(0.6)
    p.sent(resend=True)                 # keeps the latency of the first state
    assert p.latency_ms == [None]
    clock.now += 0.4
    assert p.next_action(lambda: False).action is Action.WAIT      # resent 0.4 s ago
    # A command for another step is not taken; the one for this step is, with its latency.
    assert not p.accept(np.ones(3), 60.0, 0.0, 60.0)
    assert p.accept(np.array([0.1, 0.0, 0.0]), 0.0, 0.0, 60.0)
    assert p.latency_ms == [pytest.approx(1000.0)]
    decision = p.next_action(lambda: False)
    assert decision.action is Action.STEP and not decision.timed_out
    np.testing.assert_array_equal(p.command, [0.1, 0.0, 0.0])
    p.stepped(decision.timed_out)
    assert not p.waiting and p.timed_out == [False]
    assert not p.accept(np.ones(3), 0.0, 0.0, 60.0)                 # no state waits
    assert p.next_action(lambda: False).action is Action.SEND       # no startup wait again


def test_lockstep_coasts_after_command_timeout():
    p, clock = pacer(startup_timeout=0.0, resend_interval=100.0)
    clock.now += 0.01
    p.sent()
    clock.now += 5.0
    assert p.next_action(lambda: False).action is Action.WAIT
    clock.now += 0.01
    decision = p.next_action(lambda: False)
    assert decision.action is Action.STEP and decision.timed_out
    assert decision.waited == pytest.approx(5.01)
    p.stepped(decision.timed_out)
    assert p.timed_out == [True] and p.latency_ms == [None] and p.command is None


def test_realtime_steps_on_the_next_tick_with_or_without_a_command():
    p, clock = pacer(lockstep=False, startup_timeout=0.0)
    clock.now += 0.01
    p.sent()
    decision = p.next_action(lambda: False)
    assert decision.action is Action.STEP and decision.timed_out
    p.stepped(True)
    p.sent()
    assert p.accept(np.zeros(3), 60.0, 60.0, 60.0)
    assert p.next_action(lambda: False) == p.next_action(lambda: False)
    assert not p.next_action(lambda: False).timed_out


def test_a_pause_moves_the_clocks_on_and_sends_the_state_again():
    p, clock = pacer(startup_timeout=0.0)
    assert not p.start()                # the first activation
    clock.now += 0.01
    p.sent()
    clock.now += 4.0
    p.pause()
    assert p.paused
    clock.now += 100.0                  # paused: no time the planner took
    assert p.start() and not p.paused
    clock.now += 0.002                  # the next tick
    decision = p.next_action(lambda: False)
    assert decision.action is Action.RESEND and decision.waited == pytest.approx(4.002)
    p.sent(resend=True)
    clock.now += 1.0
    assert p.next_action(lambda: False).timed_out                   # 5.01 s waited in all


def test_a_pause_before_the_planner_came_keeps_the_startup_wait():
    p, clock = pacer(startup_timeout=1.0)
    p.start()
    clock.now += 0.9
    p.pause()
    clock.now += 50.0
    p.start()
    assert p.next_action(lambda: False).action is Action.WAIT
    clock.now += 0.11
    assert p.next_action(lambda: False).action is Action.SEND


def test_the_drain_ends_the_flight_once_and_a_pause_lengthens_it():
    p, clock = pacer(startup_timeout=0.0)
    clock.now += 0.01
    p.sent()
    p.stepped(False)
    p.drain()
    assert p.draining and not p.flown
    clock.now += 0.2
    p.pause()
    clock.now += 10.0
    p.start()
    assert p.next_action(lambda: False).action is Action.WAIT
    clock.now += 0.11
    assert p.next_action(lambda: False).action is Action.DRAINED
    assert p.flown and not p.draining
    assert p.next_action(lambda: False).action is Action.WAIT       # said once


def test_a_new_episode_starts_its_records_and_forget_starts_afresh():
    p, clock = pacer(startup_timeout=5.0)
    clock.now += 6.0
    p.sent()
    p.stepped(True)
    p.next_episode()
    assert p.latency_ms == [] and p.timed_out == []
    assert p.next_action(lambda: False).action is Action.SEND       # the flight has begun
    p.forget()
    assert not p.waiting and not p.flown and not p.paused
    assert p.next_action(lambda: False).action is Action.WAIT       # waits for the planner
