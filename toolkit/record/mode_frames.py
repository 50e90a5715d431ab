"""Recorded, expert-labelled frames as the inputs and labels of each mode network (behaviour cloning).

A frame is a training example of mode m when the paper's switching picked m there (``expert_mode``), it
has an action (not the last frame) and m's expert action is one of m's actions. Its inputs are built as
the policy builds them when it acts (:func:`toolkit.rl.observations.mode_inputs`): the RGB and depth
images of the recording, the feature-point image from the SLAM's extractor run on the recorded RGB, and
(o_dis, o_angle) of the held waypoint, and with ``observation.map_rays`` the rays on the nav map replayed
from the recorded depth (:mod:`toolkit.record.map_replay`). Episodes, not frames, are split into training
and validation.
Arrays are kept compact in memory (RGB and o_fpm as uint8, depth as float16).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import torch

from toolkit.errors import DataError
from toolkit.planning.noise import NOISE_MODE
from toolkit.record.frames import LABEL_COLUMNS
from toolkit.record.map_replay import RecordedNavMap, recording_settings
from toolkit.record.reader import RecordedDataset
from toolkit.rl.map_rays import map_rays
from toolkit.rl.modes import MODE_ACTIONS, MODE_INPUTS, Mode
from toolkit.rl.observations import ObservationConfig, mode_inputs
from toolkit.rl.rewards import depth_stats
from toolkit.robot import Action
from toolkit.slam.config import ORBConfig
from toolkit.slam.features import ORBExtractor

_COMPACT = {"rgb": (np.uint8, 255.0), "fpm": (np.uint8, 1.0), "depth": (np.float16, 1.0)}


def compact(x: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Inputs as kept in memory: RGB and o_fpm as uint8, depth as float16, C order."""
    out = {}
    for k, v in x.items():
        dtype, scale = _COMPACT.get(k, (np.float32, 1.0))
        a = (v * scale).round().astype(dtype) if dtype == np.uint8 else v.astype(dtype)
        # C order: a transposed view (RGB is HWC -> CHW) would stack into strided batches, and this
        # torch CPU build's convolution backward crashes on those (segfault, "double free")
        out[k] = np.ascontiguousarray(a)
    return out


# A process's decoded inputs by (episode folder, frame, mode, observation settings): DAgger clones again
# after every round on the demonstrations plus the rounds so far, and decoding the recorded images
# (about 80 ms a frame) was most of a round's cloning time. Recorded episodes never change once
# published (a rerun writes new folders), so an entry is never stale.
_INPUTS: dict[tuple, dict[str, np.ndarray]] = {}


@dataclass
class ModeExamples:
    """The examples of one mode, one split: input arrays by name, labels (action indices), episode ids."""

    inputs: dict[str, list[np.ndarray]] = field(default_factory=dict)
    labels: list[int] = field(default_factory=list)

    def add(self, x: dict[str, np.ndarray], label: int) -> None:
        self.add_compact(compact(x), label)

    def add_compact(self, x: dict[str, np.ndarray], label: int) -> None:
        """Add inputs already made compact by :func:`compact`."""
        for k, v in x.items():
            self.inputs.setdefault(k, []).append(v)
        self.labels.append(label)

    def __len__(self) -> int:
        return len(self.labels)

    def batches(self, batch_size: int, rng: np.random.Generator | None = None):
        """(inputs as float32 tensors, labels) in batches; shuffled with ``rng``."""
        order = rng.permutation(len(self)) if rng is not None else np.arange(len(self))
        for k in range(0, len(order), batch_size):
            idx = order[k : k + batch_size]
            batch = {}
            for name, arrs in self.inputs.items():
                a = np.ascontiguousarray(np.stack([arrs[i] for i in idx]), dtype=np.float32)
                batch[name] = torch.from_numpy(a / _COMPACT.get(name, (None, 1.0))[1])
            yield batch, torch.tensor([self.labels[i] for i in idx], dtype=torch.long)


def require_labels(ds: RecordedDataset) -> None:
    """A clear error for a recording made without ``labels: expert``."""
    if not ds.episodes:
        raise DataError(f"{ds.root} holds no episodes; record some with `safenav record <config>`")
    cols = set(ds.episodes[0].frames.columns)
    labelled = {n for n, _, _ in LABEL_COLUMNS} <= cols and (ds.episodes[0].frames["expert_normal"] >= 0).any()
    if not labelled:
        raise DataError(
            f"{ds.root} has no expert labels: record it with `labels: expert` in the record config "
            "(e.g. datasets/record-expert.yaml), or relabel the driver's frames that way"
        )


