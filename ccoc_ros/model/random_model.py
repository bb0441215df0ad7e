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
Random control matrices ``B(k)`` and additive process noise.

Every model is written in one affine form,

    B(k) = B0(k) + sum_l xi_{k,l} B_l(k),

with a random vector ``xi_k`` (length ``p``) of known mean and covariance, independent across
steps. Column multipliers on chosen rows (the paper's gamma and beta cases) have ``p = m`` and
``B_l`` the masked column ``l``; the general form of the paper (mean and covariance of
``vec(B(k))``, correlations allowed) has ``p = n m`` with ``B_l`` the unit matrices in
column-major (``vec``) order. Moments come from scipy.stats, sampling from the same objects.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence
import warnings

from ccoc_ros.errors import ConfigError, DimensionError
from ccoc_ros.validation import finite_number
import numpy as np
import scipy.stats
from scipy.stats._distn_infrastructure import rv_continuous

Sampler = Callable[[np.random.Generator, int], np.ndarray]

_ALIASES = {'normal': 'norm', 'gaussian': 'norm', 'lognormal': 'lognorm', 'log_normal': 'lognorm'}
# Families with a log-concave density for the parameters checked in _is_log_concave: sums of
# independent such variables are unimodal (strong unimodality, Ibragimov 1956).
_LOG_CONCAVE = {'norm', 'gamma', 'beta', 'uniform', 'laplace', 'expon', 'logistic', 'truncnorm'}
# Families whose own moment code integrates numerically (studentized_range: a triple integral,
# minutes for one variance).
_SLOW_MOMENTS = {'studentized_range'}
_SUGGESTION = 'gamma, beta, norm, uniform, lognorm, truncnorm'


@dataclass(frozen=True)
class Distribution:
    """
    A scalar scipy.stats distribution given by name and parameters.

    Parameters
    ----------
    family : str
        Name in ``scipy.stats`` (``gamma``, ``beta``, ``norm``, ``uniform``, ``lognorm``...);
        ``normal`` and ``lognormal`` are accepted as aliases.
    params : mapping
        Keyword arguments of the family (shape parameters, ``loc``, ``scale``).

    """

    family: str
    params: Any = ()

    def __post_init__(self) -> None:
        items = self.params.items() if isinstance(self.params, Mapping) else self.params
        object.__setattr__(self, 'params', tuple(sorted((str(k), float(v)) for k, v in items)))

    @property
    def kwargs(self) -> dict[str, float]:
        """Parameters as keyword arguments of the scipy.stats family."""
        return dict(self.params)

    @classmethod
    def from_config(cls, cfg: Any, where: str) -> 'Distribution':
        """Build from ``{family: NAME, <param>: value, ...}``, validating every field."""
        if not isinstance(cfg, Mapping):
            raise ConfigError(where, f'expected a mapping with a "family" key, got {cfg!r}')
        if 'family' not in cfg:
            raise ConfigError(f'{where}.family',
                              'missing; expected a scipy.stats name such as gamma, beta, norm')
        params = {}
        for key, value in cfg.items():
            if key == 'family':
                continue
            if not isinstance(key, str) or not key.isidentifier():
                raise ConfigError(f'{where}.{key}', 'expected a parameter name (loc, scale or a '
                                  'shape parameter of the family)')
            params[key] = finite_number(value, f'{where}.{key}')
        if not isinstance(cfg['family'], str):
            raise ConfigError(f'{where}.family', f'expected the name of a scipy.stats family, got '
                              f'{cfg["family"]!r}')
        dist = cls(cfg['family'], params)
        dist.frozen(where)
        return dist

    def frozen(self, where: str = 'distribution') -> Any:
        """
        Build the frozen scipy.stats object, checking that its moments are finite.

        Raises
        ------
        ConfigError
            Unknown family, bad parameters, or infinite/undefined mean or variance.

        """
        name = _ALIASES.get(self.family.lower(), self.family.lower())
        family = getattr(scipy.stats, name, None)
        if not isinstance(family, scipy.stats.rv_continuous):
            raise ConfigError(f'{where}.family',
                              f'unknown distribution {self.family!r}; expected a continuous '
                              'scipy.stats family such as gamma, beta, norm, uniform, lognorm')
        try:
            frozen = family(**self.kwargs)
            shapes = family._parse_args(**self.kwargs)[0]   # type: ignore[attr-defined]
        except (TypeError, ValueError) as exc:
            accepted = ', '.join([*(family.shapes or '').replace(',', ' ').split(), 'loc',
                                  'scale'])
            raise ConfigError(where, f'bad parameters for {name} ({accepted}): '
                              f'{str(exc).replace("_parse_args() ", "")}') from exc
        why = _slow_reason(family, shapes)
        if why:
            raise ConfigError(f'{where}.family', f'{name} is refused: scipy has no closed form '
                              f'for {why} (seconds to minutes per call); use a family such as '
                              f'{_SUGGESTION}')
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter('always')
            try:
                mean, var = (float(v) for v in frozen.stats(moments='mv'))
            except (TypeError, ValueError, ArithmeticError) as exc:
                raise ConfigError(where, f'bad parameters for {name}: {exc}') from exc
        caught = [w for w in caught if not issubclass(
            w.category, (DeprecationWarning, PendingDeprecationWarning, FutureWarning))]
        if not (np.isfinite(mean) and np.isfinite(var)) or var < 0:
            raise ConfigError(where, f'{name}{self.kwargs} has mean {mean} and variance {var}; '
                              'a finite mean and a finite non-negative variance are required')
        if caught:
            raise ConfigError(where, f'{name}{self.kwargs}: scipy warned while computing the '
                              f'mean and variance ({" ".join(str(caught[0].message).split())})')
        return frozen

    @property
    def scipy_name(self) -> str:
        """Canonical scipy.stats name."""
        return _ALIASES.get(self.family.lower(), self.family.lower())

    @property
    def log_concave(self) -> bool:
        """Tell whether the density is known to be log-concave (hence strongly unimodal)."""
        name = self.scipy_name
        if name not in _LOG_CONCAVE:
            return False
        if name == 'gamma':
            return self.kwargs.get('a', 0.0) >= 1.0
        if name == 'beta':
            return self.kwargs.get('a', 0.0) >= 1.0 and self.kwargs.get('b', 0.0) >= 1.0
        return True


@dataclass(frozen=True)
class RandomControlMatrix:
    """
    Affine random control matrix ``B(k) = B0(k) + sum_l xi_{k,l} B_l(k)``.

    Parameters
    ----------
    offset : ndarray, shape (N, n, m)
        Deterministic part ``B0(k)``.
    basis : ndarray, shape (N, p, n, m)
        Matrices ``B_l(k)`` multiplying each random coordinate.
    mean : ndarray, shape (N, p)
        ``E[xi_k]``.
    cov : ndarray, shape (N, p, p)
        ``Cov[xi_k]``, symmetric positive semidefinite.
    samplers : tuple of callables
        ``samplers[k](rng, size)`` returns ``size`` draws of ``xi_k``, shape (size, p).
    gaussian : bool
        Every ``xi_k`` is jointly Gaussian (the exact Gaussian bound then applies).
    log_concave : bool
        Every coordinate is independent with a log-concave density, so each ``G x(k)`` is
        provably unimodal.
    description : str
        Human-readable summary.
    laws : tuple of tuple, optional
        ``laws[k][l]``: the frozen scipy.stats law of ``xi_{k,l}`` when the coordinates of
        every step are independent scalars (column multipliers), the very objects the
        samplers draw from; None otherwise (the model check of :mod:`ccoc_ros.closed_loop`
        tests observed multipliers against them).

    """

    offset: np.ndarray
    basis: np.ndarray
    mean: np.ndarray
    cov: np.ndarray
    samplers: tuple[Sampler, ...]
    gaussian: bool = False
    log_concave: bool = False
    description: str = ''
    laws: tuple[tuple[Any, ...], ...] | None = None

    def __post_init__(self) -> None:
        horizon, n, m = self.offset.shape
        p = self.basis.shape[1]
        if self.basis.shape != (horizon, p, n, m):
            raise DimensionError('random_model', f'basis shape {self.basis.shape} does not match '
                                 f'offset {self.offset.shape}')
        if self.mean.shape != (horizon, p) or self.cov.shape != (horizon, p, p):
            raise DimensionError('random_model', f'mean {self.mean.shape} / covariance '
                                 f'{self.cov.shape} do not fit N={horizon}, p={p}')
        if len(self.samplers) != horizon:
            raise DimensionError('random_model',
                                 f'{len(self.samplers)} samplers for {horizon} steps')
        if self.laws is not None and (len(self.laws) != horizon
                                      or any(len(step) != p for step in self.laws)):
            raise DimensionError('random_model', f'laws must be {horizon} steps x {p} coordinates')
        check_covariance(self.cov, 'random_model.covariance')

    @property
    def horizon(self) -> int:
        """Count the steps (N)."""
        return int(self.offset.shape[0])

    @property
    def dims(self) -> tuple[int, int, int]:
        """``(n, m, p)``: state, input and random-coordinate dimensions."""
        return int(self.offset.shape[1]), int(self.offset.shape[2]), int(self.basis.shape[1])

    def mean_matrix(self) -> np.ndarray:
        """
        Compute the expected control matrices.

        Returns
        -------
        ndarray, shape (N, n, m)

        """
        return self.offset + np.einsum('kl,klnm->knm', self.mean, self.basis)

    def sample(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """
        Draw the random coordinates of every step.

        Returns
        -------
        ndarray, shape (size, N, p)

        """
        return np.stack([s(rng, size) for s in self.samplers], axis=1)

    def matrices(self, xi: np.ndarray) -> np.ndarray:
        """
        Control matrices for given draws.

        Parameters
        ----------
        xi : ndarray, shape (size, N, p)
            Draws of the random coordinates.

        Returns
        -------
        ndarray, shape (size, N, n, m)

        """
        return self.offset[None] + np.einsum('skl,klnm->sknm', xi, self.basis)

    def matrix(self, k: int, xi: np.ndarray) -> np.ndarray:
        """
        Control matrix of step ``k`` for one draw.

        Parameters
        ----------
        k : int
            Step.
        xi : ndarray, shape (p,)
            Random coordinates of that step.

        Returns
        -------
        ndarray, shape (n, m)

        """
        return self.offset[k] + np.einsum('l,lnm->nm', xi, self.basis[k])

    def columns(self) -> np.ndarray | None:
        """
        Give the column of each coordinate when every ``B_l(k) = b_l(k) e_l^T``, else None.

        Column multipliers (the paper's cases) have this form: coordinate ``l`` scales the
        (masked) input column ``l`` and nothing else.

        Returns
        -------
        ndarray, shape (N, n, p), or None
            ``b_l(k)``: the column coordinate ``l`` multiplies at step ``k``.

        """
        _, n, m = self.offset.shape
        p = self.basis.shape[1]
        if p != m:
            return None
        cols = np.stack([self.basis[:, c, :, c] for c in range(p)], axis=2)
        rebuilt = np.zeros_like(self.basis)
        for c in range(p):
            rebuilt[:, c, :, c] = cols[:, :, c]
        return cols if np.array_equal(rebuilt, self.basis) else None

    def tail(self, start: int) -> 'RandomControlMatrix':
        """Restrict the model to steps ``start .. N-1`` (for a shrinking horizon)."""
        return RandomControlMatrix(self.offset[start:], self.basis[start:], self.mean[start:],
                                   self.cov[start:], self.samplers[start:], self.gaussian,
                                   self.log_concave, self.description,
                                   None if self.laws is None else self.laws[start:])


def _slow_reason(family: Any, shapes: tuple[Any, ...]) -> str:
    """
    Say what scipy would compute numerically, slowly, for this family ('' if nothing).

    The mean and variance are closed-form when the family's ``_stats`` gives both for these
    shape parameters, or its ``_munp`` is its own (except :data:`_SLOW_MOMENTS`); sampling is
    direct when the family has its own ``_rvs`` or ``_ppf`` (otherwise scipy inverts the cdf
    numerically for every draw).
    """
    cls = type(family)
    moments = False
    if cls._stats is not rv_continuous._stats:
        try:
            with warnings.catch_warnings(), np.errstate(all='ignore'):
                warnings.simplefilter('ignore')
                if family._argcheck(*shapes):
                    stats = (family._stats(*shapes, moments='mv') if family._stats_has_moments
                             else family._stats(*shapes))
                    moments = stats[0] is not None and stats[1] is not None
                else:
                    moments = True      # refused below for its parameters, quickly
        except (TypeError, ValueError, ArithmeticError):
            moments = True              # ditto: stats() reports the bad parameters
    if not moments and cls._munp is not rv_continuous._munp:
        moments = family.name not in _SLOW_MOMENTS
    if not moments:
        return 'its mean and variance, which it would integrate numerically'
    if cls._rvs is rv_continuous._rvs and cls._ppf is rv_continuous._ppf:
        return 'its quantile function, which it would invert numerically for every draw'
    return ''


def check_covariance(cov: np.ndarray, where: str) -> None:
    if not np.all(np.isfinite(cov)):
        raise ConfigError(where, 'entries must be finite')
    if not np.allclose(cov, np.swapaxes(cov, -1, -2), atol=1e-12, rtol=1e-9):
        raise ConfigError(where, 'must be symmetric')
    for k, c in enumerate(np.atleast_3d(cov) if cov.ndim == 3 else [cov]):
        if c.size and np.linalg.eigvalsh(c).min() < -1e-10 * max(1.0, np.abs(c).max()):
            raise ConfigError(where, f'step {k}: must be positive semidefinite '
                              '(a variance cannot be negative)')


def _scalar_sampler(frozen: Sequence[Any]) -> Sampler:
    """Sampler drawing each coordinate independently from its frozen distribution."""
    same = all(f is frozen[0] for f in frozen)

    def sample(rng: np.random.Generator, size: int) -> np.ndarray:
        if same:
            return np.asarray(frozen[0].rvs(size=(size, len(frozen)), random_state=rng), float)
        return np.stack([np.asarray(f.rvs(size=size, random_state=rng), float) for f in frozen], 1)

    return sample


def column_multipliers(nominal: np.ndarray, rows: Sequence[int],
                       distributions: Sequence[Sequence[Distribution]]) -> RandomControlMatrix:
    """
    Column ``i`` of the chosen rows of ``B(k)`` multiplied by an independent random scalar.

    Parameters
    ----------
    nominal : ndarray, shape (N, n, m)
        Nominal control matrices.
    rows : sequence of int
        Rows that are multiplied (e.g. ``[0, 1, 2]``: positions only, the paper's gamma case).
    distributions : sequence, shape (N, m)
        Distribution of the multiplier of each column at each step.

    Returns
    -------
    RandomControlMatrix
        With ``p = m``.

    """
    nominal = np.asarray(nominal, dtype=float)
    horizon, n, m = nominal.shape
    rows = list(rows)
    if not rows or any(not isinstance(r, (int, np.integer)) or not 0 <= r < n for r in rows):
        raise ConfigError(
            'random_model.rows',
            f'expected a non-empty list of row indices in [0, {n - 1}], got {rows}')
    if len(distributions) != horizon or any(len(d) != m for d in distributions):
        raise DimensionError('random_model.distribution',
                             f'expected {horizon} steps x {m} columns of distributions')
    mask = np.zeros((n, 1))
    mask[rows] = 1.0
    offset = nominal * (1.0 - mask)
    basis = np.zeros((horizon, m, n, m))
    mean = np.zeros((horizon, m))
    cov = np.zeros((horizon, m, m))
    samplers = []
    laws = []
    cache: dict[Distribution, tuple[Any, float, float]] = {}
    for k in range(horizon):
        frozen = []
        for i, dist in enumerate(distributions[k]):
            if dist not in cache:
                f = dist.frozen(f'random_model.distribution[step {k}, column {i}]')
                cache[dist] = (f, *(float(v) for v in f.stats(moments='mv')))
            f, mean[k, i], cov[k, i, i] = cache[dist]
            frozen.append(f)
            basis[k, i, :, i] = nominal[k, :, i] * mask[:, 0]
        samplers.append(_scalar_sampler(frozen))
        laws.append(tuple(frozen))
    flat = [d for step in distributions for d in step]
    return RandomControlMatrix(
        offset, basis, mean, cov, tuple(samplers),
        gaussian=all(d.scipy_name == 'norm' for d in flat),
        log_concave=all(d.log_concave for d in flat),
        description=f'column multipliers on rows {rows}: ' + ', '.join(sorted({
            f'{d.scipy_name}({", ".join(f"{k}={v:g}" for k, v in d.params)})' for d in flat})),
        laws=tuple(laws))


def covariance_model(mean_matrix: np.ndarray, covariance: np.ndarray) -> RandomControlMatrix:
    """
    General form: ``vec(B(k))`` Gaussian with given mean and covariance (column-major ``vec``).

    Parameters
    ----------
    mean_matrix : ndarray, shape (N, n, m)
        ``E[B(k)]``.
    covariance : ndarray, shape (N, n m, n m)
        ``Cov[vec(B(k))]``; correlations between any entries allowed.

    Returns
    -------
    RandomControlMatrix
        With ``p = n m``; Monte Carlo samples are multivariate normal.

    """
    mean_matrix = np.asarray(mean_matrix, dtype=float)
    covariance = np.asarray(covariance, dtype=float)
    horizon, n, m = mean_matrix.shape
    p = n * m
    if covariance.shape != (horizon, p, p):
        raise DimensionError(
            'random_model.covariance',
            f'expected shape ({horizon}, {p}, {p}) (or ({p}, {p})), got {covariance.shape}')
    check_covariance(covariance, 'random_model.covariance')
    basis = np.zeros((horizon, p, n, m))
    for col in range(m):
        for row in range(n):
            basis[:, col * n + row, row, col] = 1.0
    mean = mean_matrix.transpose(0, 2, 1).reshape(horizon, p)
    samplers = []
    for k in range(horizon):
        factor = psd_factor(covariance[k])
        mu = mean[k].copy()

        def sample(rng: np.random.Generator, size: int, mu: np.ndarray = mu,
                   factor: np.ndarray = factor) -> np.ndarray:
            return mu + rng.standard_normal((size, factor.shape[0])) @ factor

        samplers.append(sample)
    return RandomControlMatrix(
        np.zeros_like(mean_matrix),
        basis,
        mean,
        covariance,
        tuple(samplers),
        gaussian=True,
        log_concave=True,
        description='Gaussian vec(B(k)) with full covariance')


def psd_factor(cov: np.ndarray) -> np.ndarray:
    """
    Factor of a positive semidefinite matrix.

    Parameters
    ----------
    cov : ndarray, shape (p, p)
        Symmetric positive semidefinite matrix.

    Returns
    -------
    ndarray, shape (p, p)
        ``R`` with ``R.T @ R == cov``.

    """
    w, v = np.linalg.eigh(np.asarray(cov, dtype=float))
    return (v * np.sqrt(np.clip(w, 0.0, None))).T
