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
rosbag2's bag metadata: what one MCAP file holds, and the ``metadata.yaml`` of a split bag.

rosbag2 describes a bag in one YAML document, ``rosbag2_bagfile_information`` (version 9 in
Jazzy): its files (``relative_file_paths`` and ``files``, each with its start, duration and
message count), its topics with their QoS, type hash and message count, and the whole bag's
start, duration and count. A single MCAP file carries the document of itself in its ``rosbag2``
metadata record; a split bag is a directory of numbered files ``<name>_0.mcap``,
``<name>_1.mcap``, ... each carrying its own, plus a ``metadata.yaml`` with the document of
them all (what ``ros2 bag`` and rosbags open). :class:`FileRecord` is one file's part,
:func:`bag_information` the document, :func:`write_bag_yaml` writes ``metadata.yaml`` so that
it is always either the old or the new one (a temporary file renamed over it), and
:func:`bag_files` lists the files of a bag directory as a reader should read them.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import re
from typing import Any, Sequence

from ccoc_ros.atomic_file import replace_file
from ccoc_ros.errors import ConfigError, ReaderError
from ccoc_ros.yaml_reader import load_yaml_file
import yaml

#: File name of a split bag's metadata.
METADATA_YAML = 'metadata.yaml'
_NUMBERED = re.compile(r'(?P<stem>.+)_(?P<index>\d+)\.mcap')


@dataclass(frozen=True)
class FileRecord:
    """
    What the bag metadata says of one closed MCAP file.

    Attributes
    ----------
    name : str
        The file's name, relative to the bag directory.
    topics : tuple of dict
        Per topic: ``name``, ``type``, ``offered_qos_profiles``, ``type_description_hash`` and
        ``message_count`` (of this file).
    first : int or None
        Log time of the first message, ns since the epoch (None: no message).
    last : int
        Log time of the last message, ns (0: no message).

    """

    name: str
    topics: tuple[dict[str, Any], ...]
    first: int | None
    last: int

    @property
    def count(self) -> int:
        """Messages in the file."""
        return sum(int(t['message_count']) for t in self.topics)


def _span(first: int | None, last: int) -> tuple[int, dict[str, int]]:
    start = first or 0
    return start, {'nanoseconds': max(last - start, 0) if first is not None else 0}


def bag_directory(path: str | os.PathLike[str]) -> Path:
    """Return the bag directory a log path names (``runs/x.mcap`` and ``runs/x``: ``runs/x``)."""
    p = Path(path)
    return p.with_suffix('') if p.suffix == '.mcap' else p


def bag_information(files: Sequence[FileRecord]) -> str:
    """
    Write the ``rosbag2_bagfile_information`` YAML of a bag made of ``files``.

    Parameters
    ----------
    files : sequence of FileRecord
        The bag's files in order (one: the ``serialized_metadata`` of a single file).

    Returns
    -------
    str
        The YAML document: topics merged by name (their counts summed, the first file's
        QoS), the bag's start at its earliest message and its duration to the last.

    """
    topics: dict[str, dict[str, Any]] = {}
    for f in files:
        for t in f.topics:
            entry = topics.setdefault(t['name'], {'topic_metadata': {
                'name': t['name'], 'type': t['type'], 'serialization_format': 'cdr',
                'offered_qos_profiles': t['offered_qos_profiles'],
                'type_description_hash': t['type_description_hash']}, 'message_count': 0})
            entry['message_count'] += int(t['message_count'])
    firsts = [f.first for f in files if f.first is not None]
    first = min(firsts) if firsts else None
    start, duration = _span(first, max((f.last for f in files), default=0))
    entries = []
    for f in files:
        f_start, f_duration = _span(f.first, f.last)
        entries.append({'path': f.name, 'starting_time': {'nanoseconds_since_epoch': f_start},
                        'duration': f_duration, 'message_count': f.count})
    info = {'rosbag2_bagfile_information': {
        'version': 9, 'storage_identifier': 'mcap', 'duration': duration,
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(f.count for f in files),
        'topics_with_message_count': list(topics.values()), 'compression_format': '',
        'compression_mode': '', 'relative_file_paths': [f.name for f in files],
        'files': entries, 'custom_data': {}, 'ros_distro': 'jazzy'}}
    return yaml.safe_dump(info, sort_keys=False)


