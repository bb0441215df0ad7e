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
The package's layers, checked from the source: ``python -m ccoc_ros.tools.layers``.

Every module's imports are read with :mod:`ast` (nothing is imported), those inside a function
marked *deferred* (they run only when the function is called). The import graph between the
subpackages is printed, and the exit status is 1 when an import goes against :data:`LAYERS`:
upward, sideways between two subpackages of one layer, to a subpackage the table does not list,
at module level where the table allows it only deferred, or to a third-party package a layer
must not load; likewise when modules of one unit import each other in a circle (deferred imports
count: see :func:`circles`). ``from ccoc_ros import name`` counts as an import of the module
that defines ``name`` (the lazy exports of ``ccoc_ros/__init__.py``).
"""

from __future__ import annotations

import argparse
import ast
from dataclasses import dataclass
from pathlib import Path
import sys
from typing import Sequence

from ccoc_ros.tools.layer_table import (  # noqa: F401 (the table's names, read here too)
    ANYWHERE, CORE, DEFERRED, FOUNDATION, FRONT, GROUPS, Layer, LAYERS, NEVER, PACKAGE,
    SOLVER_ROOMS)
import numpy as np
from scipy.sparse import csr_array
from scipy.sparse.csgraph import breadth_first_order, connected_components


@dataclass(frozen=True)
class Import:
    """
    One import statement's target, as read from the source.

    Attributes
    ----------
    module : str
        Dotted name of the importing module.
    path : Path
        Its source file, relative to the folder that holds the package.
    line : int
        Line of the statement.
    target : str
        Dotted name of the imported module (for ``from ccoc_ros import name``, the module
        that defines ``name``).
    deferred : bool
        The statement is inside a function (or under ``if TYPE_CHECKING``): it does not run
        when the module is imported.

    """

    module: str
    path: Path
    line: int
    target: str
    deferred: bool

    @property
    def internal(self) -> bool:
        """Tell whether the target is a module of the package."""
        return self.target == PACKAGE or self.target.startswith(PACKAGE + '.')


@dataclass(frozen=True)
class Violation:
    """
    An import that :data:`LAYERS` does not allow.

    Attributes
    ----------
    imp : Import
        The offending import.
    kind : str
        ``upward``, ``sideways``, ``forbidden``, ``deferred-only``, ``external``,
        ``unknown`` or ``circle``.
    message : str
        What is wrong, in words.

    """

    imp: Import
    kind: str
    message: str

    def __str__(self) -> str:
        """Format as ``path:line: [kind] message``."""
        return f'{self.imp.path}:{self.imp.line}: [{self.kind}] {self.message}'


def package_root() -> Path:
    """Return the folder of the installed ``ccoc_ros`` sources."""
    return Path(__file__).resolve().parents[1]


def module_name(path: Path, root: Path) -> str:
    """
    Dotted module name of a source file.

    Parameters
    ----------
    path : Path
        A ``.py`` file under ``root``.
    root : Path
        The package folder (``.../ccoc_ros``).

    Returns
    -------
    str

    """
    parts = list(path.relative_to(root).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join([root.name, *parts])


def unit_of(module: str) -> str | None:
    """
    Layer unit of a module of the package: a subpackage name, a solvers' room or ``foundation``.

    Parameters
    ----------
    module : str
        Dotted name starting with ``ccoc_ros``.

    Returns
    -------
    str or None
        None for a module that is in no unit of :data:`LAYERS`.

    """
    parts = module.split('.')
    if parts == [PACKAGE]:
        return 'foundation'
    if parts[1] in FOUNDATION:
        return 'foundation'
    if parts[1] == 'solvers' and len(parts) > 2:
        if parts[2] in SOLVER_ROOMS:
            return f'solvers.{parts[2]}'
        if parts[2] in FRONT:
            return 'solvers.front'
    return parts[1] if parts[1] in LAYERS and parts[1] != 'foundation' else None


def group_of(target: str) -> str | None:
    """
    Third-party group of an imported module (see :data:`GROUPS`).

    Parameters
    ----------
    target : str
        Dotted name of the imported module.

    Returns
    -------
    str or None
        None when the module belongs to no group.

    """
    root = target.split('.')[0]
    for group, names in GROUPS.items():
        if root in names:
            return group
    # Message and service packages: ``*_msgs`` (``lifecycle_msgs`` too), ``*_srvs``
    # (``std_srvs``), ``*_interfaces``.
    if (root.endswith(('_msgs', '_srvs', '_interfaces'))
            or root.startswith(('rosidl', 'rosbag2', 'rcl'))
            or root in ('launch', 'launch_ros', 'rmw', 'rpyutils')):
        return 'ros'
    return None


def _lazy_exports(root: Path) -> dict[str, str]:
    """Read ``_EXPORTS`` (public name -> defining module) of the package's ``__init__.py``."""
    init = root / '__init__.py'
    if not init.exists():
        return {}
    for node in ast.parse(init.read_text(), str(init)).body:
        if isinstance(node, ast.Assign):
            targets, value = node.targets, node.value
        elif isinstance(node, ast.AnnAssign) and node.value is not None:
            targets, value = [node.target], node.value
        else:
            continue
        if any(isinstance(t, ast.Name) and t.id == '_EXPORTS' for t in targets):
            return {str(k): str(v) for k, v in dict(ast.literal_eval(value)).items()}
    return {}


