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
The managed-node base both nodes subclass: lifecycle plumbing written once.

:class:`ManagedNode` declares the parameter table, refuses impossible transitions with
``success: false`` (:func:`~ccoc_ros.ros.common.guard_change_state`), keeps the state as a
:class:`~ccoc_ros.ros.common.Lifecycle`, runs ``configure`` with one failure policy (a
:class:`~ccoc_ros.errors.CcocError` or ``OSError`` is FAILURE with the reason kept for
:func:`~ccoc_ros.ros.common.autostart` and said once; anything else is the ERROR transition,
whose ``on_error`` releases everything), autostarts, keeps the node in the graph for a grace
period after ``shutdown`` so that the ``change_state`` client gets its answer, and destroys the
lifecycle state machine with the node (rclpy 7.1 leaves it alive). The transitions are written
here once too: ``activate`` and ``deactivate`` switch the lifecycle publishers, ``cleanup`` and
``shutdown`` wind the node up. A subclass supplies what it makes and releases, what it does on
activating and deactivating, and how it reports.
"""

from __future__ import annotations

import time
from typing import Any, Callable, ClassVar, Sequence

from ccoc_ros.errors import CcocError, ConfigError
from ccoc_ros.ros import topics
from ccoc_ros.ros.common import autostart, declare, guard_change_state, Lifecycle, Param
from rclpy.lifecycle import (
    LifecycleNode, LifecyclePublisher, LifecycleState, TransitionCallbackReturn)
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription
from rclpy.timer import Timer

#: After shutdown, keep spinning this long (s) so that the change_state client gets its answer.
FINALIZED_GRACE_S = 0.5


class ManagedNode(LifecycleNode):
    """
    A lifecycle node with the package's transitions, autostart and error handling.

    Subclasses implement :meth:`_configure` (make everything; raise ``CcocError`` or
    ``OSError`` for bad input), :meth:`_release` (undo it; safe to call twice),
    :meth:`_configured`, :meth:`_activated` and :meth:`_deactivated` (what activate and
    deactivate do besides switching the lifecycle publishers), :meth:`_report` (say a state or
    failure on ``/diagnostics``) and set :attr:`os_error_field`, the parameter an ``OSError``
    of configure is blamed on. The ``on_<transition>`` callbacks take the state the transition
    starts from (``LifecycleState``) and return a ``TransitionCallbackReturn``, as rclpy's do.
    A subclass's constructor takes the keyword arguments of
    ``rclpy.lifecycle.LifecycleNode`` (``context``, ``parameter_overrides``, ...) and raises
    ``ConfigError`` when ``configure`` fails with ``autostart`` (e.g. no such scenario file).

    Parameters
    ----------
    name : str
        Node name.
    params : sequence of Param
        The parameter table (``autostart`` among them).
    **kwargs
        Passed to ``rclpy.lifecycle.LifecycleNode``.

    """

    #: Parameter named when configure fails with an ``OSError`` (a file it opens).
    os_error_field: ClassVar[str] = ''

    def __init__(self, name: str, params: Sequence[Param], **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        guard_change_state(self)
        self.values = declare(self, params)
        topics.check_retired(self, self.values, name)
        #: Primary lifecycle state: unconfigured, inactive, active or finalized.
        self.lifecycle = Lifecycle.UNCONFIGURED
        self._failure: BaseException | None = None
        self._starting = False
        self._finalized_at: float | None = None

    # -- what a subclass supplies -----------------------------------------------------------
    def _configure(self) -> None:
        """Make what the configured node has (raise ``CcocError``/``OSError`` on bad input)."""
        raise NotImplementedError

    def _release(self) -> None:
        """Release what :meth:`_configure` made (safe to call twice)."""
        raise NotImplementedError

    def _report(self, failure: str | None = None) -> None:
        """Say the current state on ``/diagnostics``, or ``failure`` as an error."""
        raise NotImplementedError

    def _configured(self) -> bool:
        """Tell whether :meth:`_configure` made what ``activate`` needs."""
        raise NotImplementedError

    def _activated(self) -> None:
        """Start working, now active (the lifecycle publishers are enabled); say so."""

    def _deactivated(self) -> None:
        """Stop working, now inactive (the lifecycle publishers are disabled); say so."""

    def _recover(self) -> None:
        """Undo everything after a failed transition or on cleanup (default: :meth:`_release`)."""
        self._release()

    def close(self) -> None:
        """Close what must be closed before the node is destroyed (default: nothing)."""

    # -- the shared transitions -------------------------------------------------------------
    def start(self, short_name: str) -> None:
        """
        Configure and activate at once with ``autostart``, else say how to do it.

        Parameters
        ----------
        short_name : str
            Name in the messages (``planner``, ``sim``).

        """
        if self.values['autostart']:
            autostart(self, short_name)
        else:
            self.get_logger().info(f'{short_name} unconfigured (autostart false): configure and '
                                   'activate it through its lifecycle services')

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """
        Make everything the configured node has (:meth:`_configure`).

        FAILURE (back to unconfigured, the reason in the log and diagnostics) for bad input;
        ERROR for anything else (``on_error`` cleans up).
        """
        self._failure = None
        try:
            self._configure()
        except (CcocError, OSError) as exc:
            self._release()
            self._failure = exc if isinstance(exc, CcocError) else ConfigError(
                self.os_error_field, str(exc))
            if not self._starting:       # at start-up the process says it in one line
                self.get_logger().error(f'configure failed: {self._failure}')
            self._report(f'configure failed: {self._failure}')
            return TransitionCallbackReturn.FAILURE
        except Exception as exc:       # a bug: the ERROR transition, on_error cleans up
            self._failure = exc
            self.get_logger().error(f'configure failed: {exc!r}')
            return TransitionCallbackReturn.ERROR
        self.lifecycle = Lifecycle.INACTIVE
        if not self._starting:           # autostart goes on to active at once
            self._report()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Recover from a transition that raised: undo everything, back to unconfigured."""
        self._recover()
        self.lifecycle = Lifecycle.UNCONFIGURED
        self._report('transition failed: unconfigured')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Enable the lifecycle publishers and start working (:meth:`_activated`)."""
        if not self._configured():
            return TransitionCallbackReturn.FAILURE      # not configured (rcl prevents it)
        return self._switch(super().on_activate(state), Lifecycle.ACTIVE, self._activated)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Disable the lifecycle publishers and stop working (:meth:`_deactivated`)."""
        return self._switch(super().on_deactivate(state), Lifecycle.INACTIVE, self._deactivated)

    def _switch(self, publishers: TransitionCallbackReturn, lifecycle: Lifecycle,
                then: Callable[[], None]) -> TransitionCallbackReturn:
        """Enter ``lifecycle`` and run ``then`` once the publishers switched (``publishers``)."""
        if publishers != TransitionCallbackReturn.SUCCESS:
            return publishers
        self.lifecycle = lifecycle
        then()
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Wind up (:meth:`_recover`) and release what configure made: back to unconfigured."""
        return self._wind_up(Lifecycle.UNCONFIGURED)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Wind up and end the node (the process exits once the service answered)."""
        result = self._wind_up(Lifecycle.FINALIZED)
        self._mark_finalized()                     # the grace period starts once it is done
        return result

    def _wind_up(self, lifecycle: Lifecycle) -> TransitionCallbackReturn:
        """Undo what configure made (:meth:`_recover`), enter ``lifecycle`` and report it."""
        self._recover()
        self.lifecycle = lifecycle
        self._report()
        return TransitionCallbackReturn.SUCCESS

    def _destroy(self, *entities: Any) -> None:
        """Destroy publishers (lifecycle ones too), subscriptions and timers; skip None."""
        for entity in entities:
            if isinstance(entity, LifecyclePublisher):
                self.destroy_lifecycle_publisher(entity)
            elif isinstance(entity, Publisher):
                self.destroy_publisher(entity)
            elif isinstance(entity, Subscription):
                self.destroy_subscription(entity)
            elif isinstance(entity, Timer):
                self.destroy_timer(entity)
            elif entity is not None:
                raise TypeError(f'cannot destroy {entity!r}')

    def _mark_finalized(self) -> None:
        """Start the grace period after shutdown (call when the shutdown is done)."""
        self._finalized_at = time.monotonic()

    @property
    def shut_down(self) -> bool:
        """Tell whether the node was shut down (a moment ago, so the service could answer)."""
        return (self._finalized_at is not None
                and time.monotonic() - self._finalized_at > FINALIZED_GRACE_S)

    def destroy_node(self) -> None:
        """Close, destroy the node and its lifecycle state machine."""
        self.close()
        super().destroy_node()
        # rclpy 7.1 leaves the state machine (which holds the node's handle) alive, so that the
        # destroyed node stayed in the graph with its services until the process exited.
        self._state_machine.destroy_when_not_in_use()
