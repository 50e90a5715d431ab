"""``safenav slam``: run Nav-SLAM on a TUM folder, render the test sequences, build a vocabulary."""

from __future__ import annotations

import argparse
from pathlib import Path

from toolkit.errors import ConfigError
from toolkit.io import json_text


def add_parser(sub) -> None:
    p = sub.add_parser(
        "slam",
        help="Nav-SLAM: `slam SEQUENCE_DIR --out DIR`, `slam sequences`, `slam vocab`",
        description="safenav slam SEQUENCE_DIR --out DIR | safenav slam sequences --out DIR | "
        "safenav slam vocab SEQUENCE_DIR... --out FILE",
    )
    p.add_argument("target", help="a TUM RGB-D folder, or the word 'sequences' or 'vocab'")
    p.add_argument("more", nargs="*", help="vocab: more TUM folders; sequences: names to render")
    p.add_argument("--out", required=True, help="output folder (run, sequences) or file (vocab)")
    p.add_argument("--config", help="SLAM YAML (see docs/slam.md); default: built-in defaults")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a SLAM config value (dotted key, YAML value; repeatable), e.g. --set tracking.min_inliers=20",
    )
    p.add_argument(
        "--camera", help="camera.yaml, a camera.txt ('fx fy cx cy width height'), or a preset (tum1, tum2, tum3)"
    )
    p.add_argument("--max-frames", type=int)
    p.add_argument(
        "--backend",
        choices=("navslam", "orbslam3"),
        default="navslam",
        help="navslam (the toolkit's) or orbslam3 (the peer, through the optional pyorbslam3)",
    )
    p.add_argument("--vocabulary", help="orbslam3: a DBoW2 text vocabulary of depth >= 4 (or $PYORBSLAM3_VOCAB)")
    p.add_argument("--k", type=int, default=10, help="vocab: branching factor")
    p.add_argument("--levels", type=int, default=3, help="vocab: depth (ORB-SLAM3 works with 4 or more)")
    p.set_defaults(func=run)


def _config(args: argparse.Namespace):
    from toolkit.slam.config import offline_defaults

    return offline_defaults(_given_config(args))


def _given_config(args: argparse.Namespace):
    from toolkit.config import load_yaml_model, overridden_model, parse_override
    from toolkit.slam.config import SlamConfig

    if args.config:
        return load_yaml_model(args.config, SlamConfig, dict(parse_override(o) for o in args.set))
    return overridden_model({}, args.set, SlamConfig)


def run(args: argparse.Namespace) -> None:
    if args.target == "sequences":
        from toolkit.record.sequences import SEQUENCES, render_sequence

        unknown = [n for n in args.more if n not in SEQUENCES]
        if unknown:
            names = ", ".join(SEQUENCES)
            raise ConfigError(f"unknown sequence(s) {', '.join(unknown)}; the test sequences are {names}")
        for name in args.more or SEQUENCES:
            out = render_sequence(name, Path(args.out) / name)
            print(f"wrote {name} to {out}")
        return
    if args.target == "vocab":
        from toolkit.slam.vocab_build import build_vocabulary

        voc = build_vocabulary(args.more, args.out, k=args.k, levels=args.levels)
        print(f"wrote a {voc.k}^{voc.levels} vocabulary ({voc.n_words} words) to {args.out}")
        return
    if args.backend == "orbslam3":
        from toolkit.slam.orbslam3 import run_orbslam3
        from toolkit.slam.run import load_camera

        cam = load_camera(Path(args.target), args.camera)
        metrics = run_orbslam3(args.target, args.out, cam, args.vocabulary, _config(args).orb, args.max_frames)
        print(json_text(metrics, sort_keys=True))
        print(f"wrote ORB-SLAM3 outputs to {args.out}")
        return
    from toolkit.slam.run import run_slam

    metrics = run_slam(args.target, args.out, _config(args), camera=args.camera, max_frames=args.max_frames)
    print(json_text(metrics, sort_keys=True))
    print(f"wrote SLAM outputs to {args.out}")
