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
