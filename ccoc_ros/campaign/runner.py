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
Run a campaign on dask.distributed: a LocalCluster, or any scheduler by address.

:func:`run_campaign` opens the output folder (:class:`~ccoc_ros.campaign.store.CampaignStore`),
skips the chunks already saved there, sends the rest to the cluster as one task each
(:func:`~ccoc_ros.campaign.chunks.run_chunk`), saves every chunk as it completes, and when all
are done writes the summary and the figures. A worker that dies mid-chunk has its chunk
recomputed elsewhere by the scheduler; a chunk that raises is retried (:data:`RETRIES`) and
then reported, the others going on. SIGINT and SIGTERM stop the run with every completed chunk
saved; the same command resumes it.
"""

from __future__ import annotations

from dataclasses import dataclass
import json
import logging
import os
from pathlib import Path
import re
import shutil
import signal
import sys
import tempfile
import time
from typing import Any, Callable
import uuid

from ccoc_ros.campaign.chunks import context_of, plan_chunks, run_chunk
from ccoc_ros.campaign.config import Campaign
from ccoc_ros.campaign.store import CampaignStore, read_episodes, read_timings
from ccoc_ros.campaign.summary import markdown, summarize
from ccoc_ros.errors import CampaignError, ConfigError, WriterError
from ccoc_ros.validation import integer

#: Seconds to wait for a scheduler to answer, and for it to have a worker.
CONNECT_TIMEOUT_S = 5.0
WORKER_TIMEOUT_S = 30.0
#: Retries of a chunk whose task raised (a dead worker's chunk is rescheduled anyway).
RETRIES = 2

_ADDRESS = re.compile(r'^(tcp|tls|inproc|ucx|ws|wss)://\S+$')


@dataclass(frozen=True)
class CampaignRun:
    """
    A completed campaign.

    Attributes
    ----------
    summary : dict
        ``summary.json``'s content.
    paths : dict
        Files written, by name.
    flown, resumed : int
        Chunks flown by this run, and found already done.

    """

    summary: dict[str, Any]
    paths: dict[str, Path]
    flown: int
    resumed: int


def default_workers() -> int:
    """Count the cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:      # not Linux
        return max(1, os.cpu_count() or 1)


def check_address(address: str) -> str:
    """
    Check a scheduler address (``tcp://host:port`` and the other dask protocols).

    Parameters
    ----------
    address : str
        The address.

    Returns
    -------
    str

    Raises
    ------
    ConfigError
        Naming ``--scheduler``.

    """
    if not isinstance(address, str) or not _ADDRESS.match(address):
        raise ConfigError('--scheduler', f'expected an address such as tcp://host:8786, got '
                          f'{str(address)[:100]!r}')
    return address


class _Cluster:
    """A dask client on a LocalCluster (owned) or on a running scheduler (borrowed)."""

    def __init__(self, workers: int | None, scheduler: str | None) -> None:
        from distributed import Client, LocalCluster
        self.cluster = None
        self.scratch: str | None = None
        if scheduler is not None:
            address = check_address(scheduler)
            try:
                self.client = Client(address, timeout=f'{CONNECT_TIMEOUT_S}s',
                                     set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise ConfigError('--scheduler', f'no dask scheduler answers at {address}: '
                                  f'{_first_line(exc)}') from None
            try:
                self.client.wait_for_workers(1, timeout=WORKER_TIMEOUT_S)
            except (OSError, TimeoutError):
                self.client.close()
                raise ConfigError('--scheduler', f'the scheduler at {address} has no worker '
                                  f'(waited {WORKER_TIMEOUT_S:g} s)') from None
            self.kind = f'scheduler {address}'
        else:
            count = default_workers() if workers is None else integer(workers, '--workers',
                                                                      low=1)
            self.scratch = tempfile.mkdtemp(prefix='ccoc-dask-')
            self.cluster = LocalCluster(n_workers=count, threads_per_worker=1, processes=True,
                                        dashboard_address=None, host='127.0.0.1',
                                        local_directory=self.scratch,
                                        silence_logs=logging.ERROR)
            self.client = Client(self.cluster, set_as_default=False)
            self.kind = f'LocalCluster of {count} processes'

    @property
    def workers(self) -> int:
        """Worker processes now connected."""
        return len(self.client.scheduler_info().get('workers', {}))

    def close(self) -> None:
        """Close the client and the cluster it owns, quickly."""
        try:
            self.client.close(timeout=5)
        except Exception:   # noqa: BLE001 - closing must not hide the run's own outcome
            pass
        if self.cluster is not None:
            try:
                self.cluster.close(timeout=5)
            except Exception:   # noqa: BLE001
                pass
        if self.scratch is not None:
            shutil.rmtree(self.scratch, ignore_errors=True)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0][:300]


