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
then reported, the others going on. SIGINT and SIGTERM, at any stage, stop the run with every
completed chunk saved and the cluster's scratch folder removed; the same command resumes it. A
finished folder is left as it is ("nothing to do").

A LocalCluster listens on 127.0.0.1 only and serves no dashboard: its scheduler's HTTP server
(which dask always starts) is bound to a free loopback port and has no route; dask's logs are
silenced, a failed chunk being reported in the run's one error line.
"""

from __future__ import annotations

from contextlib import contextmanager, ExitStack
from dataclasses import dataclass
import ipaddress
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
from typing import Any, Callable, Iterator
import uuid

from ccoc_ros.campaign.chunks import (
    context_of, episode_schema, plan_chunks, run_chunk, timing_schema)
from ccoc_ros.campaign.config import Campaign
from ccoc_ros.campaign.store import CampaignStore, read_episodes, read_timings
from ccoc_ros.campaign.summary import markdown, summarize
from ccoc_ros.errors import CampaignError, ConfigError, WriterError
from ccoc_ros.validation import integer

#: Seconds to wait for a scheduler to answer, and for it to have a worker.
CONNECT_TIMEOUT_S = 5.0
WORKER_TIMEOUT_S = 10.0
#: Retries of a chunk whose task raised (a dead worker's chunk is rescheduled anyway).
RETRIES = 2
#: Figures written beside the summary (``summary.json`` is written last: it marks the end).
FIGURES = ('trajectories.png', 'fuel.png', 'satisfaction.png', 'solve_times.png', 'deadline.png')

_ADDRESS = re.compile(r'^(tcp|tls)://(\[[^\[\]/]+\]|[^:/\[\]@\s]+):([0-9]{1,5})$')
_NAME = re.compile(r'^(?=.{1,253}$)[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?'
                   r'(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*$')


@dataclass(frozen=True)
class CampaignRun:
    """
    A completed campaign: its summary and the files it wrote.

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
    Check a scheduler address: ``tcp://host:port`` or ``tls://host:port``.

    ``host`` is a host name, an IPv4 address or an IPv6 address in brackets; ``port`` is 1 to
    65535.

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
    match = _ADDRESS.match(address) if isinstance(address, str) else None
    host = match.group(2) if match else ''
    if host.startswith('['):
        try:
            ipaddress.IPv6Address(host[1:-1])
        except ValueError:
            match = None
    elif re.fullmatch(r'[0-9.]+', host):
        try:
            ipaddress.IPv4Address(host)
        except ValueError:
            match = None
    elif not _NAME.match(host):
        match = None
    if match is None or not 1 <= int(match.group(3)) <= 65535:
        raise ConfigError('--scheduler', f'expected an address such as tcp://host:8786 '
                          '(tcp:// or tls://, a host name, IPv4 address or [IPv6] address, '
                          f'a port 1-65535), got {str(address)[:100]!r}')
    return address


@contextmanager
def _quiet_dask() -> Iterator[None]:
    """Silence dask's loggers in this process (the run reports in its own lines)."""
    loggers = [logging.getLogger(name) for name in
               ('distributed', 'distributed.worker', 'distributed.scheduler',
                'distributed.nanny', 'distributed.core', 'distributed.client',
                'distributed.comm', 'distributed.deploy', 'tornado', 'asyncio')]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels):
            lg.setLevel(level)


