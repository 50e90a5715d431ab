"""Shared fixtures: small hand-built scenes whose geometry the tests know exactly."""

from __future__ import annotations

import contextlib
import math
import os
from pathlib import Path

import pytest

from toolkit.episodes.episode import EpisodeInfo, Goal, PointNavEpisode
from toolkit.geometry import yaw_to_quat_xyzw
from toolkit.scenes.rooms import box_room
from toolkit.scenes.spec import SceneSpec


def episode_at(
    x: float, y: float, yaw: float, goal: tuple[float, float], scene_id: str = "box_room"
) -> PointNavEpisode:
    d = math.hypot(goal[0] - x, goal[1] - y)
    return PointNavEpisode(
        episode_id="0",
        scene_id=scene_id,
        start_position=(x, y, 0.0),
        start_rotation=tuple(yaw_to_quat_xyzw(yaw)),
        goals=[Goal(position=(*goal, 0.0))],
        info=EpisodeInfo(geodesic_distance=d, euclidean_distance=d),
    )


@pytest.fixture
def room() -> SceneSpec:
    return box_room()


TINY_DATASET = """name: tiny
seed: {seed}
output_dir: {out}
scenes:
  apartment: {{size_x: {size_x}, size_y: {size_y}, rooms: [{rooms}, {rooms}]}}
  furniture: {{density: {furniture}}}
featureless: {{walls: 0.0, floor: 0.0, furniture: 0.0}}
episodes: {{min_geodesic: 1.0, max_geodesic: {max_geodesic}}}
splits:
  {split}: {{scenes: {scenes}, episodes_per_scene: {episodes}}}
trackability: {trackability}
"""


def make_tiny_dataset(
    root,
    seed: int = 4,
    max_geodesic: float = 4.0,
    episodes: int = 2,
    split: str = "test",
    rooms: int = 3,
    furniture: float = 0.18,
    size_x=(6, 7),
    size_y=(5, 6),
    trackability: str = "{enabled: false}",
    scenes: int = 1,
):
    """A small textured dataset (one scene by default) generated under ``root`` (for the end-to-end tests)."""
    from toolkit.config import load_yaml_model
    from toolkit.episodes.dataset import DatasetConfig
    from toolkit.generate import generate_dataset

    text = TINY_DATASET.format(
        seed=seed,
        out=root / "data",
        size_x=list(size_x),
        size_y=list(size_y),
        rooms=rooms,
        furniture=furniture,
        max_geodesic=max_geodesic,
        split=split,
        episodes=episodes,
        trackability=trackability,
        scenes=scenes,
    )
    (root / "tiny.yaml").write_text(text)
    return generate_dataset(load_yaml_model(root / "tiny.yaml", DatasetConfig))


def flat_dataset(tmp_path: Path) -> Path:
    """A dataset folder holding only dataset.json (tiny apartments of its train stream): enough for the flat
    simulator, which generates the apartments it drives without rendering."""
    import json

    from toolkit.episodes.dataset import DatasetConfig

    ds = tmp_path / "ds"
    ds.mkdir(exist_ok=True)
    dataset = DatasetConfig(
        name="tiny",
        seed=4,
        output_dir=str(ds),
        scenes={"apartment": {"size_x": [6, 7], "size_y": [5, 6], "rooms": [3, 3]}},
        episodes={"min_geodesic": 1.0, "max_geodesic": 4.0},
    )
    (ds / "dataset.json").write_text(json.dumps({"config": dataset.model_dump(mode="json")}))
    return ds


@pytest.fixture(scope="session")
def tracked_dataset(tmp_path_factory):
    """A one-scene generated dataset with (coarse) trackability maps and checked start views."""
    return make_tiny_dataset(
        tmp_path_factory.mktemp("tracked"), episodes=3, trackability="{resolution: 1.0, headings: 4}"
    )


@pytest.fixture(scope="session")
def expert_recording(tmp_path_factory, tracked_dataset):
    """Three Safe-expert episodes of the tracked dataset with expert labels (ground-truth pose: fast)."""
    from toolkit.record.recorder import RecordConfig, record

    out = tmp_path_factory.mktemp("expert-rec")
    cfg = RecordConfig(
        name="expert",
        dataset=str(tracked_dataset),
        split="test",
        output_dir=str(out),
        planner="expert",
        labels="expert",
        slam=False,
        workers=1,
    )
    record(cfg)
    return out


def child_pids(pid: int) -> set[int]:
    """The live child processes of ``pid`` (every thread's children: pool workers are started by a thread)."""
    kids: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError):
            kids |= {int(c) for c in (task / "children").read_text().split()}
    return kids


def process_running(pid: int) -> bool:
    """Whether ``pid`` is a live process (a zombie has exited: some containers have no init to reap it)."""
    try:
        state = Path(f"/proc/{pid}/status").read_text().split("State:")[1].split()[0]
    except (FileNotFoundError, IndexError):
        return False
    return state not in ("Z", "X")


def kill_and_check_workers(proc, seconds: float = 10.0) -> None:
    """SIGKILL ``proc`` (its main process only) and assert that its worker processes die with it (they poll
    their parent every 0.5 s; on a loaded 2-core machine that took up to ~3 s, so the limit is 10 s --
    without the poll they would run for minutes)."""
    import signal
    import time

    workers = child_pids(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.time() + seconds
    while any(process_running(w) for w in workers) and time.time() < deadline:
        time.sleep(0.05)
    alive = [w for w in workers if process_running(w)]
    for w in alive:
        os.kill(w, signal.SIGKILL)
    assert not alive, f"worker processes {alive} outlived the killed main process"


def temporaries(folder) -> list:
    """Temporary files of interrupted atomic writes under ``folder`` (there must be none after a run)."""
    return sorted(p for p in Path(folder).rglob(".*.tmp-*"))


def kill_at_random_points(argv: list[str], seed: int, kills: int, window_s: tuple[float, float]) -> list[str]:
    """Start ``safenav <argv>`` and SIGKILL its main process after a delay drawn from ``window_s`` (seeded),
    ``kills`` times in a row, each start at once after the last kill (as a user rerunning would); checks
    every time that the workers died with it. Returns what happened per start ("killed at 4.31 s" or
    "finished"), for the failure message: a run that finished before its kill ends the chain."""
    import random
    import subprocess
    import sys

    rng = random.Random(seed)
    log = []
    for _ in range(kills):
        delay = rng.uniform(*window_s)
        proc = subprocess.Popen(
            [sys.executable, "-m", "toolkit.cli", *argv], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        try:
            proc.wait(timeout=delay)
        except subprocess.TimeoutExpired:
            kill_and_check_workers(proc)
            log.append(f"killed at {delay:.2f} s")
            continue
        assert proc.returncode == 0, f"safenav {' '.join(argv)} failed (exit {proc.returncode}) after {log}"
        log.append("finished")
        break
    return log