class _Signals:
    """SIGTERM raises KeyboardInterrupt while the run is on (SIGINT already does)."""

    def __enter__(self) -> '_Signals':
        self._old = signal.getsignal(signal.SIGTERM)
        try:
            signal.signal(signal.SIGTERM, self._raise)
        except ValueError:      # not the main thread: leave signals alone
            self._old = None
        return self

    @staticmethod
    def _raise(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt(signal.Signals(signum).name)

    def __exit__(self, *exc: object) -> None:
        if self._old is not None:
            signal.signal(signal.SIGTERM, self._old)


def _progress(total: int, initial: int, quiet: bool, name: str) -> Any:
    from tqdm import tqdm
    return tqdm(total=total, initial=initial, unit='episode', desc=name, file=sys.stderr,
                disable=quiet or not sys.stderr.isatty(), dynamic_ncols=True)


def run_campaign(campaign: Campaign, out: str | os.PathLike[str], *,
                 workers: int | None = None, scheduler: str | None = None,
                 quiet: bool = False, say: Callable[[str], None] | None = None,
                 source: dict[str, Any] | None = None) -> CampaignRun:
    """
    Run (or resume) a campaign into a folder.

    Parameters
    ----------
    campaign : Campaign
        The validated campaign.
    out : path-like
        Output folder; one holding the same campaign is resumed, one holding another refused.
    workers : int, optional
        Worker processes of the LocalCluster (default: the cores available); ignored with
        ``scheduler``.
    scheduler : str, optional
        Address of a running dask scheduler (``tcp://host:8786``) to use instead.
    quiet : bool
        No progress bar (there is none without a terminal either).
    say : callable, optional
        Receives a few status lines (cluster, resume).
    source : dict, optional
        Informative entries for ``campaign.json`` (the file, the command line).

    Returns
    -------
    CampaignRun

    Raises
    ------
    ConfigError
        A bad ``--out`` (another campaign, locked) or ``--scheduler`` (no answer, no worker).
    CampaignError
        Interrupted, or chunks failed; every completed chunk is saved.

    """
    say = say or (lambda line: None)
    start = time.perf_counter()
    chunks = plan_chunks(campaign)
    with CampaignStore(Path(out), campaign.identity(), source) as store, _Signals():
        done = store.done()
        todo = [c for c in chunks if c.name not in done]
        resumed = len(chunks) - len(todo)
        if resumed:
            say(f'resuming: {resumed} of {len(chunks)} chunks already in {store.out}')
        workers_used = 0
        if todo:
            workers_used = _fly(campaign, store, todo, workers, scheduler, quiet, say,
                                initial=sum(c.size for c in chunks if c.name in done))
        wall = time.perf_counter() - start
        episodes, timings = read_episodes(store.out), read_timings(store.out)
        summary = summarize(campaign, episodes, timings, wall_time_s=wall,
                            workers=workers_used, chunks=len(chunks), chunks_resumed=resumed)
        paths = {'episodes': store.out / 'episodes.parquet',
                 'timings': store.out / 'timings.parquet'}
        paths['summary.json'] = store.write_file(
            'summary.json', (json.dumps(summary, indent=2) + '\n').encode())
        paths['summary.md'] = store.write_file('summary.md', markdown(summary).encode())
        from ccoc_ros.campaign.figures import render
        for name, data in render(campaign, episodes, timings, summary).items():
            paths[name] = store.write_file(name, data)
    return CampaignRun(summary, paths, len(todo), resumed)


def _fly(campaign: Campaign, store: CampaignStore, todo: list, workers: int | None,
         scheduler: str | None, quiet: bool, say: Callable[[str], None], initial: int) -> int:
    """Fly the chunks still to do; return the number of workers that flew them."""
    cluster = _Cluster(workers, scheduler)
    saved = failed = 0
    errors: list[str] = []
    bar = None
    futures: list[Any] = []
    try:
        count = cluster.workers
        say(f'cluster: {cluster.kind}, {count} workers; {len(todo)} chunks to fly')
        from distributed import as_completed
        client = cluster.client
        [context] = client.scatter([context_of(campaign)], broadcast=True, hash=False)
        token = uuid.uuid4().hex[:8]
        futures = [client.submit(run_chunk, context, chunk, key=f'ccoc-{token}-{chunk.name}',
                                 retries=RETRIES, pure=False)
                   for chunk in todo]
        bar = _progress(campaign.total_episodes, initial, quiet, campaign.name)
        for future in as_completed(futures, loop=client.loop):
            if future.status != 'finished':
                failed += 1
                if len(errors) < 3:
                    errors.append(f'{future.key.split("-", 2)[-1]}: '
                                  f'{_first_line(future.exception())}')
                continue
            result = future.result()
            store.save(result)
            saved += 1
            bar.update(result.chunk.size)
            future.release()
        count = max(count, cluster.workers)
    except WriterError as exc:
        for future in futures:
            future.cancel()
        raise CampaignError(f'{exc}; {len(store.done())} of {len(plan_chunks(campaign))} chunks '
                            f'saved in {store.out}; make room and run the same command to '
                            'resume') from None
    except KeyboardInterrupt as exc:
        for future in futures:
            future.cancel()
        raise CampaignError(
            f'interrupted ({exc or "SIGINT"}): {len(store.done())} of '
            f'{len(plan_chunks(campaign))} chunks saved in {store.out}; run the same command '
            'to resume', interrupted=True) from None
    finally:
        if bar is not None:
            bar.close()
        cluster.close()
    if failed:
        raise CampaignError(f'{failed} of {len(todo)} chunks failed ({"; ".join(errors)}); '
                            f'{saved} flown now and every other done chunk saved in {store.out};'
                            ' run the same command to retry the failed ones')
    return count
