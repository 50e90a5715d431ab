"""The recorded dataset's ``manifest.json`` and card ``README.md``, and ``safenav dataset verify``.

The manifest lists every file of every episode with its SHA-256, the recording config, the toolkit
version and git commit; everything but its ``run`` section (wall time of the last session) is a pure
function of the data, so two recordings with the same config and seed have equal manifests
(``episode.rrd`` files excepted: Rerun stamps them with the wall clock).
"""

from __future__ import annotations

import json
import subprocess
from collections import Counter
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from toolkit import __version__
from toolkit.io import atomic_write_bytes, atomic_write_text, json_text, sha256_file
from toolkit.record.frames import COLUMNS, SCHEMA, read_episode_info, read_frames_table
from toolkit.runlock import TEMP_GLOB

MANIFEST_FORMAT = "safenav-recording/1"
# config keys that change how a recording ran, never what it holds: left out so that the same data on
# another machine (more workers, a Ray cluster) has the same manifest
HOW_IT_RAN = {"workers", "executor", "ray_address", "episodes_per_job"}


def git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent, timeout=5
        )
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def episode_folders(root: Path) -> list[Path]:
    ep = root / "episodes"
    return sorted(p for p in ep.iterdir() if p.is_dir() and not p.name.startswith(".")) if ep.exists() else []


def write_manifest(root: Path, cfg, run: dict) -> dict:
    files = {}
    for folder in episode_folders(root):
        for f in sorted(folder.rglob("*")):
            if f.is_file():
                files[f.relative_to(root).as_posix()] = sha256_file(f)
    manifest = {
        "format": MANIFEST_FORMAT,
        "name": cfg.name,
        "toolkit_version": __version__,
        "git_commit": git_commit(),
        "seed": cfg.seed,
        "config": cfg.model_dump(mode="json", exclude=HOW_IT_RAN),
        "episodes": [p.name for p in episode_folders(root)],
        "files": files,
        "run": run,
    }
    atomic_write_text(root / "manifest.json", json_text(manifest, indent=1, sort_keys=True) + "\n")
    return manifest


def _histogram(values, edges) -> str:
    counts, _ = np.histogram(values, bins=edges)
    top = max(int(counts.max()), 1) if len(counts) else 1
    rows = zip(edges[:-1], edges[1:], counts, strict=True)
    lines = [f"{lo:6.0f}-{hi:<6.0f} | {'#' * int(round(30 * c / top)):<30} {c}" for lo, hi, c in rows]
    return "```\n" + "\n".join(lines) + "\n```\n"


