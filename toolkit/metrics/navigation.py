"""Navigation metrics of the paper ("Evaluation metrics")."""

from __future__ import annotations


def spl(success: bool, geodesic: float, path_length: float) -> float:
    """Success weighted by path length of one run (eq. 25): S * l / max(p, l), l the geodesic distance."""
    if not success:
        return 0.0
    if geodesic <= 0:
        raise ValueError(f"the geodesic distance must be positive, got {geodesic}")
    return geodesic / max(path_length, geodesic)
