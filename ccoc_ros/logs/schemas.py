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
Message type descriptions the way rosbag2 records them: ``ros2msg`` schema text and type hash.

The schema of a type is its ``.msg`` source followed by every dependency once (a line of 80
``=``, ``MSG: pkg/Type``, its source), as found in the installed interface packages; the hash
is the ``RIHS01_...`` string of the type's installed ``.json`` description. Both are read from
files under the ament prefixes: nothing here imports rclpy or a generated message module.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import re
import sys

from ccoc_ros.errors import WriterError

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
    raise WriterError(f'no {suffix} file for {type_name} under {searched}')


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

    Raises
    ------
    WriterError
        When the type or one of its dependencies has no installed ``.msg`` file.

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
    """
    Read the ``RIHS01_...`` hash of the type ``pkg/msg/Type`` from its installed ``.json`` file.

    Raises
    ------
    WriterError
        When the description is not installed or does not hash the type.

    """
    data = json.loads(_interface_file(type_name, '.json').read_text())
    for entry in data['type_hashes']:
        if entry['type_name'] == type_name:
            return entry['hash_string']
    raise WriterError(f'no type hash for {type_name}')
