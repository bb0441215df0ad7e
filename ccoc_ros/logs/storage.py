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
What :class:`~ccoc_ros.logs.reader.Reader` needs of a storage, and the records it yields.

A storage is one kind of log on disk. :class:`Storage` is the protocol: ``open`` (check the
file and raise :class:`~ccoc_ros.errors.ReaderError` when it is not one of its kind),
``messages`` (every message as a :class:`LoggedMessage`: topic, type, CDR bytes, times and the
channel's offered QoS), ``metadata`` (a named key-value record) and ``close``. Two implement
it: one MCAP file (:mod:`.storage_mcap`) and a rosbag2 bag directory of them, a split log
(:mod:`.storage_split`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Protocol


@dataclass(frozen=True)
class LoggedMessage:
    """One message read back: topic, type name, times (ns), raw CDR, offered QoS YAML."""

    topic: str
    type_name: str
    log_time: int
    publish_time: int
    data: bytes
    qos: str


class Storage(Protocol):
    """A log on disk that yields its messages and metadata records."""

    path: Path

    def open(self) -> None:  # noqa: A003 (the lifecycle name rosbags uses too)
        """Open the log; raise ReaderError when it is missing or not of this storage's kind."""

    def close(self) -> None:
        """Release the log (closing twice is harmless)."""

    def messages(self) -> Iterator[LoggedMessage]:
        """Yield every message in log-time order; raise ReaderError on unreadable data."""

    def metadata(self, name: str) -> dict[str, str]:
        """Return the key-value pairs of the metadata record ``name`` (empty when absent)."""
