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

    runs.json                one entry per run that flew chunks (its time, workers, episodes)

A part is written to ``DIR/.tmp/``, flushed to disk and renamed into place, timings first: a
chunk is done when both its parts are there, readable, with the campaign's columns and the
chunk's row count (:meth:`CampaignStore.done`; a damaged part is flown again), and no reader
ever sees half a part. A lock (``DIR/.lock``, ``flock``) keeps two campaigns from writing one
folder at once. The store only ever deletes what it wrote: ``*.part`` files in ``DIR/.tmp``,
and damaged parts of its own chunks; a non-empty folder without ``campaign.json`` is refused,
not used.
"""

from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path
from typing import Any

from ccoc_ros.atomic_file import replace_file
from ccoc_ros.campaign.chunks import (ChunkResult, EPISODE_COLUMNS_ADDED, MODEL_FIELDS,
                                      TIMING_COLUMNS_ADDED, timing_schema)
from ccoc_ros.errors import ConfigError, WriterError
import pyarrow as pa
import pyarrow.parquet as pq

EPISODES = 'episodes.parquet'
TIMINGS = 'timings.parquet'
IDENTITY = 'campaign.json'
RUNS = 'runs.json'
#: What the store creates in a folder before ``campaign.json``: such a folder is taken as new.
_OWN = {'.lock', '.tmp'}
#: Format version of the folder; a different one is refused on resume.
FORMAT = 1


def _differences(old: Any, new: Any, where: str = '') -> list[str]:
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for key in sorted(set(old) | set(new), key=str):
            out += _differences(old.get(key), new.get(key), f'{where}.{key}' if where else key)
        return out
    return [] if old == new else [f'{where} ({json.dumps(old)} there, {json.dumps(new)} now)']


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
        #: The folder held no campaign when opened (it was created, or empty).
        self.fresh = False
        self._created = False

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
        if not str(self.out).strip():
            raise ConfigError('--out', 'expected a folder, got an empty path')
        try:
            if out.exists() and not out.is_dir():
                raise ConfigError('--out', f'{out} exists and is not a folder')
            self.fresh = not (out / IDENTITY).exists()
            if out.is_dir() and self.fresh:
                self._check_new(out)
            self._created = not out.exists()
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
            self._drop_unfinished()
            self._check_identity()
            for sub in ('.tmp', EPISODES, TIMINGS):
                (out / sub).mkdir(exist_ok=True)
        except OSError as exc:
            self.close()
            raise ConfigError('--out', f'cannot use {out}: {exc.strerror or exc}') from None
        except BaseException:
            self.close()
            raise

    @staticmethod
    def _check_new(out: Path) -> None:
        """Refuse a folder that holds anything but what the store creates before its record."""
        entries = {p.name for p in out.iterdir()}
        tmp = out / '.tmp'
        foreign = sorted(entries - _OWN) + sorted(
            f'.tmp/{p.name}' for p in (tmp.iterdir() if tmp.is_dir() else ())
            if not p.name.endswith('.part'))
        if foreign:
            if any((out / sub).exists() for sub in (EPISODES, TIMINGS)):
                raise ConfigError('--out', f'{out} holds campaign results but no {IDENTITY}; '
                                  'use another --out')
            raise ConfigError('--out', f'{out} is not empty and holds no campaign ({IDENTITY}: '
                              f'found {", ".join(foreign[:3])}'
                              f'{", ..." if len(foreign) > 3 else ""}); give a new or empty '
                              'folder')

    def _drop_unfinished(self) -> None:
        """Delete the half-written files of an earlier run (only ``.tmp/*.part``)."""
        tmp = self.out / '.tmp'
        if tmp.is_dir():
            for part in tmp.glob('*.part'):
                if part.is_file() and not part.is_symlink():
                    part.unlink()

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

    def discard(self) -> None:
        """Remove what opening a fresh folder wrote (nothing else), and the folder if new."""
        if not self.fresh:
            return
        for name in (IDENTITY, RUNS):
            (self.out / name).unlink(missing_ok=True)
        self._drop_unfinished()
        for sub in ('.tmp', EPISODES, TIMINGS):
            try:
                (self.out / sub).rmdir()        # only if empty
            except OSError:
                pass
        (self.out / '.lock').unlink(missing_ok=True)
        self.close()
        if self._created:
            try:
                self.out.rmdir()
            except OSError:
                pass

    def close(self) -> None:
        """Release the lock (idempotent)."""
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None

    def done(self) -> set[str]:
        """Names of the chunks whose episodes part exists (not checked: see :meth:`survey`)."""
        return {p.stem for p in (self.out / EPISODES).glob('*.parquet')}

    def survey(self, sizes: dict[str, int], episodes: pa.Schema,
               timings: pa.Schema) -> tuple[set[str], list[str]]:
        """
        Check the saved parts: which chunks are done, which are damaged (and deleted).

        A chunk is done when both its parts open, have the campaign's columns and the chunk's
        row count (read from the Parquet footer: cheap). A damaged part of a chunk of the
        campaign is deleted, so that the chunk is flown again.

        Parameters
        ----------
        sizes : dict
            Chunk name -> episode count, for every chunk of the campaign.
        episodes, timings : pyarrow.Schema
            The columns of the two parts.

        Returns
        -------
        done : set of str
            Names of the chunks done.
        damaged : list of str
            ``name: what is wrong`` of each part deleted.

        Raises
        ------
        ConfigError
            A file in the datasets is no part of this campaign (named; nothing is deleted).

        """
        foreign = []
        for sub in (EPISODES, TIMINGS):
            for path in sorted((self.out / sub).iterdir()):
                if (path.suffix != '.parquet' or path.stem not in sizes
                        or path.is_symlink() or not path.is_file()):
                    foreign.append(f'{sub}/{path.name}')
        if foreign:
            raise ConfigError('--out', f'{self.out} holds files that are no chunk of this '
                              f'campaign: {", ".join(foreign[:3])}'
                              f'{f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""}'
                              '; move them out of the folder')
        done, damaged = set(), []
        for name, size in sizes.items():
            ok = True
            for sub, schema in ((TIMINGS, timings), (EPISODES, episodes)):
                path = self.out / sub / f'{name}.parquet'
                if not path.exists():
                    ok = False
                    continue
                problem = _part_problem(path, size, schema)
                if problem:
                    ok = False
                    damaged.append(f'{sub}/{path.name}: {problem}')
                    path.unlink()
            if ok:
                done.add(name)
        return done, damaged

    def runs(self) -> list[dict[str, Any]]:
        """Load the runs that flew chunks into the folder (``runs.json``; none if unreadable)."""
        try:
            runs = json.loads((self.out / RUNS).read_text())
        except (OSError, ValueError):
            return []
        return [r for r in runs if isinstance(r, dict)] if isinstance(runs, list) else []

    def add_run(self, entry: dict[str, Any]) -> None:
        """
        Append a run to ``runs.json``.

        Parameters
        ----------
        entry : dict
            ``wall_time_s, workers, episodes, chunks`` of the run.

        Raises
        ------
        WriterError
            The disk is full or the folder not writable.

        """
        self._atomic_write(self.out / RUNS,
                           (json.dumps([*self.runs(), entry], indent=2) + '\n').encode())

    def _atomic_write(self, path: Path, data: bytes | pa.Table) -> None:
        tmp = self.out / '.tmp' / (path.name + '.part')
        tmp.parent.mkdir(exist_ok=True)
        try:
            replace_file(path, lambda t: pq.write_table(data, t, compression='zstd')
                         if isinstance(data, pa.Table) else t.write_bytes(data), tmp)
        except OSError as exc:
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


def read_table(out: Path, name: str) -> pa.Table:
    """
    Read a table of a campaign folder, sorted by cell and episode.

    Parameters
    ----------
    out : Path
        The folder.
    name : str
        The table's file, :data:`EPISODES` or :data:`TIMINGS`.

    Returns
    -------
    pyarrow.Table

    """
    # each table read with its current columns: parts saved before a column was added give
    # nulls there
    table = pq.read_table(Path(out) / name, schema=timing_schema() if name == TIMINGS
                          else _episode_schema(Path(out) / name))
    return table.sort_by([('cell', 'ascending'), ('episode', 'ascending')])


def _episode_schema(folder: Path) -> pa.Schema | None:
    """Give the episode table's current columns, from a part of it (None: no part yet)."""
    parts = sorted(folder.glob('*.parquet'))
    if not parts:
        return None
    found = pq.read_schema(parts[0])
    older = pa.schema([f for f in found if f.name not in EPISODE_COLUMNS_ADDED])
    return pa.schema(list(older) + [pa.field(name, kind) for name, kind in MODEL_FIELDS])


def read_episodes(out: Path) -> pa.Table:
    """Read the episode table of a campaign folder (:func:`read_table` of :data:`EPISODES`)."""
    return read_table(out, EPISODES)


def read_timings(out: Path) -> pa.Table:
    """Read the timing table of a campaign folder (:func:`read_table` of :data:`TIMINGS`)."""
    return read_table(out, TIMINGS)


def _earlier(found: pa.Schema, schema: pa.Schema) -> bool:
    """
    Tell whether a part was saved before columns were added to its table.

    Those of :data:`TIMING_COLUMNS_ADDED` or :data:`EPISODE_COLUMNS_ADDED`: the part has
    every other column, in order.
    """
    for added in (TIMING_COLUMNS_ADDED, EPISODE_COLUMNS_ADDED):
        if all(name in schema.names for name in added):
            older = pa.schema([f for f in schema if f.name not in added])
            if found.equals(older, check_metadata=False):
                return True
    return False


def _part_problem(path: Path, rows: int, schema: pa.Schema) -> str | None:
    """Say what is wrong with a saved part, from its footer (None: nothing)."""
    try:
        meta = pq.read_metadata(path)
        found = meta.schema.to_arrow_schema()
    except (OSError, pa.ArrowException) as exc:
        return f'unreadable ({(str(exc).strip() or type(exc).__name__).splitlines()[0][:120]})'
    if not found.equals(schema, check_metadata=False) and not _earlier(found, schema):
        return 'not the columns of this campaign'
    if meta.num_rows != rows:
        return f'{meta.num_rows} rows instead of {rows}'
    return None
