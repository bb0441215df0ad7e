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
A log split like rosbag2's: a bag directory of numbered MCAP files and one ``metadata.yaml``.

:class:`SplitBagWriter` takes what :class:`~ccoc_ros.logs.writer.BagWriter` takes and writes
``<dir>/<name>_0.mcap``, ``<name>_1.mcap``, ... (``<name>``: the directory's name, as
``ros2 bag record -o <dir>`` names them). A file is closed and the next one started when it
has reached ``max_bag_size`` bytes or spans ``max_bag_duration`` seconds of log time
(:class:`SplitPolicy`, rosbag2's ``--max-bag-size`` and ``--max-bag-duration``), checked when
the log is flushed (the split itself is made by the next call that writes, so a flushed step
is kept whatever the split meets, and no file is empty): the simulator flushes after every
step, so a step is never cut across files (a file may pass the size by its last step's chunk,
and its summary comes after). Every file is complete and
indexed on its own: its header, every schema and channel, the metadata records given so far
(``ccoc_ros`` with the scenario), its ``rosbag2`` record, summary and index.

``metadata.yaml`` lists the files that are *closed* (:mod:`.bag_info`), rewritten atomically
at every split and at the end: ``ros2 bag`` and rosbags open a bag cut short by a SIGKILL or a
full disk up to its last split, and this project's reader reads the open file too, up to its
last complete chunk (:func:`~ccoc_ros.logs.bag_info.bag_files`). So a hard kill or a full disk
in the middle of a split loses at most the open file's unfinished chunk, as with one file.
Failures are :class:`~ccoc_ros.errors.WriterError` as the single writer's are
(:attr:`SplitBagWriter.failed` for a failure of the medium).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import os
from pathlib import Path
from typing import Any, TYPE_CHECKING

from ccoc_ros.errors import ConfigError, WriterError
from ccoc_ros.logs.bag_info import bag_directory, FileRecord, METADATA_YAML, write_bag_yaml
from ccoc_ros.logs.writer import BagWriter, describe_topic, MEDIUM_ERRORS

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile


@dataclass(frozen=True)
class SplitPolicy:
    """
    When a bag starts its next file (rosbag2's ``max_bagfile_size`` / ``max_bagfile_duration``).

    Parameters
    ----------
    max_bag_size : int
        Bytes a file reaches before the next is started; 0: no limit.
    max_bag_duration : float
        Seconds of log time a file spans before the next is started; 0: no limit.

    Raises
    ------
    ConfigError
        Naming the field, when a value is negative, not finite or not a number.

    """

    max_bag_size: int = 0
    max_bag_duration: float = 0.0

    def __post_init__(self) -> None:
        size = self.max_bag_size
        if isinstance(size, bool) or not isinstance(size, int) or size < 0:
            raise ConfigError('max_bag_size', f'expected a whole number of bytes >= 0 (0: no '
                              f'splitting by size), got {size!r}')
        seconds = self.max_bag_duration
        if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) \
                or not math.isfinite(seconds) or seconds < 0:
            raise ConfigError('max_bag_duration', f'expected a number of seconds >= 0 (0: no '
                              f'splitting by duration), got {seconds!r}')

    @property
    def splits(self) -> bool:
        """Whether the log is split at all (then it is a bag directory)."""
        return self.max_bag_size > 0 or self.max_bag_duration > 0

    def due(self, record: FileRecord, size: int) -> bool:
        """Tell whether a file of ``size`` bytes holding ``record`` is full."""
        if record.first is None:
            return False            # a file without a message is never closed for the next
        if self.max_bag_size and size >= self.max_bag_size:
            return True
        span = (record.last - record.first) * 1e-9
        return bool(self.max_bag_duration) and span >= self.max_bag_duration


