"""``safenav bench slam``: Nav-SLAM on the rendered test sequences, one JSON line.

Renders (or reuses, with ``--sequences DIR``) the four test sequences and reports per sequence the
ATE (SE(3)-aligned and in the start frame), frames per tracking state, the largest error while OK,
tracking FPS (ORB + tracking, the tracking thread of ORB-SLAM) and overall FPS (everything, in one
thread), the time per stage, and for the loop sequence the ATE with loop closing off. For the
featureless turn it reports how many frames after the view turned featureless (fewer than 20 ORB
keypoints) the SLAM reported LOST.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from toolkit.record.sequences import SEQUENCES, render_sequence
from toolkit.slam.config import SlamConfig
from toolkit.slam.run import run_slam

FEATURELESS_KEYPOINTS = 20


def add_parser(sub) -> None:
    p = sub.add_parser("slam", help="Nav-SLAM ATE / FPS / tracking states on the rendered test sequences")
    p.add_argument("--sequences", help="folder with already rendered sequences (default: render to a temp dir)")
    p.add_argument("--names", nargs="*", default=list(SEQUENCES))


def _lost_latency(out: Path) -> int | None:
    rows = [ln.split(",") for ln in (out / "frames.csv").read_text().splitlines()[1:]]
    featureless = [i for i, r in enumerate(rows) if int(r[2]) < FEATURELESS_KEYPOINTS]
    if not featureless:
        return None
    lost = [i for i, r in enumerate(rows) if r[1] == "LOST" and i >= featureless[0]]
    return lost[0] - featureless[0] if lost else None


def run(args: argparse.Namespace) -> dict:
    root = Path(args.sequences) if args.sequences else Path(tempfile.mkdtemp(prefix="safenav-slam-"))
    result: dict = {"benchmark": "slam", "sequences": {}}
    for name in args.names:
        seq = root / name
        if not (seq / "associations.txt").is_file():
            render_sequence(name, seq)
        out = root / f"{name}.out"
        m = run_slam(seq, out, SlamConfig())
        ms = m["ms_per_frame"]
        entry = {
            k: m.get(k)
            for k in (
                "frames",
                "ate_rmse_m",
                "ate_origin_rmse_m",
                "max_error_while_ok_m",
                "keyframes",
                "loop_closures",
                "states",
                "fps",
            )
        }
        entry["tracking_fps"] = round(1000.0 / max(ms.get("orb", 0) + ms.get("track", 0), 1e-6), 1)
        entry["ms_per_frame"] = ms
        if name == "loop":
            cfg = SlamConfig()
            cfg.loop.enabled = False
            entry["ate_rmse_m_without_loop_closing"] = run_slam(seq, root / "loop-noclose.out", cfg)["ate_rmse_m"]
        if name == "featureless_turn":
            entry["lost_after_featureless_frames"] = _lost_latency(out)
        result["sequences"][name] = entry
    fps = [e["tracking_fps"] for e in result["sequences"].values()]
    result["tracking_fps_median"] = float(np.median(fps)) if fps else None
    result["orbslam3"] = _orbslam3_status()
    result["outputs"] = str(root)
    return result


def _orbslam3_status() -> str:
    try:
        import pyorbslam3  # noqa: F401
    except ImportError:
        return "not installed (pip install -e '.[orbslam3]' to compare)"
    return "installed; side-by-side comparison not wired yet"