def write_bag_yaml(directory: Path, files: Sequence[FileRecord]) -> None:
    """
    Replace ``directory/metadata.yaml`` with the document of ``files``, never half-written.

    The text goes to a temporary file in the directory, is synced, and is renamed over the
    old one (then the directory is synced): a reader sees the old document or the new one.

    Parameters
    ----------
    directory : Path
        The bag directory.
    files : sequence of FileRecord
        The files the document lists.

    Raises
    ------
    OSError
        When the medium refuses the text (the old document is left as it was).

    """
    text = bag_information(files).encode()
    replace_file(directory / METADATA_YAML, lambda tmp: tmp.write_bytes(text),
                 directory / f'.{METADATA_YAML}.tmp')


def bag_files(directory: Path) -> list[Path]:
    """
    List the MCAP files of a bag directory in the order they were written.

    The files ``metadata.yaml`` lists, then the numbered files it does not list yet (the file
    that was open when a run was killed, or whose split a full disk stopped): names
    ``<stem>_<k>.mcap`` with the directory's name or a listed file's stem, by ``k`` (with no
    file listed and one stem in the directory: that stem's, a bag renamed after its run).

    Parameters
    ----------
    directory : Path
        A rosbag2 bag directory.

    Returns
    -------
    list of Path

    Raises
    ------
    ReaderError
        When ``metadata.yaml`` is unreadable, is not rosbag2 bag metadata, lists a file that
        is missing or outside the directory, or the directory holds no MCAP file of the bag.

    """
    listed = _listed(directory)
    stems = {directory.name}
    for name in listed:
        match = _NUMBERED.fullmatch(name)
        if match:
            stems.add(match['stem'])
    groups: dict[str, list[tuple[int, str]]] = {}
    try:
        entries = sorted(p.name for p in directory.iterdir())
    except OSError as exc:
        raise ReaderError(f'cannot list {directory}: {exc.strerror or exc}') from exc
    for name in entries:
        match = _NUMBERED.fullmatch(name)
        if match and name not in listed:
            groups.setdefault(match['stem'], []).append((int(match['index']), name))
    if not stems & set(groups) and len(groups) == 1 and not listed:
        stems = set(groups)               # a bag directory renamed after its run
    numbered = sorted(n for stem in stems & set(groups) for n in groups[stem])
    names = listed + [name for _, name in numbered]
    if not names:
        raise ReaderError(f'{directory} is a directory without MCAP files of a bag (neither '
                          f'{METADATA_YAML} nor files named {directory.name}_<k>.mcap)')
    missing = [n for n in listed if not (directory / n).is_file()]
    if missing:
        raise ReaderError(f'{directory / METADATA_YAML} lists files that are missing: '
                          f'{", ".join(missing)}')
    return [directory / n for n in names]


def _listed(directory: Path) -> list[str]:
    """Return the file names ``metadata.yaml`` lists (none when there is no such file)."""
    path = directory / METADATA_YAML
    if not path.exists():
        return []
    try:
        doc = load_yaml_file(path)      # the package's safe reader: bounded, one line errors
    except ConfigError as exc:
        raise ReaderError(f"{exc} (the bag directory's metadata)") from None
    info = doc.get('rosbag2_bagfile_information') if isinstance(doc, dict) else None
    paths = info.get('relative_file_paths') if isinstance(info, dict) else None
    if not isinstance(paths, list) or not all(isinstance(p, str) for p in paths):
        raise ReaderError(f'{path} is not rosbag2 bag metadata: expected '
                          'rosbag2_bagfile_information.relative_file_paths, a list of file '
                          'names')
    names = []
    for p in paths:
        name = Path(p).name        # rosbag2 may write them with the bag's own directory
        if not name or name in ('.', '..') or not name.endswith('.mcap'):
            raise ReaderError(f'{path} lists {p!r}: expected the name of an MCAP file of '
                              'the bag')
        if name not in names:
            names.append(name)
    return names
