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

"""Campaign figures (:mod:`ccoc_ros.campaign.figures`): cell colours never mean 'violated'."""

from ccoc_ros.campaign.figures import cell_colours, VIOLATION
from matplotlib.colors import to_hex


def test_no_cell_is_drawn_in_the_violation_colour():
    colours = cell_colours(12)
    assert len(colours) == 12 and to_hex(VIOLATION) not in colours
    assert len(set(colours[:9])) == 9          # the cycle less red, then it repeats
    assert colours[9] == colours[0]
