"""95 % intervals for the report's numbers, and the rule that turns a paired interval into a verdict.

Neighbouring steps of a walk are not independent (a stumble spoils several), so a mean over steps
gets its interval from a block bootstrap: the steps are cut into contiguous spans of
``BLOCK_SECONDS`` of one session, and whole spans are resampled. Two models on the same steps are
compared on their per-step difference, resampled the same way (paired). Planning targets are
independent: a hit share gets the exact binomial (Clopper-Pearson) interval. Fewer than
``MIN_BLOCKS`` spans give no interval (NaN), and a comparison without one is a tie. Resampling draws from
one fixed seed, so the same errors give the same interval bits.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd
from numpy.typing import NDArray

LEVEL = 0.95
BLOCK_SECONDS = 20.0  # [s]: a span of walking whose steps are resampled together
RESAMPLES = 2000
#: fewer blocks than this give no interval: a bootstrap of two or three spans says nothing
MIN_BLOCKS = 5
_SEED = 20100619  # the bootstrap's own seed: intervals are a function of the errors alone

Interval = tuple[float, float, float]  # estimate, low, high


def time_blocks(steps: pd.DataFrame, seconds: float = BLOCK_SECONDS) -> NDArray[np.int64]:
    """Per row of a steps table (any order), the id of its span: ``seconds`` of one session."""
    session = steps["robot"].astype(str) + "/" + steps["session"].astype(str)
    t = steps["time"].to_numpy(dtype=float)
    start = steps.assign(_t=t).groupby(session)["_t"].transform("min").to_numpy()
    span = np.floor((t - start) / seconds).astype(np.int64)
    return pd.Series(list(zip(session, span, strict=True))).factorize()[0]


def _bootstrap(
    values: NDArray[np.float64],
    blocks: NDArray[np.int64],
    statistic: Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]],
) -> Interval:
    """``statistic(sums (r, k), counts (r,))`` on the data and on block resamples of it."""
    if len(blocks) == 0:
        return (np.nan, np.nan, np.nan)
    values = np.asarray(values, dtype=float).reshape(len(blocks), -1)
    ok = np.isfinite(values).all(axis=1)
    if not ok.any():
        return (np.nan, np.nan, np.nan)
    _, block = np.unique(np.asarray(blocks)[ok], return_inverse=True)
    n = int(block.max()) + 1
    sums = np.zeros((n, values.shape[1]))
    np.add.at(sums, block, values[ok])
    counts = np.bincount(block, minlength=n).astype(float)
    estimate = float(statistic(sums.sum(axis=0)[None], counts.sum()[None])[0])
    if n < MIN_BLOCKS:
        return (estimate, np.nan, np.nan)
    rng = np.random.default_rng(_SEED)
    draws = rng.integers(0, n, size=(RESAMPLES, n))
    weights = np.zeros((RESAMPLES, n))
    np.add.at(weights, (np.arange(RESAMPLES)[:, None], draws), 1.0)
    resampled = statistic(weights @ sums, weights @ counts)
    low, high = np.quantile(resampled, [(1 - LEVEL) / 2, (1 + LEVEL) / 2])
    return (estimate, float(low), float(high))


def mean_interval(values: NDArray[np.float64], blocks: NDArray[np.int64]) -> Interval:
    """The mean of ``values`` (one per step) with its block-bootstrap interval; NaN left out."""
    return _bootstrap(values, blocks, lambda s, c: s[:, 0] / c)


def difference_interval(
    a: NDArray[np.float64], b: NDArray[np.float64], blocks: NDArray[np.int64]
) -> Interval:
    """mean(a - b) over the steps both have, with the paired block-bootstrap interval."""
    return mean_interval(np.asarray(a, dtype=float) - np.asarray(b, dtype=float), blocks)


def ratio_interval(
    a: NDArray[np.float64], b: NDArray[np.float64], blocks: NDArray[np.int64]
) -> Interval:
    """mean(a) / mean(b) over the rows both have, with the paired block-bootstrap interval."""
    return _bootstrap(np.column_stack([a, b]), blocks, lambda s, c: s[:, 0] / s[:, 1])


def share_interval(hits: int, n: int) -> Interval:
    """A share of independent tries with its exact (Clopper-Pearson) binomial interval."""
    from scipy.stats import binomtest

    if n == 0:
        return (np.nan, np.nan, np.nan)
    ci = binomtest(int(hits), int(n)).proportion_ci(LEVEL, method="exact")
    return (hits / n, float(ci.low), float(ci.high))


def correlation_interval(r: float, n: int) -> Interval:
    """Pearson's r with the Fisher-z interval (independent pairs assumed)."""
    if n <= 3 or not np.isfinite(r):
        return (r, np.nan, np.nan)
    z, half = np.arctanh(np.clip(r, -1 + 1e-15, 1 - 1e-15)), 1.959964 / np.sqrt(n - 3)
    return (float(r), float(np.tanh(z - half)), float(np.tanh(z + half)))


def compare(low: float, high: float, lower_is_better: bool = True) -> str:
    """The verdict of a difference A - B from its interval: ``"beats"`` (A is better) only when
    the interval excludes 0 on A's side, ``"loses"`` when it excludes 0 on B's, else ``"tie"``."""
    if not (np.isfinite(low) and np.isfinite(high)):
        return "tie"
    better, worse = (high < 0, low > 0) if lower_is_better else (low > 0, high < 0)
    return "beats" if better else "loses" if worse else "tie"


__all__ = [
    "BLOCK_SECONDS",
    "LEVEL",
    "compare",
    "correlation_interval",
    "difference_interval",
    "mean_interval",
    "ratio_interval",
    "share_interval",
    "time_blocks",
]