def load_mode_examples(
    roots: list[str],
    modes: tuple[Mode, ...],
    obs_cfg: ObservationConfig,
    far: float,
    val_fraction: float = 0.15,
    seed: int = 0,
    max_frames: int | None = None,
    orb: ORBConfig | None = None,
    targets: str = "mode_experts",
    collision_frames_m: float | None = None,
    workers: int = 1,
    workers_lock: str | None = None,
    actions: dict[Mode, tuple[Action, ...]] | None = None,
) -> dict[str, dict[Mode, ModeExamples]]:
    """{"train": {mode: examples}, "val": {...}} from some labelled recorded datasets.

    ``targets``: ``mode_experts`` — each mode's expert action (``expert_<mode>``); ``driver`` — the action
    the recording's driver took, where it is one of the mode's actions (frames where it is not are left
    out): with the Safe expert driving, its view-aware route, split by the mode the switching picks.

    ``collision_frames_m``: collision avoidance also learns from the frames where the switching picked
    another mode but the nearest depth is under this distance (every frame carries each mode's expert
    label); None: only from the frames where the switching picks it.

    ``workers``: processes that decode the recorded images (about 80 ms a frame), ``workers_lock`` the run's
    lock they hold (:func:`toolkit.parallel.run_jobs`); the examples are the same for any number.

    ``actions``: each mode's actions (default ``MODE_ACTIONS``); a label outside them is left out, and the
    target is its index there."""
    actions = {**MODE_ACTIONS, **(actions or {})}
    if targets not in ("mode_experts", "driver"):
        raise ValueError(f"targets must be 'mode_experts' or 'driver', got {targets!r}")
    o = orb or ORBConfig()
    settings = (obs_cfg.model_dump_json(), float(far), o.model_dump_json())
    episodes = []
    for root in roots:
        ds = RecordedDataset(root)
        require_labels(ds)
        episodes += ds.episodes
    ids = sorted({(str(ep.folder), ep.id) for ep in episodes})
    rng = np.random.default_rng(seed)
    n_val = int(round(val_fraction * len(ids))) if len(ids) > 1 else 0
    val_ids = {ids[i] for i in rng.permutation(len(ids))[:n_val]}
    out = {"train": {m: ModeExamples() for m in modes}, "val": {m: ModeExamples() for m in modes}}
    near_ca = collision_frames_m is not None and Mode.COLLISION_AVOIDANCE in modes
    wanted = []  # (split, mode, episode, frame, label) in the order the examples are added
    counts = {(sp, m): 0 for sp in out for m in modes}
    for ep in episodes:
        split = "val" if (str(ep.folder), ep.id) in val_ids else "train"
        f = ep.frames
        for i in range(len(f)):
            row = f.iloc[i]
            if row["action"] < 0 or row["expert_mode"] == "":
                continue
            picked = Mode(row["expert_mode"])
            for mode in (picked, Mode.COLLISION_AVOIDANCE) if near_ca else (picked,):
                if mode not in modes or (mode is not picked and not _near(ep, i, far, collision_frames_m)):
                    continue
                if targets == "driver" and row["mode"] == NOISE_MODE:
                    continue  # the injected noise's action, not the driver's
                label = int(row["action"] if targets == "driver" else row[f"expert_{mode.value}"])
                if label < 0 or Action(label) not in actions[mode]:
                    continue
                if max_frames is not None and counts[split, mode] >= max_frames:
                    continue
                counts[split, mode] += 1
                wanted.append((split, mode, ep, i, label))
    _decode([(ep, i, mode) for _, mode, ep, i, _ in wanted], settings, workers, workers_lock)
    for split, mode, ep, i, label in wanted:
        out[split][mode].add_compact(
            _INPUTS[(str(ep.folder), i, mode.value, settings)], actions[mode].index(Action(label))
        )
    return out