class _Cluster:
    """A dask client on a LocalCluster (owned) or on a running scheduler (borrowed)."""

    def __init__(self, workers: int | None, scheduler: str | None) -> None:
        self.cluster: Any = None
        self.client: Any = None
        self.scratch: str | None = None
        self._stack = ExitStack()
        try:
            self._stack.enter_context(_quiet_dask())
            if scheduler is not None:
                self._connect(check_address(scheduler))
            else:
                self._start(workers)
        except BaseException:
            self.close()
            raise

    def _connect(self, address: str) -> None:
        from distributed import Client
        _probe(address)
        try:
            self.client = Client(address, timeout=f'{CONNECT_TIMEOUT_S}s',
                                 set_as_default=False)
        except Exception as exc:    # noqa: BLE001 - refused, timed out, not dask, bad TLS...
            raise ConfigError('--scheduler', f'no dask scheduler answers at {address}: '
                              f'{_first_line(exc)}') from None
        try:
            self.client.wait_for_workers(1, timeout=WORKER_TIMEOUT_S)
        except Exception:   # noqa: BLE001
            raise ConfigError('--scheduler', f'the scheduler at {address} has no worker '
                              f'(waited {WORKER_TIMEOUT_S:g} s)') from None
        self.kind = f'scheduler {address}'

    def _start(self, workers: int | None) -> None:
        import dask
        from distributed import Client, LocalCluster
        count = default_workers() if workers is None else integer(workers, '--workers', low=1)
        _clean_stale_scratch()
        self.scratch = tempfile.mkdtemp(prefix=f'ccoc-dask-{os.getpid()}-')
        # The scheduler keeps its lock files in the configured temporary directory (not
        # local_directory), and always starts an HTTP server: no route, a free loopback port.
        # The workers' statistical profiler (a stack sample every 10 ms) holds the GIL: off, a
        # worker flies 28 episodes/s as this process does, on, 20 to 24.
        self._stack.enter_context(dask.config.set({
            'temporary-directory': self.scratch,
            'distributed.worker.profile.enabled': False,
            'distributed.scheduler.http.routes': [],
            'distributed.worker.http.routes': []}))
        from distributed.deploy.spec import SpecCluster
        before = set(SpecCluster._instances)
        try:
            self.cluster = LocalCluster(
                n_workers=count, threads_per_worker=1, processes=True, dashboard_address=None,
                host='127.0.0.1', local_directory=self.scratch, silence_logs=logging.CRITICAL,
                scheduler_kwargs={'dashboard': False, 'dashboard_address': '127.0.0.1:0'})
        except BaseException:
            # Interrupted half-way: close what was started, and keep dask's exit hook from
            # closing it again (it would fail with a traceback on a cluster never started).
            for cluster in set(SpecCluster._instances) - before:
                try:
                    cluster.close(timeout=5)
                except BaseException:   # noqa: BLE001 - best effort, the interrupt goes on
                    pass
                cluster.shutdown_on_close = False
            raise
        self.client = Client(self.cluster, set_as_default=False)
        self.kind = f'LocalCluster of {count} processes'

    @property
    def workers(self) -> int:
        """Worker processes now connected."""
        return len(self.client.scheduler_info().get('workers', {}))

    def close(self) -> None:
        """Close the client and the cluster it owns, quickly; remove the scratch folder."""
        for thing in (self.client, self.cluster):
            if thing is not None:
                try:
                    thing.close(timeout=5)
                except Exception:   # noqa: BLE001 - closing must not hide the run's outcome
                    pass
        self.client = self.cluster = None
        if self.scratch is not None:
            shutil.rmtree(self.scratch, ignore_errors=True)
            self.scratch = None
        self._stack.close()


def _clean_stale_scratch() -> None:
    """Remove the scratch folders of campaigns whose process is gone (a SIGKILL leaves them)."""
    for path in Path(tempfile.gettempdir()).glob('ccoc-dask-*-*'):
        pid = path.name.split('-')[2]
        if not pid.isdigit() or not path.is_dir() or path.is_symlink():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(path, ignore_errors=True)
        except (OSError, OverflowError):    # alive under another user, or no such pid
            pass


def _probe(address: str) -> None:
    """
    Ask the server at ``address`` who it is, in a loop of its own (nothing left behind).

    Raises
    ------
    ConfigError
        Nothing answers, or something that is not a dask scheduler.

    """
    import asyncio

    from distributed.comm import connect
    from distributed.security import Security

    async def identity() -> Any:
        comm = await connect(address, timeout=CONNECT_TIMEOUT_S,
                             **Security().get_connection_args('client'))
        try:
            await asyncio.wait_for(comm.write({'op': 'identity', 'reply': True}),
                                   CONNECT_TIMEOUT_S)
            return await asyncio.wait_for(comm.read(), CONNECT_TIMEOUT_S)
        finally:
            comm.abort()

    try:
        reply = asyncio.run(identity())
    except (OSError, asyncio.TimeoutError) as exc:
        raise ConfigError('--scheduler', f'no dask scheduler answers at {address}: '
                          f'{_first_line(exc)}') from None
    except Exception as exc:    # noqa: BLE001 - MemoryError, ValueError...: not dask talking
        reply = exc
    if not (isinstance(reply, dict) and reply.get('type') == 'Scheduler'):
        what = (_first_line(reply) if isinstance(reply, BaseException)
                else f'it says it is {str(reply)[:80]}')
        raise ConfigError('--scheduler', f'what answers at {address} is not a dask scheduler '
                          f'({what})')


