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
Seed a copy of the package with the checkout's numba cache, so the copy loads what it compiled.

numba (>= 0.61) stamps a cache entry with a hash of the source file's contents, so a copy of the
same source loads the checkout's entries from its own cache folder instead of compiling them
again (~20 s of CPU a copy on a 2-core machine). Where the checkout has no cache (the kernels were
never warmed), nothing is seeded and the copy compiles: slower, the same result.
"""

from pathlib import Path
import shutil

ROOT = Path(__file__).resolve().parents[2]
#: The modules with cached numba functions, relative to the package root.
CACHED = ('ccoc_ros/solvers/joint/kernels.py', 'ccoc_ros/closed_loop/check_kernels.py',
          'ccoc_ros/model/bin_kernels.py')


def seed(package_root, cache_dir=None, skip=()):
    """
    Copy the checkout's cache where numba looks for the entries of a copy of the package.

    Parameters
    ----------
    package_root : path
        The folder that holds the copy's ``ccoc_ros/`` (a source copy, or site-packages).
    cache_dir : path, optional
        The folder numba is told to use (``NUMBA_CACHE_DIR``); None: ``__pycache__`` next to
        each cached module of the copy.
    skip : tuple of str
        Function names whose entries are left out (the copy compiles them itself).

    Returns
    -------
    int
        Files copied.

    """
    count = 0
    for module in CACHED:
        copy = Path(package_root) / module
        if cache_dir is None:
            dest = copy.parent / '__pycache__'
        else:
            from numba.core.caching import UserProvidedCacheLocator
            dest = Path(cache_dir) / UserProvidedCacheLocator.get_suitable_cache_subpath(
                str(copy))
        count += _copy(ROOT / module, dest, skip)
    return count


def _copy(module, dest, skip):
    source = module.parent / '__pycache__'
    entries = [p for p in source.glob(f'{module.stem}.*.nb[ic]')
               if p.name.split('.')[1].split('-')[0] not in skip] if source.is_dir() else []
    if entries:
        dest.mkdir(parents=True, exist_ok=True)
    for p in entries:
        shutil.copy2(p, dest / p.name)
    return len(entries)
