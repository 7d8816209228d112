"""Interval estimates over a few seeds (Agarwal et al., NeurIPS 2021, "Deep RL at the edge of the
statistical precipice"): interquartile mean, stratified bootstrap confidence intervals,
probability of improvement and performance profiles.

Scores come in strata: one array of per-run (per-session) scores per task (env). A trial is
one task, so its strata are a single array; the functions take several so that comparisons
over a suite of envs resample each env's runs separately, as the paper does.

Plain numpy (scipy and the paper's `rliable` package are not dependencies of the lab): the
bootstrap draws `reps` resamples of each stratum with replacement from a seeded generator, so
the same scores always give the same interval, and reads the interval off the resampled
statistics by the percentile method. Non-finite scores (a metric undefined for a session) are
left out of their stratum.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

REPS = 2000  # bootstrap resamples; the paper's library uses the same default
CONFIDENCE = 0.95
SEED = 0

Strata = Sequence[Sequence[float] | np.ndarray]


def _clean(strata: Strata) -> list[np.ndarray]:
    """Each stratum as a float array of its finite scores; empty strata dropped."""
    arrays = [np.asarray(s, dtype=float).ravel() for s in strata]
    return [a[np.isfinite(a)] for a in arrays if np.isfinite(a).any()]


def _iqm_rows(x: np.ndarray) -> np.ndarray:
    """IQM of each row of x (rows, n): sorted, floor(n/4) dropped at each end, mean of the rest."""
    n = x.shape[-1]
    cut = n // 4
    return np.sort(x, axis=-1)[..., cut:n - cut].mean(axis=-1)


def iqm(scores: Sequence[float] | np.ndarray) -> float:
    """Interquartile mean: the mean of the middle half of the scores.

    With n scores, the floor(n/4) lowest and the floor(n/4) highest are left out (scipy's
    trim_mean at 0.25, as the paper's library computes it): n = 4 gives the mean of the
    middle two; fewer than 4 scores give their mean. nan when no score is finite.
    """
    clean = _clean([scores])
    return float(_iqm_rows(clean[0])) if clean else float("nan")


def _resample(strata: list[np.ndarray], reps: int, rng: np.random.Generator) -> list[np.ndarray]:
    """`reps` bootstrap resamples of every stratum: (reps, n_m) arrays, drawn within each stratum."""
    return [s[rng.integers(0, s.size, size=(reps, s.size))] for s in strata]


def _percentile_interval(values: np.ndarray, confidence: float) -> tuple[float, float]:
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(values, [tail, 1.0 - tail], axis=0)
    return float(low), float(high)


def pooled_iqm(samples: list[np.ndarray]) -> np.ndarray:
    """The IQM of the scores of all strata together, per resample: (reps,) from (reps, n_m) arrays."""
    return _iqm_rows(np.concatenate(samples, axis=-1))


def bootstrap_interval(strata: Strata, statistic: Callable[[list[np.ndarray]], np.ndarray] = pooled_iqm,
                       confidence: float = CONFIDENCE, reps: int = REPS,
                       seed: int = SEED) -> tuple[float, float]:
    """Stratified bootstrap (percentile) interval of `statistic` over the strata's scores.

    `statistic` maps the list of (reps, n_m) resampled strata to (reps,) values; the default is
    the IQM of all scores together. (nan, nan) when any stratum has fewer than two finite
    scores: one run says nothing about the spread of runs.
    """
    clean = _clean(strata)
    if not clean or len(clean) != len(strata) or min(s.size for s in clean) < 2:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    return _percentile_interval(statistic(_resample(clean, reps, rng)), confidence)


def iqm_interval(scores: Sequence[float] | np.ndarray, confidence: float = CONFIDENCE, reps: int = REPS,
                 seed: int = SEED) -> tuple[float, float, float]:
    """(IQM, low, high) of one task's run scores: the point IQM and its bootstrap interval."""
    low, high = bootstrap_interval([scores], confidence=confidence, reps=reps, seed=seed)
    return iqm(scores), low, high


def _improvement_rows(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Mann-Whitney P(X > Y) per row: x (rows, n), y (rows, k); a tie counts one half."""
    diff = x[..., :, None] - y[..., None, :]
    return ((diff > 0) + 0.5 * (diff == 0)).mean(axis=(-2, -1))


def probability_of_improvement(x_strata: Strata, y_strata: Strata) -> float:
    """P(X > Y): for each task, the chance that a run of X scores above a run of Y (ties count
    one half), averaged over tasks. 0.5 when neither is better; nan without scores."""
    x, y = _clean(x_strata), _clean(y_strata)
    if not x or len(x) != len(y) or len(x) != len(x_strata) or len(y) != len(y_strata):
        return float("nan")
    return float(np.mean([_improvement_rows(a, b) for a, b in zip(x, y)]))


def improvement_interval(x_strata: Strata, y_strata: Strata, confidence: float = CONFIDENCE,
                         reps: int = REPS, seed: int = SEED) -> tuple[float, float, float]:
    """(P(X > Y), low, high): the runs of X and of Y are resampled independently within each task."""
    point = probability_of_improvement(x_strata, y_strata)
    x, y = _clean(x_strata), _clean(y_strata)
    if not np.isfinite(point) or min(s.size for s in (*x, *y)) < 2:
        return point, float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    xs, ys = _resample(x, reps, rng), _resample(y, reps, rng)
    values = np.mean([_improvement_rows(a, b) for a, b in zip(xs, ys)], axis=0)
    return (point, *_percentile_interval(values, confidence))


def _fraction_above(scores: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """Fraction of scores (rows, n) above each tau: (rows, len(taus))."""
    return (scores[..., None, :] > taus[:, None]).mean(axis=-1)


def performance_profile(strata: Strata, taus: Sequence[float] | np.ndarray, confidence: float = CONFIDENCE,
                        reps: int = REPS, seed: int = SEED) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The score distribution: at each threshold tau, the fraction of runs scoring above it,
    averaged over tasks, with a stratified bootstrap band (nan without two runs per task).

    Returns (fraction, low, high), each of len(taus). Runs of different envs are only
    comparable on one axis when their scores are normalised first (e.g. strength / max).
    """
    taus = np.asarray(taus, dtype=float)
    clean = _clean(strata)
    if not clean:
        nans = np.full(taus.shape, np.nan)
        return nans, nans, nans
    point = np.mean([_fraction_above(s, taus) for s in clean], axis=0)
    if min(s.size for s in clean) < 2:
        return point, np.full(taus.shape, np.nan), np.full(taus.shape, np.nan)
    rng = np.random.default_rng(seed)
    values = np.mean([_fraction_above(s, taus) for s in _resample(clean, reps, rng)], axis=0)
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(values, [tail, 1.0 - tail], axis=0)
    return point, low, high
