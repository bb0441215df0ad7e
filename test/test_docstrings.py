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
Every numpydoc ``Parameters`` section lists exactly its signature's parameters, in order.

Public functions, classes (against the constructor's signature) and methods of every module of
the package are walked with :mod:`inspect`; ``self``, ``cls``, ``*args`` and ``**kwargs`` are
left out on both sides, and ``a, b : type`` names both ``a`` and ``b``. A docstring without a
``Parameters`` section is not checked.
"""

import enum
import importlib
import inspect
from pathlib import Path
import warnings

from ccoc_ros.tools import layers
import pytest

docscrape = pytest.importorskip('numpydoc.docscrape', reason='numpydoc is not installed')
PKG = Path(__file__).resolve().parents[1] / 'ccoc_ros'
_VARIADIC = (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)


def _public(name):
    return not name.startswith('_') or name in ('__init__', '__call__')


def _members(module):
    """Yield ``(qualified name, object)`` of the public callables a module defines."""
    for name, obj in vars(module).items():
        if name.startswith('_') or getattr(obj, '__module__', None) != module.__name__:
            continue
        if inspect.isfunction(obj):
            yield f'{module.__name__}.{name}', obj
        elif inspect.isclass(obj):
            yield f'{module.__name__}.{name}', obj
            for attr, member in vars(obj).items():
                func = member.__func__ if isinstance(member, (staticmethod, classmethod)) \
                    else member
                if _public(attr) and inspect.isfunction(func):
                    yield f'{module.__name__}.{name}.{attr}', func


def _documented():
    """Public callables with a Parameters section, by qualified name."""
    found = {}
    for path in sorted(PKG.rglob('*.py')):
        module = importlib.import_module(layers.module_name(path, PKG))
        for qualname, obj in _members(module):
            if inspect.isclass(obj) and issubclass(obj, enum.Enum):
                continue                         # documents its members, not a constructor
            doc = vars(obj).get('__doc__') if inspect.isclass(obj) else obj.__doc__
            if doc and '\nParameters\n' in inspect.cleandoc(doc) + '\n':
                found[qualname] = obj
    return found


DOCUMENTED = _documented()


def documented_names(obj):
    """Names in the ``Parameters`` section (``a, b`` split; starred names left out)."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')          # unknown sections are not this test's concern
        params = docscrape.NumpyDocString(inspect.cleandoc(obj.__doc__))['Parameters']
    names = [n.strip() for p in params for n in p.name.split(',')]
    return [n for n in names if n and not n.startswith('*')]


def signature_names(obj):
    """Parameter names of a function, or of a class's constructor (``self``/``cls`` left out)."""
    sig = inspect.signature(obj)
    names = [p.name for p in sig.parameters.values() if p.kind not in _VARIADIC]
    if inspect.isfunction(obj) and names[:1] in (['self'], ['cls']):
        names = names[1:]
    return names


# Mismatches in files this change does not own: what the docstring must say instead.
XFAIL = {}


@pytest.mark.parametrize('qualname', [
    pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=XFAIL[n])) if n in XFAIL else n
    for n in sorted(DOCUMENTED)])
def test_parameters_section_matches_the_signature(qualname):
    obj = DOCUMENTED[qualname]
    assert documented_names(obj) == signature_names(obj)


def test_the_walk_finds_the_package():
    assert len(DOCUMENTED) > 50
    assert 'ccoc_ros.solvers.api.solve' in DOCUMENTED
    assert 'ccoc_ros.model.problem.InputSet' in DOCUMENTED          # a class, by its fields
    assert 'ccoc_ros.closed_loop.planner.RecedingHorizonPlanner.make_step' in DOCUMENTED


def test_names_are_read_the_numpydoc_way():
    def f(a, b, *args, c=1, **kwargs):
        """
        Do it.

        Parameters
        ----------
        a, b : int
            Two.
        *args
            Rest.
        c : int
            Keyword.
        **kwargs
            More.

        """
    assert documented_names(f) == signature_names(f) == ['a', 'b', 'c']


def test_a_wrong_order_or_a_missing_name_shows():
    def f(x, y, z):
        pass
    f.__doc__ = 'Do it.\n\nParameters\n----------\ny, x : float\n    Swapped, z missing.\n'
    assert documented_names(f) == ['y', 'x'] != signature_names(f)
