"""Navigation metrics of the paper ("Evaluation metrics")."""

from __future__ import annotations

import math

import numpy as np


def spl(success: bool, geodesic: float, path_length: float) -> float:
    """Success weighted by path length of one run (eq. 25): S * l / max(p, l), l the geodesic distance."""
    if not success:
        return 0.0
    if geodesic <= 0:
        raise ValueError(f"the geodesic distance must be positive, got {geodesic}")
    return geodesic / max(path_length, geodesic)


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval (95 % by default) of a binomial rate: honest at 0 / n and n / n, where the
    normal approximation collapses to a point."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def bootstrap_mean_interval(values, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile-bootstrap interval of a mean (SPL, ATE: not binomial, so no Wilson interval); seeded, so a
    report is reproducible. One value (or none) gives the degenerate interval at it."""
    x = np.asarray(values, float)
    if len(x) < 2:
        m = float(x.mean()) if len(x) else 0.0
        return m, m
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, len(x), (n_boot, len(x)))].mean(1)
    a = (1 - level) / 2
    return float(np.quantile(means, a)), float(np.quantile(means, 1 - a))


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value from the discordant pairs: runs where only A / only B succeeded
    (binomial test of only_a against n = only_a + only_b at p = 0.5). No discordant pair: p = 1."""
    n = only_a + only_b
    if n == 0:
        return 1.0
    from scipy.stats import binom

    return float(min(1.0, 2 * binom.cdf(min(only_a, only_b), n, 0.5)))


def paired_bootstrap(a, b, n_boot: int = 2000, level: float = 0.95, seed: int = 0) -> dict:
    """Mean of the paired differences b - a with its percentile-bootstrap interval and a two-sided p-value
    (twice the share of resampled means on the far side of 0)."""
    d = np.asarray(b, float) - np.asarray(a, float)
    if len(d) == 0:
        return {"mean": 0.0, "ci95": [0.0, 0.0], "p": 1.0}
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, len(d), (n_boot, len(d)))].mean(1)
    lo, hi = np.quantile(means, [(1 - level) / 2, 1 - (1 - level) / 2])
    p = 1.0 if np.all(d == 0) else float(min(1.0, 2 * min((means <= 0).mean(), (means >= 0).mean())))
    return {"mean": float(d.mean()), "ci95": [float(lo), float(hi)], "p": p}
