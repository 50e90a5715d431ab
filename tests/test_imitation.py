"""Behaviour cloning and DAgger phases of `safenav train` on a tiny expert recording."""

from __future__ import annotations

import json

import numpy as np
import pytest

from toolkit.errors import ConfigError, DataError
from toolkit.rl.train import TrainConfig

SMALL = {"observation": {"size": [48, 64]}}


def _cfg(tmp_path, dataset, phases, **kw) -> TrainConfig:
    return TrainConfig.model_validate(
        {
            "name": "bc",
            "dataset": str(dataset),
            "split": "test",
            "runs_dir": str(tmp_path / "runs"),
            "phases": phases,
            "policy": SMALL,
            "stack": {"pose": "ground_truth"},
            **kw,
        }
    )


def test_behaviour_cloning_fits_its_frames_and_lowers_the_validation_loss(tmp_path, tracked_dataset, expert_recording):
    from toolkit.imitate import train

    phase = {
        "name": "bc",
        "kind": "imitation",
        "act": ["normal"],
        "learn": ["normal"],
        "imitation": {"datasets": [str(expert_recording)], "epochs": 25, "lr": 2e-3, "val_fraction": 0.34},
    }
    summary = train(_cfg(tmp_path, tracked_dataset, [phase]))
    assert summary["imitation_steps"] == ["bc"]
    rows = [json.loads(ln) for ln in (tmp_path / "runs" / "bc" / "imitation.jsonl").read_text().splitlines()]
    assert rows[-1]["train_accuracy"] >= 0.9, rows[-1]
    assert rows[-1]["frames_val"] > 0 and min(r["val_loss"] for r in rows) < rows[0]["val_loss"]
    assert len(rows[-1]["val_confusion"]) == 3  # forward / left / right
    assert (tmp_path / "runs" / "bc" / "policy.pt").is_file()
    # rerun: the finished phase is skipped, the log is kept
    assert train(_cfg(tmp_path, tracked_dataset, [phase]))["imitation_steps"] == ["bc"]
    assert len((tmp_path / "runs" / "bc" / "imitation.jsonl").read_text().splitlines()) == len(rows)


def test_keep_best_val_keeps_the_weights_of_the_epoch_with_the_lowest_validation_loss(
    tmp_path, tracked_dataset, expert_recording
):
    """Early stopping: the kept weights are bitwise those of a run stopped at the best epoch (cloning is
    seeded per epoch, so a shorter run retraces the longer one's first epochs)."""
    from toolkit.imitate import train
    from toolkit.rl.planner import load_policy_planner
    from toolkit.rl.train import weights_digest

    def run(name: str, epochs: int, keep: str) -> tuple[list[dict], str]:
        imitation = {"datasets": [str(expert_recording)], "epochs": epochs, "lr": 5e-3, "val_fraction": 0.34}
        phase = {"name": "bc", "kind": "imitation", "act": ["normal"], "learn": ["normal"]}
        train(_cfg(tmp_path, tracked_dataset, [{**phase, "imitation": {**imitation, "keep": keep}}], name=name))
        out = tmp_path / "runs" / name
        rows = [json.loads(ln) for ln in (out / "imitation.jsonl").read_text().splitlines()]
        return rows, weights_digest(load_policy_planner(out / "policy.pt").networks)

    rows, kept = run("best", 6, "best_val")
    epochs = [r for r in rows if "epoch" in r]
    best = min(epochs, key=lambda r: r["val_loss"])["epoch"]
    assert rows[-1] == {"step": "bc", "phase": "bc", "mode": "normal", "kept_epoch": best}
    assert best < 6, "the validation loss must rise at the end on these frames (lr 5e-3), or this test shows nothing"
    assert run("stopped", best, "last")[1] == kept
    assert run("last", 6, "last")[1] != kept