class SplitBagWriter:
    """
    Write a rosbag2 bag directory of numbered MCAP files; the methods of :class:`BagWriter`.

    Parameters
    ----------
    path : str or Path
        The bag directory (a ``.mcap`` suffix is dropped); an existing one is refused.
    policy : SplitPolicy
        When a file is full.

    Raises
    ------
    WriterError
        When the directory exists.

    """

    def __init__(self, path: str | os.PathLike[str], policy: SplitPolicy) -> None:
        self.path = bag_directory(path)
        if self.path.exists():
            raise WriterError(f'{self.path} exists; refusing to overwrite it')
        self.policy = policy
        self._bag: BagWriter | None = None
        self._closed: list[FileRecord] = []
        self._kept = 0                    # messages of the closed files
        self._channels: list[tuple[str, str, str, dict[str, str]]] = []
        self._records: list[tuple[str, dict[str, Any]]] = []
        self._created = False
        self._done = False
        self._full = False                # the open file is full: the next write splits
        #: The failure that stopped the writing (None while it goes well).
        self.error: WriterError | None = None

    def __enter__(self) -> SplitBagWriter:
        if not self._created:
            self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def created(self) -> bool:
        """Whether :meth:`open` created the directory."""
        return self._created

    @property
    def failed(self) -> bool:
        """Whether a failure of the medium stopped the bag's writing (see :attr:`error`)."""
        return self.error is not None

    @property
    def kept(self) -> int:
        """Messages the files hold in complete records."""
        return self._kept + (self._bag.kept if self._bag is not None else 0)

    @property
    def files(self) -> list[Path]:
        """List the files written so far (the closed ones, then the open one)."""
        names = [r.name for r in self._closed]
        if self._bag is not None:
            names.append(self._bag.path.name)
        return [self.path / n for n in names]

    def open(self) -> None:  # noqa: A003 (BagWriter's lifecycle)
        """
        Create the directory, its (empty) ``metadata.yaml`` and the first file.

        Raises
        ------
        WriterError
            When the directory exists by now or cannot be created, or the writer was opened
            before; :attr:`failed` when the medium refuses.

        """
        if self._created or self.error is not None:
            raise WriterError(f'{self.path} was opened already; open it only once')
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.mkdir()
        except FileExistsError:
            raise WriterError(f'{self.path} exists; refusing to overwrite it') from None
        except OSError as exc:
            raise self._medium(exc, 'creating the bag directory') from exc
        self._created = True
        self._write_yaml()
        self._start()

    def add_topic(self, topic: str, msg_type: type, qos: QoSProfile) -> None:
        """Register a topic in every file (:meth:`BagWriter.add_topic`)."""
        self.add_channel(topic, *describe_topic(msg_type, qos))

    def add_channel(self, topic: str, type_name: str, schema: str,
                    metadata: dict[str, str]) -> None:
        """Register a recorded topic in every file (:meth:`BagWriter.add_channel`)."""
        self._call(self._writer().add_channel, topic, type_name, schema, metadata)
        self._channels.append((topic, type_name, schema, dict(metadata)))

    def write(self, topic: str, msg: Any, log_time_ns: int | None = None,
              publish_time_ns: int | None = None) -> None:
        """Append one message to the open file (:meth:`BagWriter.write`)."""
        self._call(self._writer().write, topic, msg, log_time_ns, publish_time_ns)

    def write_serialized(self, topic: str, data: bytes, log_time_ns: int | None = None,
                         publish_time_ns: int | None = None) -> None:
        """Append one CDR message to the open file (:meth:`BagWriter.write_serialized`)."""
        self._call(self._writer().write_serialized, topic, data, log_time_ns, publish_time_ns)

    def add_metadata(self, name: str, values: dict[str, Any]) -> None:
        """Add a metadata record to the open file and every later one."""
        self._call(self._writer().add_metadata, name, values)
        self._records.append((name, dict(values)))

    def flush(self) -> None:
        """
        Put the open file on disk; when it is full, the next call that writes splits.

        The split (closing the full file, listing it in ``metadata.yaml``, starting the next
        with the channels and metadata records) is done by the first call after the flush
        that writes, so a step that was flushed is kept whatever the split meets.

        Raises
        ------
        WriterError
            As :meth:`BagWriter.flush`; or when the split before it fails (then
            :attr:`failed`; every file keeps what was flushed to it).

        """
        self._usable()
        if self._full or self._bag is None:
            return                  # flushed when found full; nothing was written since
        bag = self._bag
        self._call(bag.flush)
        self._full = self.policy.due(bag.record(), bag.size)

    def close(self) -> None:
        """
        Finalise the open file and list it in ``metadata.yaml``; safe to call twice.

        Raises
        ------
        WriterError
            When the file or ``metadata.yaml`` cannot be finalised (everything flushed is kept).

        """
        bag = self._bag
        self._done = True
        if self.error is None and bag is not None:
            self._finish(bag)

    # -- the files -------------------------------------------------------------------------
    def _start(self) -> BagWriter:
        """Start the next numbered file with every channel and metadata record so far."""
        bag = BagWriter(self.path / f'{self.path.name}_{len(self._closed)}.mcap')
        self._bag = bag
        self._call(bag.open)
        for channel in self._channels:
            self._call(bag.add_channel, *channel)
        for name, values in self._records:
            self._call(bag.add_metadata, name, values)
        self._call(bag.flush)
        return bag

    def _finish(self, bag: BagWriter) -> None:
        """Close ``bag`` and list it in ``metadata.yaml``."""
        self._call(bag.close)
        self._closed.append(bag.record())
        self._kept += bag.kept
        self._bag = None
        self._write_yaml()

    def _write_yaml(self) -> None:
        try:
            write_bag_yaml(self.path, self._closed)
        except OSError as exc:
            raise self._medium(exc, f'writing {METADATA_YAML}') from exc

    def _call(self, method: Any, *args: Any) -> None:
        """Call a method of the open file's writer; its failure of the medium is this one's."""
        try:
            method(*args)
        except WriterError as exc:
            if self._bag is not None and self._bag.failed and self.error is None:
                self.error = exc
            raise

    def _medium(self, exc: OSError, during: str) -> WriterError:
        error = WriterError(f'{self.path}: {during} failed: {exc.strerror or exc}; logging '
                            f'stopped (the bag keeps the {self.kept} messages written before)')
        if exc.errno in MEDIUM_ERRORS:
            self.error = error
            try:
                if self._bag is not None:
                    self._bag.close()    # what it holds is flushed
            except WriterError:
                pass                     # the same medium: one failure is said, this one
        return error

    def _usable(self) -> None:
        if self.error is not None:
            raise WriterError(f'{self.path} is not written any more: {self.error}')
        if self._done:
            raise WriterError(f'{self.path} is already closed')
        if not self._created:
            raise WriterError(f'{self.path} is not open yet; call open() first')

    def _writer(self) -> BagWriter:
        """Return the open file's writer; the first call after a full flush splits."""
        self._usable()
        if self._bag is not None and self._full:
            self._full = False
            self._finish(self._bag)
        return self._bag if self._bag is not None else self._start()
