"""The nav-map rays input (observation.map_rays, a memory of the sides): geometry, replay from recordings,
networks that widen to it, and cloning with it."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from pydantic import ValidationError

from toolkit.planning.local import NavMapView
from toolkit.rl.map_rays import MapRaysConfig, map_rays
from toolkit.rl.modes import Mode

RES = 0.05


def _room(wall_x: float | None = None, wall_y: float | None = None) -> NavMapView:
    """A 4 x 4 m map centred on the origin: free, unknown on the left half of the rows, and walls."""
    n = int(4 / RES)
    grid = np.zeros((n, n), np.int8)
    grid[:, : n // 4] = -1  # unknown cells read as free
    origin = (-2.0, -2.0)
    if wall_x is not None:
        grid[:, round((wall_x + 2) / RES) :] = 100
    if wall_y is not None:
        grid[round((wall_y + 2) / RES) :, :] = 100
    return NavMapView(grid, origin, RES)


def test_rays_read_the_distance_to_the_first_occupied_cell_around_the_body():
    cfg = MapRaysConfig(count=4, range_m=1.0)
    rays = map_rays(_room(wall_x=0.5), (0.0, 0.0, 0.0), cfg)
    # bearings: ahead, left, behind, right (counter-clockwise from the heading)
    assert rays[0] == pytest.approx(0.5, abs=RES) and rays[1:].tolist() == [1.0, 1.0, 1.0]
    # turned to face +y: the wall at x = 0.5 is now on the right; a second wall 0.3 m ahead
    rays = map_rays(_room(wall_x=0.5, wall_y=0.3), (0.0, 0.0, np.pi / 2), cfg)
    assert rays[0] == pytest.approx(0.3, abs=RES) and rays[3] == pytest.approx(0.5, abs=RES)
    assert rays[1] == 1.0 and rays[2] == 1.0
    assert rays.dtype == np.float32 and rays.shape == (4,)
    # farther than range_m, no map, and off
    assert map_rays(_room(wall_x=1.8), (0.0, 0.0, 0.0), cfg)[0] == 1.0
    assert map_rays(None, (0.0, 0.0, 0.0), cfg).tolist() == [1.0] * 4
    assert MapRaysConfig().count == 0 and MapRaysConfig().used_by(Mode.NORMAL) == 0


def test_rays_go_only_to_modes_with_a_nonspatial_input():
    assert MapRaysConfig(count=8).used_by(Mode.COLLISION_AVOIDANCE) == 8
    assert MapRaysConfig(count=8).used_by(Mode.TRACKING_FAILURE_AVOIDANCE) == 0
    with pytest.raises(ValidationError, match="no waypoint input"):
        MapRaysConfig(count=8, modes=["tracking_failure_avoidance"])


def test_a_network_widened_to_the_rays_acts_as_before_until_they_are_learnt():
    from toolkit.rl.planner import PolicyConfig, PolicyPlanner, networks_from_checkpoint

    plain = PolicyConfig(observation={"size": [32, 40]})
    ck = PolicyPlanner(plain).state_dict()
    rays_cfg = PolicyConfig(observation={"size": [32, 40], "map_rays": {"count": 12}})
    with pytest.raises(RuntimeError):  # without widening the shapes do not fit
        networks_from_checkpoint(ck, rays_cfg)
    widened = networks_from_checkpoint(ck, rays_cfg, widen=True)
    before = networks_from_checkpoint(ck, plain)
    gen = torch.Generator().manual_seed(0)
    x = {
        "rgb": torch.rand(3, 3, 32, 40, generator=gen),
        "depth": torch.rand(3, 1, 32, 40, generator=gen),
        "fpm": torch.rand(3, 1, 32, 40, generator=gen),
        "nonspatial": torch.rand(3, 2, generator=gen),
    }
    for mode in (Mode.NORMAL, Mode.COLLISION_AVOIDANCE):
        xm = {k: v for k, v in x.items() if k in ("nonspatial", *before[mode].spatial_names)}
        logits, value = before[mode](xm)
        logits_w, value_w = widened[mode]({**xm, "rays": torch.rand(3, 12, generator=gen)})
        assert torch.allclose(logits, logits_w, atol=1e-6) and torch.allclose(value, value_w, atol=1e-6)
    assert widened[Mode.TRACKING_FAILURE_AVOIDANCE].rays is None


def test_flip_augmentation_mirrors_the_rays_about_the_heading():
    from toolkit.rl.imitation import AugmentConfig, augment_batch
    from toolkit.rl.modes import MODE_ACTIONS

    k = 8
    rays = torch.arange(k, dtype=torch.float32).repeat(16, 1)
    batch = {"nonspatial": torch.rand(16, 2), "rays": rays}
    out, _ = augment_batch(
        batch,
        torch.zeros(16, dtype=torch.long),
        MODE_ACTIONS[Mode.NORMAL],
        AugmentConfig(flip=True),
        np.random.default_rng(0),
    )
    mirrored = out["nonspatial"][:, 1] != batch["nonspatial"][:, 1]
    assert 0 < int(mirrored.sum()) < 16
    for i in range(16):  # bearing j reads what bearing -j read: ahead and behind stay, left and right swap
        expected = [(-j) % k for j in range(k)] if mirrored[i] else list(range(k))
        assert out["rays"][i].tolist() == expected


def test_the_replayed_map_of_a_recording_is_the_map_the_stack_saved(expert_recording):
    from toolkit.record.map_replay import RecordedNavMap, recording_settings
    from toolkit.record.reader import RecordedDataset

    ds = RecordedDataset(expert_recording)
    stack, robot = recording_settings(ds.root)
    for ep in ds.episodes[:2]:
        replay = RecordedNavMap(ep.folder, ep.frames, stack, robot)
        view = replay.view_at(len(ep) - 1, ep.depth)
        saved = np.load(ep.folder / "navmap.npy")
        known = (saved != -1) | (view.grid != -1)
        agree = (saved == view.grid)[known].mean()
        assert known.sum() > 500 and agree > 0.98, (known.sum(), agree)  # depth PNGs hold millimetres
        with pytest.raises(ValueError, match="in order"):
            replay.view_at(0, ep.depth)


def test_cloning_with_rays_starts_from_a_checkpoint_without_them(tmp_path, tracked_dataset, expert_recording):
    from toolkit.imitate import train
    from toolkit.record import mode_frames
    from toolkit.rl.planner import load_policy_planner
    from toolkit.rl.train import TrainConfig

    def cfg(name: str, observation: dict, **kw) -> TrainConfig:
        phase = {
            "name": "bc",
            "kind": "imitation",
            "act": ["normal", "collision_avoidance"],
            "learn": ["normal"],
            "imitation": {"datasets": [str(expert_recording)], "epochs": 1, "val_fraction": 0.34},
        }
        return TrainConfig.model_validate(
            {
                "name": name,
                "dataset": str(tracked_dataset),
                "split": "test",
                "runs_dir": str(tmp_path / "runs"),
                "phases": [phase],
                "policy": {"observation": observation},
                "stack": {"pose": "ground_truth"},
                **kw,
            }
        )

    small = {"size": [48, 64]}
    train(cfg("plain", small))
    plain = tmp_path / "runs" / "plain" / "policy.pt"
    with_rays = {**small, "map_rays": {"count": 16}}
    train(cfg("rays", with_rays, init_from=str(plain)))
    planner = load_policy_planner(tmp_path / "runs" / "rays" / "policy.pt")
    assert planner.needs_navmap and planner.networks[Mode.NORMAL].rays is not None
    # the examples carry the rays, in [0, 1], some of them nearer than the range
    from toolkit.rl.observations import ObservationConfig

    ex = mode_frames.load_mode_examples([str(expert_recording)], (Mode.NORMAL,), ObservationConfig(**with_rays), 10.0)
    rays = np.stack(ex["train"][Mode.NORMAL].inputs["rays"] + ex["val"][Mode.NORMAL].inputs.get("rays", []))
    assert rays.shape[1] == 16 and rays.min() >= 0 and rays.max() <= 1 and (rays < 1).any()
    row = json.loads((tmp_path / "runs" / "rays" / "imitation.jsonl").read_text().splitlines()[-1])
    assert row["frames_train"] + row["frames_val"] == len(rays)
    # a checkpoint with other rays than the config's is refused by name
    from toolkit.errors import ConfigError

    with pytest.raises(ConfigError, match="map_rays"):
        train(cfg("other", {**small, "map_rays": {"count": 8}}, init_from=str(tmp_path / "runs/rays/policy.pt")))


def test_the_rays_a_policy_read_live_are_those_replayed_from_its_recording(tmp_path, tracked_dataset, monkeypatch):
    """Cloning reads what acting read: a policy with rays drives (and records) an episode; the rays rebuilt
    from the recording's depth and poses are those the planner computed at each step."""
    from toolkit.record.map_replay import RecordedNavMap, recording_settings
    from toolkit.record.reader import RecordedDataset
    from toolkit.record.recorder import RecordConfig, record
    from toolkit.rl import planner as planner_module
    from toolkit.rl.planner import PolicyConfig, PolicyPlanner

    cfg = PolicyConfig(observation={"size": [48, 64], "map_rays": {"count": 16}})
    PolicyPlanner(cfg).save(tmp_path / "rays.pt")
    live = []
    original = planner_module.map_rays
    monkeypatch.setattr(planner_module, "map_rays", lambda *a: live.append(original(*a)) or live[-1])
    out = tmp_path / "rec"
    rec = RecordConfig(
        name="rays",
        dataset=str(tracked_dataset),
        split="test",
        output_dir=str(out),
        planner="policy",
        checkpoint=str(tmp_path / "rays.pt"),
        max_episodes=1,
        slam=False,
        workers=1,
        env={"max_episode_steps": 30},
    )
    record(rec)
    ep = RecordedDataset(out).episodes[0]
    replay = RecordedNavMap(ep.folder, ep.frames, *recording_settings(out))
    rays_cfg = cfg.observation.map_rays
    replayed = [map_rays(replay.view_at(i, ep.depth), replay.pose(i), rays_cfg) for i in range(len(live))]
    assert len(live) == len(ep) - 1 >= 5
    assert (np.array(live) < 1).any()
    assert np.abs(np.array(live) - np.array(replayed)).max() <= 0.1  # a cell at most: depth PNGs hold millimetres
