"""toolkit.pictures.plots: histograms and scatter charts drawn with Pillow."""

import numpy as np

from toolkit.pictures import histogram, scatter
from toolkit.pictures.plots import nice_ticks

BAR = np.array([70, 110, 170])


def test_histogram_bar_heights_follow_the_counts():
    values = np.r_[np.zeros(90), np.ones(10), np.nan, np.inf]  # non-finite values are dropped
    img = histogram(values, bins=2, value_range=(0.0, 1.0), width=200, height=150)
    assert img.shape == (150, 200, 3) and img.dtype == np.uint8
    bar = np.abs(img.astype(int) - BAR).sum(axis=2) < 10
    cols = bar.sum(axis=0)  # bar pixels per column; the plot spans the columns that have any
    xs = np.flatnonzero(cols)
    mid = (xs[0] + xs[-1]) // 2
    left, right = cols[:mid].max(), cols[mid + 2 :].max()
    assert left > 5 * right > 0  # 90 vs 10 values


def test_histogram_of_constant_values_still_draws():
    img = histogram(np.full(5, 3.0))
    assert (np.abs(img.astype(int) - BAR).sum(axis=2) < 10).any()


def test_scatter_highlights_one_point():
    img = scatter([(0, 1), (1, 0.5), (2, 0.2)], ["a", "b", "c"], highlight=1, width=300, height=200)
    red = np.abs(img.astype(int) - np.array([200, 60, 40])).sum(axis=2) < 10
    assert img.shape == (200, 300, 3) and red.sum() > 20


def test_nice_ticks():
    assert nice_ticks(0.0, 1.0, 5) == [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    assert nice_ticks(-0.3, 0.3, 3)[0] >= -0.3 and nice_ticks(2.0, 2.0) == [2.0]
