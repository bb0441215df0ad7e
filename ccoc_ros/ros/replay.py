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
Replay an MCAP log (this project's or a rosbag2 recording) on its topics, like ros2 bag play.

The log is one file or a bag directory of them (a split log).

``replay LOG.mcap [--rate R] [--topics T ...] [--start S] [--duration D] [--loop] [--clock]``

Messages go out as recorded CDR bytes on publishers with the recorded QoS (history depth raised
to the topic's message count, so a burst is never dropped), at their recorded relative log
times divided by the rate. Before the first message the publishers wait to be matched
(``--wait`` seconds at most, like ``ros2 bag play --delay``), and at the end reliable ones wait
until every subscriber has acknowledged (like ``--wait-for-all-acked``). A message type that is
not installed is skipped with one warning naming it. ``--clock`` publishes ``/clock`` with the
log time of each message.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time
from typing import Sequence

from ccoc_ros.errors import CcocError, ReaderError
from ccoc_ros.logs.qos import qos_from_yaml
from ccoc_ros.logs.reader import message_class, read_messages
from rclpy.duration import Duration


def build_parser() -> argparse.ArgumentParser:
    """Build the ``replay`` argument parser."""
    p = argparse.ArgumentParser(prog='replay', description='Replay an MCAP log on its topics.')
    p.add_argument('log', type=Path, help='MCAP file, or a bag directory of them (a split log)')
    p.add_argument('--rate', type=float, default=1.0, help='playback speed factor (> 0)')
    p.add_argument('--topics', nargs='+', help='only these topics')
    p.add_argument('--start', type=float, default=0.0, help='skip the first S seconds of the log')
    p.add_argument('--duration', type=float, help='play only D seconds of the log')
    p.add_argument('--loop', action='store_true', help='play again and again until interrupted')
    p.add_argument('--clock', action='store_true', help='publish /clock from the log time')
    p.add_argument('--wait', type=float, default=2.0,
                   help='wait up to this many seconds for subscribers before the first message')
    return p


def replay(log: Path, *, rate: float = 1.0, topics: Sequence[str] | None = None,
           start: float = 0.0, duration: float | None = None, loop: bool = False,
           clock: bool = False, wait: float = 2.0, context=None) -> int:
    """
    Publish the messages of ``log``; returns how many were sent.

    Parameters
    ----------
    log : Path
        MCAP file.
    rate : float
        Playback speed (2 plays twice as fast).
    topics : sequence of str, optional
        Only these topics.
    start, duration : float
        Window of the log to play, s from its first message.
    loop : bool
        Repeat until interrupted.
    clock : bool
        Publish ``/clock`` with each message's log time.
    wait : float
        Longest wait for subscribers before the first message, s.
    context : rclpy Context, optional
        For tests; default the global context (initialised by the caller).

    Returns
    -------
    int

    """
    import rclpy
    from rosgraph_msgs.msg import Clock

    from ccoc_ros.ros.topics import CLOCK, create_publisher

    if not (rate > 0.0):
        raise CcocError(f'--rate must be positive, got {rate}')
    if not log.exists():
        raise CcocError(f'no such log file: {log}')
    messages = list(read_messages(log))
    if not messages:
        return 0
    first = messages[0].log_time
    lo = first + int(start * 1e9)
    hi = None if duration is None else lo + int(duration * 1e9)
    messages = [m for m in messages if m.log_time >= lo and (hi is None or m.log_time <= hi)
                and (not topics or m.topic in topics)]
    node = rclpy.create_node('replay', context=context)
    if clock and any(m.topic == CLOCK.default for m in messages):
        node.get_logger().warn(f'--clock replaces the recorded {CLOCK.default} with the log time')
        messages = [m for m in messages if m.topic != CLOCK.default]
    try:
        counts: dict[str, int] = {}
        for m in messages:
            counts[m.topic] = counts.get(m.topic, 0) + 1
        pubs, skipped = {}, set()
        for m in messages:
            if m.topic in pubs or m.topic in skipped:
                continue
            try:
                cls = message_class(m.type_name)
            except ReaderError:
                node.get_logger().warn(f'message type {m.type_name} is not installed: '
                                       f'skipping {m.topic}')
                skipped.add(m.topic)
                continue
            qos = qos_from_yaml(m.qos, min(counts[m.topic], 10000))
            pubs[m.topic] = node.create_publisher(cls, m.topic, qos)
        clock_pub = create_publisher(node, CLOCK) if clock else None
        if not pubs:
            node.get_logger().warn(f'nothing to replay from {log} with these options')
            return 0
        end = time.monotonic() + wait
        while time.monotonic() < end and not all(p.get_subscription_count() > 0
                                                 for p in pubs.values()):
            time.sleep(0.01)
        sent = 0
        while True:
            t0 = time.monotonic()
            base = messages[0].log_time if messages else 0
            for m in messages:
                pub = pubs.get(m.topic)
                if pub is None:
                    continue
                due = t0 + (m.log_time - base) / 1e9 / rate
                delay = due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                if clock_pub is not None:
                    stamp = Clock()
                    stamp.clock.sec, stamp.clock.nanosec = divmod(m.log_time, 1_000_000_000)
                    clock_pub.publish(stamp)
                pub.publish(m.data)
                sent += 1
            if not loop:
                break
        for pub in pubs.values():
            pub.wait_for_all_acked(Duration(seconds=5))
        return sent
    finally:
        node.destroy_node()


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point ``replay`` (ROS arguments after ``--ros-args`` are passed on)."""
    import rclpy

    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    args = build_parser().parse_args(argv[:len(argv) - len(ros_args)])
    rclpy.init(args=['replay', *ros_args])
    import signal
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        sent = replay(args.log, rate=args.rate, topics=args.topics, start=args.start,
                      duration=args.duration, loop=args.loop, clock=args.clock, wait=args.wait)
        print(f'replayed {sent} messages from {args.log}')
        return 0
    except CcocError as exc:
        sys.stderr.write(f'replay: error: {exc}\n')
        return 2
    except KeyboardInterrupt:
        return 0
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
