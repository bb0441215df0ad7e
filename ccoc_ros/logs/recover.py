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
Rewrite a cut-off log as a finalised one: :func:`recover` (``ccoc log recover IN OUT``).

A run that was killed hard (SIGKILL, power loss) or whose disk filled up leaves an MCAP file
without its summary: this project's reader reads it sequentially, but the ``mcap`` library's
indexed reader, rosbags and rosbag2 need the summary, statistics and index. :func:`recover`
reads the input record by record up to its first incomplete or damaged one and writes
everything before it to a new file with :class:`~ccoc_ros.logs.writer.BagWriter`: the same
schemas, channels (with their ``offered_qos_profiles`` and ``topic_type_hash``), messages (the
recorded CDR bytes and times, in the input's order) and metadata records (``ccoc_ros`` with the
scenario, so ``ccoc report`` and ``replay`` work on the copy), then a fresh ``rosbag2`` record
for what was kept, the summary and the index. The input is only read, so the output may go to
another filesystem when the input's is full. rclpy is not needed.

A split log (a bag directory, :mod:`.split`) is recovered file by file into a new bag directory
(files ``<output name>_<k>.mcap`` in the input's order, the file a kill left open among them)
with a ``metadata.yaml`` listing them all.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import json
import os
from pathlib import Path
from typing import Iterator

from ccoc_ros.errors import ReaderError, WriterError
from ccoc_ros.logs.bag_info import bag_directory, bag_files, FileRecord, write_bag_yaml
from ccoc_ros.logs.storage_mcap import McapStorage
from ccoc_ros.logs.writer import BagWriter
from mcap.records import Channel, Footer, McapRecord, Message, Metadata, Schema

__all__ = ['Recovered', 'recover']

# Where a sim_node log keeps the two messages that end a step (older logs: these names).
_STEP_TOPICS = {'applied': '/sim/cmd_applied', 'multipliers': '/sim/b_multipliers'}


@dataclass
class Recovered:
    """
    What :func:`recover` kept.

    Attributes
    ----------
    source, output : Path
        The input and the file (or bag directory) written.
    messages : int
        Messages copied.
    topics : dict
        Topic -> messages copied.
    steps : int or None
        Complete simulator steps (an applied command and its multipliers) among them; None
        when the input is not a ``sim_node`` log.
    finalised : bool
        Whether the input was finalised already (it ended with its footer).
    skipped : int
        Messages left out: on a channel never described, or with no ``cdr`` encoding.
    files : int
        MCAP files written (more than one: a split log).

    """

    source: Path
    output: Path
    messages: int = 0
    topics: dict[str, int] = field(default_factory=dict)
    steps: int | None = None
    finalised: bool = False
    skipped: int = 0
    files: int = 1

    def summary(self) -> str:
        """Return one line for the command line."""
        steps = '' if self.steps is None else f', {self.steps} complete steps'
        state = 'was finalised already' if self.finalised else 'was cut off'
        skipped = f'; {self.skipped} messages left out (no usable channel)' if self.skipped \
            else ''
        files = f' in {self.files} files' if self.files != 1 else ''
        return (f'recovered {self.source} -> {self.output}: kept {self.messages} messages on '
                f'{len(self.topics)} topics{files}{steps} (the input {state}){skipped}')


def recover(source: str | os.PathLike[str], output: str | os.PathLike[str]) -> Recovered:
    """
    Write a finalised rosbag2-format copy of a (cut-off) log.

    Parameters
    ----------
    source : str or Path
        The MCAP log to read (left as it is), or the bag directory of a split log.
    output : str or Path
        The file to write (a split log: the bag directory, a ``.mcap`` suffix dropped);
        never overwritten.

    Returns
    -------
    Recovered

    Raises
    ------
    ReaderError
        When ``source`` is missing or not an MCAP file.
    WriterError
        When ``output`` exists or cannot be written (a partial output is removed).

    """
    src, dst = Path(source), Path(output)
    if src.is_dir():
        return _recover_bag(src, bag_directory(dst))
    return _recover_file(src, dst)[0]


def _recover_file(src: Path, dst: Path) -> tuple[Recovered, FileRecord]:
    """Recover one MCAP file; what was kept and the bag metadata of the copy."""
    bag = BagWriter(dst)                      # refuses an existing output before anything
    storage = McapStorage(src)
    storage.open()
    try:
        records = storage.records()           # ReaderError now when it is not a log
        try:
            bag.open()
            result = _copy(records, bag, Recovered(src, dst))
            bag.close()
        except BaseException:
            _discard(bag)
            raise
    finally:
        storage.close()
    return result, bag.record()


def _recover_bag(src: Path, dst: Path) -> Recovered:
    """Recover every file of a bag directory into a new one, with its ``metadata.yaml``."""
    files = bag_files(src)                    # ReaderError when it is not a bag
    try:
        dst.mkdir(parents=True)
    except FileExistsError:
        raise WriterError(f'{dst} exists; refusing to overwrite it') from None
    except OSError as exc:
        raise WriterError(f'cannot create {dst}: {exc.strerror or exc}') from exc
    total = Recovered(src, dst, finalised=True, files=len(files))
    written: list[FileRecord] = []
    try:
        for k, path in enumerate(files):
            part, record = _recover_file(path, dst / f'{dst.name}_{k}.mcap')
            written.append(record)
            total.messages += part.messages
            total.skipped += part.skipped
            total.finalised = total.finalised and part.finalised
            for topic, n in part.topics.items():
                total.topics[topic] = total.topics.get(topic, 0) + n
            if part.steps is not None:
                total.steps = (total.steps or 0) + part.steps
        write_bag_yaml(dst, written)
    except BaseException as exc:
        for path in dst.iterdir():            # everything in it was written by this call
            path.unlink(missing_ok=True)
        dst.rmdir()
        if isinstance(exc, OSError):
            raise WriterError(f'{dst}: writing the bag failed: {exc.strerror or exc}') from exc
        raise
    return total


def _copy(records: Iterator[McapRecord], bag: BagWriter, result: Recovered) -> Recovered:
    schemas: dict[int, Schema] = {}
    channels: dict[int, str | None] = {}       # channel id -> topic written (None: skipped)
    types: dict[str, str] = {}                 # topic written -> its type
    meta: dict[str, dict[str, str]] = {}
    for record in records:
        if isinstance(record, Schema):
            schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            if record.id not in channels:
                channels[record.id] = _channel(record, schemas.get(record.schema_id), bag,
                                               types)
        elif isinstance(record, Message):
            topic = channels.get(record.channel_id)
            if topic is None:
                result.skipped += 1
                continue
            bag.write_serialized(topic, record.data, record.log_time, record.publish_time)
            result.messages += 1
            result.topics[topic] = result.topics.get(topic, 0) + 1
        elif isinstance(record, Metadata):
            if record.name != 'rosbag2' and record.name not in meta:   # rosbag2: written anew
                meta[record.name] = dict(record.metadata)
                bag.add_metadata(record.name, meta[record.name])
        elif isinstance(record, Footer):
            result.finalised = True
    if 'ccoc_ros' in meta:
        try:
            names = {**_STEP_TOPICS, **json.loads(meta['ccoc_ros'].get('topics', '{}'))}
        except (ValueError, TypeError):
            names = dict(_STEP_TOPICS)
        result.steps = min(result.topics.get(names['applied'], 0),
                           result.topics.get(names['multipliers'], 0))
    return result


def _channel(channel: Channel, schema: Schema | None, bag: BagWriter,
             types: dict[str, str]) -> str | None:
    """Register a channel of the input on the output; None when it cannot be a rosbag2 one."""
    if schema is None or channel.message_encoding != 'cdr' or schema.encoding != 'ros2msg':
        return None
    if channel.topic in types:                # a second channel of a topic: merged if it can be
        return channel.topic if types[channel.topic] == schema.name else None
    try:
        text = schema.data.decode()
    except UnicodeDecodeError:
        return None
    bag.add_channel(channel.topic, schema.name, text, dict(channel.metadata))
    types[channel.topic] = schema.name
    return channel.topic


def _discard(bag: BagWriter) -> None:
    """Remove the output this call created (half written), leaving any other file alone."""
    try:
        bag.close()
    except (WriterError, ReaderError):
        pass
    if bag.created:
        try:
            bag.path.unlink()
        except OSError:
            pass
