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
Shared helpers and reference code of the tests: test modules import these, never each other.

- :mod:`.campaigns`: the small seeded campaign, its reference table, the ``ccoc`` CLI in a
  fresh interpreter, a free loopback port.
- :mod:`.disk`: the ``os`` module as a writer sees it on a disk that fills up.
- :mod:`.processes`: node processes started, signalled and read line by line.
- :mod:`.ros`: spinning until a condition, the team's ``shared/`` fixtures, service and
  lifecycle clients over DDS.
- :mod:`.nlp_reference`, :mod:`.envelope_sets`, :mod:`.envelope_report`: the independent
  IPOPT reference and the dispersion sets of the envelope tests.
"""
