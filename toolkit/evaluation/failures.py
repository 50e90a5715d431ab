"""Failure analysis: why and where the runs of each method that did not succeed ended."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

import numpy as np

from toolkit.evaluation.collisions import collision_summary

REASONS = ("collision", "tracking_failure", "timeout", "no_path", "not_initialized")
LAST_FRAMES = 3  # frames before the end whose feature counts describe what the camera saw


def failure_breakdown(
    rows: list[dict], th_points: int, collision_geometry: Callable[[dict], dict] | None = None
) -> dict:
    """Per reason: runs, share of all runs, median step and path length at the end, the mode the last step
    ran in (most common), and the median share of the last LAST_FRAMES frames with fewer than
    ``th_points`` ORB features (the featureless share before a tracking failure). With
    ``collision_geometry`` (a row -> :meth:`toolkit.evaluation.collisions.CollisionGeometry.of_run`),
    collisions also count contacts outside the view and obstacles the camera had seen before."""
    n = len(rows)
    out = {}
    for reason in REASONS:
        failed = [r for r in rows if r["outcome"] == reason]
        if not failed:
            continue
        last_modes = Counter((r.get("modes") or [""])[-1] or "-" for r in failed)

        def sparse_of(runs):
            return [
                float(np.mean(np.asarray(r["features"][-LAST_FRAMES:]) < th_points)) for r in runs if r.get("features")
            ]

        sparse = sparse_of(failed)
        by_scene = {s: sparse_of([r for r in failed if r["scene"] == s]) for s in sorted({r["scene"] for r in failed})}
        out[reason] = {
            "runs": len(failed),
            "share": round(len(failed) / n, 4),
            "median_step": float(np.median([r["steps"] for r in failed])),
            "median_path_m": round(float(np.median([r["path_length"] for r in failed])), 2),
            "last_mode": last_modes.most_common(1)[0][0],
            "sparse_view_share": round(float(np.median(sparse)), 2) if sparse else None,
            "scenes": dict(sorted(Counter(r["scene"] for r in failed).items())),
            "sparse_view_share_per_scene": {s: round(float(np.median(v)), 2) for s, v in by_scene.items() if v},
        }
        if reason == "collision" and collision_geometry is not None and all(r.get("trajectory") for r in failed):
            out[reason]["contact"] = collision_summary([collision_geometry(r) for r in failed])
    return out


def failures_markdown(breakdown: dict[str, dict], th_points: int) -> str:
    """The failure table of results.md."""
    lines = [
        "## Failures\n",
        "| Method | reason | runs | share | median step | median path m | last mode | sparse views before | "
        "per scene |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for method, reasons in breakdown.items():
        for reason, f in reasons.items():
            sparse = "-" if f["sparse_view_share"] is None else f"{f['sparse_view_share']:.2f}"
            scenes = " ".join(f"{s[-3:]}:{c}" for s, c in f["scenes"].items())
            lines.append(
                f"| {method} | {reason} | {f['runs']} | {f['share']:.2f} | {f['median_step']:.0f} | "
                f"{f['median_path_m']:.2f} | {f['last_mode']} | {sparse} | {scenes} |"
            )
    contacts = [(m, r["collision"]["contact"]) for m, r in breakdown.items() if "contact" in r.get("collision", {})]
    if contacts:
        lines += [
            "\nCollisions by where the obstacle was: outside the 57 deg view at contact, and in the camera's view at "
            "an earlier step (ground-truth line of sight; `toolkit/evaluation/collisions.py`):\n",
            "| Method | collisions | outside the view | seen before | both | median steps since seen |",
            "|---|---|---|---|---|---|",
        ]
        for method, c in contacts:
            since = "-" if c["median_steps_since_in_view"] is None else f"{c['median_steps_since_in_view']:.0f}"
            lines.append(
                f"| {method} | {breakdown[method]['collision']['runs']} | {c['outside_view']} | {c['seen_before']} | "
                f"{c['outside_view_seen_before']} | {since} |"
            )
    lines.append(
        f"\n'sparse views before': median share of the last {LAST_FRAMES} frames with fewer than Th_points = "
        f"{th_points} ORB features (1.00: the camera saw a featureless view; low: the SLAM lost a textured view). "
        "'-': runs recorded before feature counts were kept.\n"
    )
    return "\n".join(lines) + "\n"
