import numpy as np
import pandas as pd
import pytest
from scipy.stats import binomtest

from stepcast.intervals import (
    MIN_BLOCKS,
    compare,
    correlation_interval,
    difference_interval,
    mean_interval,
    ratio_interval,
    share_interval,
    time_blocks,
)


def test_time_blocks_are_spans_of_one_session():
    steps = pd.DataFrame(
        {
            "robot": ["a"] * 4 + ["b"] * 2,
            "session": ["s"] * 6,
            "time": [0.0, 19.9, 20.0, 41.0, 0.0, 25.0],
        }
    )
    blocks = time_blocks(steps, seconds=20.0)
    assert blocks[0] == blocks[1] != blocks[2] != blocks[3]
    assert len(set(blocks)) == 5  # robot b's spans are its own
    reversed_ = time_blocks(steps.iloc[::-1], 20.0)[::-1]  # any row order: the same spans
    assert (pd.factorize(reversed_)[0] == blocks).all()


def test_the_mean_interval_covers_the_mean_at_about_the_level(rng):
    """Independent blocks of i.i.d. values: the interval holds the true mean about 95 % of the
    time (200 draws: at least 88 %, a binomial 1-in-1000 lower bound for 95 %)."""
    covered = 0
    for _ in range(200):
        values = rng.normal(1.0, 0.5, 400)
        estimate, low, high = mean_interval(values, np.arange(400) // 10)
        assert estimate == pytest.approx(values.mean(), abs=1e-12)
        covered += low <= 1.0 <= high
    assert covered >= 0.88 * 200


def test_blocks_widen_the_interval_of_correlated_steps(rng):
    """Steps that come in runs (a stumble spoils a span): resampling single steps would claim
    a precision the data do not have; spans of them do not."""
    values = np.repeat(rng.normal(0, 1, 40), 25)
    _, low1, high1 = mean_interval(values, np.arange(1000))
    _, low25, high25 = mean_interval(values, np.arange(1000) // 25)
    assert (high25 - low25) > 3 * (high1 - low1)


def test_paired_difference_ratio_and_the_verdict(rng):
    base = rng.normal(2.0, 0.5, 500)
    blocks = np.arange(500) // 20
    better = base - 0.3 + rng.normal(0, 0.05, 500)
    d, low, high = difference_interval(better, base, blocks)
    assert d == pytest.approx(-0.3, abs=0.02) and high < 0
    assert compare(low, high) == "beats" and compare(-high, -low) == "loses"
    assert compare(-0.1, 0.1) == "tie" and compare(np.nan, np.nan) == "tie"
    assert compare(0.1, 0.2, lower_is_better=False) == "beats"
    r, low, high = ratio_interval(better, base, blocks)
    assert r == pytest.approx(better.mean() / base.mean()) and low < r < high
    # NaN steps are left out of both
    a, b = better.copy(), base.copy()
    a[:10] = np.nan
    assert difference_interval(a, b, blocks)[0] == pytest.approx(np.mean(a[10:] - b[10:]))


def test_too_few_blocks_give_no_interval():
    estimate, low, high = mean_interval(np.arange(10.0), np.arange(10) // 5)  # two blocks
    assert estimate == 4.5 and np.isnan(low) and np.isnan(high) and MIN_BLOCKS > 2
    assert np.isnan(mean_interval(np.array([]), np.array([], dtype=int))[0])


def test_same_errors_same_interval_bits(rng):
    values, blocks = rng.normal(0, 1, 300), np.arange(300) // 10
    assert mean_interval(values, blocks) == mean_interval(values.copy(), blocks.copy())


def test_share_and_correlation_intervals():
    ci = binomtest(69, 100).proportion_ci(0.95, method="exact")
    assert share_interval(69, 100) == (0.69, ci.low, ci.high)
    assert share_interval(100, 100)[1] == pytest.approx(0.9638, abs=1e-4)
    r, low, high = correlation_interval(0.241, 3000)
    assert r == 0.241 and low < 0.241 < high and high - low == pytest.approx(0.067, abs=0.002)
