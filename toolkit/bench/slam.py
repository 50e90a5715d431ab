"""``safenav bench slam``: Nav-SLAM on the rendered test sequences, one JSON line.

Renders (or reuses, with ``--sequences DIR``) the test sequences (``SEQUENCES``) and reports per sequence the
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

from toolkit.config import overridden_model
from toolkit.record.sequences import SEQUENCES, render_sequence
from toolkit.slam.config import SlamConfig, offline_defaults
from toolkit.slam.run import run_slam

FEATURELESS_KEYPOINTS = 20


def add_parser(sub) -> None:
    p = sub.add_parser("slam", help="Nav-SLAM ATE / FPS / tracking states on the rendered test sequences")
    p.add_argument("--sequences", help="folder with already rendered sequences (default: render to a temp dir)")
    p.add_argument("--names", nargs="*", default=list(SEQUENCES))
    p.add_argument(
        "--vocabulary",
        help="ORB-SLAM3's vocabulary (depth >= 4); default: $PYORBSLAM3_VOCAB, else one built from the sequences",
    )
    p.add_argument(
        "--workers",
        choices=("process", "async", "inline"),
        default="process",
        help="process: Nav-SLAM's nav map and bundle adjustment in worker processes and the next frame read ahead "
        "in a thread (as `safenav slam` runs; deterministic); async: the same, the bundle adjustment never waited "
        "for (ORB-SLAM's local mapping timing, slam.ba.worker: async; not deterministic); inline: every stage in "
        "one thread (the tracking thread's own speed)",
    )
    p.add_argument(
        "--repeat",
        type=int,
        default=1,
        help="runs of each system per sequence, alternating Nav-SLAM and ORB-SLAM3 (FPS: the median of each, and "
        "their ratio; ORB-SLAM3's threads moved from 15 to 26 FPS between runs minutes apart on this 2-core machine)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a Nav-SLAM config value (dotted key, YAML value; repeatable), e.g. --set ba.every=2",
    )


def _lost_latency(out: Path) -> int | None:
    rows = [ln.split(",") for ln in (out / "frames.csv").read_text().splitlines()[1:]]
    featureless = [i for i, r in enumerate(rows) if int(r[2]) < FEATURELESS_KEYPOINTS]
    if not featureless:
        return None
    lost = [i for i, r in enumerate(rows) if r[1] == "LOST" and i >= featureless[0]]
    return lost[0] - featureless[0] if lost else None


def _recovery_latency(out: Path) -> int | None:
    """Frames from the first trackable view after a loss (>= FEATURELESS_KEYPOINTS ORB features) to the first
    OK frame after it (relocalised or a new map); None if it never came back."""
    rows = [ln.split(",") for ln in (out / "frames.csv").read_text().splitlines()[1:]]
    lost = next((i for i, r in enumerate(rows) if r[1] == "LOST"), None)
    if lost is None:
        return None
    view = next((i for i in range(lost, len(rows)) if int(rows[i][2]) >= FEATURELESS_KEYPOINTS), None)
    ok = next((i for i in range(lost, len(rows)) if rows[i][1] == "OK"), None)
    return None if view is None or ok is None else ok - view


def run(args: argparse.Namespace) -> dict:
    root = Path(args.sequences) if args.sequences else Path(tempfile.mkdtemp(prefix="safenav-slam-"))
    # FPS of both systems count reading the images (PNG decoding) inside the timed loop
    workers = getattr(args, "workers", "process")
    navmap_worker = "inline" if workers == "inline" else "process"
    result: dict = {"benchmark": "slam", "sequences": {}, "navmap_worker": navmap_worker, "ba_worker": workers}
    result["read_ahead"] = workers != "inline"
    result["fps_includes_image_reading"] = True
    overrides = list(getattr(args, "set", []) or [])
    if overrides:
        result["slam_overrides"] = overrides
    for name in args.names:
        seq = root / name
        if not (seq / "associations.txt").is_file():
            render_sequence(name, seq)
    peer = _orbslam3_vocabulary(root, args)
    result["orbslam3"] = {"vocabulary": peer} if Path(peer).suffix == ".txt" else peer
    for name in args.names:
        seq = root / name
        out = root / f"{name}.out"
        # as `safenav slam` runs it (workers: process, local BA window 3)
        base = {"navmap": {"worker": navmap_worker}, "ba": {"worker": workers}}
        cfg = offline_defaults(overridden_model(base, overrides, SlamConfig))
        repeat = max(1, int(getattr(args, "repeat", 1) or 1))
        peer_runs: list[dict] = []
        runs = []
        for _ in range(repeat):  # alternating, so both see the machine's slow and fast minutes alike
            runs.append(run_slam(seq, out, cfg, read_ahead=workers != "inline"))
            if isinstance(result["orbslam3"], dict):  # right after Nav-SLAM on the same frames
                peer_runs.append(_orbslam3(root, name, peer))
        m = _median_run(runs)
        ms = m["ms_per_frame"]
        entry = {
            k: m.get(k)
            for k in (
                "frames",
                "ate_rmse_m",
                "ate_origin_rmse_m",
                "max_error_while_ok_m",
                "keyframes",
                "culled_keyframes",
                "loop_closures",
                "maps",
                "ate_ok_frames_rmse_m",
                "ate_ok_per_map",
                "local_ba",
                "states",
                "fps",
                "ms_per_frame_quarters",
                "last_over_first_quarter",
                "ba_window",
            )
        }
        entry["tracking_fps"] = round(1000.0 / max(ms.get("orb", 0) + ms.get("track", 0), 1e-6), 1)
        entry["ms_per_frame"] = ms
        if name == "loop":
            cfg = SlamConfig()
            cfg.loop.enabled = False
            entry["ate_rmse_m_without_loop_closing"] = run_slam(seq, root / "loop-noclose.out", cfg)["ate_rmse_m"]
        if name in ("featureless_turn", "featureless_return"):
            entry["lost_after_featureless_frames"] = _lost_latency(out)
        if name == "featureless_return":
            entry["ok_after_trackable_frames"] = _recovery_latency(out)
        result["sequences"][name] = entry
        if repeat > 1:
            entry["fps_runs"] = [r["fps"] for r in runs]
        if peer_runs:
            peer_entry = result["orbslam3"][name] = _median_run(peer_runs)
            entry["fps_over_orbslam3"] = round(entry["fps"] / max(peer_entry["fps"], 1e-9), 2)
            if repeat > 1:
                peer_entry["fps_runs"] = [r["fps"] for r in peer_runs]
                entry["fps_over_orbslam3_runs"] = [
                    round(a["fps"] / max(b["fps"], 1e-9), 2) for a, b in zip(runs, peer_runs, strict=True)
                ]
    fps = [e["tracking_fps"] for e in result["sequences"].values()]
    result["tracking_fps_median"] = float(np.median(fps)) if fps else None
    result["outputs"] = str(root)
    return result


def _median_run(runs: list[dict]) -> dict:
    """The run of median FPS (the lower middle one of an even count): its figures, all from one run."""
    return sorted(runs, key=lambda r: r["fps"])[(len(runs) - 1) // 2]


def _orbslam3_vocabulary(root: Path, args: argparse.Namespace) -> str:
    """The vocabulary ORB-SLAM3 runs with, or why it does not run."""
    import os

    try:
        import pyorbslam3  # noqa: F401
    except ImportError:
        return "not installed (pip install -e '.[orbslam3]' to compare)"
    from toolkit.slam.vocab_build import build_vocabulary

    voc = args.vocabulary or os.environ.get("PYORBSLAM3_VOCAB")
    if not voc:  # ORB-SLAM3 wants depth >= 4; build one from the rendered frames (ORBvoc.txt is not shipped)
        voc = str(root / "orbslam3_voc_k10_l4.txt")
        if not Path(voc).is_file():
            build_vocabulary([root / n for n in args.names], voc, k=10, levels=4, every=2)
    return voc


def _orbslam3(root: Path, name: str, voc: str) -> dict:
    """ORB-SLAM3 on one sequence, with the same camera and ORB settings."""
    from toolkit.slam.orbslam3 import run_orbslam3
    from toolkit.slam.run import load_camera

    seq = root / name
    m = run_orbslam3(seq, root / f"{name}.orbslam3", load_camera(seq, None), voc)
    keys = (
        "frames",
        "ate_rmse_m",
        "ate_origin_rmse_m",
        "ate_ok_frames",
        "ate_frames",
        "ate_ok_per_map",
        "states",
        "maps",
        "first_map_frames",
        "fps",
    )
    return {k: m.get(k) for k in keys}