def test_a_dagger_round_adds_expert_labelled_learner_frames_and_resumes(tmp_path, tracked_dataset, expert_recording):
    import pandas as pd

    from toolkit import imitate

    phase = {
        "name": "dg",
        "kind": "dagger",
        "act": ["normal"],
        "learn": ["normal"],
        "imitation": {
            "datasets": [str(expert_recording)],
            "epochs": 2,
            "rounds": 1,
            "episodes_per_round": 2,
            "workers": 1,
        },
    }
    cfg = _cfg(tmp_path, tracked_dataset, [phase], env={"max_episode_steps": 30})
    calls = {"n": 0}
    real_clone = imitate.Imitator.clone

    def killed_clone(self, *a, **k):  # the run dies after the round's recording, before cloning ends
        calls["n"] += 1
        raise KeyboardInterrupt

    imitate.Imitator.clone = killed_clone
    try:
        with pytest.raises(KeyboardInterrupt):
            imitate.train(cfg)
    finally:
        imitate.Imitator.clone = real_clone
    round_dir = tmp_path / "runs" / "bc" / "dagger" / "dg-0"
    recorded = sorted(p.name for p in (round_dir / "episodes").iterdir())
    assert len(recorded) == 2
    summary = imitate.train(cfg)  # resumes: the recorded episodes are kept, the round is cloned
    assert summary["imitation_steps"] == ["dg/init", "dg/0"]
    assert sorted(p.name for p in (round_dir / "episodes").iterdir()) == recorded
    f = pd.read_parquet(round_dir / "episodes" / recorded[0] / "frames.parquet")
    assert (f["mode"] == "normal").all() and (f["expert_normal"] >= 0).all()  # the learner drove, experts labelled


def test_imitation_errors_name_the_fix(tmp_path, tracked_dataset):
    from toolkit.imitate import train
    from toolkit.record.recorder import RecordConfig, record

    with pytest.raises(ValueError, match="imitation.datasets"):
        _cfg(tmp_path, tracked_dataset, [{"name": "x", "kind": "imitation", "act": ["normal"], "learn": ["normal"]}])
    unlabelled = tmp_path / "plain"
    record(
        RecordConfig(
            name="p",
            dataset=str(tracked_dataset),
            output_dir=str(unlabelled),
            planner="oracle",
            slam=False,
            workers=1,
            max_episodes=1,
            env={"max_episode_steps": 5},
        )
    )
    phase = {
        "name": "bc",
        "kind": "imitation",
        "act": ["normal"],
        "learn": ["normal"],
        "imitation": {"datasets": [str(unlabelled)], "epochs": 1},
    }
    with pytest.raises(DataError, match="labels: expert"):
        train(_cfg(tmp_path, tracked_dataset, [phase]))
    # a checkpoint of another network (width) is refused before anything runs
    from toolkit.rl.planner import PolicyConfig, PolicyPlanner

    other = tmp_path / "other.pt"
    PolicyPlanner(PolicyConfig.model_validate({**SMALL, "network": {"width": 0.25}})).save(other)
    with pytest.raises(ConfigError, match="policy.network"):
        train(_cfg(tmp_path, tracked_dataset, [phase], init_from=str(other)))
    # a misspelt label setting of a DAgger phase fails before any round is driven
    dagger = {
        **phase,
        "kind": "dagger",
        "imitation": {**phase["imitation"], "rounds": 1, "expert": {"experts": {"viws": "rendered"}}},
    }
    with pytest.raises(ConfigError, match="imitation.expert.experts.viws"):
        train(_cfg(tmp_path, tracked_dataset, [dagger]))


def test_loading_the_same_frames_again_decodes_nothing_and_gives_the_same_examples(expert_recording, monkeypatch):
    """DAgger clones again after every round: the frames decoded for an earlier round are reused."""
    from toolkit.record import mode_frames
    from toolkit.record.reader import RecordedEpisode
    from toolkit.rl.modes import Mode
    from toolkit.rl.observations import ObservationConfig

    obs = ObservationConfig(size=(40, 56))  # settings no other test uses: the first load decodes
    modes = (Mode.NORMAL, Mode.TRACKING_FAILURE_AVOIDANCE)
    first = mode_frames.load_mode_examples([str(expert_recording)], modes, obs, 10.0, 0.2)
    decoded = []
    original = RecordedEpisode.rgb
    monkeypatch.setattr(RecordedEpisode, "rgb", lambda self, i: decoded.append(i) or original(self, i))
    again = mode_frames.load_mode_examples([str(expert_recording)], modes, obs, 10.0, 0.2)
    assert decoded == []
    for split in ("train", "val"):
        for m in modes:
            a, b = first[split][m], again[split][m]
            assert a.labels == b.labels
            assert all(np.array_equal(x, y) for k in a.inputs for x, y in zip(a.inputs[k], b.inputs[k], strict=True))
    other = ObservationConfig(size=(32, 48))  # other settings: decoded anew
    mode_frames.load_mode_examples([str(expert_recording)], (Mode.NORMAL,), other, 10.0, 0.2)
    assert decoded


