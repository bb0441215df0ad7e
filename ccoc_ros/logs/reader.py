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
Read run logs back: :class:`Reader` over a :class:`~ccoc_ros.logs.storage.Storage`.

>>> with Reader('runs/log.mcap') as reader:                       # doctest: +SKIP
...     scenario = reader.metadata('ccoc_ros')['scenario']
...     states = [decode(m) for m in reader.messages() if m.topic == '/deputy/odom']

:func:`read_messages`, :func:`read_metadata` and :func:`decode` are the same as one-call
functions. Every failure to read is a :class:`~ccoc_ros.errors.ReaderError`; rclpy and the
generated message classes are imported only by :func:`decode` and :func:`message_class`.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path
import re
from typing import Any, Iterator

from ccoc_ros.errors import ReaderError
from ccoc_ros.logs.storage import LoggedMessage, Storage
from ccoc_ros.logs.storage_mcap import McapStorage

__all__ = ['LoggedMessage', 'Reader', 'decode', 'message_class', 'read_messages',
           'read_metadata']

_TYPE_NAME = re.compile(r'[A-Za-z_]\w*/msg/[A-Za-z_]\w*')


def _storage_for(path: Path) -> Storage:
    """Pick the storage of a log: a bag directory (a split log) or one MCAP file."""
    if path.is_dir():
        from ccoc_ros.logs.storage_split import SplitStorage
        return SplitStorage(path)
    return McapStorage(path)


class Reader:
    """
    Read one run log; use it as a context manager or call :meth:`open` and :meth:`close`.

    Parameters
    ----------
    path : str or Path
        The log: an MCAP file, or a bag directory of them (a split log, :mod:`.split`).
    storage : Storage, optional
        The storage to read through (default: chosen from ``path``).

    """

    def __init__(self, path: str | os.PathLike[str], storage: Storage | None = None) -> None:
        self.path = Path(path)
        self.storage = _storage_for(self.path) if storage is None else storage
        self._open = False

    def __enter__(self) -> Reader:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:  # noqa: A003 (the lifecycle name rosbags uses too)
        """
        Open the log.

        Raises
        ------
        ReaderError
            When it is missing or not a log.

        """
        self.storage.open()
        self._open = True

    def close(self) -> None:
        """Close the log (closing twice is harmless)."""
        self.storage.close()
        self._open = False

    def messages(self) -> Iterator[LoggedMessage]:
        """
        Yield every message in log-time order (a hard-killed run: up to its last record).

        The storage's :meth:`~ccoc_ros.logs.storage.Storage.messages`, once the reader is open;
        :class:`~ccoc_ros.errors.ReaderError` when it is not or the log is unreadable.

        """
        self._check_open()
        yield from self.storage.messages()

    def metadata(self, name: str) -> dict[str, str]:
        """
        Read the key-value pairs of the metadata record ``name`` (``ccoc_ros``, ``rosbag2``).

        The storage's :meth:`~ccoc_ros.logs.storage.Storage.metadata`, once the reader is open:
        empty when there is no such record.

        """
        self._check_open()
        return self.storage.metadata(name)

    def _check_open(self) -> None:
        if not self._open:
            raise ReaderError(f'{self.path} is not open; use the Reader in a with statement '
                              'or call open()')


def read_messages(path: str | os.PathLike[str]) -> Iterator[LoggedMessage]:
    """
    Yield every message of the log ``path`` in log-time order (:meth:`Reader.messages`).

    Uses the summary and index when the file was closed properly; a file without them (a
    hard-killed run) is read sequentially up to its last complete record; a bag directory (a
    split log) is read as one log. A file that is missing or not an MCAP file is a
    :class:`~ccoc_ros.errors.ReaderError`.

    """
    with Reader(path) as reader:
        yield from reader.messages()


def read_metadata(path: str | os.PathLike[str], name: str) -> dict[str, str]:
    """
    Read the metadata record ``name`` of the log ``path`` (:meth:`Reader.metadata`).

    Empty when there is no such record; a file that is missing or not an MCAP file is a
    :class:`~ccoc_ros.errors.ReaderError`.

    """
    with Reader(path) as reader:
        return reader.metadata(name)


def message_class(type_name: str) -> type:
    """
    Import the generated class of the message type ``type_name``, ``pkg/msg/Type``.

    Raises
    ------
    ReaderError
        When the type is not installed (or the name is not a message type's).

    """
    if not _TYPE_NAME.fullmatch(type_name):
        raise ReaderError(f'{type_name!r} is not a message type name (pkg/msg/Type)')
    pkg, _, name = type_name.partition('/msg/')
    try:
        return getattr(importlib.import_module(f'{pkg}.msg'), name)
    except (ImportError, AttributeError) as exc:
        raise ReaderError(f'message type {type_name} is not installed') from exc


def decode(message: LoggedMessage) -> Any:
    """
    Deserialise a logged message with its generated class.

    Parameters
    ----------
    message : LoggedMessage
        A message read back.

    Returns
    -------
    message
        An instance of the generated class of ``message.type_name``.

    Raises
    ------
    ReaderError
        When the type is not installed or the bytes are not CDR of that type.

    """
    from rclpy.serialization import deserialize_message

    cls = message_class(message.type_name)
    try:
        return deserialize_message(message.data, cls)
    except RuntimeError as exc:   # rclpy's RMWError: not a serialised message of this type
        raise ReaderError(f'the {message.type_name} message on {message.topic} logged at '
                          f'{message.log_time} ns is not valid CDR') from exc
