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
CACHED = ('ccoc_ros/solvers/joint/kernels.py', 'ccoc_ros/closed_loop/check_kernels.py')


def seed_in_tree(package_root, skip=()):
    """
    Copy the checkout's cache into ``__pycache__`` next to each cached module of a copy.

    Parameters
    ----------
    package_root : path
        The folder that holds the copy's ``ccoc_ros/`` (a source copy, or site-packages).
    skip : tuple of str
        Function names whose entries are left out (the copy compiles them itself).

    Returns
    -------
    int
        Files copied.

    """
    return sum(_copy(ROOT / module, Path(package_root) / Path(module).parent / '__pycache__',
                     skip) for module in CACHED)


def seed_cache_dir(cache_dir, package_root, skip=()):
    """
    Copy the checkout's cache where numba looks for a copy's entries under ``NUMBA_CACHE_DIR``.

    Parameters
    ----------
    cache_dir : path
        The folder numba is told to use (``numba.config.CACHE_DIR``).
    package_root : path
        The folder that holds the copy's ``ccoc_ros/``.
    skip : tuple of str
        Function names whose entries are left out (the copy compiles them itself).

    Returns
    -------
    int
        Files copied.

    """
    from numba.core.caching import UserProvidedCacheLocator
    count = 0
    for module in CACHED:
        sub = UserProvidedCacheLocator.get_suitable_cache_subpath(
            str(Path(package_root) / module))
        count += _copy(ROOT / module, Path(cache_dir) / sub, skip)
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
