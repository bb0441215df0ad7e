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
The benchmark figures that need ROS: demo latency over DDS and the cost of MCAP logging.

Kept apart from :mod:`ccoc_ros.tools.bench` so that the numerical core imports no ROS package.
"""

from __future__ import annotations

import json
import time
from typing import Any

from ccoc_ros.analysis.stats import median_max


def latency(runs: int) -> dict[str, Any]:
    """State stamp to command receipt over ``runs`` demo episodes (wall ms)."""
    from pathlib import Path
    import tempfile

    from ccoc_ros.tools.demo import run_demo
    lat, solve, ok = [], [], 0
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(runs):
            summary = run_demo('paper_gamma', Path(tmp) / str(r), seed=r, quiet=True)
            ok += int(summary['success'] and summary['all_certified'])
            episode = json.loads((Path(tmp) / str(r) / 'episode.json').read_text())['episodes'][0]
            lat += [s['latency_ms'] for s in episode['per_step'] if s['latency_ms'] is not None]
            lines = (Path(tmp) / str(r) / 'planner.jsonl').read_text().splitlines()
            solve += [json.loads(line)['solve_time_ms'] for line in lines]
    lat_ms, solve_ms = median_max(lat), median_max(solve)
    return {'runs': runs, 'successful_certified_runs': ok, 'steps': len(lat),
            'latency_median_ms': lat_ms['median'], 'latency_max_ms': lat_ms['max'],
            'solve_median_ms': solve_ms['median'], 'solve_max_ms': solve_ms['max']}


def logging_overhead(episodes: int = 40) -> dict[str, Any]:
    """
    Measure simulator steps per second with and without the MCAP log (lockstep, in-process).

    A minimal node answers every state with a zero command, so the figure is the simulator
    node's own rate over DDS on loopback, with and without logging every step to disk.
    """
    from pathlib import Path
    import tempfile

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from ccoc_ros.ros import topics
    from ccoc_ros.ros.common import RELIABLE
    from ccoc_ros.ros.sim_node import SimNode
    from geometry_msgs.msg import Vector3Stamped
    from nav_msgs.msg import Odometry

    rates = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, log in (('without_log', 'none'), ('with_log', str(Path(tmp) / 'log.mcap'))):
            ctx = Context()
            rclpy.init(context=ctx)
            try:
                sim = SimNode(context=ctx, parameter_overrides=[
                    Parameter('episodes', value=episodes), Parameter('log_file', value=log),
                    Parameter('startup_settle', value=0.2), Parameter('drain_time', value=0.0)])
                answer = rclpy.create_node('zero_planner', context=ctx)
                pub = answer.create_publisher(Vector3Stamped, topics.COMMAND.name, RELIABLE)

                def reply(msg: Odometry, pub=pub) -> None:
                    cmd = Vector3Stamped()
                    cmd.header = msg.header
                    pub.publish(cmd)

                answer.create_subscription(Odometry, topics.STATE.name, reply, RELIABLE)
                ex = SingleThreadedExecutor(context=ctx)
                ex.add_node(sim)
                ex.add_node(answer)
                while sim.sim.k == 0 and not sim.pacer.waiting:
                    ex.spin_once(timeout_sec=0.01)
                start = time.perf_counter()
                while not sim.finished:
                    ex.spin_once(timeout_sec=0.01)
                elapsed = time.perf_counter() - start
                rates[label] = episodes * sim.scenario.horizon / elapsed
                ex.shutdown()
                sim.destroy_node()
                answer.destroy_node()
            finally:
                ctx.try_shutdown()
    rates['overhead_percent'] = 100.0 * (rates['without_log'] / rates['with_log'] - 1.0)
    return rates
