"""The depth range scan, the flat simulator that casts it without a renderer, and DAgger in that simulator."""

import math

import numpy as np
import pytest
import torch
from conftest import flat_dataset, make_tiny_dataset

from toolkit.flat.world import FlatWorld
from toolkit.rl.imitation import AugmentConfig, FlatConfig, augment_batch
from toolkit.rl.map_rays import MapRaysConfig
from toolkit.rl.modes import Mode
from toolkit.rl.scan import ScanConfig, bin_bearings, depth_scan
from toolkit.robot import Action, RobotConfig
from toolkit.scenes.occupancy import compute_occupancy
from toolkit.scenes.rooms import box_room
from toolkit.scenes.spec import Box, Role, SceneSpec
from toolkit.sim.kinematics import Pose2D

ROBOT = RobotConfig()
ORIGIN = Pose2D(1.0, 2.0, 0.0)


def _wall_depth(z: float, shape=(480, 640)) -> np.ndarray:
    """A level camera facing a plane wall at depth ``z`` that ends at the floor (floor pixels below it)."""
    h, w = shape
    fx = ROBOT.camera.fx
    v = np.arange(h)[:, None] - (h / 2 - 0.5)
    depth = np.full(shape, z, np.float32)
    floor = ROBOT.camera.mount_height * fx / np.maximum(v, 1e-9)  # depth where a pixel's ray meets the floor
    return np.where((v > 0) & (floor < z), floor, depth).astype(np.float32) * np.ones((1, w), np.float32)


def test_the_scan_of_a_wall_reads_its_horizontal_range_per_bearing_and_ignores_the_floor():
    cfg = ScanConfig(bins=8, range_m=3.0)
    scan = depth_scan(_wall_depth(1.5), ROBOT, cfg) * cfg.range_m
    # the nearest pixel of each bin is at its inner edge: range = z / cos(bearing of that edge)
    half = math.radians(ROBOT.camera.hfov_deg) / 2
    edges = np.linspace(-half, half, 9)
    inner = np.minimum(np.abs(edges[:-1]), np.abs(edges[1:]))
    np.testing.assert_allclose(scan, 1.5 / np.cos(inner), atol=0.02)
    far = depth_scan(_wall_depth(5.0), ROBOT, cfg)
    assert np.all(far == 1.0)  # beyond range_m; the floor in front is no obstacle
    assert bin_bearings(ROBOT.camera, 8)[0] < 0  # bin 0 is the rightmost (clockwise of the axis)


def _one_box_world(dx: float, half=(0.2, 0.2), z=(0.0, 0.5)) -> FlatWorld:
    """A 6 x 4 m room with a box ``dx`` ahead of the robot at ORIGIN (the far wall beyond the scan's range)."""
    room = box_room(width=6.0, depth=4.0)
    box = Box(
        name="crate",
        role=Role.FURNITURE,
        material=room.boxes[0].material,
        center=(ORIGIN.x + dx, ORIGIN.y, (z[0] + z[1]) / 2),
        half_size=(*half, (z[1] - z[0]) / 2),
    )
    spec = room.model_copy(update={"boxes": [*room.boxes, box]})
    return FlatWorld(spec, ROBOT, compute_occupancy(spec, ROBOT.height))


