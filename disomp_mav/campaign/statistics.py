"""The one place that tests differences: a sample's mean and 95% interval, and Welch's and
the paired t-test of two planners' results (campaign and benchmark alike)."""

from __future__ import annotations

import math
import warnings

import numpy as np



def statistics(values: list[float]) -> dict:
    """Mean, sample standard deviation and a 95% confidence interval of the mean (Student t).
    One value has no spread and no interval (None), and no value no mean either."""
    a = np.asarray(values, dtype=float)
    n = len(a)
    if n < 2:
        return {"mean": float(a.mean()) if n else None, "std": None, "ci95": None, "n": n}
    mean = float(a.mean())
    std = float(a.std(ddof=1))
    half = _t95(n - 1) * std / math.sqrt(n)
    return {"mean": mean, "std": std, "ci95": [mean - half, mean + half], "n": n}


def _t95(dof: int) -> float:
    """Two-sided 95% quantile of Student's t."""
    from scipy.stats import t

    return float(t.ppf(0.975, dof))


def welch(a, b) -> dict:
    """Welch's t-test of mean(a) - mean(b): the difference, its 95% interval, the p-value."""
    from scipy import stats as _stats  # imported here: it takes a second, which every command would pay

    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    diff = float(a.mean() - b.mean())
    if a.var() == 0.0 and b.var() == 0.0:  # two constant samples: scipy has no answer
        return {"diff": diff, "ci95": [diff, diff], "p": 1.0 if diff == 0.0 else 0.0}
    with warnings.catch_warnings():
        # a constant sample (the lawnmower on Table 1's straight tracks) makes scipy warn of
        # precision loss in its moments; the test is then the one-sample t-test, and exact
        warnings.filterwarnings("ignore", "Precision loss occurred", RuntimeWarning)
        res = _stats.ttest_ind(a, b, equal_var=False)
        ci = res.confidence_interval(0.95)
    return {"diff": diff, "ci95": [float(ci.low), float(ci.high)], "p": float(res.pvalue)}


def paired(a, b) -> dict:
    """The paired t-test of mean(a - b), a[i] and b[i] being one mission: the difference, its
    95% interval, the p-value."""
    from scipy import stats as _stats

    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape or not len(a):
        raise ValueError(f"paired samples must match and not be empty: {len(a)} and {len(b)}")
    d = a - b
    diff = float(d.mean())
    if d.var() == 0.0:  # the same difference on every mission: no spread to test against
        return {"diff": diff, "ci95": [diff, diff], "p": 1.0 if diff == 0.0 else 0.0}
    res = _stats.ttest_rel(a, b)
    ci = res.confidence_interval(0.95)
    return {"diff": diff, "ci95": [float(ci.low), float(ci.high)], "p": float(res.pvalue)}
