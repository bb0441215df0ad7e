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
Proofs: sound lower bounds on the global optimum, global optimality and infeasibility.

In the order a bound is made: :mod:`.cuts` (the risk's tangents and chords, pairs of opposite
half-spaces) and :mod:`.program` (the conic relaxation built from them) make the program of
:class:`.relaxation.Relaxation`; :mod:`.dual_bound` turns a solver's answer into a bound that
holds in floating point whatever the solver did; :mod:`.tightening` narrows the ranges the
relaxation is built on; :mod:`.relaxation` gives the bound of a plan (``lower_bound``) and
:mod:`.prove` the branch-and-bound of ``ccoc prove``. They read the compiled problem only.
"""