def test_the_flat_world_casts_the_scan_at_the_box_and_maps_what_it_saw():
    world = _one_box_world(2.0)  # its near face 1.8 m ahead of the base centre
    cfg = ScanConfig(bins=8)
    scan = world.scan(ORIGIN, cfg) * cfg.range_m
    gap = 1.8 - ROBOT.camera.mount_forward
    bearings = bin_bearings(ROBOT.camera, 8)
    assert np.all(np.abs(scan[3:5] - gap / np.cos(np.abs(bearings[3:5]))) < 0.02)  # the bins about the axis
    assert np.all(scan[[0, 7]] == cfg.range_m)  # the outer bins pass beside it
    assert abs(world.d_min(ORIGIN, 10.0) - gap) < 1e-6
    rays = MapRaysConfig(count=4, range_m=3.0)
    assert np.all(world.rays(ORIGIN, rays) == 1.0)  # nothing seen yet
    world.observe(ORIGIN)
    assert abs(world.rays(ORIGIN, rays)[0] * 3.0 - 1.8) < 0.05  # ray 0 (ahead) now ends at the near face
    turned = Pose2D(ORIGIN.x, ORIGIN.y, math.pi)  # facing away the map still holds it: a memory of the sides
    assert abs(world.rays(turned, rays)[2] * 3.0 - 1.8) < 0.05
    assert world.step(Pose2D(ORIGIN.x + 1.55, ORIGIN.y, 0.0), Action.FORWARD)[1]  # 0.07 m of gap: 0.1 m hits
    assert not world.step(Pose2D(ORIGIN.x + 1.45, ORIGIN.y, 0.0), Action.FORWARD)[1]


def test_a_box_below_the_view_is_not_in_the_scan_until_far_enough_to_be_seen():
    cfg = ScanConfig(bins=4)
    near = _one_box_world(0.8, z=(0.0, 0.1))  # 0.1 m tall: below the lower edge of the view up close
    assert np.all(near.scan(ORIGIN, cfg) == 1.0)
    far = _one_box_world(2.5, z=(0.0, 0.1))
    assert far.scan(ORIGIN, cfg).min() < 1.0


def test_the_flat_scan_matches_the_depth_scan_of_rendered_frames(tmp_path):
    from toolkit.episodes.episode import read_episodes
    from toolkit.sim.env import make_env

    root = make_tiny_dataset(tmp_path, episodes=2)
    spec = SceneSpec.load(root / "scenes" / "test_000" / "scene.json")
    eps = read_episodes(root / "episodes" / "test" / "content" / "test_000.json.gz")
    env = make_env(spec, eps)
    base = env.unwrapped
    world = FlatWorld(spec, base.cfg.robot, base.gt_map)
    cfg = ScanConfig(bins=24)
    errors = []
    try:
        for i in range(len(eps)):
            obs, info = env.reset(options={"episode_index": i})
            for k in range(6):
                T = np.asarray(info["T_world_base"], float).reshape(4, 4)
                pose = Pose2D(T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0]))
                errors.append(np.abs(depth_scan(obs["depth"], base.cfg.robot, cfg) - world.scan(pose, cfg)))
                obs, _, term, trunc, info = env.step(int(Action.TURN_LEFT if k % 2 else Action.FORWARD))
                if term or trunc:
                    break
    finally:
        env.close()
    err = np.concatenate(errors) * cfg.range_m
    assert np.median(err) < 0.02 and np.quantile(err, 0.9) < 0.1  # bins that straddle an edge differ most


def test_flipping_a_batch_mirrors_the_scan_bins():
    n = 16
    scan = torch.arange(6, dtype=torch.float32)[None].repeat(n, 1)
    batch = {"scan": scan, "nonspatial": torch.tensor([[0.5, 0.3]]).repeat(n, 1)}
    labels = torch.ones(n, dtype=torch.long)  # turn left
    turns = (Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT)
    out, y = augment_batch(batch, labels, turns, AugmentConfig(flip=True), np.random.default_rng(1))
    flipped = out["nonspatial"][:, 1] < 0
    assert flipped.any() and (~flipped).any()
    assert torch.equal(out["scan"][flipped], scan[flipped].flip(1)) and torch.equal(
        out["scan"][~flipped], scan[~flipped]
    )
    assert (y[flipped] == 2).all() and (y[~flipped] == 1).all()


