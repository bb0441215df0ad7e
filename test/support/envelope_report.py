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
Envelope report: the joint NLP reference beside ``ccoc_ros.solve`` on every dispersion set.

Run from the repository root::

    PYTHONPATH=$PWD python test/support/envelope_report.py [--count K] [--sets SUBSTR] [--starts]

For each set of :mod:`envelope_sets` it prints the number of states, how many the NLP
certifies, how many the package certifies (``solve(sc, x0=..., alpha=..., method=bound)``,
default allocation), how many of the package's certified states the NLP also certifies, the
largest and median relative cost gap ``cost_pkg / cost_nlp - 1`` where both certify (negative:
the package found a cheaper local optimum), the median wall time of each, and the issue's
acceptance (every NLP-certified state certified, gap <= 0.5%). ``--starts`` adds, per set, how
often each NLP start reached the best plan and the states where starts ended at different
certified local optima.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))

from ccoc_ros import solve  # noqa: E402
from ccoc_ros.solvers.compiled import compile_problem  # noqa: E402
from envelope_sets import build, EnvelopeSet, SPECS  # noqa: E402
from nlp_reference import certify_plan, joint_nlp, NlpResult, solve_joint_nlp  # noqa: E402
import numpy as np  # noqa: E402

#: The issue's cost tolerance: the package's cost at most this much above the NLP's.
COST_RTOL = 0.005


def compare_set(es: EnvelopeSet) -> dict:
    """
    Solve every state of a set with the NLP and with the package.

    Returns
    -------
    dict
        Per-state lists ``nlp`` (NlpResult), ``pkg`` (Solution), ``pkg_time``, ``pkg_ok``
        (the package's plan certified by the package and by :func:`certify_plan`).

    """
    sc = es.scenario
    compile_problem(sc)
    joint_nlp(sc, es.bound)       # build the CasADi programs outside the timings
    rows = {'nlp': [], 'pkg': [], 'pkg_time': [], 'pkg_ok': []}
    for x0 in es.states:
        nlp = solve_joint_nlp(sc, x0, es.alpha, es.bound)
        t0 = time.perf_counter()
        try:
            sol = solve(sc, x0=x0, alpha=es.alpha, method=es.bound)
        except Exception as exc:  # a crash is a failure of the package, reported as such
            sol = exc
        rows['pkg_time'].append(time.perf_counter() - t0)
        ok = (not isinstance(sol, Exception) and bool(sol.certified)
              and certify_plan(sc, x0, sol.inputs, es.alpha, es.bound).certified)
        rows['nlp'].append(nlp)
        rows['pkg'].append(sol)
        rows['pkg_ok'].append(ok)
    return rows


def summarise(es: EnvelopeSet, rows: dict) -> dict:
    """Reduce :func:`compare_set`'s rows to the report's figures."""
    nlp_ok = np.array([r.certified for r in rows['nlp']])
    pkg_ok = np.array(rows['pkg_ok'])
    both = nlp_ok & pkg_ok
    gaps = np.array([rows['pkg'][i].cost / rows['nlp'][i].cost - 1.0
                     for i in np.nonzero(both)[0]])
    accept = bool(np.all(pkg_ok[nlp_ok]) and (gaps.size == 0 or gaps.max() <= COST_RTOL))
    return {
        'name': es.name, 'states': len(es.states), 'nlp': int(nlp_ok.sum()),
        'pkg': int(pkg_ok.sum()), 'both': int(both.sum()),
        'gap_max': float(gaps.max()) if gaps.size else float('nan'),
        'gap_med': float(np.median(gaps)) if gaps.size else float('nan'),
        'nlp_time': float(np.median([r.wall_time_s for r in rows['nlp']])),
        'pkg_time': float(np.median(rows['pkg_time'])),
        'accept': accept,
    }


def _pct(x: float) -> str:
    return '-' if not np.isfinite(x) else f'{100 * x:+.2f}%'


def table(summaries: list[dict]) -> str:
    """Format the per-set figures as a Markdown table."""
    lines = ['| set | states | NLP cert. | pkg cert. | pkg cert. & NLP cert. | max gap | '
             'median gap | NLP time (median) | pkg time (median) | acceptance |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for s in summaries:
        lines.append(
            f"| {s['name']} | {s['states']} | {s['nlp']} | {s['pkg']} | {s['both']} | "
            f"{_pct(s['gap_max'])} | {_pct(s['gap_med'])} | {1e3 * s['nlp_time']:.0f} ms | "
            f"{1e3 * s['pkg_time']:.0f} ms | {'pass' if s['accept'] else 'FAIL'} |")
    return '\n'.join(lines)


def start_details(es: EnvelopeSet, nlps: list[NlpResult]) -> list[str]:
    """Which NLP starts reached the best plan, and states with several local optima."""
    wins: dict[str, int] = {}
    lines = []
    for k, r in enumerate(nlps):
        if not r.certified:
            lines.append(f'    state {k}: nothing certified; least risk {r.least_risk:.4g}, '
                         f'max-min lambda {r.max_min_lambda:.4g}')
            continue
        for s in r.starts:
            if s.certified and s.cost <= r.cost * (1 + 1e-6):
                wins[s.name] = wins.get(s.name, 0) + 1
        optima = r.local_optima
        if len(optima) > 1:
            detail = ', '.join(f'{s.name} {s.cost:.6g}' if s.certified else
                               f'{s.name} ({s.status})' for s in r.starts)
            lines.append(f'    state {k}: {len(optima)} local optima, spread '
                         f'{optima[-1] / optima[0] - 1:+.2%}: {detail}')
        elif any(not s.certified for s in r.starts):
            failed = ', '.join(f'{s.name} ({s.status})' for s in r.starts if not s.certified)
            lines.append(f'    state {k}: starts not certified: {failed}')
    head = '  starts reaching the best plan: ' + ', '.join(
        f'{k} {v}' for k, v in sorted(wins.items(), key=lambda kv: -kv[1]))
    return [head] + lines


def main(argv: list[str] | None = None) -> int:
    """Run the report and print it."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--count', type=int, default=None,
                        help="states per set (default: each set's own count)")
    parser.add_argument('--sets', default='', help='only sets whose name contains this')
    parser.add_argument('--starts', action='store_true', help='per-start details')
    args = parser.parse_args(argv)
    start = time.perf_counter()
    summaries = []
    details = []
    for spec in SPECS:
        if args.sets not in spec.name:
            continue
        es = build(spec, args.count)
        rows = compare_set(es)
        summaries.append(summarise(es, rows))
        if args.starts:
            details.append(f'{es.name}:')
            details += start_details(es, rows['nlp'])
        print(f'  done {es.name} ({time.perf_counter() - start:.0f} s)', file=sys.stderr)
    print(table(summaries))
    total = {k: sum(s[k] for s in summaries) for k in ('states', 'nlp', 'pkg', 'both')}
    print(f"\nAll sets: {total['states']} states, NLP certifies {total['nlp']}, package "
          f"{total['pkg']} ({total['both']} of them NLP-certified too); acceptance "
          f"{sum(s['accept'] for s in summaries)} of {len(summaries)} sets. "
          f'Gap = cost_pkg / cost_nlp - 1 where both certify. '
          f'Wall time {time.perf_counter() - start:.0f} s.')
    if details:
        print('\n' + '\n'.join(details))
    return 0


if __name__ == '__main__':
    sys.exit(main())