def _first_line(exc: BaseException | None) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0][:300]


def _signal_name(exc: KeyboardInterrupt) -> str:
    """Name the signal of an interrupt (SIGTERM's carries it; a bare one is SIGINT)."""
    return str(exc.args[0]) if exc.args and exc.args[0] else 'SIGINT'


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(signal.Signals(signum).name)


class _Signals:
    """SIGTERM raises KeyboardInterrupt while the run is on (SIGINT already does)."""

    def __enter__(self) -> '_Signals':
        self._old: dict[int, Any] = {}
        try:
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.getsignal(sig)
            signal.signal(signal.SIGTERM, _raise_interrupt)
        except ValueError:      # not the main thread: leave signals alone
            self._old = {}
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


def _hold_signals() -> None:
    """Ignore further signals while an interrupted run cleans up (in bounded time)."""
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
    except ValueError:      # not the main thread
        pass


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
        Output folder: new or empty, or holding the same campaign (resumed); one holding
        another campaign, or other files, is refused.
    workers : int, optional
        Worker processes of the LocalCluster (default: the cores available); not with
        ``scheduler``.
    scheduler : str, optional
        Address of a running dask scheduler (``tcp://host:8786``) to use instead.
    quiet : bool
        No progress bar (there is none without a terminal either).
    say : callable, optional
        Receives a few status lines (cluster, resume, damaged parts, nothing to do).
    source : dict, optional
        Informative entries for ``campaign.json`` (the file, the command line).

    Returns
    -------
    CampaignRun

    Raises
    ------
    ConfigError
        A bad ``--out`` (another campaign, foreign files, locked), ``--workers`` or
        ``--scheduler`` (malformed, no answer, no worker); checked before anything is written.
    CampaignError
        Interrupted, chunks failed, or the disk is full; every completed chunk is saved.

    """
    say = say or (lambda line: None)
    if scheduler is not None:
        check_address(scheduler)
        if workers is not None:
            raise ConfigError('--workers', 'sizes a LocalCluster and does not go with '
                              "--scheduler (the scheduler's workers fly the chunks)")
    elif workers is not None:
        integer(workers, '--workers', low=1)
    chunks = plan_chunks(campaign)
    with _Signals(), CampaignStore(Path(out), campaign.identity(), source) as store:
        try:
            return _run(campaign, store, chunks, workers, scheduler, quiet, say)
        except KeyboardInterrupt as exc:
            _hold_signals()
            raise CampaignError(
                f'interrupted ({_signal_name(exc)}): {_saved(store, chunks)} saved in '
                f'{store.out}; run the same command to resume', interrupted=True) from None
        except WriterError as exc:
            raise CampaignError(f'{exc}; {_saved(store, chunks)} saved in {store.out}; make '
                                'room and run the same command to resume') from None


def _saved(store: CampaignStore, chunks: list) -> str:
    return f'{len(store.done() & {c.name for c in chunks})} of {len(chunks)} chunks'


def _run(campaign: Campaign, store: CampaignStore, chunks: list, workers: int | None,
         scheduler: str | None, quiet: bool, say: Callable[[str], None]) -> CampaignRun:
    scenario = campaign.scenario
    done, damaged = store.survey({c.name: c.size for c in chunks},
                                 episode_schema(scenario.n, scenario.m), timing_schema())
    if damaged:
        say(f'{len(damaged)} damaged parts deleted, their chunks are flown again: '
            f'{"; ".join(damaged[:3])}{"; ..." if len(damaged) > 3 else ""}')
    todo = [c for c in chunks if c.name not in done]
    resumed = len(chunks) - len(todo)
    paths = {'episodes': store.out / 'episodes.parquet',
             'timings': store.out / 'timings.parquet',
             **{name: store.out / name for name in ('summary.md', *FIGURES, 'summary.json')}}
    if not todo and all(p.exists() for p in paths.values()):
        try:
            summary = json.loads(paths['summary.json'].read_text())
        except (OSError, ValueError):
            pass
        else:
            say(f'nothing to do: all {len(chunks)} chunks, the summary and the figures are in '
                f'{store.out}')
            return CampaignRun(summary, paths, 0, resumed)
    if resumed:
        say(f'resuming: {resumed} of {len(chunks)} chunks already in {store.out}')
    if todo:
        tally = {'chunks': 0, 'episodes': 0, 'workers': 0}
        start = time.perf_counter()
        try:
            _fly(campaign, store, todo, workers, scheduler, quiet, say, tally,
                 initial=sum(c.size for c in chunks if c.name in done))
        except ConfigError:
            if store.fresh and not store.done():
                store.discard()     # a refused cluster leaves no folder behind
            raise
        finally:
            if tally['chunks']:
                try:
                    store.add_run({**tally, 'wall_time_s': time.perf_counter() - start})
                except WriterError:
                    pass        # the run's own error says the disk is full
    try:
        episodes, timings = read_episodes(store.out), read_timings(store.out)
    except (OSError, ValueError) as exc:
        raise CampaignError(f'cannot read the saved chunks in {store.out}: '
                            f'{_first_line(exc)}') from None
    summary = summarize(campaign, episodes, timings, runs=store.runs(), chunks=len(chunks),
                        chunks_resumed=resumed)
    store.write_file('summary.md', markdown(summary).encode())
    from ccoc_ros.campaign.figures import render
    for name, data in render(campaign, episodes, timings, summary).items():
        paths[name] = store.write_file(name, data)
    store.write_file('summary.json', (json.dumps(summary, indent=2) + '\n').encode())
    return CampaignRun(summary, paths, len(todo), resumed)


def _fly(campaign: Campaign, store: CampaignStore, todo: list, workers: int | None,
         scheduler: str | None, quiet: bool, say: Callable[[str], None],
         tally: dict[str, int], initial: int) -> None:
    """Fly the chunks still to do, counting what is saved (and the workers) in ``tally``."""
    failed = 0
    errors: list[str] = []
    bar = None
    futures: list[Any] = []
    cluster = None
    try:
        cluster = _Cluster(workers, scheduler)
        tally['workers'] = count = cluster.workers
        say(f'cluster: {cluster.kind}, {count} workers; {len(todo)} chunks to fly')
        from distributed import as_completed
        client = cluster.client
        [context] = client.scatter([context_of(campaign)], broadcast=True, hash=False)
        token = uuid.uuid4().hex[:8]
        futures = [client.submit(run_chunk, context, chunk, key=f'ccoc-{token}-{chunk.name}',
                                 retries=RETRIES, pure=False)
                   for chunk in todo]
        bar = _progress(campaign.total_episodes, initial, quiet, campaign.name)
        done = as_completed(futures, loop=client.loop)
        lost: dict[str, int] = {}
        for future in done:
            if future.status in ('lost', 'pending') and lost.get(future.key, 0) <= RETRIES:
                # finished, then its worker died before the result came here: the scheduler
                # flies the chunk again, and it comes back through as_completed
                lost[future.key] = lost.get(future.key, 0) + 1
                done.add(future)
                continue
            if future.status != 'finished':
                failed += 1
                if len(errors) < 3:
                    errors.append(f'{future.key.split("-", 2)[-1]}: '
                                  f'{_first_line(future.exception())}')
                continue
            result = future.result()
            store.save(result)
            tally['chunks'] += 1
            tally['episodes'] += result.chunk.size
            bar.update(result.chunk.size)
            future.release()
        tally['workers'] = max(count, cluster.workers)
    except KeyboardInterrupt:
        _hold_signals()     # until _Signals restores them: the cluster closes in peace
        raise
    finally:
        if bar is not None:
            bar.close()
        if cluster is not None:
            for future in futures:
                try:
                    future.cancel()
                except Exception:   # noqa: BLE001 - the cluster may be gone
                    pass
            cluster.close()
    if failed:
        raise CampaignError(f'{failed} of {len(todo)} chunks failed ({"; ".join(errors)}); '
                            f'{tally["chunks"]} flown now and every other done chunk saved in '
                            f'{store.out}; run the same command to retry the failed ones')
