"""Statistics and table helpers against closed forms and scipy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps

from proact.experiments.common import (
    bootstrap_ci,
    describe,
    fmt,
    markdown_table,
    paired_reduction,
    paired_saved,
    pct,
)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=2, max_size=40))
def test_describe_matches_numpy_and_the_scipy_t_interval(xs: list[float]) -> None:
    s = describe(xs)
    a = np.asarray(xs)
    assert s.n == len(xs) and s.n_missing == 0
    assert s.mean == pytest.approx(a.mean(), abs=1e-9)
    assert s.std == pytest.approx(a.std(ddof=1), abs=1e-9)
    assert (s.min, s.max) == (a.min(), a.max())
    if a.std() > 1e-9:
        lo, hi = sps.t.interval(0.95, len(a) - 1, loc=a.mean(), scale=sps.sem(a))
        assert (s.ci_lo, s.ci_hi) == (pytest.approx(lo), pytest.approx(hi))


def test_describe_drops_nan_and_counts_it() -> None:
    s = describe([1.0, float("nan"), 3.0])
    assert (s.n, s.n_missing, s.mean) == (2, 1, 2.0)
    # t_{0.975,1} = 12.706; std = sqrt(2); half width = 12.706 * sqrt(2) / sqrt(2)
    assert s.ci_hi - s.mean == pytest.approx(12.7062047, rel=1e-6)


def test_describe_of_one_or_no_value() -> None:
    one = describe([5.0])
    assert one.mean == 5.0 and math.isnan(one.std) and math.isnan(one.ci_lo)
    none = describe([float("nan")])
    assert none.n == 0 and none.n_missing == 1 and math.isnan(none.mean)


def test_bootstrap_interval_of_the_mean_is_close_to_the_t_interval() -> None:
    """For a large normal sample the percentile bootstrap of the mean ~ the t interval."""
    x = np.random.default_rng(0).normal(10.0, 2.0, 400)
    lo, hi = bootstrap_ci(np.mean, x, np.random.default_rng(1), n_boot=3000)
    s = describe(x)
    assert lo == pytest.approx(s.ci_lo, abs=0.05) and hi == pytest.approx(s.ci_hi, abs=0.05)
    assert lo < x.mean() < hi


def test_bootstrap_is_reproducible_and_keeps_rows_paired() -> None:
    """Rows are resampled whole: a statistic of a column difference sees paired rows."""
    rows = np.column_stack([np.arange(10.0), np.arange(10.0) + 3.0])
    a = bootstrap_ci(lambda r: float(np.mean(r[:, 1] - r[:, 0])), rows, np.random.default_rng(2))
    b = bootstrap_ci(lambda r: float(np.mean(r[:, 1] - r[:, 0])), rows, np.random.default_rng(2))
    assert a == b == (pytest.approx(3.0), pytest.approx(3.0))


def test_table_cells() -> None:
    assert fmt(float("nan")) == "-" and fmt(1.23456, 3) == "1.235" and fmt(True) == "yes"
    md = markdown_table(["a", "b"], [[1, 2.5]])
    assert md.splitlines() == ["| a | b |", "|---|---|", "| 1 | 2.50 |"]


def test_paired_statistics_closed_form() -> None:
    """Baseline 80 and 100 s, the other condition 60 and 90 s: it saves 1 - 75/90 of the
    mean time and 15 s per unit; percentages print with one decimal, '-' when not finite."""
    x = np.array([[80.0, 60.0], [100.0, 90.0]])
    assert paired_reduction(x) == pytest.approx(1.0 - 75.0 / 90.0)
    assert paired_saved(x) == pytest.approx(15.0)
    assert pct(0.1234) == "12.3" and pct(float("nan")) == "-"