@pytest.mark.slow
def test_flat_dagger_learns_from_its_rounds_and_the_checkpoint_drives_the_rendered_loop(tmp_path):
    import json

    import yaml

    from toolkit.config import validate_model
    from toolkit.imitate import train
    from toolkit.planning.loop import run_episode
    from toolkit.planning.stack import StackConfig
    from toolkit.rl.planner import load_policy_planner
    from toolkit.rl.train import TrainConfig
    from toolkit.sim.env import make_env

    root = make_tiny_dataset(tmp_path, episodes=2, split="train")
    cfg = {
        "name": "flat",
        "dataset": str(root),
        "runs_dir": str(tmp_path / "runs"),
        "policy": {
            "modes": ["normal", "collision_avoidance"],
            "observation": {"scan": {"bins": 12}, "map_rays": {"count": 8}},
        },
        "phases": [
            {
                "name": "flat",
                "kind": "flat_dagger",
                "act": ["normal", "collision_avoidance"],
                "learn": ["normal", "collision_avoidance"],
                "imitation": {"rounds": 2, "epochs": 3, "batch_size": 64, "lr": 0.003, "val_fraction": 0.0},
                "flat": {"scenes": 2, "episodes_per_scene": 4, "episodes_per_round": 6, "max_steps": 80, "workers": 1},
            }
        ],
    }
    train(validate_model(cfg, TrainConfig))
    run = tmp_path / "runs" / "flat"
    rows = [json.loads(ln) for ln in (run / "imitation.jsonl").read_text().splitlines()]
    drives = [r for r in rows if "driver" in r]
    assert [r["driver"] for r in drives] == ["experts", "learner"] and all(r["episodes"] == 6 for r in drives)
    normal = [r for r in rows if r.get("mode") == "normal"]
    assert normal[-1]["frames_train"] > normal[0]["frames_train"]  # round 1 added the learner's frames
    assert normal[-1]["train_eval_loss"] < normal[0]["train_loss"]
    assert (run / "flat" / "flat-0.npz").is_file() and (run / "flat" / "flat-1.json").is_file()
    # the checkpoint drives the rendered loop, reading the scan from the depth image
    planner = load_policy_planner(run / "policy.pt")
    spec = SceneSpec.load(root / "scenes" / "train_000" / "scene.json")
    from toolkit.episodes.episode import read_episodes

    eps = read_episodes(root / "episodes" / "train" / "content" / "train_000.json.gz")
    env = make_env(spec, eps)
    try:
        out = run_episode(env, 0, planner, StackConfig(pose="ground_truth"))
    finally:
        env.close()
    assert out.steps > 0 and sum(out.extra["mode_steps"].values()) > 0
    assert yaml.safe_load((run / "config.yaml").read_text())["phases"][0]["kind"] == "flat_dagger"
    assert planner.networks[Mode.NORMAL].scan is not None and not planner.networks[Mode.NORMAL].spatial


def test_in_the_flat_world_a_mode_that_reads_images_is_driven_by_its_expert_and_records_no_frames():
    from toolkit.experts.safe import SafeExpertConfig
    from toolkit.flat.dagger import FlatEpisode
    from toolkit.rl.observations import ObservationConfig
    from toolkit.rl.planner import PolicyConfig

    obs = ObservationConfig(scan=ScanConfig(bins=8, modes=(Mode.COLLISION_AVOIDANCE,)))
    policy = PolicyConfig(modes=(Mode.NORMAL, Mode.COLLISION_AVOIDANCE), observation=obs)
    world = _one_box_world(0.62)  # its face 0.42 m ahead: d_min 0.27 m < Th_depth, collision avoidance fires
    nets = {Mode.COLLISION_AVOIDANCE: policy.make_network(Mode.COLLISION_AVOIDANCE)}
    run = FlatEpisode(world, policy, SafeExpertConfig(), ORIGIN, (4.5, 2.0))
    trace: list = []
    frames, row = run.run(nets, 60, 0.0, np.random.default_rng(0), 0.2, trace=trace)
    assert {m for _, m, _, _ in trace} == {Mode.NORMAL, Mode.COLLISION_AVOIDANCE}
    assert frames and {m for m, _, _ in frames} == {Mode.COLLISION_AVOIDANCE}
    normal = [(a, label) for _, m, a, label in trace if m is Mode.NORMAL]
    assert all(a == label for a, label in normal)  # the normal expert drove its steps