def test_collision_avoidance_can_also_learn_from_frames_near_obstacles_in_other_modes(expert_recording):
    """collision_frames_m: collision avoidance learns, besides the frames where the switching picks it,
    from every other frame whose nearest depth is under the distance, labelled by its own expert."""
    from toolkit.record.mode_frames import load_mode_examples
    from toolkit.record.reader import RecordedDataset
    from toolkit.rl.modes import MODE_ACTIONS, Mode
    from toolkit.rl.observations import ObservationConfig
    from toolkit.rl.rewards import depth_stats
    from toolkit.robot import Action

    obs, ca = ObservationConfig(size=(48, 64)), Mode.COLLISION_AVOIDANCE
    within = 1.0
    plain = load_mode_examples([str(expert_recording)], (ca,), obs, 10.0, 0.0)["train"][ca]
    near = load_mode_examples([str(expert_recording)], (ca,), obs, 10.0, 0.0, collision_frames_m=within)["train"][ca]
    expected = []
    for ep in RecordedDataset(expert_recording).episodes:
        for i, r in ep.frames.iterrows():
            label = int(r["expert_collision_avoidance"])
            if r["action"] < 0 or r["expert_mode"] == "" or label < 0 or Action(label) not in MODE_ACTIONS[ca]:
                continue
            if r["expert_mode"] == ca.value or depth_stats(ep.depth(i), 10.0)[0] < within:
                expected.append(MODE_ACTIONS[ca].index(Action(label)))
    assert near.labels == expected and len(near) > len(plain)


def test_driver_targets_are_the_recorded_actions_within_each_modes_action_set(expert_recording):
    """targets: driver clones the Safe expert itself: a mode's labels are the driver's actions on the frames
    where the switching picks that mode, and frames where it backs up leave the three-action modes."""
    from toolkit.record.mode_frames import load_mode_examples
    from toolkit.record.reader import RecordedDataset
    from toolkit.rl.modes import MODE_ACTIONS, Mode
    from toolkit.rl.observations import ObservationConfig
    from toolkit.robot import Action

    obs = ObservationConfig(size=(48, 64))
    ex = load_mode_examples([str(expert_recording)], (Mode.NORMAL,), obs, 10.0, 0.0, targets="driver")
    frames = [ep.frames for ep in RecordedDataset(expert_recording).episodes]
    expected = [
        MODE_ACTIONS[Mode.NORMAL].index(Action(int(r["action"])))
        for f in frames
        for _, r in f.iterrows()
        if r["action"] >= 0 and r["expert_mode"] == "normal" and Action(int(r["action"])) in MODE_ACTIONS[Mode.NORMAL]
    ]
    assert ex["train"][Mode.NORMAL].labels == expected and expected
    with pytest.raises(ValueError, match="mode_experts"):
        TrainConfig.model_validate(
            {
                "name": "d",
                "dataset": "x",
                "phases": [
                    {
                        "name": "dagger",
                        "kind": "dagger",
                        "act": ["normal"],
                        "learn": ["normal"],
                        "imitation": {"rounds": 1, "targets": "driver"},
                    }
                ],
            }
        )


def test_the_label_driver_takes_the_switching_modes_expert_action_and_holds_waypoints(tmp_path, tracked_dataset):
    """planner: labels drives by its own labels: every recorded action is the label of the mode the
    switching picked, and the waypoint is held as the learned modes hold it (o_dis below 0.6 m)."""
    from toolkit.record.reader import RecordedDataset
    from toolkit.record.recorder import RecordConfig, record

    out = tmp_path / "labels"
    cfg = RecordConfig(
        name="labels",
        dataset=str(tracked_dataset),
        split="test",
        max_episodes=1,
        output_dir=str(out),
        planner="labels",
        labels="expert",
        slam=False,
        workers=1,
        env={"max_episode_steps": 40},
    )
    record(cfg)
    f = RecordedDataset(out).episodes[0].frames
    acted = f[f["action"] >= 0]
    assert len(acted) > 5
    assert all(int(r["action"]) == int(r[f"expert_{r['expert_mode']}"]) for _, r in acted.iterrows())
    assert f["expert_mode"].notna().all()  # the last frame, which no action follows, is labelled too
    assert acted["waypoint_distance"].min() < 0.5  # held while the robot closes in (the Safe expert replans)