def _is_type_checking(test: ast.expr) -> bool:
    return ((isinstance(test, ast.Name) and test.id == 'TYPE_CHECKING')
            or (isinstance(test, ast.Attribute) and test.attr == 'TYPE_CHECKING'))


class _Visitor(ast.NodeVisitor):
    """Collect the imports of one module, each marked deferred or not."""

    def __init__(self, module: str, path: Path, is_package: bool, root: Path,
                 exports: dict[str, str]) -> None:
        self.module, self.path, self.root, self.exports = module, path, root, exports
        self.package = module if is_package else module.rpartition('.')[0]
        self.depth = 0
        self.found: list[Import] = []

    def _add(self, node: ast.stmt, target: str) -> None:
        self.found.append(Import(self.module, self.path, node.lineno, target, self.depth > 0))

    def _nested(self, node: ast.AST) -> None:
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = _nested  # noqa: N815

    def visit_If(self, node: ast.If) -> None:  # noqa: N802
        """Count imports under ``if TYPE_CHECKING:`` as deferred (they never run)."""
        if not _is_type_checking(node.test):
            self.generic_visit(node)
            return
        self.depth += 1
        for child in node.body:
            self.visit(child)
        self.depth -= 1
        for child in node.orelse:
            self.visit(child)

    def visit_Import(self, node: ast.Import) -> None:  # noqa: N802
        """Record ``import a.b``."""
        for alias in node.names:
            self._add(node, alias.name)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:  # noqa: N802
        """Record ``from a import b`` (relative ones resolved, lazy exports followed)."""
        if node.level:
            base = self.package.split('.')
            base = base[:len(base) - node.level + 1]
            source = '.'.join(base + ([node.module] if node.module else []))
        else:
            source = node.module or ''
        if source == '__future__':
            return
        if source != PACKAGE:
            self._add(node, source)
            return
        for alias in node.names:
            if alias.name in self.exports:
                self._add(node, self.exports[alias.name])
            elif ((self.root / alias.name).is_dir()
                  or (self.root / f'{alias.name}.py').exists()):
                self._add(node, f'{PACKAGE}.{alias.name}')
            else:
                self._add(node, PACKAGE)


def scan(root: Path | None = None) -> list[Import]:
    """
    Read the imports of every module of the package.

    Parameters
    ----------
    root : Path, optional
        The package folder (default: the one this module belongs to).

    Returns
    -------
    list of Import
        In file order, then line order.

    """
    root = package_root() if root is None else root
    exports = _lazy_exports(root)
    found: list[Import] = []
    for path in sorted(root.rglob('*.py')):
        shown = path.relative_to(root.parent)
        visitor = _Visitor(module_name(path, root), shown, path.name == '__init__.py', root,
                           exports)
        visitor.visit(ast.parse(path.read_text(), str(path)))
        found += visitor.found
    return found