def test_init_modes_starts_one_mode_from_another_checkpoint(tmp_path):
    from toolkit.config import validate_model
    from toolkit.rl.observations import ObservationConfig
    from toolkit.rl.planner import PolicyConfig, PolicyPlanner
    from toolkit.rl.train import TrainConfig, initial_networks

    obs = ObservationConfig(scan=ScanConfig(bins=8, modes=(Mode.COLLISION_AVOIDANCE,)))
    policy = PolicyConfig(modes=(Mode.NORMAL, Mode.COLLISION_AVOIDANCE), observation=obs)
    donor = {m: policy.make_network(m) for m in policy.modes}
    PolicyPlanner(policy, donor).save(tmp_path / "donor.pt")
    phase = {"name": "p", "kind": "ppo", "tasks": 1, "act": ["normal", "collision_avoidance"], "learn": ["normal"]}
    cfg = {"name": "r", "dataset": "d", "phases": [phase], "policy": policy.model_dump(mode="json")}
    _, nets = initial_networks(
        validate_model({**cfg, "init_modes": {"collision_avoidance": str(tmp_path / "donor.pt")}}, TrainConfig)
    )
    ca = nets[Mode.COLLISION_AVOIDANCE].state_dict()
    assert all(torch.equal(ca[k], v) for k, v in donor[Mode.COLLISION_AVOIDANCE].state_dict().items())
    fresh = nets[Mode.NORMAL].state_dict()
    assert not all(torch.equal(fresh[k], v) for k, v in donor[Mode.NORMAL].state_dict().items())
    other = PolicyConfig(modes=policy.modes)  # the donor's collision avoidance reads a scan; this one images
    bad = {
        **cfg,
        "policy": other.model_dump(mode="json"),
        "init_modes": {"collision_avoidance": str(tmp_path / "donor.pt")},
    }
    with pytest.raises(Exception, match="does not fit"):
        initial_networks(validate_model(bad, TrainConfig))


def test_the_scan_is_for_modes_with_a_waypoint_input():
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="no waypoint input for the scan"):
        ScanConfig(bins=8, modes=(Mode.TRACKING_FAILURE_AVOIDANCE,))
    assert (
        ScanConfig(bins=8).used_by(Mode.NORMAL) == 8
        and ScanConfig(bins=8).used_by(Mode.TRACKING_FAILURE_AVOIDANCE) == 0
    )


def _scan_policy(bins: int = 8, rays: int = 8):
    from toolkit.rl.observations import ObservationConfig
    from toolkit.rl.planner import PolicyConfig

    obs = ObservationConfig(scan=ScanConfig(bins=bins), map_rays=MapRaysConfig(count=rays))
    return PolicyConfig(modes=(Mode.NORMAL, Mode.COLLISION_AVOIDANCE), observation=obs)


