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
The seeded solves of a speed change's "same answers" check, written or compared.

``python test/support/solve_table.py OUT.json`` solves 264 seeded problems (gamma and beta; VP
and Cantelli; the scenario's alpha, 0.05, 0.1; N = 5, 10, 20, 40; dispersions of +-0.5 m, +-1
mm/s and, at N = 5, +-2 m, +-5 mm/s) and 240 receding-horizon re-plans (the tail of every
length 1 .. 5 of gamma and beta, from the VP plan's mean state at its step, dispersed by
+-0.25 m, +-0.5 mm/s, four states each; VP, Cantelli, the Gaussian bound and the sampled
method's surrogate, at budgets 0.01, 0.05 and 0.15), with whatever ``ccoc_ros`` is on the path,
so that an older checkout can write its table too (``PYTHONPATH=/path/to/old python
test/support/solve_table.py old.json``); ``python test/support/solve_table.py --compare OLD.json
NEW.json`` prints the status changes, the largest relative cost differences and the median
solve times.
"""

import argparse
import json
from pathlib import Path
import sys

import numpy as np

DISPERSIONS = {'narrow': [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3], 'wide': [2, 2, 2, 5e-3, 5e-3, 5e-3]}


def solve_table() -> list[dict]:
    """Solve every problem of the table; one record per solve."""
    from ccoc_ros.closed_loop.dispersion import Dispersion
    from ccoc_ros.solvers.compiled import compile_problem
    from ccoc_ros.tools.paper import paper_scenario
    out = []
    for case in ('gamma', 'beta'):
        for horizon in (None, 10, 20, 40):
            sc = paper_scenario(case, horizon) if horizon else paper_scenario(case)
            problem = compile_problem(sc)
            for method in ('vp', 'cantelli'):
                for alpha in (None, 0.05, 0.1):
                    for name, half in DISPERSIONS.items():
                        if horizon and name == 'wide':
                            continue
                        disp = Dispersion('uniform', half)
                        for i in range(8 if horizon is None else 2):
                            x0 = sc.x0 + (disp.sample(7, i) if i else 0.0)
                            sol = problem.solve(x0=x0, alpha=alpha, method=method)
                            out.append({'key': f'{case}/{horizon}/{method}/{alpha}/{name}/{i}',
                                        'status': sol.status.value,
                                        'cost': sol.cost if sol.ok else None,
                                        'solve_time_s': sol.solve_time_s})
    return out + tail_table()


#: Half-widths of the dispersion about the VP plan's mean state of the tail table.
TAIL_DISPERSION = [0.25, 0.25, 0.25, 5e-4, 5e-4, 5e-4]


def tail_table() -> list[dict]:
    """
    Solve the re-plans of a receding horizon: every tail, four bounds, budgets to 0.01.

    The Gaussian bound and the sampled method's surrogate go through the joint solve directly
    (``solve_allocation``): the Gaussian bound refuses the paper's non-Gaussian model in
    ``solve``, and the surrogate's plans are what the sampled method certifies.
    """
    from ccoc_ros.bounds import get_bound
    from ccoc_ros.bounds.sampled import BOUND as SURROGATE
    from ccoc_ros.closed_loop.dispersion import Dispersion
    from ccoc_ros.solvers.compiled import compile_problem
    from ccoc_ros.solvers.result import Allocation
    from ccoc_ros.tools.paper import paper_scenario
    try:
        from ccoc_ros.solvers.paper.acs import acs_settings
        from ccoc_ros.solvers.joint.default import solve_allocation

        def replan(problem, bound, x0, alpha):
            return solve_allocation(problem, acs_settings(problem, bound, Allocation.JOINT,
                                                          x0=x0, alpha=alpha))
    except ImportError:     # a checkout before acs_settings (c9d739c): the same solve
        def replan(problem, bound, x0, alpha):
            return problem.solve_surrogate(bound, problem.acs_settings(
                bound, Allocation.JOINT, x0=x0, alpha=alpha))
    disp = Dispersion('uniform', TAIL_DISPERSION)
    bounds = {'vp': get_bound('vp'), 'cantelli': get_bound('cantelli'),
              'gaussian': get_bound('gaussian'), 'sampled': SURROGATE}
    out = []
    for case in ('gamma', 'beta'):
        sc = paper_scenario(case)
        mean = sc.mean_trajectory(compile_problem(sc).solve().inputs, sc.x0)
        for left in range(1, sc.horizon + 1):
            k = sc.horizon - left
            tail = sc.tail(k)
            problem = compile_problem(tail)
            for name, bound in bounds.items():
                for alpha in (0.01, 0.05, 0.15):
                    for i in range(4):
                        x0 = mean[k] + disp.sample(11, i)
                        sol = replan(problem, bound, x0, alpha)
                        out.append({'key': f'{case}/tail{left}/{name}/{alpha}/replan/{i}',
                                    'status': sol.status.value,
                                    'cost': sol.cost if sol.ok else None,
                                    'solve_time_s': sol.solve_time_s})
    return out


def compare(old: list[dict], new: list[dict]) -> str:
    """Describe how ``new`` differs from ``old``, record by record."""
    before = {r['key']: r for r in old}
    lines, diffs = [], []
    for r in new:
        o = before[r['key']]
        if o['status'] != r['status']:
            lines.append(f"status {r['key']}: {o['status']} -> {r['status']}")
        elif o['cost'] is not None:
            diffs.append(((r['cost'] - o['cost']) / max(o['cost'], 1e-15), r['key']))
    diffs.sort()
    lines.append(f'{len(new)} solves, {len(lines)} status changes, {len(diffs)} costs compared')
    if diffs:
        lines.append(f'relative cost difference: min {diffs[0][0]:.3g} ({diffs[0][1]}), '
                     f'max {diffs[-1][0]:.3g} ({diffs[-1][1]}); over 1e-9: '
                     f'{sum(abs(d) > 1e-9 for d, _ in diffs)}')
    for horizon in ('None', '10', '20', '40', *(f'tail{k}' for k in range(1, 6))):
        times = [[x['solve_time_s'] for x in rows if x['key'].split('/')[1] == horizon]
                 for rows in (old, new)]
        if times[0] and times[1]:
            lines.append(f'N = {horizon if horizon != "None" else 5}: median solve '
                         f'{1e3 * np.median(times[0]):.2f} ms -> '
                         f'{1e3 * np.median(times[1]):.2f} ms')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Write a table, or compare two."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('files', nargs='+', help='OUT.json, or OLD.json NEW.json with --compare')
    parser.add_argument('--compare', action='store_true')
    args = parser.parse_args(argv)
    if args.compare:
        if len(args.files) != 2:
            parser.error('--compare takes OLD.json NEW.json')
        old, new = (json.loads(Path(f).read_text()) for f in args.files)
        print(compare(old, new))
        return 0
    Path(args.files[0]).write_text(json.dumps(solve_table()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
