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
MCAP logs the way rosbag2 writes them, and reading them back.

Writer: header profile ``ros2``; one ``ros2msg`` schema per type whose text is the type's
``.msg`` source followed by every dependency once (a line of 80 ``=``, ``MSG: pkg/Type``, its
source), found in the installed interface packages; ``cdr`` messages serialised by
``rclpy.serialization``; channel metadata ``offered_qos_profiles`` and ``topic_type_hash``; and
at the end a metadata record ``rosbag2`` with the bag metadata YAML, plus the summary and
statistics rosbag2 needs. The writer is the ``mcap`` library's.

Durability: :meth:`BagWriter.flush` closes the chunk in progress and flushes the file; the
simulator calls it after every step, so a hard-killed run leaves every completed step on disk.
Such a file has no summary: :func:`read_messages` then falls back to a sequential scan that
stops at the first incomplete record (``mcap.stream_reader.StreamReader``).
"""

from __future__ import annotations

from dataclasses import dataclass
import importlib
import json
import os
from pathlib import Path
import re
import sys
import time
from typing import Any, Iterator

from ccoc_ros.errors import ConfigError
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message, serialize_message
import yaml

_PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
               'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}
_SEPARATOR = '=' * 80


def _share_dirs() -> list[Path]:
    dirs = [Path(p) / 'share' for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
            if p]
    dirs.append(Path(sys.prefix) / 'share')   # the ROS wheels make the venv an ament prefix
    return dirs


def _interface_file(type_name: str, suffix: str) -> Path:
    pkg, _, name = type_name.partition('/msg/')
    for share in _share_dirs():
        path = share / pkg / 'msg' / f'{name}{suffix}'
        if path.is_file():
            return path
    searched = ', '.join(str(d) for d in _share_dirs())
    raise ConfigError('type', f'no {suffix} file for {type_name} under {searched}')


def type_name_of(msg_type: type) -> str:
    """``pkg/msg/Type`` of a generated message class."""
    module = msg_type.__module__.split('.')
    return f'{module[0]}/msg/{msg_type.__name__}'


def _dependencies(type_name: str, text: str) -> list[str]:
    pkg = type_name.split('/')[0]
    deps = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]
        if '=' in line.split(None, 1)[-1] and field_type.split('[')[0] in _PRIMITIVES:
            continue                                  # a constant
        base = re.sub(r'\[.*\]$', '', field_type)
        base = re.sub(r'<=\d+$', '', base)
        if base in _PRIMITIVES:
            continue
        if '/' not in base:
            base = f'{pkg}/{base}'
        dep_pkg, dep_name = base.split('/')[0], base.split('/')[-1]
        deps.append(f'{dep_pkg}/msg/{dep_name}')
    return deps


def schema_text(type_name: str) -> str:
    """
    Build the ``ros2msg`` schema of a type: its ``.msg`` text and every dependency once.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type``.

    Returns
    -------
    str

    """
    root = _interface_file(type_name, '.msg').read_text()
    seen: set[str] = set()
    parts = [root]

    def visit(name: str, text: str) -> None:
        for dep in sorted(set(_dependencies(name, text))):
            if dep in seen:
                continue
            seen.add(dep)
            dep_text = _interface_file(dep, '.msg').read_text()
            pkg, _, short = dep.partition('/msg/')
            parts.append(f'{_SEPARATOR}\nMSG: {pkg}/{short}\n{dep_text}')
            visit(dep, dep_text)

    visit(type_name, root)
    return '\n'.join(p.rstrip('\n') for p in parts) + '\n'


def type_hash(type_name: str) -> str:
    """Read the ``RIHS01_...`` hash of a type from its installed ``.json`` description."""
    data = json.loads(_interface_file(type_name, '.json').read_text())
    for entry in data['type_hashes']:
        if entry['type_name'] == type_name:
            return entry['hash_string']
    raise ConfigError('type', f'no type hash for {type_name}')


def qos_yaml(qos: QoSProfile) -> str:
    """``offered_qos_profiles`` metadata (rosbag2's YAML list of one profile)."""
    def duration(d: Any) -> dict[str, int]:
        ns = d.nanoseconds
        return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}

    profile = {'history': int(qos.history), 'depth': int(qos.depth),
               'reliability': int(qos.reliability), 'durability': int(qos.durability),
               'deadline': duration(qos.deadline), 'lifespan': duration(qos.lifespan),
               'liveliness': int(qos.liveliness),
               'liveliness_lease_duration': duration(qos.liveliness_lease_duration),
               'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions)}
    return yaml.safe_dump([profile], sort_keys=False)


def message_class(type_name: str) -> type:
    """Import the generated class of ``pkg/msg/Type`` (raises ConfigError when absent)."""
    pkg, _, name = type_name.partition('/msg/')
    try:
        return getattr(importlib.import_module(f'{pkg}.msg'), name)
    except (ImportError, AttributeError) as exc:
        raise ConfigError('type', f'message type {type_name} is not installed') from exc


@dataclass
class _Channel:
    channel_id: int
    type_name: str
    qos: str
    count: int = 0


class BagWriter:
    """
    Write one rosbag2-compatible MCAP file.

    Parameters
    ----------
    path : str or Path
        File to create; an existing file is never overwritten.

    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise ConfigError('log_file', f'{self.path} exists; refusing to overwrite it')
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open('xb')
        self._writer = Writer(self._file, compression=CompressionType.NONE)
        self._writer.start(profile='ros2', library='ccoc_ros')
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, _Channel] = {}
        self._first: int | None = None
        self._last = 0
        self._closed = False

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def add_topic(self, topic: str, msg_type: type, qos: QoSProfile) -> None:
        """
        Register a topic before its first message.

        Parameters
        ----------
        topic : str
            Topic name.
        msg_type : type
            Generated message class.
        qos : QoSProfile
            The QoS it is offered with (recorded for replay).

        """
        self._check_open()
        name = type_name_of(msg_type)
        if topic in self._channels:
            if self._channels[topic].type_name != name:
                raise ConfigError('topic', f'{topic} is already logged as '
                                  f'{self._channels[topic].type_name}')
            return
        if name not in self._schemas:
            self._schemas[name] = self._writer.register_schema(
                name=name, encoding='ros2msg', data=schema_text(name).encode())
        qos_text = qos_yaml(qos)
        cid = self._writer.register_channel(
            topic=topic, message_encoding='cdr', schema_id=self._schemas[name],
            metadata={'offered_qos_profiles': qos_text, 'topic_type_hash': type_hash(name)})
        self._channels[topic] = _Channel(cid, name, qos_text)

    def write(self, topic: str, msg: Any, log_time_ns: int | None = None,
              publish_time_ns: int | None = None) -> None:
        """
        Append one message.

        Parameters
        ----------
        topic : str
            A registered topic.
        msg : message
            The message (serialised to CDR here).
        log_time_ns : int, optional
            Receive time, ns since the epoch (default: now). Replay timing follows it.
        publish_time_ns : int, optional
            Send time, ns (default: the log time).

        """
        self._check_open()
        channel = self._channels.get(topic)
        if channel is None:
            raise ConfigError('topic', f'{topic} was not registered')
        log_time = time.time_ns() if log_time_ns is None else int(log_time_ns)
        self._writer.add_message(channel.channel_id, log_time=log_time,
                                 data=serialize_message(msg),
                                 publish_time=log_time if publish_time_ns is None
                                 else int(publish_time_ns))
        channel.count += 1
        self._first = log_time if self._first is None else min(self._first, log_time)
        self._last = max(self._last, log_time)

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        """
        Add a metadata record (e.g. the scenario the run used).

        Parameters
        ----------
        name : str
            Record name.
        values : dict of str
            Its key-value pairs.

        """
        self._check_open()
        self._writer.add_metadata(name, {str(k): str(v) for k, v in values.items()})

    def flush(self) -> None:
        """Close the chunk in progress and push it to the file (and the disk)."""
        self._check_open()
        self._writer.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        """Write the rosbag2 metadata, the summary and the index, and close the file."""
        if self._closed:
            return
        self._writer.add_metadata('rosbag2', {'serialized_metadata': self._bag_metadata()})
        self._writer.finish()
        self._file.close()
        self._closed = True

    def _bag_metadata(self) -> str:
        first = self._first or 0
        topics = [{'topic_metadata': {'name': t, 'type': c.type_name,
                                      'serialization_format': 'cdr', 'offered_qos_profiles': c.qos,
                                      'type_description_hash': type_hash(c.type_name)},
                   'message_count': c.count} for t, c in self._channels.items()]
        info = {'rosbag2_bagfile_information': {
            'version': 9, 'storage_identifier': 'mcap',
            'duration': {'nanoseconds': max(self._last - first, 0)},
            'starting_time': {'nanoseconds_since_epoch': first},
            'message_count': sum(c.count for c in self._channels.values()),
            'topics_with_message_count': topics, 'compression_format': '',
            'compression_mode': '', 'relative_file_paths': [self.path.name],
            'files': [{'path': self.path.name,
                       'starting_time': {'nanoseconds_since_epoch': first},
                       'duration': {'nanoseconds': max(self._last - first, 0)},
                       'message_count': sum(c.count for c in self._channels.values())}],
            'custom_data': {}, 'ros_distro': 'jazzy'}}
        return yaml.safe_dump(info, sort_keys=False)

    def _check_open(self) -> None:
        if self._closed:
            raise ConfigError('log_file', f'{self.path} is already closed')


@dataclass(frozen=True)
class LoggedMessage:
    """One message read back: topic, type name, times (ns), raw CDR, decoded message or None."""

    topic: str
    type_name: str
    log_time: int
    publish_time: int
    data: bytes
    qos: str


def read_messages(path: str | os.PathLike[str]) -> Iterator[LoggedMessage]:
    """
    Every message of an MCAP file in log-time order.

    Uses the summary and index when the file was closed properly; a file without them (a
    hard-killed run) is read sequentially up to its last complete record.

    Parameters
    ----------
    path : str or Path
        The MCAP file.

    Yields
    ------
    LoggedMessage

    """
    with open(path, 'rb') as f:
        try:
            reader = make_reader(f)
            summary = reader.get_summary()
        except McapError:
            summary = None
        if summary is not None and summary.statistics is not None:
            for schema, channel, message in reader.iter_messages(log_time_order=True):
                yield LoggedMessage(channel.topic, schema.name, message.log_time,
                                    message.publish_time, message.data,
                                    channel.metadata.get('offered_qos_profiles', ''))
            return
    yield from _scan(path)


def _scan(path: str | os.PathLike[str]) -> Iterator[LoggedMessage]:
    from mcap.records import Channel, Message, Schema
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str, str]] = {}
    out = []
    with open(path, 'rb') as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel):
                    channels[record.id] = (record.topic, schemas.get(record.schema_id, ''),
                                           record.metadata.get('offered_qos_profiles', ''))
                elif isinstance(record, Message) and record.channel_id in channels:
                    topic, type_name, qos = channels[record.channel_id]
                    out.append(LoggedMessage(topic, type_name, record.log_time,
                                             record.publish_time, record.data, qos))
        except (McapError, EOFError, ValueError, IndexError, Exception):
            pass   # truncated at the point of the kill: everything before it is kept
    out.sort(key=lambda m: m.log_time)
    yield from out


def read_metadata(path: str | os.PathLike[str], name: str) -> dict[str, str]:
    """
    Read the key-value pairs of the metadata record ``name`` (empty when absent or unreadable).

    Parameters
    ----------
    path : str or Path
        The MCAP file.
    name : str
        Record name (``ccoc_ros``, ``rosbag2``).

    Returns
    -------
    dict

    """
    from mcap.records import Metadata
    with open(path, 'rb') as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Metadata) and record.name == name:
                    return dict(record.metadata)
        except Exception:
            pass
    return {}


def decode(message: LoggedMessage) -> Any:
    """Deserialise a logged message with its generated class."""
    return deserialize_message(message.data, message_class(message.type_name))