def test_a_flat_ppo_episode_closes_every_step_and_a_collision_ends_it_terminal_with_the_penalty():
    from toolkit.experts.safe import SafeExpertConfig
    from toolkit.flat.dagger import FlatEpisode
    from toolkit.flat.ppo import ppo_episode

    torch.manual_seed(0)
    policy = _scan_policy()
    nets = {m: policy.make_network(m).eval() for m in policy.modes}
    world = _one_box_world(0.9)  # the goal lies beyond a crate: the untrained networks mostly hit something
    outcomes = set()
    for seed in range(6):
        run = FlatEpisode(world, policy, SafeExpertConfig(), ORIGIN, (4.5, 2.0))
        gen = torch.Generator().manual_seed(seed)
        bufs, row = ppo_episode(run, nets, policy.modes, gen, 200, 0.2)
        outcomes.add(row["outcome"])
        assert sum(len(b) for b in bufs.values()) == row["steps"]  # every step of a learning mode is kept
        for buf in bufs.values():
            assert not buf.open and len(buf.actions) == len(buf.rewards) == len(buf.inputs)
            if len(buf):
                assert buf.terminal[-1] or buf.cut[-1]  # each trajectory ends: appendable across episodes
        if row["outcome"] == "collision":
            last = max(bufs.values(), key=lambda b: len(b) and b.terminal[-1])
            assert last.terminal[-1] and last.rewards[-1] <= -policy.rewards.r_co + 6  # progress is at most +5
    assert "collision" in outcomes
    # through the waypoints, only the episode's end (a collision or the goal) is terminal
    run = FlatEpisode(world, policy, SafeExpertConfig(), ORIGIN, (4.5, 2.0))
    for seed in range(3):
        bufs, row = ppo_episode(run, nets, policy.modes, torch.Generator().manual_seed(seed), 200, 0.2, True)
        terminals = sum(sum(b.terminal) for b in bufs.values())
        assert terminals == (row["outcome"] != "timeout")


def _flat_ppo_run(tmp_path, iterations: int, warmup: int) -> dict:
    from toolkit.config import validate_model
    from toolkit.imitate import train
    from toolkit.rl.train import TrainConfig

    ds = flat_dataset(tmp_path)
    cfg = {
        "name": "ppo",
        "dataset": str(ds),
        "runs_dir": str(tmp_path / "runs"),
        "init_from": str(tmp_path / "init.pt"),
        "policy": _scan_policy().model_dump(mode="json"),
        "ppo": {"lr": 0.001, "epochs": 2, "minibatches": 2},
        "phases": [
            {
                "name": "p",
                "kind": "flat_ppo",
                "act": ["normal", "collision_avoidance"],
                "learn": ["normal", "collision_avoidance"],
                "flat": {
                    "scenes": 2,
                    "episodes_per_scene": 3,
                    "episodes_per_round": 4,
                    "scenes_per_round": 2,
                    "max_steps": 40,
                    "workers": 1,
                    "iterations": iterations,
                    "value_warmup": warmup,
                },
            }
        ],
    }
    return train(validate_model(cfg, TrainConfig))


