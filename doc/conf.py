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

"""Sphinx configuration of the ccoc_ros docs (rosdoc2 layout: doc/ with Markdown pages)."""

from pathlib import Path
import sys

DOC = Path(__file__).resolve().parent
sys.path.insert(0, str(DOC.parent))

from ccoc_ros.tools.layers import layer_table  # noqa: E402

project = 'ccoc_ros'
author = 'ccoc_ros developers'
copyright = '2026, ccoc_ros developers'  # noqa: A001 (the name Sphinx reads)
extensions = ['myst_parser', 'sphinx.ext.autodoc', 'numpydoc']
source_suffix = {'.md': 'markdown', '.rst': 'restructuredtext'}
root_doc = 'index'
exclude_patterns = ['_build', 'generated/*.md']
myst_heading_anchors = 3
numpydoc_show_class_members = False
numpydoc_validation_checks: set[str] = set()
autodoc_typehints = 'none'
html_theme = 'alabaster'
suppress_warnings = ['myst.header']

# The architecture page's layer table is generated from the table the import check enforces.
(DOC / 'generated').mkdir(exist_ok=True)
(DOC / 'generated' / 'layers.md').write_text(layer_table())
