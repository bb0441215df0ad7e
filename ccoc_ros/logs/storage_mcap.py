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
The MCAP file storage: one file as a :class:`~ccoc_ros.logs.storage.Storage`.

A file that was closed properly is read through its summary and index, in log-time order. A
file without them (a hard-killed run) is read sequentially and stops at the first incomplete
record (``mcap.stream_reader.StreamReader``), keeping everything before it; a file cut inside
its magic or header (an empty one, say) is a log without messages. A file that does not start
with the MCAP magic and a header record is not a log: :class:`~ccoc_ros.errors.ReaderError`.
"""

from __future__ import annotations

import os
from pathlib import Path
import struct
from typing import BinaryIO, Iterator

from ccoc_ros.errors import ReaderError
from ccoc_ros.logs.storage import LoggedMessage
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader, McapReader
from mcap.records import Channel, Header, McapRecord, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

MAGIC = b'\x89MCAP0\r\n'
HEADER_OPCODE = bytes([Opcode.HEADER])


def _corrupt_data_errors() -> tuple[type[BaseException], ...]:
    """List what the mcap library raises on bytes that are not (or stop being) records."""
    errors: list[type[BaseException]] = [McapError, struct.error, EOFError, IndexError,
                                         ValueError]   # ValueError: bad UTF-8, bad CRC
    try:
        import zstandard
        errors.append(zstandard.ZstdError)
    except ImportError:
        pass
    try:
        import lz4.frame  # noqa: F401
        errors.append(RuntimeError)                      # what lz4.frame raises on bad frames
    except ImportError:
        pass
    return tuple(errors)


CORRUPT = _corrupt_data_errors()


class McapStorage:
    """
    One MCAP file, as this project and rosbag2 write them.

    Parameters
    ----------
    path : str or Path
        The MCAP file.

    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._file: BinaryIO | None = None

    def open(self) -> None:  # noqa: A003 (the lifecycle name rosbags uses too)
        """
        Open the file and check that it starts like an MCAP file.

        Raises
        ------
        ReaderError
            When the file is missing, unreadable or does not start with the MCAP magic.

        """
        if self._file is not None:
            return
        try:
            f = self.path.open('rb')
        except FileNotFoundError:
            raise ReaderError(f'no such log file: {self.path}') from None
        except IsADirectoryError:
            raise ReaderError(f'{self.path} is a directory, not an MCAP file') from None
        except OSError as exc:
            raise ReaderError(f'cannot read {self.path}: {exc.strerror or exc}') from exc
        head = f.read(len(MAGIC))
        if head != MAGIC and not (len(head) < len(MAGIC) and MAGIC.startswith(head)):
            f.close()
            raise ReaderError(f'{self.path} is not an MCAP file (it does not start with the '
                              'MCAP magic bytes)')
        self._file = f

    def close(self) -> None:
        """Close the file (closing twice is harmless)."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def messages(self) -> Iterator[LoggedMessage]:
        """
        Yield every message in log-time order.

        Yields
        ------
        LoggedMessage

        Raises
        ------
        ReaderError
            When the file has no header record or its index points at unreadable data.

        """
        reader = self._indexed_reader()
        if reader is not None:
            yield from self._indexed(reader)
        else:
            yield from self._scan()

    def metadata(self, name: str) -> dict[str, str]:
        """
        Return the key-value pairs of the metadata record ``name``.

        Parameters
        ----------
        name : str
            Record name (``ccoc_ros``, ``rosbag2``).

        Returns
        -------
        dict
            Empty when there is no such record (or the file ends before it).

        Raises
        ------
        ReaderError
            When the file has no header record.

        """
        records = self._records()
        try:
            for record in records:
                if isinstance(record, Metadata) and record.name == name:
                    return dict(record.metadata)
        except CORRUPT:
            pass   # truncated (or damaged) before the record
        return {}

    def records(self) -> Iterator[McapRecord]:
        """
        Return the records after the header in file order, chunks opened.

        They stop silently before the first record that is incomplete or damaged (the last one
        of a hard-killed run).

        Returns
        -------
        iterator of mcap records
            Schemas, channels, messages, metadata and, in a finalised file, the summary's
            records and the footer.

        Raises
        ------
        ReaderError
            At once (not when iterated) when the file has no header record.

        """
        return self._until_damaged(self._records())

    @staticmethod
    def _until_damaged(records: Iterator[McapRecord]) -> Iterator[McapRecord]:
        try:
            yield from records
        except CORRUPT:
            return    # truncated (or damaged) here: everything before it is kept

    def _opened(self) -> BinaryIO:
        if self._file is None:
            raise ReaderError(f'{self.path} is not open; open() it first')
        return self._file

    def _indexed_reader(self) -> McapReader | None:
        """Return a reader of the summary and index, or None when the file has no statistics."""
        f = self._opened()
        f.seek(0)
        try:
            reader = make_reader(f)
            summary = reader.get_summary()
        except CORRUPT + (OSError,):   # OSError: a footer offset before the start of the file
            return None    # no (readable) summary: the file was never finalised
        if summary is None or summary.statistics is None:
            return None
        return reader

    def _indexed(self, reader: McapReader) -> Iterator[LoggedMessage]:
        records = reader.iter_messages(log_time_order=True)
        while True:
            try:
                schema, channel, message = next(records)
            except StopIteration:
                return
            except CORRUPT as exc:
                raise ReaderError(f'{self.path}: its index points at unreadable data '
                                  f'({type(exc).__name__}: {exc})') from exc
            yield LoggedMessage(channel.topic, schema.name if schema is not None else '',
                                message.log_time, message.publish_time, message.data,
                                channel.metadata.get('offered_qos_profiles', ''))

    def _records(self) -> Iterator[McapRecord]:
        """Return the records after the header, sequentially (raises if there is no header)."""
        f = self._opened()
        f.seek(len(MAGIC))
        opcode = f.read(1)
        f.seek(0)
        records = StreamReader(f, skip_magic=False).records
        try:
            first = next(records, None) if opcode in (b'', HEADER_OPCODE) else None
        except (EndOfFile, struct.error):
            return iter(())   # cut inside the magic or the header: no records yet
        except CORRUPT:
            first = None
        if not isinstance(first, Header):
            raise ReaderError(f'{self.path} is not an MCAP file (no header record after the '
                              'MCAP magic bytes)')
        return records

    def _scan(self) -> Iterator[LoggedMessage]:
        records = self._records()
        schemas: dict[int, str] = {}
        channels: dict[int, tuple[str, str, str]] = {}
        out = []
        try:
            for record in records:
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel):
                    channels[record.id] = (record.topic, schemas.get(record.schema_id, ''),
                                           record.metadata.get('offered_qos_profiles', ''))
                elif isinstance(record, Message) and record.channel_id in channels:
                    topic, type_name, qos = channels[record.channel_id]
                    out.append(LoggedMessage(topic, type_name, record.log_time,
                                             record.publish_time, record.data, qos))
        except CORRUPT:
            pass   # truncated at the point of the kill: everything before it is kept
        out.sort(key=lambda m: m.log_time)
        yield from out
