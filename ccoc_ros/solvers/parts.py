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
What the solvers read of a compiled problem: the scenario and its compiled parts.

:class:`CompiledParts` (moment maps, U-step, tightened right-hand sides) is built once per
scenario structure; :class:`CompiledScenario` pairs it with one scenario. The solvers
(:mod:`.acs`, :mod:`.default`, :mod:`.uniform`, :mod:`.sampled`) take a ``CompiledScenario``;
:class:`~ccoc_ros.solvers.compiled.CompiledProblem` adds the method dispatch on top, so every
import between them goes one way: from the front door down to the pieces.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ccoc_ros.errors import ConfigError
from ccoc_ros.model.moments import Moments
from ccoc_ros.model.problem import Scenario
from ccoc_ros.solvers.ustep import make_ustep, margin_of, UStep
import numpy as np


@dataclass(frozen=True)
class CompiledParts:
    """
    What compiling a scenario builds, shared by every scenario of the same fingerprint.

    Attributes
    ----------
    moments : Moments
        Moment maps of every half-space.
    ustep : UStep
        The U-step program, laid out once.
    h_tight : ndarray, shape (M,)
        Right-hand sides tightened by the certificate margin.
    cache : dict
        Further compiled data built on first use by the solvers that need it (e.g. the
        reduced risk function of the default solve).

    """

    moments: Moments
    ustep: UStep
    h_tight: np.ndarray
    cache: dict[str, Any] = field(default_factory=dict, compare=False)

    @classmethod
    def build(cls, scenario: Scenario) -> CompiledParts:
        """
        Compile a scenario.

        Parameters
        ----------
        scenario : Scenario
            The problem.

        Returns
        -------
        CompiledParts

        """
        moments = Moments.of(scenario)
        return cls(moments, make_ustep(scenario, moments), moments.h - margin_of(moments.h))


class CompiledScenario:
    """
    A scenario with its compiled moment maps and U-step: what every solver reads.

    Parameters
    ----------
    scenario : Scenario
        The problem; its initial state, alpha, bound and ACS options are the defaults of a
        solve.
    parts : CompiledParts, optional
        Compiled parts of a scenario of the same fingerprint (default: compile now).

    Attributes
    ----------
    moments, ustep, h_tight
        Those of ``parts`` (moment maps of every half-space, the U-step program, the
        right-hand sides tightened by the certificate margin, shape (M,)).
    local_cache : dict
        Data of this scenario alone, built on first use (the sampled method's calibration
        draws: they depend on its distributions, which the fingerprint shared by ``parts``
        leaves out).

    """

    def __init__(self, scenario: Scenario, parts: CompiledParts | None = None) -> None:
        self.scenario = scenario
        self.parts = CompiledParts.build(scenario) if parts is None else parts
        self.moments: Moments = self.parts.moments
        self.ustep: UStep = self.parts.ustep
        self.h_tight: np.ndarray = self.parts.h_tight
        self.local_cache: dict[Any, Any] = {}

    def initial_state(self, x0: np.ndarray) -> np.ndarray:
        """
        Check an initial state: ``n`` finite numbers.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            The state asked for.

        Returns
        -------
        ndarray, shape (n,)

        Raises
        ------
        ConfigError
            If it is not ``n`` finite numbers.

        """
        x = np.asarray(x0, dtype=float)
        if x.shape != (self.scenario.n,) or not np.all(np.isfinite(x)):
            raise ConfigError('x0', f'expected {self.scenario.n} finite numbers, got '
                              f'{x.tolist()}')
        return x