def check(imports: Sequence[Import]) -> list[Violation]:
    """
    Check imports against :data:`LAYERS`.

    Parameters
    ----------
    imports : sequence of Import
        As returned by :func:`scan`.

    Returns
    -------
    list of Violation
        Empty when every import is allowed.

    """
    out: list[Violation] = []
    for imp in imports:
        unit = unit_of(imp.module)
        if unit is None:
            out.append(Violation(imp, 'unknown', f'{imp.module} is in no layer of the table'))
            continue
        layer = LAYERS[unit]
        where = 'inside a function' if imp.deferred else 'at module level'
        if not imp.internal:
            group = group_of(imp.target)
            mode = layer.external.get(group or '', ANYWHERE)
            if mode == NEVER or (mode == DEFERRED and not imp.deferred):
                allowed = 'never' if mode == NEVER else 'only inside functions'
                out.append(Violation(imp, 'external', f'{unit} imports {imp.target} ({group}) '
                                     f'{where}; {unit} may import {group} {allowed}'))
            continue
        target = unit_of(imp.target)
        if target is None:
            out.append(Violation(imp, 'unknown', f'{imp.target} is in no layer of the table'))
            continue
        if target == unit:
            continue
        mode = layer.imports.get(target, NEVER)
        if mode == ANYWHERE or (mode == DEFERRED and imp.deferred):
            continue
        rank, other = layer.rank, LAYERS[target].rank
        if mode == DEFERRED:
            kind, rule = 'deferred-only', f'{unit} may import {target} only inside functions'
        elif other > rank:
            kind, rule = 'upward', f'{target} is above {unit}'
        elif other == rank:
            kind, rule = 'sideways', f'{target} and {unit} are siblings of one layer'
        else:
            kind, rule = 'forbidden', f'the table does not let {unit} import {target}'
        out.append(Violation(imp, kind, f'{unit} imports {imp.target} {where}; {rule}'))
    return out


def circles(imports: Sequence[Import]) -> list[Violation]:
    """
    Find the modules of one unit that import each other in a circle.

    Deferred imports (inside a function or under ``if TYPE_CHECKING``) count: a circle through
    one is still two modules that each need the other, the usual sign that a piece is in the
    wrong module. Imports between units are left to :func:`check` (the table has no edge up).

    Parameters
    ----------
    imports : sequence of Import
        Every import :func:`scan` returns (unlike :func:`check`, not one file's: a circle
        runs through several).

    Returns
    -------
    list of Violation
        One per circle (strongly connected set of modules), of kind ``circle``, at an import
        that closes it; empty when the imports within every unit go one way.

    """
    edges: dict[str, dict[str, Import]] = {}
    for imp in imports:
        if (imp.internal and imp.target != imp.module
                and unit_of(imp.module) == unit_of(imp.target) is not None):
            edges.setdefault(imp.module, {}).setdefault(imp.target, imp)
    names = sorted(set(edges).union(*edges.values()))
    at = {name: i for i, name in enumerate(names)}
    pairs = [(at[m], at[t]) for m, targets in edges.items() for t in targets]
    matrix = csr_array((np.ones(len(pairs)), ([i for i, _ in pairs], [j for _, j in pairs])),
                       shape=(len(names), len(names)))
    _, labels = connected_components(matrix, directed=True, connection='strong')
    groups = sorted((g for g in (np.flatnonzero(labels == label) for label in set(labels))
                     if len(g) > 1), key=lambda g: g[0])
    out = []
    for group in groups:                            # first of each: its least module name
        first = names[group[0]]
        imp = edges[first][min(t for t in edges[first] if at[t] in group)]
        # a shortest chain back to ``first``: breadth first (it stays inside the set)
        _, came = breadth_first_order(matrix, at[imp.target], return_predecessors=True)
        path, step = [], at[first]
        while step >= 0:
            path.append(names[step])
            step = came[step]
        out.append(Violation(imp, 'circle', f'{" -> ".join([first, *path[::-1]])}: modules of '
                             f'{unit_of(first)} import each other (deferred imports count); '
                             'let the dependency go one way'))
    return out


def graph(imports: Sequence[Import]) -> dict[tuple[str, str], list[Import]]:
    """
    Group the imports (as :func:`scan` returns them) by edge between units, self-edges left out.

    Returns
    -------
    dict
        ``(importer unit, imported unit or third-party group)`` -> its imports. Third-party
        groups appear as ``'<group>'`` (e.g. ``'<ros>'``).

    """
    edges: dict[tuple[str, str], list[Import]] = {}
    for imp in imports:
        unit = unit_of(imp.module) or '?'
        if imp.internal:
            target = unit_of(imp.target) or '?'
        else:
            group = group_of(imp.target)
            if group is None:
                continue
            target = f'<{group}>'
        if target != unit:
            edges.setdefault((unit, target), []).append(imp)
    return edges


