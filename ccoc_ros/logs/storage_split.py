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
A bag directory as one log: a :class:`~ccoc_ros.logs.storage.Storage` over its MCAP files.

The files are those :func:`~ccoc_ros.logs.bag_info.bag_files` lists (``metadata.yaml``'s, then
the numbered file a killed run left open), each read by
:class:`~ccoc_ros.logs.storage_mcap.McapStorage` (a cut-off file up to its last complete
record); the messages of all of them come in one log-time order (a merge, so files whose times
overlap are read right too), and a metadata record is the first file's that has it. This
reads the split logs of :mod:`.split` and rosbag2's own bag directories of MCAP files.
"""

from __future__ import annotations

import heapq
import os
from pathlib import Path
from typing import Iterator

from ccoc_ros.logs.bag_info import bag_files
from ccoc_ros.logs.storage import LoggedMessage
from ccoc_ros.logs.storage_mcap import McapStorage


class SplitStorage:
    """
    A rosbag2 bag directory of MCAP files, read as one log.

    Parameters
    ----------
    path : str or Path
        The bag directory.

    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.files: list[McapStorage] = []

    def open(self) -> None:  # noqa: A003 (the lifecycle name rosbags uses too)
        """
        List the bag's files and open each.

        Raises
        ------
        ReaderError
            When ``metadata.yaml`` is not a bag's, a file it lists is missing, there is no
            file, or a file is not an MCAP file.

        """
        if self.files:
            return
        opened = []
        try:
            for path in bag_files(self.path):
                storage = McapStorage(path)
                storage.open()
                opened.append(storage)
        except BaseException:
            for storage in opened:
                storage.close()
            raise
        self.files = opened

    def close(self) -> None:
        """Close every file (closing twice is harmless)."""
        for storage in self.files:
            storage.close()
        self.files = []

    def messages(self) -> Iterator[LoggedMessage]:
        """Yield the messages of every file in one log-time order (ties: file order)."""
        yield from heapq.merge(*(s.messages() for s in self.files), key=lambda m: m.log_time)

    def metadata(self, name: str) -> dict[str, str]:
        """Return the first file's record ``name`` that has one (empty when none has)."""
        for storage in self.files:
            values = storage.metadata(name)
            if values:
                return values
        return {}
