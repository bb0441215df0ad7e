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

"""One BLAS thread while a solve runs, entered once however deeply solves nest."""

from ccoc_ros import solve
import ccoc_ros.solvers.sampled.search as search
from ccoc_ros.solvers.threads import one_blas_thread
import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits


def _blas_threads():
    return [lib['num_threads'] for lib in threadpool_info() if lib['user_api'] == 'blas']


@pytest.fixture
def two_threads():
    """
    Give the BLAS thread counts with every library asked for two (the default may be one).

    A single-threaded BLAS another test loaded stays at one: the counts are compared with these.
    """
    with threadpool_limits(2, user_api='blas'):
        counts = _blas_threads()
        if 2 not in counts:
            pytest.skip('no BLAS library loaded that runs two threads')
        yield counts


def test_nested_blocks_keep_one_thread_and_the_outermost_restores(two_threads):
    assert _blas_threads() == two_threads
    with one_blas_thread():
        assert set(_blas_threads()) == {1}
        with one_blas_thread():
            with one_blas_thread():
                assert set(_blas_threads()) == {1}
            assert set(_blas_threads()) == {1}       # an inner block leaves it alone
        assert set(_blas_threads()) == {1}
    assert _blas_threads() == two_threads


def test_a_block_left_by_an_exception_restores_the_threads(two_threads):
    with pytest.raises(ZeroDivisionError):
        with one_blas_thread():
            with one_blas_thread():
                1 / 0
    assert _blas_threads() == two_threads
    with one_blas_thread():                           # and the next block limits again
        assert set(_blas_threads()) == {1}


def test_a_sampled_solve_checks_its_plans_on_one_blas_thread(gamma, two_threads, monkeypatch):
    seen = []
    check = search.check

    def probe(*args, **kwargs):
        seen.append(tuple(_blas_threads()))
        return check(*args, **kwargs)

    monkeypatch.setattr(search, 'check', probe)
    sol = solve(gamma, method='sampled')
    assert sol.certificate_name == 'sampled' and len(seen) >= 2
    assert all(set(threads) == {1} for threads in seen), seen
    assert _blas_threads() == two_threads
    assert np.isfinite(sol.cost)