def decode_frames(folder: str, frames: list[tuple[int, str]], obs_json: str, far: float, orb_json: str) -> list:
    """The compact inputs of some (frame, mode) of one recorded episode (a worker-process job)."""
    from toolkit.record.reader import RecordedEpisode

    ep = RecordedEpisode(Path(folder))
    obs_cfg, orb = ObservationConfig.model_validate_json(obs_json), ORBConfig.model_validate_json(orb_json)
    extractor = ORBExtractor.from_config(orb)
    rays = _map_rays(ep, [i for i, m in frames if obs_cfg.map_rays.used_by(Mode(m))], obs_cfg)
    out = []
    for i, mode_name in frames:
        mode = Mode(mode_name)
        rgb, depth = ep.rgb(i), ep.depth(i)
        uv = np.zeros((0, 2))
        if "fpm" in MODE_INPUTS[mode][0]:
            uv = extractor.detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), depth).uv
        row = ep.frames.iloc[i]
        target = (float(row["waypoint_distance"]), float(row["waypoint_angle"]))
        out.append(compact(mode_inputs(mode, rgb, depth, uv, target, far, obs_cfg, rays.get(i))))
    return out


def _map_rays(ep, indices: list[int], obs_cfg: ObservationConfig) -> dict[int, np.ndarray]:
    """The nav-map rays of some frames of a recorded episode, its map replayed from the recorded depth."""
    if not indices:
        return {}
    stack, robot = recording_settings(ep.folder.parent.parent)
    replay = RecordedNavMap(ep.folder, ep.frames, stack, robot)
    return {i: map_rays(replay.view_at(i, ep.depth), replay.pose(i), obs_cfg.map_rays) for i in sorted(set(indices))}


_FRAMES_PER_JOB = 400  # a job is a fresh interpreter (about 3 s to start): enough frames to pay for it


def _decode(frames: list, settings: tuple, workers: int, workers_lock: str | None) -> None:
    """Decode into the process cache the (episode, frame, mode) inputs it does not hold yet; ``settings`` is
    (observation config JSON, far plane, ORB config JSON)."""
    from toolkit.parallel import run_jobs
    from toolkit.progress import progress

    todo: dict[str, list[tuple[int, str]]] = {}
    for ep, i, mode in frames:
        key = (str(ep.folder), i, mode.value, settings)
        if key not in _INPUTS:
            todo.setdefault(str(ep.folder), []).append((i, mode.value))
    chunks = [
        (folder, fr[k : k + _FRAMES_PER_JOB]) for folder, fr in todo.items() for k in range(0, len(fr), _FRAMES_PER_JOB)
    ]
    jobs = []  # several episodes per job: most hold far fewer frames than a job should decode
    for folder, fr in chunks:
        if jobs and sum(len(f) for _, f in jobs[-1]) + len(fr) <= _FRAMES_PER_JOB:
            jobs[-1].append((folder, fr))
        else:
            jobs.append([(folder, fr)])
    n = sum(len(fr) for _, fr in chunks)
    workers = max(1, min(workers, -(-n // _FRAMES_PER_JOB)))
    args = [(job, *settings) for job in jobs]

    with progress() as bar:
        task = bar.add_task("decoding recorded frames", total=n)

        def done(result: list[tuple[str, list[tuple[int, str]], list]]) -> None:
            for folder, fr, inputs in result:
                for (i, mode_name), x in zip(fr, inputs, strict=True):
                    _INPUTS[(folder, i, mode_name, settings)] = x
                bar.advance(task, len(fr))

        run_jobs(decode_job, args, done, workers=workers, workers_lock=workers_lock)


def decode_job(job: list[tuple[str, list[tuple[int, str]]]], obs_json: str, far: float, orb_json: str) -> list:
    """:func:`decode_frames` for the episodes of one job: [(folder, frames, inputs)]."""
    return [(folder, fr, decode_frames(folder, fr, obs_json, far, orb_json)) for folder, fr in job]


_NEAREST: dict[tuple[str, int, float], float] = {}  # d_min of a recorded frame (see _INPUTS: never stale)


def _near(ep, i: int, far: float, within_m: float) -> bool:
    """Whether frame ``i``'s nearest valid depth (d_min, as the switching measures it) is under ``within_m``."""
    key = (str(ep.folder), i, float(far))
    if key not in _NEAREST:
        _NEAREST[key] = depth_stats(ep.depth(i), far)[0]
    return _NEAREST[key] < within_m