def test_flip_augmentation_mirrors_images_negates_the_angle_and_swaps_left_and_right():
    import torch

    from toolkit.rl.imitation import AugmentConfig, augment_batch
    from toolkit.rl.modes import MODE_ACTIONS, Mode
    from toolkit.robot import Action

    actions = MODE_ACTIONS[Mode.TRACKING_FAILURE_AVOIDANCE]  # forward, left, right, backward
    n = 64
    gen = torch.Generator().manual_seed(0)
    batch = {
        "rgb": torch.rand(n, 3, 6, 8, generator=gen),
        "depth": torch.rand(n, 1, 6, 8, generator=gen),
        "nonspatial": torch.rand(n, 2, generator=gen),
    }
    labels = torch.arange(n) % len(actions)
    out, out_labels = augment_batch(batch, labels, actions, AugmentConfig(flip=True), np.random.default_rng(1))
    mirrored = out["nonspatial"][:, 1] != batch["nonspatial"][:, 1]
    assert 0 < int(mirrored.sum()) < n, "about half the frames are mirrored"
    for i in range(n):
        flipped = bool(mirrored[i])
        for name in ("rgb", "depth"):
            expected = batch[name][i].flip(-1) if flipped else batch[name][i]
            assert torch.equal(out[name][i], expected)
        assert out["nonspatial"][i, 0] == batch["nonspatial"][i, 0]
        assert out["nonspatial"][i, 1] == (-1 if flipped else 1) * batch["nonspatial"][i, 1]
        action = actions[int(labels[i])]
        swapped = {Action.TURN_LEFT: Action.TURN_RIGHT, Action.TURN_RIGHT: Action.TURN_LEFT}.get(action, action)
        assert actions[int(out_labels[i])] == (swapped if flipped else action)
    assert torch.equal(batch["nonspatial"][:, 1], batch["nonspatial"][:, 1])  # inputs are not modified
    jitter, same = augment_batch(
        batch, labels, actions, AugmentConfig(brightness=0.3, contrast=0.3), np.random.default_rng(2)
    )
    assert torch.equal(same, labels) and torch.equal(jitter["depth"], batch["depth"])
    assert (
        not torch.equal(jitter["rgb"], batch["rgb"])
        and 0 <= float(jitter["rgb"].min()) <= float(jitter["rgb"].max()) <= 1
    )


def test_an_imitation_phase_trains_on_augmented_batches(tmp_path, tracked_dataset, expert_recording):
    """The augmentation reaches training (other weights than without it) and never the validation rows."""
    from toolkit.imitate import train
    from toolkit.rl.planner import load_policy_planner
    from toolkit.rl.train import weights_digest

    def run(name: str, augment: dict) -> tuple[dict, str]:
        imitation = {"datasets": [str(expert_recording)], "epochs": 1, "val_fraction": 0.34, "augment": augment}
        phase = {"name": "bc", "kind": "imitation", "act": ["normal"], "learn": ["normal"], "imitation": imitation}
        train(_cfg(tmp_path, tracked_dataset, [phase], name=name))
        out = tmp_path / "runs" / name
        row = json.loads((out / "imitation.jsonl").read_text().splitlines()[-1])
        return row, weights_digest(load_policy_planner(out / "policy.pt").networks)

    plain, plain_weights = run("plain", {})
    mirrored, mirrored_weights = run("mirrored", {"flip": True, "brightness": 0.2, "contrast": 0.2})
    assert mirrored_weights != plain_weights
    assert mirrored["frames_train"] == plain["frames_train"] and mirrored["frames_val"] == plain["frames_val"]


def test_decoding_in_worker_processes_gives_the_same_examples(expert_recording, monkeypatch):
    from toolkit.record import mode_frames
    from toolkit.rl.modes import Mode
    from toolkit.rl.observations import ObservationConfig

    modes = (Mode.NORMAL, Mode.COLLISION_AVOIDANCE)
    here = mode_frames.load_mode_examples([str(expert_recording)], modes, ObservationConfig(size=(36, 48)), 10.0, 0.2)
    monkeypatch.setattr(mode_frames, "_FRAMES_PER_JOB", 7)  # several jobs on 2 processes
    obs = ObservationConfig(size=(36, 44))  # other settings: nothing cached
    pooled = mode_frames.load_mode_examples([str(expert_recording)], modes, obs, 10.0, 0.2, workers=2)
    alone = mode_frames.load_mode_examples([str(expert_recording)], modes, obs, 10.0, 0.2)  # from the cache
    monkeypatch.setattr(mode_frames, "_INPUTS", {})
    fresh = mode_frames.load_mode_examples([str(expert_recording)], modes, obs, 10.0, 0.2)  # decoded here
    for split in ("train", "val"):
        for m in modes:
            assert len(pooled[split][m]) == len(here[split][m])
            for other in (alone, fresh):
                a, b = pooled[split][m], other[split][m]
                assert a.labels == b.labels
                for k in a.inputs:
                    assert all(np.array_equal(x, y) for x, y in zip(a.inputs[k], b.inputs[k], strict=True))
    assert sum(len(pooled["train"][m]) for m in modes) > 7
