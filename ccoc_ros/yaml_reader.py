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
The one safe reader of the package's input files: :func:`load_yaml_file` and :func:`parse_yaml`.

Scenarios, campaigns and any other YAML file the package reads go through it: it bounds their
size, encoding, nesting and alias expansion (:class:`~ccoc_ros.validation.Limits`) and reports
every problem as one line ``file:line:column: what`` (:class:`~ccoc_ros.errors.ConfigError`).
"""

from __future__ import annotations

import codecs
import os
import re
import stat
from typing import Any, NoReturn

from ccoc_ros.errors import ConfigError
from ccoc_ros.validation import LIMIT_VARIABLES, Limits
import yaml

__all__ = ['load_yaml_file', 'parse_yaml']


def load_yaml_file(path: str | os.PathLike[str], *, limits: Limits | None = None) -> Any:
    """
    Read one YAML document from a file, safely: the one loader of the package's input files.

    The file must be a regular file of at most ``limits.file_bytes`` bytes, in UTF-8 (a
    byte-order mark is allowed); the document is parsed by :func:`parse_yaml`. Every failure is
    a :class:`~ccoc_ros.errors.ConfigError` of one line naming ``file:line:column``.

    Parameters
    ----------
    path : str or path-like
        The file.
    limits : Limits, optional
        Default: :meth:`Limits.from_env`.

    Returns
    -------
    any
        The document: mappings are dicts, sequences lists, scalars ``str``, ``int``, ``float``,
        ``bool``, ``None`` (or a date from a YAML timestamp).

    Raises
    ------
    ConfigError

    """
    limits = Limits.from_env() if limits is None else limits
    name = os.fspath(path)
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer (it is refused just below).
        fd = os.open(name, os.O_RDONLY | getattr(os, 'O_NONBLOCK', 0))
    except (OSError, ValueError) as exc:
        raise ConfigError(name, f'cannot open: {_os_reason(exc)}') from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(name, 'not a regular file' + (
                ' (a directory)' if stat.S_ISDIR(info.st_mode) else ''))
        if info.st_size > limits.file_bytes:
            raise ConfigError(name, _too_big(info.st_size, limits))
        with os.fdopen(fd, 'rb', closefd=False) as stream:
            data = stream.read(limits.file_bytes + 1)   # the file may grow meanwhile
    except OSError as exc:
        raise ConfigError(name, f'cannot read: {_os_reason(exc)}') from None
    finally:
        os.close(fd)
    if len(data) > limits.file_bytes:
        raise ConfigError(name, _too_big(len(data), limits))
    return parse_yaml(data, name, limits=limits)


def parse_yaml(data: bytes | str, name: str = '<text>', *, limits: Limits | None = None) -> Any:
    """
    Parse one YAML document, safely.

    Types are YAML's own (PyYAML's safe schema, YAML 1.1), with one correction: the floats
    YAML 1.1 misses and YAML 1.2 has (an exponent without a dot or without a sign, a sign
    before a leading dot: ``5.9472e24``, ``1e-3``, ``-.5``) are floats, not strings.

    Refused, each as one line ``name:line:column: what``: text that is not UTF-8 (or is
    UTF-16/32), control characters, syntax errors, nesting deeper than ``limits.depth``, more
    than ``limits.nodes`` nodes once aliases are expanded, an alias inside its own anchor,
    undefined aliases, duplicate keys, keys that are not scalars, tags other than YAML's
    standard scalar, sequence and mapping tags, and more than one document.

    Parameters
    ----------
    data : bytes or str
        The text (bytes are decoded as UTF-8).
    name : str
        What to call the text in messages (the file name).
    limits : Limits, optional
        Default: :meth:`Limits.from_env`.

    Returns
    -------
    any
        The document (``None`` for an empty one).

    Raises
    ------
    ConfigError

    """
    limits = Limits.from_env() if limits is None else limits
    if isinstance(data, bytes):
        text = _decode(data, name)
    else:
        text = data[1:] if data.startswith('\ufeff') else data
    if len(text) > limits.file_bytes:
        raise ConfigError(name, _too_big(len(text), limits))
    bad = _NOT_PRINTABLE.search(text)
    if bad is not None:
        line, column = _line_column(text, bad.start())
        char = ord(bad.group())
        raise ConfigError(f'{name}:{line}:{column}', f'character U+{char:04X} is not allowed in '
                          'YAML' + (' (a binary file?)' if char == 0 else ''))
    return _Builder(name, limits).build(text)


def _too_big(size: int, limits: Limits) -> str:
    return (f'{size} bytes, over the limit of {limits.file_bytes} bytes '
            f'({LIMIT_VARIABLES["file_bytes"]} changes it)')


def _os_reason(exc: BaseException) -> str:
    return getattr(exc, 'strerror', None) or str(exc)


def _decode(data: bytes, name: str) -> str:
    if data.startswith(codecs.BOM_UTF8):
        data = data[len(codecs.BOM_UTF8):]
    for bom, encoding in ((codecs.BOM_UTF32_LE, 'UTF-32'), (codecs.BOM_UTF32_BE, 'UTF-32'),
                          (codecs.BOM_UTF16_LE, 'UTF-16'), (codecs.BOM_UTF16_BE, 'UTF-16')):
        if data.startswith(bom):
            raise ConfigError(f'{name}:1:1', f'{encoding} text (byte-order mark); save the file '
                              'as UTF-8')
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as exc:
        start = data.rfind(b'\n', 0, exc.start) + 1
        line = data.count(b'\n', 0, exc.start) + 1
        column = len(data[start:exc.start].decode('utf-8', 'replace')) + 1
        raise ConfigError(f'{name}:{line}:{column}', f'not UTF-8 text: byte '
                          f'0x{data[exc.start]:02x} ({exc.reason}); a binary file, or another '
                          'encoding?') from None


def _line_column(text: str, index: int) -> tuple[int, int]:
    start = text.rfind('\n', 0, index) + 1
    return text.count('\n', 0, index) + 1, index - start + 1


# YAML's printable characters (YAML 1.1 and 1.2, c-printable): everything else is refused.
_NOT_PRINTABLE = re.compile('[^\t\n\r\x20-\x7e\x85\xa0-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]')

_TAG = 'tag:yaml.org,2002:'
_STANDARD_TAGS = {_TAG + t for t in ('str', 'int', 'float', 'bool', 'null', 'timestamp')}
_BOOL = {'yes': True, 'Yes': True, 'YES': True, 'true': True, 'True': True, 'TRUE': True,
         'on': True, 'On': True, 'ON': True, 'no': False, 'No': False, 'NO': False,
         'false': False, 'False': False, 'FALSE': False, 'off': False, 'Off': False,
         'OFF': False}
_NULL = {'', '~', 'null', 'Null', 'NULL'}
# PyYAML's implicit int and float (YAML 1.1), and the YAML 1.2 floats that 1.1 misses: an
# exponent without a dot (1e5) or without a sign (5.9472e24), a sign before a leading dot (-.5).
_INT = re.compile('|'.join((
    r'[-+]?0b[0-1_]+', r'[-+]?0[0-7_]+', r'[-+]?(?:0|[1-9][0-9_]*)', r'[-+]?0x[0-9a-fA-F_]+',
    r'[-+]?[1-9][0-9_]*(?::[0-5]?[0-9])+')))
_FLOAT = re.compile('|'.join((
    r'[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+][0-9]+)?', r'\.[0-9_]+(?:[eE][-+][0-9]+)?',
    r'[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*', r'[-+]?\.(?:inf|Inf|INF)',
    r'\.(?:nan|NaN|NAN)',
    r'[-+]?(?:\.[0-9]+|[0-9]+\.[0-9]*)(?:[eE][-+]?[0-9]+)?', r'[-+]?[0-9]+[eE][-+]?[0-9]+')))
_DECIMAL = re.compile(r'[-+]?(?:0|[1-9][0-9]*)')
_TIMESTAMP = re.compile('|'.join((
    r'[0-9][0-9][0-9][0-9]-[0-9][0-9]-[0-9][0-9]',
    r'[0-9][0-9][0-9][0-9]-[0-9][0-9]?-[0-9][0-9]?(?:[Tt]|[ \t]+)'
    r'[0-9][0-9]?:[0-9][0-9]:[0-9][0-9](?:\.[0-9]*)?'
    r'(?:[ \t]*(?:Z|[-+][0-9][0-9]?(?::[0-9][0-9])?))?')))
_IN_PROGRESS = object()
_NO_KEY = object()
_MERGE_KEY = object()


class _Builder:
    """Turn the parser's events into Python objects, enforcing :class:`Limits` as it goes."""

    def __init__(self, name: str, limits: Limits) -> None:
        self.name = name
        self.limits = limits
        self.anchors: dict[str, Any] = {}
        self.nodes = 0
        self._constructor: Any = None

    def fail(self, mark: Any, message: str) -> NoReturn:
        where = self.name if mark is None else f'{self.name}:{mark.line + 1}:{mark.column + 1}'
        raise ConfigError(where, message)

    def build(self, text: str) -> Any:
        loader_class = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)   # LibYAML when built in
        parser = loader_class(text)
        try:
            return self._events(parser)
        except yaml.MarkedYAMLError as exc:
            mark = exc.problem_mark or exc.context_mark
            problem = ' '.join(str(exc.problem or exc.context or 'not valid YAML').split())
            if 'maximum nesting depth' in problem:      # LibYAML's own limit (1000 levels)
                self.fail(mark, self._too_deep())
            context = ''
            if exc.context and exc.problem and exc.context_mark is not None and (
                    mark is None or (exc.context_mark.line, exc.context_mark.column) !=
                    (mark.line, mark.column)):
                context = (f' ({exc.context} started at {exc.context_mark.line + 1}:'
                           f'{exc.context_mark.column + 1})')
            self.fail(mark, f'not valid YAML: {problem}{context}')
        except yaml.YAMLError as exc:
            self.fail(None, 'not valid YAML: ' + ' '.join(str(exc).split()))
        finally:
            parser.dispose()

    def _events(self, parser: Any) -> Any:
        # One frame per open collection: [container, anchor, nodes before it, start mark,
        # pending key (mappings), its mark, mappings merged in with <<].
        stack: list[list[Any]] = []
        documents = 0
        root: Any = None
        get_event = parser.get_event
        while True:
            event = get_event()
            kind = type(event)
            mark = event.start_mark
            if kind is yaml.ScalarEvent:
                self._count(1, mark)
                value = self._scalar(event)
                if event.anchor is not None:
                    self.anchors[event.anchor] = (value, 1)
            elif kind is yaml.AliasEvent:
                entry = self.anchors.get(event.anchor)
                if entry is None:
                    self.fail(mark, f'alias *{event.anchor} has no anchor before it')
                if entry is _IN_PROGRESS:
                    self.fail(mark, f'alias *{event.anchor} is inside its own anchor (a '
                              'recursive structure)')
                value, size = entry
                self._count(size, mark)
            elif kind is yaml.SequenceStartEvent or kind is yaml.MappingStartEvent:
                if len(stack) >= self.limits.depth:
                    self.fail(mark, self._too_deep())
                mapping = kind is yaml.MappingStartEvent
                tag = event.tag
                if tag is not None and tag != '!' and tag != _TAG + ('map' if mapping else 'seq'):
                    self.fail(mark, f'tag {_short(tag)} is not accepted here')
                self._count(1, mark)
                if event.anchor is not None:
                    self.anchors[event.anchor] = _IN_PROGRESS
                stack.append([{} if mapping else [], event.anchor, self.nodes - 1, mark,
                              _NO_KEY, None, []])
                continue
            elif kind is yaml.SequenceEndEvent or kind is yaml.MappingEndEvent:
                frame = stack.pop()
                value, mark = frame[0], frame[3]
                if frame[6]:
                    value = _merge(value, frame[6])
                if frame[1] is not None:
                    self.anchors[frame[1]] = (value, self.nodes - frame[2])
            elif kind is yaml.DocumentStartEvent:
                documents += 1
                if documents > 1:
                    self.fail(mark, 'more than one YAML document (a second "---")')
                continue
            elif kind is yaml.StreamEndEvent:
                if root is _MERGE_KEY:
                    self.fail(None, '<< (the merge key) is only a mapping key')
                return root
            else:
                continue
            if not stack:
                root = value
                continue
            frame = stack[-1]
            container = frame[0]
            if frame[4] is _NO_KEY and isinstance(container, dict):
                if isinstance(value, (list, dict)):
                    self.fail(mark, 'a mapping key must be a scalar')
                if value in container or (value is _MERGE_KEY and frame[6]):
                    self.fail(mark, 'duplicate key ' + ('<<' if value is _MERGE_KEY else
                                                        _clip(str(value))))
                frame[4], frame[5] = value, mark
                continue
            if value is _MERGE_KEY:
                self.fail(mark, '<< (the merge key) is only a mapping key')
            if isinstance(container, list):
                container.append(value)
            elif frame[4] is _MERGE_KEY:
                sources = value if isinstance(value, list) else [value]
                if not sources or not all(isinstance(s, dict) for s in sources):
                    self.fail(frame[5], 'the merge key << takes a mapping or a list of mappings')
                frame[6].extend(sources)
                frame[4] = _NO_KEY
            else:
                container[frame[4]] = value
                frame[4] = _NO_KEY

    def _too_deep(self) -> str:
        return (f'nested deeper than {self.limits.depth} levels ({LIMIT_VARIABLES["depth"]} '
                'changes the limit)')

    def _count(self, size: int, mark: Any) -> None:
        self.nodes += size
        if self.nodes > self.limits.nodes:
            self.fail(mark, f'more than {self.limits.nodes} nodes once aliases are '
                      f'expanded (an alias bomb?); {LIMIT_VARIABLES["nodes"]} changes the limit')

    def _scalar(self, event: Any) -> Any:
        value = event.value
        tag = event.tag
        if tag is None or tag == '!':
            if not event.implicit[0] or tag == '!':
                return value            # quoted, block or '!'-tagged: a string
            if value in _BOOL:
                return _BOOL[value]
            if value in _NULL:
                return None
            if value == '<<':
                return _MERGE_KEY
            if _DECIMAL.fullmatch(value):
                return self._convert(int, value, event)
            if _FLOAT.fullmatch(value):
                if '_' in value or ':' in value or value[-1] in 'fFnN':   # 1_0.5, 1:30.0, .inf
                    return self._special('float', value, event)
                return float(value)
            if _INT.fullmatch(value):
                return self._special('int', value, event)
            if _TIMESTAMP.fullmatch(value):
                return self._special('timestamp', value, event)
            return value
        if tag not in _STANDARD_TAGS:
            self.fail(event.start_mark, f'tag {_short(tag)} is not accepted (only standard '
                      'scalars, sequences and mappings)')
        kind = tag[len(_TAG):]
        if kind == 'str':
            return value
        if kind == 'bool':
            if value not in _BOOL:
                self.fail(event.start_mark, f'{value!r} is not a boolean')
            return _BOOL[value]
        if kind == 'null':
            if value not in _NULL:
                self.fail(event.start_mark, f'{value!r} is not null')
            return None
        pattern = {'int': _INT, 'float': _FLOAT, 'timestamp': _TIMESTAMP}[kind]
        if not pattern.fullmatch(value) and not (kind == 'float' and _INT.fullmatch(value)):
            self.fail(event.start_mark, f'{value!r} is not {"an" if kind == "int" else "a"} '
                      f'{kind}')
        return self._special(kind, value, event)

    def _convert(self, function: Any, value: str, event: Any) -> Any:
        try:
            return function(value)
        except ValueError as exc:   # e.g. an integer of more than 4300 digits
            self.fail(event.start_mark, f'{_clip(value)} is not a usable number: '
                      f'{str(exc).split(";")[0]}')

    def _special(self, kind: str, value: str, event: Any) -> Any:
        """Build an int, float or timestamp as PyYAML's SafeConstructor does."""
        if self._constructor is None:
            self._constructor = yaml.constructor.SafeConstructor()
        node = yaml.ScalarNode(_TAG + kind, value, event.start_mark, event.end_mark)
        method = {'int': 'construct_yaml_int', 'float': 'construct_yaml_float',
                  'timestamp': 'construct_yaml_timestamp'}[kind]
        return self._convert(lambda _: getattr(self._constructor, method)(node), value, event)


def _merge(mapping: dict[Any, Any], sources: list[dict[Any, Any]]) -> dict[Any, Any]:
    """Apply merge keys as PyYAML does: the mapping's own keys win, then the first source."""
    merged: dict[Any, Any] = {}
    for source in reversed(sources):
        merged.update(source)
    merged.update(mapping)
    return merged


def _short(tag: str) -> str:
    return '!!' + tag[len(_TAG):] if tag.startswith(_TAG) else tag


def _clip(text: str, size: int = 40) -> str:
    return repr(text if len(text) <= size else text[:size] + '...')
