"""Navigation metrics of the paper ("Evaluation metrics")."""

from __future__ import annotations

import math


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