def test_flat_ppo_fits_the_critics_first_then_updates_the_actors_and_resumes(tmp_path):
    import json

    from toolkit.rl.planner import PolicyPlanner, read_checkpoint

    torch.manual_seed(0)
    policy = _scan_policy()
    PolicyPlanner(policy, {m: policy.make_network(m) for m in policy.modes}).save(tmp_path / "init.pt")

    def weights(name: str) -> dict:
        return read_checkpoint(tmp_path / name)["networks"]["normal"]

    init = weights("init.pt")
    _flat_ppo_run(tmp_path, iterations=1, warmup=1)
    after_warmup = weights("runs/ppo/policy.pt")
    changed = {k for k in init if not torch.equal(init[k].float(), after_warmup[k].float())}
    assert changed and all(k.startswith("critic.") for k in changed)  # the critic alone learnt
    _flat_ppo_run(tmp_path, iterations=2, warmup=1)  # a rerun with more iterations resumes after the first
    rows = [json.loads(ln) for ln in (tmp_path / "runs/ppo/imitation.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == ["p/0", "p/1"]
    assert rows[0]["normal"]["critic_only"] and not rows[1]["normal"]["critic_only"]
    assert rows[1]["episodes"] == 4 and rows[1]["normal"]["steps"] > 0
    final = weights("runs/ppo/policy.pt")
    assert any(not torch.equal(after_warmup[k].float(), final[k].float()) for k in final if k.startswith("actor."))
    assert (tmp_path / "runs/ppo/flat/p-ppo.pt").is_file()  # the optimisers' state, for the resume


def test_a_flat_ppo_phase_needs_iterations_and_scan_reading_learners():
    from pydantic import ValidationError

    from toolkit.errors import ConfigError
    from toolkit.rl.train import PhaseConfig, TrainConfig, check_phases

    with pytest.raises(ValidationError, match="flat.iterations >= 1"):
        PhaseConfig(name="p", kind="flat_ppo", act=("normal",), learn=("normal",))
    phase = PhaseConfig(name="p", kind="flat_ppo", act=("normal",), learn=("normal",), flat={"iterations": 1})
    with pytest.raises(ConfigError, match="read images"):
        check_phases(TrainConfig(name="x", dataset="d", phases=[phase]))


def _plain_room(poster: bool = False) -> FlatWorld:
    """A 6 x 4 m room with plain walls and floor; ``poster``: a textured poster 4.95 m ahead of ORIGIN."""
    from toolkit.scenes.rooms import MATERIALS

    room = box_room(width=6.0, depth=4.0, walls=("white",) * 4, floor="white")
    boxes, materials = list(room.boxes), list(room.materials)
    if poster:
        boxes.append(
            Box(name="poster", role=Role.POSTER, material="brick", center=(5.94, 2.0, 0.6), half_size=(0.01, 0.4, 0.3))
        )
        materials += [m for m in MATERIALS if m.name == "brick"]
    spec = room.model_copy(update={"boxes": boxes, "materials": materials})
    return FlatWorld(spec, ROBOT, compute_occupancy(spec, ROBOT.height))


def test_the_flat_texture_bins_see_textured_surfaces_posters_and_floors_but_not_plain_ones():
    cfg = ScanConfig(bins=24, texture=True)
    assert not _plain_room().texture(ORIGIN, cfg).any()
    with_poster = _plain_room(poster=True).texture(ORIGIN, cfg)
    # the poster spans +-4.7 deg of the 57 deg view: the middle bins only
    assert with_poster[10:14].min() > 0 and with_poster[:8].max() == 0 and with_poster[16:].max() == 0
    textured = _one_box_world(2.0)  # brick walls, tiled floor
    assert textured.texture(ORIGIN, cfg).min() == 1.0


def test_keypoint_texture_counts_the_keypoints_with_depth_per_bin_up_to_full():
    from toolkit.rl.scan import keypoint_texture

    cfg = ScanConfig(bins=4, texture=True, texture_full=2)
    cam = ROBOT.camera
    uv = np.array([[0.0, 10.0], [1.0, 200.0], [5.0, 300.0], [639.0, 240.0], [330.0, 240.0], [330.0, 100.0]])
    depth = np.array([1.0, 2.0, 0.0, 1.5, 1.0, 0.0])  # the third and the last have no depth: not counted
    # bin 0 is the rightmost (the largest u); u = 330 is just right of the centre: bin 1
    np.testing.assert_allclose(keypoint_texture(uv, depth, cam, cfg), [0.5, 0.5, 0.0, 1.0])


def test_the_flat_world_loses_the_track_after_lost_steps_views_without_texture():
    from toolkit.experts.safe import SafeExpertConfig
    from toolkit.flat.dagger import FlatEpisode

    policy = _scan_policy()
    run = FlatEpisode(_plain_room(), policy, SafeExpertConfig(), ORIGIN, (4.5, 2.0), FlatConfig(lost_share=0.1))
    _, row = run.run(None, 60, 0.0, np.random.default_rng(0), 0.2)
    assert row["outcome"] == "tracking_failure" and row["steps"] == 2
    run = FlatEpisode(_plain_room(), policy, SafeExpertConfig(), ORIGIN, (4.5, 2.0))  # lost_share 0: never
    assert run.run(None, 60, 0.0, np.random.default_rng(0), 0.2)[1]["outcome"] == "success"


def test_a_scan_checkpoint_without_texture_widens_into_a_texture_network_that_acts_the_same():
    from toolkit.rl.planner import PolicyPlanner, networks_from_checkpoint

    torch.manual_seed(0)
    plain = _scan_policy()
    nets = {m: plain.make_network(m) for m in plain.modes}
    ck = PolicyPlanner(plain, nets).state_dict()
    obs = plain.observation.model_copy(update={"scan": ScanConfig(bins=8, texture=True)})
    textured = plain.model_copy(update={"observation": obs})
    widened = networks_from_checkpoint(ck, textured, widen=True)
    x = {"nonspatial": torch.randn(5, 2), "rays": torch.rand(5, 8), "scan": torch.rand(5, 8)}
    for m in plain.modes:
        before, _ = nets[m](x)
        after, _ = widened[m]({**x, "texture": torch.rand(5, 8)})
        torch.testing.assert_close(before, after)


def test_the_flat_experts_judge_views_by_the_texture_where_the_track_can_be_lost():
    from toolkit.experts.safe import SafeExpertConfig
    from toolkit.flat.dagger import FlatEpisode
    from toolkit.flat.world import FlatViews

    cfg = ScanConfig(bins=24, texture=True)
    assert FlatViews(_plain_room(), cfg).render(ORIGIN.x, ORIGIN.y, ORIGIN.yaw) == 0.0
    assert 0 < FlatViews(_plain_room(poster=True), cfg).render(ORIGIN.x, ORIGIN.y, ORIGIN.yaw) < 1000
    policy = _scan_policy()
    world = _plain_room(poster=True)
    assert (
        FlatEpisode(world, policy, SafeExpertConfig(), ORIGIN, (4.5, 2.0), FlatConfig(lost_share=0.1)).experts.views
        is not None
    )
    assert FlatEpisode(world, policy, SafeExpertConfig(), ORIGIN, (4.5, 2.0)).experts.views is None


def test_bench_texture_compares_the_flat_texture_with_rendered_keypoints(tmp_path):
    import argparse

    from toolkit.bench.texture import run as bench_texture

    root = make_tiny_dataset(tmp_path, episodes=2)
    args = argparse.Namespace(dataset=str(root), split="test", episodes=2, steps=4, bins=12)
    out = bench_texture(args)
    assert out["bench"] == "texture" and 2 <= out["frames"] <= 8
    # every surface of the tiny apartments is textured: the flat bins read 1, and so do most rendered ones
    assert (
        out["bin_agreement_at_0.5"] > 0.6
        and sum(r["frames"] for r in out["features_by_flat_share"].values()) == out["frames"]
    )


def test_bench_flat_policy_drives_a_checkpoint_on_apartments_it_was_not_trained_on(tmp_path):
    import argparse

    from toolkit.bench.flat import add_policy_parser, run_policy
    from toolkit.rl.planner import PolicyPlanner

    torch.manual_seed(0)
    policy = _scan_policy()
    PolicyPlanner(policy, {m: policy.make_network(m) for m in policy.modes}).save(tmp_path / "p.pt")
    parser = argparse.ArgumentParser()
    add_policy_parser(parser.add_subparsers(dest="bench"))
    common = [
        str(tmp_path / "p.pt"),
        "--scenes",
        "1",
        "--episodes",
        "3",
        "--max-steps",
        "30",
        "--waypoints",
        "seen_map",
    ]
    args = parser.parse_args(["flat-policy", *common])
    out = run_policy(args)
    assert out["episodes"] == 3 and out["apartments"] == [300, 300]
    assert out["success"] + out["collision"] + out["tracking_failure"] + out["timeout"] == 3
    assert out["tracking_failure"] == 0  # lost_share 0: the flat world never loses the track
    seen = run_policy(parser.parse_args(["flat-policy", *common, "--experts", "--expert-knowledge", "seen"]))
    assert seen["driver"] == "experts" and seen["expert_knowledge"] == "seen" and seen["episodes"] == 3


def test_experts_that_know_the_seen_map_meet_an_obstacle_only_once_the_camera_has_seen_it():
    from toolkit.flat.known import SeenKnowledge

    world = _one_box_world(1.0)  # its near face 0.8 m ahead of the base centre
    g = world.grid
    known = SeenKnowledge(world.seen, g.resolution, g.origin, ROBOT.radius)
    near = Pose2D(ORIGIN.x + 0.55, ORIGIN.y, 0.0)  # 0.07 m of gap: a forward step hits the box
    v, w = ROBOT.velocities(Action.FORWARD)

    def known_hit() -> bool:
        _, collision = known.around(near.x, near.y)
        return collision.move(near, v, w, ROBOT.action_duration, ROBOT.radius)[1]

    assert world.step(near, Action.FORWARD)[1]
    assert not known_hit()  # nothing seen yet: the experts would drive on
    world.observe(ORIGIN)
    assert known_hit()
    grid, collision = known.around(near.x, near.y)
    xs, ys = np.broadcast_arrays(*grid.cell_centers())
    pts = np.stack([xs.ravel(), ys.ravel()], 1)
    exact = collision.clearance(pts)
    assert np.all(np.abs(grid.clearance.ravel() - exact) < g.resolution)  # the grid's paths see the same cells


def test_seen_map_experts_reach_a_goal_and_meet_the_side_of_a_box_they_never_saw():
    from toolkit.experts.safe import SafeExpertConfig
    from toolkit.flat.dagger import FlatEpisode

    expert = SafeExpertConfig.model_validate({"experts": {"normal": "search"}})

    def drive(goal, knowledge: str) -> tuple[list, dict]:
        world = _one_box_world(1.0)
        flat = FlatConfig(waypoints="seen_map", expert_knowledge=knowledge)
        run = FlatEpisode(world, _scan_policy(), expert, ORIGIN, goal, flat)
        return run.run(None, 300, 0.0, np.random.default_rng(0), 0.2)

    frames, row = drive((ORIGIN.x + 2.0, ORIGIN.y + 1.2), "seen")
    assert row["outcome"] == "success" and frames
    # straight behind the box: they pass its seen front face and turn into its side, which the camera, facing
    # ahead, never saw -- what the ground-truth experts know and a clone's inputs do not hold
    behind = (ORIGIN.x + 2.0, ORIGIN.y)
    assert drive(behind, "world")[1]["outcome"] == "success"
    assert drive(behind, "seen")[1]["outcome"] == "collision"


class _AlwaysForward(torch.nn.Module):
    """A mode network that always prefers forward (then left, then right)."""

    def forward(self, x: dict) -> tuple[torch.Tensor, torch.Tensor]:
        n = next(iter(x.values())).shape[0]
        return torch.tensor([[3.0, 2.0, 1.0]]).repeat(n, 1), torch.zeros(n)


def test_the_shield_on_the_seen_map_turns_a_network_from_a_box_it_has_seen():
    from toolkit.experts.safe import SafeExpertConfig
    from toolkit.flat.dagger import FlatEpisode
    from toolkit.planning.shield import ActionShield, ShieldConfig

    policy = _scan_policy()
    nets = {m: _AlwaysForward() for m in (Mode.NORMAL, Mode.COLLISION_AVOIDANCE)}
    world = _one_box_world(1.0)  # straight ahead
    run = FlatEpisode(world, policy, SafeExpertConfig(), ORIGIN, (ORIGIN.x + 2.0, ORIGIN.y))
    assert run.run(nets, 20, 0.0, np.random.default_rng(0), 0.2)[1]["outcome"] == "collision"
    shield = ActionShield(ROBOT, ShieldConfig(enabled=True, steps=3, margin=0.02))
    trace: list = []
    _, row = run.run(nets, 20, 0.0, np.random.default_rng(0), 0.2, trace, shield)
    assert row["outcome"] == "timeout" and shield.overrides > 0  # past the box (later, a wall: it only goes forward)
    assert {a for _, _, a, _ in trace} >= {Action.FORWARD, Action.TURN_LEFT}
