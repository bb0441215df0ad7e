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
A log that survives a failing medium: the simulator's MCAP log, written fail-soft.

:class:`FailSoftLog` owns one :class:`~ccoc_ros.logs.writer.BagWriter` from ``open`` (the node's
``configure``) to ``close`` (``cleanup``, ``shutdown`` or the end of the process). When the
medium fails (a full disk, an I/O error, the file removed) it says so in one error line,
stops logging and lets the caller fly on: the file keeps every step flushed before, and
:attr:`FailSoftLog.error` and :attr:`FailSoftLog.steps` tell what happened and what was kept.
A misuse of the writer (an unregistered topic, a call out of order) still raises. No ROS here:
the messages are given to the writer as they come, and the lines go to the callables passed in.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Iterable

from ccoc_ros.errors import WriterError
from ccoc_ros.logs.split import SplitBagWriter, SplitPolicy
from ccoc_ros.logs.writer import BagWriter


class FailSoftLog:
    """
    The MCAP log of a run that stops on a failure of its medium, never the run.

    Parameters
    ----------
    error : callable
        Writes one error line (e.g. ``node.get_logger().error``).
    info : callable
        Writes one info line.
    changed : callable
        Called without arguments when the log fails or closes (the node reports its health).

    """

    def __init__(self, error: Callable[[str], Any], info: Callable[[str], Any],
                 changed: Callable[[], Any] = lambda: None) -> None:
        self._error, self._info, self._changed = error, info, changed
        self.reset()

    def reset(self) -> None:
        """Forget the last log: no file, no failure, no step kept."""
        #: The log's file (None: no log was opened).
        self.path: Path | None = None
        #: Why logging stopped (None: it did not).
        self.error: str | None = None
        #: Steps flushed to the file.
        self.steps = 0
        #: The open writer (None: not logging, or logging stopped).
        self.bag: BagWriter | SplitBagWriter | None = None

    @property
    def active(self) -> bool:
        """Tell whether messages are being logged."""
        return self.bag is not None

    def open(self, path: Path, topics: Iterable[tuple[str, type, Any]],  # noqa: A003
             metadata: dict[str, Any], split: SplitPolicy | None = None) -> bool:
        """
        Create the file, register the topics and write the ``ccoc_ros`` metadata record.

        Parameters
        ----------
        path : Path
            The file to create (a split log: its bag directory, :func:`.split.bag_directory`).
        topics : iterable of (str, type, QoSProfile)
            Name, message class and QoS of every topic to be logged.
        metadata : dict
            The values of the ``ccoc_ros`` metadata record.
        split : SplitPolicy, optional
            When to start the next file of a split log (default, or one that never splits:
            one MCAP file).

        Returns
        -------
        bool
            True when logging; False when the medium failed already (said once).

        Raises
        ------
        WriterError
            When the file exists or the path cannot be created (a configuration error).

        """
        self.reset()
        self.path = path
        bag: BagWriter | SplitBagWriter = SplitBagWriter(path, split) \
            if split is not None and split.splits else BagWriter(path)
        self.path = bag.path
        try:
            bag.open()
            for name, msg_type, profile in topics:
                bag.add_topic(name, msg_type, profile)
            bag.add_metadata('ccoc_ros', metadata)
            bag.flush()
        except WriterError as exc:
            if not bag.failed:
                raise
            self._stop(exc)
            return False
        self.bag = bag
        self._info(f'logging to {path}')
        return True

    def write(self, topic: str, msg: Any, sim_time: float | None = None) -> bool:
        """
        Log one message (nothing when not logging).

        Parameters
        ----------
        topic : str
            A registered topic's name.
        msg : message
            The ROS message.
        sim_time : float, optional
            Its publish time, s of simulated time (default: none).

        Returns
        -------
        bool
            Whether it went to the log.

        """
        return self._call('write', topic, msg, publish_time_ns=None if sim_time is None
                          else int(round(sim_time * 1e9)))

    def flush(self) -> bool:
        """Put everything written so far on disk; return whether it went through."""
        return self._call('flush')

    def keep_step(self) -> bool:
        """Flush after a step, counting it as kept when it reached the disk (see :attr:`steps`)."""
        if not self.flush():
            return False
        self.steps += 1            # this step is on disk before the next one starts
        return True

    def close(self) -> bool | None:
        """
        Finalise the log (summary, statistics, index); safe to call twice.

        Returns
        -------
        bool or None
            True when finalised, False when finalising failed (said once), None when there was
            nothing to close.

        """
        bag = self.bag
        if bag is None:
            return None
        if not self._call('close'):
            return False
        self.bag = None
        self._info(f'log closed: {bag.path}')
        self._changed()
        return True

    def status(self, idle: str) -> tuple[bool, str]:
        """
        Say the log's health in one line.

        Parameters
        ----------
        idle : str
            The line when no log was opened.

        Returns
        -------
        failed : bool
            Whether logging failed.
        message : str
            ``logging failed: <why>; <n> steps kept``, ``logging: ...``, ``log closed: ...``
            or ``idle``.

        """
        n = self.steps
        kept = f'{n} step{"" if n == 1 else "s"} kept'
        if self.error is not None:
            return True, f'logging failed: {self.error}; {kept}'
        if self.path is None:
            return False, idle
        return False, f'logging: {kept}' if self.bag is not None else f'log closed: {kept}'

    def record(self) -> dict[str, Any]:
        """Return what the result file says of the log: its ``file``, ``error`` and ``steps``."""
        return {'file': None if self.path is None else str(self.path), 'error': self.error,
                'steps': self.steps}

    def _call(self, method: str, *args: Any, **kwargs: Any) -> bool:
        """Call a method of the writer; on a failure of the medium, stop logging."""
        if self.bag is None:
            return False
        try:
            getattr(self.bag, method)(*args, **kwargs)
        except WriterError as exc:
            if not self.bag.failed:
                raise           # a programming error (unregistered topic, call out of order)
            self._stop(exc)
            return False
        return True

    def _stop(self, exc: WriterError) -> None:
        """Report a failed log once, as an error, and stop writing it (the run goes on)."""
        if self.error is None:
            self.error = str(exc)
            n = self.steps
            kept = (f'it holds the first {n} step{"s" if n > 1 else ""} (`ccoc report` reads '
                    f'it as it is; `ccoc log recover {self.path} OUT` writes a '
                    'finalised copy)') if n else 'it holds no step'
            self._error(f'{exc}; {kept}; the flight goes on without logging')
        bag, self.bag = self.bag, None
        if bag is not None:
            bag.close()         # after a failure: nothing left to do
        self._changed()