def write_card(root: Path, manifest: dict) -> None:
    """The dataset card: counts, outcome shares, feature-count and tracking-state histograms, thumbnails."""
    import cv2

    outcomes, frames, feats, states, errors = Counter(), 0, [], Counter(), []
    thumbs = []
    for folder in episode_folders(root):
        ep = read_episode_info(folder)
        outcomes[ep["outcome"]["outcome"]] += 1
        if (ep.get("ate") or {}).get("rmse_m") is not None:
            errors.append(100 * ep["ate"]["rmse_m"])
        t = read_frames_table(folder, columns=["n_features", "tracking_state", "timestamp"])
        frames += t.num_rows
        feats += t.column("n_features").to_pylist()
        states.update(t.column("tracking_state").to_pylist())
        if len(thumbs) < 4 and t.num_rows:
            ts = t.column("timestamp").to_pylist()[t.num_rows // 2]
            img = cv2.imread(str(folder / "rgb" / f"{ts:.6f}.png"))
            ok, png = cv2.imencode(".png", cv2.resize(img, (160, 120), interpolation=cv2.INTER_AREA))
            name = f"card/{folder.name}.png"
            atomic_write_bytes(root / name, png.tobytes())
            thumbs.append(name)
    n = max(sum(outcomes.values()), 1)
    cfg = manifest["config"]
    lines = [
        f"# Recorded dataset `{manifest['name']}`\n",
        f"Driver `{cfg['planner']}` on split `{cfg['split']}` of `{cfg['dataset']}`, "
        f"{'Nav-SLAM' if cfg['slam'] else 'ground-truth pose with the feature-count tracking proxy'}; "
        f"toolkit {manifest['toolkit_version']} at commit `{manifest['git_commit'][:10]}`, seed {manifest['seed']}.\n",
        f"**{len(manifest['episodes'])} episodes, {frames} frames** "
        f"({cfg['env']['robot']['camera']['width']}x{cfg['env']['robot']['camera']['height']} RGB-D).\n",
        "| outcome | episodes | share |",
        "|---|---|---|",
        *[f"| {k} | {v} | {v / n:.2f} |" for k, v in sorted(outcomes.items())],
        (
            f"\nTrajectory error (ATE RMSE, SE(3)-aligned, per episode; `ate` in episode.json): median "
            f"{np.median(errors):.2f} cm, max {np.max(errors):.2f} cm over {len(errors)} episodes.\n"
            if errors
            else "\nTrajectory error: no episode has 3 frames or more.\n"
        ),
        "ORB features per frame:\n",
        _histogram(np.array(feats), np.arange(0, 1101, 100)),
        "Tracking state of the frames:\n",
        "| state | frames |",
        "|---|---|",
        *[f"| {k} | {v} |" for k, v in sorted(states.items())],
        "",
        " ".join(f"![{Path(t).stem}]({t})" for t in thumbs),
        "\nLayout and columns: docs/datasets.md of the toolkit; check integrity with "
        "`safenav dataset verify <this folder>`.\n",
    ]
    atomic_write_text(root / "README.md", "\n".join(lines))


def leftovers(root: Path) -> list[str]:
    """What an interrupted writer leaves: ``episodes/.partial-<id>`` folders and ``.<name>.tmp-*`` files of
    atomic writes (the next ``safenav record`` into the folder removes them)."""
    found = []
    ep = root / "episodes"
    if ep.is_dir():
        partial = sorted(ep.glob(".partial-*"))
        found += [f"partial episode (an interrupted recording): episodes/{p.name}" for p in partial]
    found += [
        f"temporary file of an interrupted write: {p.relative_to(root).as_posix()}"
        for p in sorted(root.rglob(TEMP_GLOB))
        if p.is_file()
    ]
    if found:
        found.append(f"rerun the same `safenav record` config into {root} to finish or clean the interrupted run")
    return found


def verify(root: str | Path) -> list[str]:
    """Problems of a recorded dataset: missing, changed or unlisted files, a wrong frames schema."""
    root = Path(root)
    path = root / "manifest.json"
    if not path.is_file():
        return [f"{path} is missing: not a recorded dataset, or the recording has not finished (rerun safenav record)"]
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        return [f"{path} is not valid JSON ({e})"]
    if not isinstance(manifest, dict) or manifest.get("format") != MANIFEST_FORMAT:
        return [f"{path} is not a Safe-Nav recording manifest"]
    listed, episodes = manifest.get("files"), manifest.get("episodes")
    if not isinstance(listed, dict) or not isinstance(episodes, list):
        return [f"{path} is malformed: it needs a 'files' mapping and an 'episodes' list (re-run safenav record)"]
    problems = []
    inside = root.resolve()
    for rel, digest in sorted(listed.items()):
        f = root / rel
        if not f.resolve().is_relative_to(inside):
            problems.append(f"outside the dataset (refused, not read): {rel}")
        elif not f.is_file():
            problems.append(f"missing: {rel}")
        elif sha256_file(f) != digest:
            problems.append(f"corrupt (SHA-256 differs from the manifest): {rel}")
    for folder in episode_folders(root):
        for f in folder.rglob("*"):
            if f.is_file() and f.relative_to(root).as_posix() not in listed:
                problems.append(f"not in the manifest: {f.relative_to(root).as_posix()}")
        fp = folder / "frames.parquet"
        if fp.is_file() and f"episodes/{folder.name}/frames.parquet" in listed:
            try:
                schema = pq.read_schema(fp)
            except Exception as e:
                problems.append(f"unreadable frames table: {fp.relative_to(root)} ({e})")
                continue
            if not schema.remove_metadata().equals(SCHEMA):
                want = {n for n, _, _ in COLUMNS}
                have = set(schema.names)
                problems.append(
                    f"frames schema differs: {fp.relative_to(root)} (missing {sorted(want - have)}, "
                    f"extra {sorted(have - want)})"
                )
    problems += leftovers(root)
    for name in episodes:
        if not isinstance(name, str) or not (root / "episodes" / name).resolve().is_relative_to(inside):
            problems.append(f"episode name outside the dataset (refused): {name!r}")
        elif not (root / "episodes" / name).is_dir():
            problems.append(f"missing episode folder: episodes/{name}")
    return problems
