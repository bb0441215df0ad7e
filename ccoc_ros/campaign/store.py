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
The output folder of a campaign: what is saved, how, and how a resume finds it.

Layout of ``DIR``::

    campaign.json            the campaign's identity (what determines the table) and its file
    episodes.parquet/        dataset directory: one part per completed chunk
        cell0000-chunk000000.parquet ...
    timings.parquet/         the same chunks' solve times (machine-dependent, kept apart)
    summary.json, summary.md, *.png    written when every chunk is done

A part is written to ``DIR/.tmp/``, flushed to disk and renamed into place, timings first: a
chunk is done exactly when its episodes part exists, and no reader ever sees half a part. A
lock (``DIR/.lock``, ``flock``) keeps two campaigns from writing one folder at once.
"""

from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path
import shutil
from typing import Any

from ccoc_ros.campaign.chunks import ChunkResult
from ccoc_ros.errors import ConfigError, WriterError
import pyarrow as pa
import pyarrow.parquet as pq

EPISODES = 'episodes.parquet'
TIMINGS = 'timings.parquet'
IDENTITY = 'campaign.json'
#: Format version of the folder; a different one is refused on resume.
FORMAT = 1


def _differences(old: Any, new: Any, where: str = '') -> list[str]:
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for key in sorted(set(old) | set(new), key=str):
            out += _differences(old.get(key), new.get(key), f'{where}.{key}' if where else key)
        return out
    return [] if old == new else [f'{where} ({json.dumps(old)} there, {json.dumps(new)} now)']


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class CampaignStore:
    """
    A campaign's output folder, opened for writing (a context manager).

    Parameters
    ----------
    out : Path
        The folder (created if missing).
    identity : dict
        :meth:`Campaign.identity` of the campaign to run; an existing folder must hold the
        same.
    source : dict
        Informative part of ``campaign.json`` (file, command), not compared on resume.

    Raises
    ------
    ConfigError
        ``--out`` is not a folder, holds another campaign (the differing fields are named), or
        another process is writing to it.

    """

    def __init__(self, out: Path, identity: dict[str, Any],
                 source: dict[str, Any] | None = None) -> None:
        self.out = Path(out)
        self.identity = {'format': FORMAT, **identity}
        self.source = source or {}
        self._lock: int | None = None

    def __enter__(self) -> 'CampaignStore':
        """Open: check or write the identity, take the lock, drop unfinished parts."""
        self.open_folder()
        return self

    def __exit__(self, *exc: object) -> None:
        """Release the lock."""
        self.close()

    def open_folder(self) -> None:
        """Open the folder (see the class)."""
        out = self.out
        try:
            if out.exists() and not out.is_dir():
                raise ConfigError('--out', f'{out} exists and is not a folder')
            out.mkdir(parents=True, exist_ok=True)
            lock = os.open(out / '.lock', os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise ConfigError('--out', f'cannot use {out}: {exc.strerror or exc}') from None
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(lock)
            raise ConfigError('--out', f'another campaign is writing to {out}') from None
        self._lock = lock
        try:
            self._check_identity()
            shutil.rmtree(out / '.tmp', ignore_errors=True)
            for sub in ('.tmp', EPISODES, TIMINGS):
                (out / sub).mkdir(exist_ok=True)
        except BaseException:
            self.close()
            raise

    def _check_identity(self) -> None:
        path = self.out / IDENTITY
        if path.exists():
            try:
                saved = json.loads(path.read_text())['identity']
            except (OSError, ValueError, KeyError, TypeError) as exc:
                raise ConfigError('--out', f'{path} is not a campaign record ({exc}); use '
                                  'another --out') from None
            diff = _differences(saved, self.identity)
            if diff:
                raise ConfigError('--out', f'{self.out} holds a different campaign: '
                                  f'{"; ".join(diff[:3])}'
                                  f'{f"; and {len(diff) - 3} more" if len(diff) > 3 else ""}'
                                  '; use another --out or the same settings')
            return
        if any((self.out / sub).exists() for sub in (EPISODES, TIMINGS)):
            raise ConfigError('--out', f'{self.out} holds campaign results but no {IDENTITY}; '
                              'use another --out')
        self._atomic_write(path, json.dumps({'identity': self.identity, **self.source},
                                            indent=2).encode())

    def close(self) -> None:
        """Release the lock (idempotent)."""
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None

    def done(self) -> set[str]:
        """Names of the completed chunks (their episodes part exists)."""
        return {p.stem for p in (self.out / EPISODES).glob('*.parquet')}

    def _atomic_write(self, path: Path, data: bytes | pa.Table) -> None:
        tmp = self.out / '.tmp' / (path.name + '.part')
        tmp.parent.mkdir(exist_ok=True)
        try:
            if isinstance(data, pa.Table):
                pq.write_table(data, tmp, compression='zstd')
            else:
                tmp.write_bytes(data)
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
            os.replace(tmp, path)
            _fsync_dir(path.parent)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise WriterError(f'cannot write {path}: {exc.strerror or exc}') from None

    def save(self, result: ChunkResult) -> None:
        """
        Save a flown chunk (timings first, then episodes: the episodes part marks it done).

        Parameters
        ----------
        result : ChunkResult
            The chunk.

        Raises
        ------
        WriterError
            The disk is full or the folder not writable; the chunks saved before stay.

        """
        name = result.chunk.name + '.parquet'
        self._atomic_write(self.out / TIMINGS / name, result.timings)
        self._atomic_write(self.out / EPISODES / name, result.episodes)

    def write_file(self, name: str, data: bytes) -> Path:
        """
        Write a whole file of the folder (summary, figure) atomically.

        Parameters
        ----------
        name : str
            File name in the folder.
        data : bytes
            Content.

        Returns
        -------
        Path

        """
        path = self.out / name
        self._atomic_write(path, data)
        return path


def read_episodes(out: Path) -> pa.Table:
    """
    Read the episode table of a campaign folder, sorted by cell and episode.

    Parameters
    ----------
    out : Path
        The folder.

    Returns
    -------
    pyarrow.Table

    """
    return _read(Path(out) / EPISODES)


def read_timings(out: Path) -> pa.Table:
    """
    Read the timing table of a campaign folder, sorted by cell and episode.

    Parameters
    ----------
    out : Path
        The folder.

    Returns
    -------
    pyarrow.Table

    """
    return _read(Path(out) / TIMINGS)


def _read(path: Path) -> pa.Table:
    table = pq.read_table(path)
    return table.sort_by([('cell', 'ascending'), ('episode', 'ascending')])
