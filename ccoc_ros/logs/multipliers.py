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
Recorded multipliers of B(k) as draws for the sampled certificate (``--samples-from FILE``).

Three kinds of file, told by their suffix:

- ``.mcap`` (or the bag directory of a split log): a log of ``sim_node``. Its
  ``/sim/b_multipliers`` messages (``std_msgs/Float64MultiArray``, label ``step_<k>``) are
  read in order; every episode whose steps ``0 .. N-1`` are all there is one draw (a
  cut-short episode is left out).
- ``.npy``: an array of shape ``(S, N, p)`` or ``(S, N p)`` (numpy, no pickles).
- ``.parquet``: a table of ``N p`` number columns, one row per draw (step-major: the ``p``
  coordinates of step 0 first), read with pyarrow.

Every draw is read as an independent draw of the whole horizon. Errors name the file and say
what was expected, in one line.
"""

from __future__ import annotations

import os
from pathlib import Path

from ccoc_ros.errors import ConfigError, ReaderError
import numpy as np

#: Draws kept at most (a file with more is refused, not read into memory).
MAX_DRAWS = 10_000_000


def load_multipliers(path: str | os.PathLike[str], horizon: int, coordinates: int, *,
                     field: str = '--samples-from', topic: str = '/sim/b_multipliers',
                     ) -> np.ndarray:
    """
    Read recorded multipliers as draws of the whole horizon.

    Parameters
    ----------
    path : str or Path
        ``.mcap``, ``.npy`` or ``.parquet`` file, or the bag directory of a split log.
    horizon : int
        Steps per draw (N).
    coordinates : int
        Random coordinates per step (p).
    field : str
        Name given in errors.
    topic : str
        Topic of the multipliers in an MCAP log.

    Returns
    -------
    ndarray, shape (S, N, p)
        Finite multipliers (not centred).

    Raises
    ------
    ConfigError
        Unreadable file, unknown suffix, wrong shape, non-finite values.

    """
    file = Path(path)
    suffix = file.suffix.lower()
    shape = (int(horizon), int(coordinates))
    if not file.exists():
        raise ConfigError(field, f'{file}: no such file')
    try:
        if file.is_dir() or suffix == '.mcap':        # a bag directory: a split log
            data = _mcap(file, shape, field, topic)
        elif suffix == '.npy':
            data = _npy(file, shape, field)
        elif suffix == '.parquet':
            data = _parquet(file, shape, field)
        else:
            raise ConfigError(field, f'{file}: expected a .mcap log (or the directory of a split '
                              f'one), a .npy array or a .parquet table, got '
                              f'{suffix or "no suffix"}')
    except (OSError, EOFError, ValueError, ReaderError) as exc:   # EOFError: an empty .npy
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(field, f'{file}: cannot be read ({type(exc).__name__}: '
                          f'{str(exc).splitlines()[0] if str(exc) else "no detail"})') from None
    if not np.all(np.isfinite(data)):
        raise ConfigError(field, f'{file}: the multipliers must be finite numbers')
    return data


def _npy(file: Path, shape: tuple[int, int], field: str) -> np.ndarray:
    array = np.load(file, allow_pickle=False, mmap_mode='r')
    if array.dtype.kind not in 'fiu':
        raise ConfigError(field, f'{file}: expected numbers, got dtype {array.dtype}')
    if array.ndim == 2 and array.shape[1] == shape[0] * shape[1]:
        array = array.reshape(array.shape[0], *shape)
    if array.ndim != 3 or array.shape[1:] != shape:
        raise ConfigError(field, f'{file}: expected shape (S, {shape[0]}, {shape[1]}) or (S, '
                          f'{shape[0] * shape[1]}), got {tuple(array.shape)}')
    if array.shape[0] > MAX_DRAWS:
        raise ConfigError(field, f'{file}: {array.shape[0]} draws; at most {MAX_DRAWS}')
    return np.array(array, dtype=float)


def _parquet(file: Path, shape: tuple[int, int], field: str) -> np.ndarray:
    import pyarrow.parquet as pq
    meta = pq.ParquetFile(file).metadata
    width = shape[0] * shape[1]
    if meta.num_columns != width:
        raise ConfigError(field, f'{file}: expected {width} columns (N p = {shape[0]} x '
                          f'{shape[1]}), got {meta.num_columns}')
    if meta.num_rows > MAX_DRAWS:
        raise ConfigError(field, f'{file}: {meta.num_rows} draws; at most {MAX_DRAWS}')
    table = pq.read_table(file)
    columns = []
    for name, column in zip(table.column_names, table.columns):
        values = column.to_numpy(zero_copy_only=False)
        if values.dtype.kind not in 'fiu':
            raise ConfigError(field, f'{file}: column {name!r} is not numeric ({values.dtype})')
        columns.append(values.astype(float))
    return np.column_stack(columns).reshape(-1, *shape) if columns else np.zeros((0, *shape))


def _mcap(file: Path, shape: tuple[int, int], field: str, topic: str) -> np.ndarray:
    from ccoc_ros.logs.reader import decode, read_messages
    horizon, p = shape
    draws: list[np.ndarray] = []
    episode: dict[int, np.ndarray] = {}
    last = -1

    def close() -> None:
        if len(episode) == horizon:
            draws.append(np.stack([episode[k] for k in range(horizon)]))

    for m in read_messages(file):
        if m.topic != topic:
            continue
        msg = decode(m)
        label = msg.layout.dim[0].label if msg.layout.dim else ''
        try:
            k = int(label.rsplit('_', 1)[-1])
        except ValueError:
            raise ConfigError(field, f'{file}: a {topic} message has label {label!r}, not '
                              'step_<k>') from None
        values = np.asarray(msg.data, dtype=float)
        if values.shape != (p,) or not 0 <= k < horizon:
            raise ConfigError(field, f'{file}: a {topic} message of step {k} has '
                              f'{values.size} values; expected {p} for steps 0 .. '
                              f'{horizon - 1}')
        if k <= last:           # the next episode starts
            close()
            episode = {}
        episode[k] = values
        last = k
        if len(draws) > MAX_DRAWS:
            raise ConfigError(field, f'{file}: more than {MAX_DRAWS} draws')
    close()
    if not draws:
        raise ConfigError(field, f'{file}: no complete episode on {topic}')
    return np.stack(draws)
