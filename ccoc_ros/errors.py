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
Exception hierarchy of ccoc_ros.

Every error the package raises on purpose derives from :class:`CcocError`, so callers can catch
one type. Subclasses also derive from the matching built-in (``ValueError``) where that is
natural, so generic code keeps working.
"""


class CcocError(Exception):
    """Root of every error raised on purpose by ccoc_ros."""


class ConfigError(CcocError, ValueError):
    """
    A configuration value (scenario file, argument, parameter) is invalid.

    Parameters
    ----------
    field : str
        Dotted name of the offending field, e.g. ``random_model.distribution.family``.
    message : str
        What was wrong and what is accepted.

    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.detail = message
        super().__init__(f'{field}: {message}' if field else message)


class DimensionError(ConfigError):
    """Matrices or vectors whose shapes do not fit together."""


class BoundError(ConfigError):
    """A tail bound used outside its domain (e.g. Vysochanskij-Petunin with alpha >= 1/6)."""


class SolverError(CcocError, RuntimeError):
    """The convex solver failed in a way that is not a property of the problem."""


class ReaderError(CcocError, ValueError):
    """A run log cannot be read: missing, not an MCAP file, or a message that does not decode."""


class WriterError(CcocError, ValueError):
    """A run log cannot be written: the file exists, a call came out of order, an unknown type."""


class CampaignError(CcocError, RuntimeError):
    """
    A campaign did not complete: chunks failed, or it was interrupted.

    What completed is saved; the same command resumes.

    Parameters
    ----------
    message : str
        What happened and what was kept.
    interrupted : bool
        Stopped by a signal (SIGINT, SIGTERM), not by a failure.

    """

    def __init__(self, message: str, *, interrupted: bool = False) -> None:
        self.interrupted = interrupted
        super().__init__(message)