def _order(unit: str) -> tuple[int, str]:
    return (LAYERS[unit].rank if unit in LAYERS else 99, unit)


def format_graph(imports: Sequence[Import], *, modules: bool = False) -> str:
    """
    Plain-text import graph between the units, lowest layer first.

    Parameters
    ----------
    imports : sequence of Import
        As returned by :func:`scan`.
    modules : bool
        Also list the module-level edges under each unit edge.

    Returns
    -------
    str

    """
    edges = graph(imports)
    lines = ['Import graph of ccoc_ros by layer (rank: unit -> what it imports; '
             '"(deferred)": only inside functions, "<group>": third-party)']
    for unit in sorted(LAYERS, key=_order):
        targets = sorted({t for u, t in edges if u == unit},
                         key=lambda t: (t.startswith('<'), _order(t.strip('<>'))))
        shown = []
        for target in targets:
            deferred = all(i.deferred for i in edges[unit, target])
            shown.append(target + (' (deferred)' if deferred else ''))
        lines.append(f'  {LAYERS[unit].rank:2}: {unit:15} -> {", ".join(shown) or "-"}')
        if modules:
            for target in targets:
                for pair in sorted({(i.module, i.target, i.deferred)
                                    for i in edges[unit, target]}):
                    lines.append(f'        {pair[0]} -> {pair[1]}'
                                 + (' (deferred)' if pair[2] else ''))
    return '\n'.join(lines)


def layer_table(root: Path | None = None) -> str:
    """
    Render :data:`LAYERS` as a Markdown table (the docs' architecture page is built from it).

    Each row is a unit, top layer first: its rank, what it owns (the first line of its
    ``__init__`` docstring, read without importing it), the units it may import (``*``: only
    inside functions) and the third-party groups it may not load (``*``: only inside
    functions).

    Parameters
    ----------
    root : Path, optional
        The package folder (default: this package's).

    Returns
    -------
    str

    """
    root = package_root() if root is None else root
    rows = ['| layer | unit | owns | may import | may not load |', '|---|---|---|---|---|']
    for unit, layer in sorted(LAYERS.items(), key=lambda item: (-item[1].rank, item[0])):
        init = root.joinpath(*unit.split('.'), '__init__.py')
        if unit == 'solvers.front':
            init = root / 'solvers' / f'{FRONT[0]}.py'
        owns = (', '.join(f'`{name}.py`' for name in FOUNDATION) if unit == 'foundation'
                else (ast.get_docstring(ast.parse(init.read_text())) or '').strip()
                .splitlines()[0].rstrip('.') if init.exists() else '')
        if unit == 'solvers.front':
            owns = ', '.join(f'`solvers/{name}.py`' for name in FRONT) + f': {owns}'
        elif unit == 'solvers':
            owns += ' (the modules of `solvers/` outside its rooms and front door)'
        imports = ', '.join(f'{u}{"*" if mode == DEFERRED else ""}'
                            for u, mode in sorted(layer.imports.items(),
                                                  key=lambda item: _order(item[0]))) or '-'
        banned = ', '.join(f'{g}{"*" if mode == DEFERRED else ""}'
                           for g, mode in sorted(layer.external.items())) or '-'
        rows.append(f'| {layer.rank} | `{unit}` | {owns} | {imports} | {banned} |')
    return '\n'.join(rows) + '\n\n`*`: only inside functions (deferred).\n'


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m ccoc_ros.tools.layers``: print the graph, 1 on violations."""
    parser = argparse.ArgumentParser(prog='python -m ccoc_ros.tools.layers',
                                     description='Check the import layers of ccoc_ros.')
    parser.add_argument('--modules', action='store_true',
                        help='list the module-to-module edges too')
    args = parser.parse_args(argv)
    imports = scan()
    print(format_graph(imports, modules=args.modules))
    violations = check(imports) + circles(imports)
    print(f'\n{len(violations)} import(s) against the layer table'
          + (':' if violations else '.'))
    for v in violations:
        print(f'  {v}')
    return 1 if violations else 0


if __name__ == '__main__':
    sys.exit(main())
