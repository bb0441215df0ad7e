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
Imports on first use: a package's public names (PEP 562) and the numba-compiled modules.

:func:`compiled_module` imports a module of ``@njit(cache=True)`` kernels, moving numba's cache
to the temporary folder where the package folder and the home are read-only, and gives None
(with one warning per module) where no folder can hold it: the caller's numpy path runs.
"""

from __future__ import annotations

import importlib
import os
import sys
import tempfile
from types import ModuleType
from typing import Any, Callable, Mapping
import warnings


def lazy_exports(package: str, exports: Mapping[str, str],
                 ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """
    Build a package's module-level ``__getattr__`` and ``__dir__``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : mapping
        Public name -> module that defines it.

    Returns
    -------
    tuple
        ``(__getattr__, __dir__)`` to assign in the package's ``__init__``.

    """
    def __getattr__(name: str) -> Any:
        try:
            module = exports[name]
        except KeyError:
            raise AttributeError(f'module {package!r} has no attribute {name!r}') from None
        value = getattr(importlib.import_module(module), name)
        setattr(sys.modules[package], name, value)     # later lookups skip this function
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return __getattr__, __dir__


def compiled_module(name: str, instead: str) -> ModuleType | None:
    """
    Import a module of numba kernels (on first use, so that ``import ccoc_ros`` stays light).

    numba caches the machine code next to the module, or else under the user's cache folder;
    where neither is writable (a read-only install, no writable home) it refuses to import a
    cached function, so the cache moves to a folder of the system's temporary directory. Where
    no folder can hold it, None comes back (with one warning naming ``instead``).

    Parameters
    ----------
    name : str
        Dotted name of the module (its kernels declared with ``cache=True``).
    instead : str
        What runs without it, for the warning (e.g. ``the default solve runs its numpy
        phases (5-10x slower)``).

    Returns
    -------
    module or None
        The module, or None when it cannot be loaded.

    """
    if name in sys.modules or name not in _COMPILE_FAILURES:
        try:
            return importlib.import_module(name)
        except RuntimeError as exc:             # numba: "cannot cache function ..."
            if 'cannot cache' not in str(exc):
                raise
            sys.modules.pop(name, None)
            import numba
            folder = f'ccoc_ros-numba-{os.getuid()}'
            try:
                folder = os.path.join(tempfile.gettempdir(), folder)
                os.makedirs(folder, exist_ok=True)
                numba.config.CACHE_DIR = folder  # type: ignore[attr-defined]
                return importlib.import_module(name)
            except (OSError, RuntimeError) as again:
                sys.modules.pop(name, None)
                _COMPILE_FAILURES[name] = f'{exc}; {folder}: {again}'
                warnings.warn(f"ccoc_ros: no writable folder for numba's cache "
                              f'({_COMPILE_FAILURES[name]}); {instead}. Set NUMBA_CACHE_DIR to '
                              'a writable folder.', RuntimeWarning, stacklevel=3)
    return None


#: Why a compiled module could not be loaded, by module (absent: it can, or was not tried).
_COMPILE_FAILURES: dict[str, str] = {}
