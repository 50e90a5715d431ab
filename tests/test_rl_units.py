"""PPO mode policies: rewards (eq. 7-24), switching, networks, observations, GAE and the PPO loss."""

import math

import numpy as np
import pytest
import torch

from toolkit.errors import DataError
from toolkit.rl.modes import MODE_ACTIONS, Mode, ModeSwitch, SwitchConfig
from toolkit.rl.networks import ModeNetwork, NetworkConfig, NonLocalAttention, ResNet18
from toolkit.rl.observations import ObservationConfig, feature_point_image, mode_inputs
from toolkit.rl.planner import PolicyConfig, PolicyPlanner, load_policy_planner, read_checkpoint
from toolkit.rl.ppo import PPOConfig, RolloutBuffer, compute_gae, ppo_loss
from toolkit.rl.rewards import (
    RewardConfig,
    Signals,
    collision_avoidance_reward,
    depth_stats,
    normal_reward,
    tracking_failure_reward,
)
from toolkit.robot import Action

C = RewardConfig()


def sig(d=1.0, a=0.0, dmin=1.0, davg=2.0, n=500):
    return Signals(d, a, dmin, davg, n)


# ---- rewards ------------------------------------------------------------------------------------
def test_normal_reward_terms_by_hand():
    r = normal_reward(sig(d=0.5, a=0.3), sig(d=0.4, a=-0.1), collided=False, tracking_failure=False, c=C)
    assert r["ds"] == pytest.approx(50 * 0.1)  # eq. 9-10
    assert r["ag"] == pytest.approx(1 * (0.3 - 0.1))  # eq. 11 on |angle|
    assert r["wp"] == 0 and r["o"] == 0 and r["tr"] == 0
    r = normal_reward(sig(d=0.3), sig(d=0.15), collided=True, tracking_failure=True, c=C)
    assert r["wp"] == 20 and r["o"] == -20 and r["tr"] == -20  # eq. 8, 12, 13
    assert sum(r.values()) == pytest.approx(20 + 50 * 0.15 - 40)


def test_collision_avoidance_rewards_increasing_depth_and_clips_the_sum():
    r = collision_avoidance_reward(sig(dmin=0.25, davg=1.00), sig(dmin=0.27, davg=1.02), collided=False, c=C)
    assert r["mindepth"] == pytest.approx(50 * 0.02) and r["avgdepth"] == pytest.approx(60 * 0.02)  # intent
    r = collision_avoidance_reward(sig(dmin=0.2, davg=1.0), sig(dmin=0.4, davg=1.5), collided=False, c=C)
    assert r["mindepth"] + r["avgdepth"] == pytest.approx(5.0)  # clipped to [-5, 5]
    r = collision_avoidance_reward(sig(dmin=0.4, davg=1.5), sig(dmin=0.2, davg=1.0), collided=False, c=C)
    assert r["mindepth"] + r["avgdepth"] == pytest.approx(-5.0)
    r = collision_avoidance_reward(sig(d=0.3), sig(d=0.1), collided=True, c=C)
    assert r["o"] == -20 and r["wp"] == 0 and r["ds"] == pytest.approx(10)  # no waypoint bonus with a collision


def test_tracking_failure_reward_features_back_and_failures():
    r = tracking_failure_reward(sig(n=200), sig(n=230), False, False, backward_run=0, c=C)
    assert r == {"po": pytest.approx(3.0), "tr": 0.0, "back": 0.0}
    r = tracking_failure_reward(sig(n=200), sig(n=400), False, False, backward_run=2, c=C)
    assert r["po"] == 6.0 and r["back"] == 0.0  # clipped; two backward steps are still allowed
    r = tracking_failure_reward(sig(n=400), sig(n=0), False, True, backward_run=3, c=C)
    assert r == {"po": -6.0, "tr": -20.0, "back": -5.0}
    assert tracking_failure_reward(sig(), sig(), True, True, 0, C)["tr"] == -20.0  # eq. 24: collision first


def test_depth_stats_ignore_invalid_pixels():
    d = np.array([[0.0, 0.5], [2.0, 0.0]], np.float32)
    assert depth_stats(d, 10.0) == (0.5, 1.25)
    assert depth_stats(np.zeros((2, 2), np.float32), 10.0) == (10.0, 10.0)


# ---- switching ----------------------------------------------------------------------------------
def test_switching_needs_two_steps_and_prefers_collision_avoidance():
    modes = (Mode.NORMAL, Mode.COLLISION_AVOIDANCE, Mode.TRACKING_FAILURE_AVOIDANCE)
    s = ModeSwitch(SwitchConfig(), modes)
    assert s.update(0.2, 500, False) == Mode.NORMAL  # one step below Th_depth is not enough
    assert s.update(0.2, 500, False) == Mode.COLLISION_AVOIDANCE
    assert s.update(0.5, 500, False) == Mode.NORMAL  # the run is broken at once
    assert s.update(0.5, 100, False) == Mode.NORMAL
    assert s.update(0.5, 100, False) == Mode.TRACKING_FAILURE_AVOIDANCE
    assert s.update(0.5, 100, True) == Mode.NORMAL  # not while the waypoint is the goal
    s.reset()
    s.update(0.2, 100, False)
    assert s.update(0.2, 100, False) == Mode.COLLISION_AVOIDANCE  # both hold: avoid the collision
    baseline = ModeSwitch(SwitchConfig(), (Mode.NORMAL,))
    assert [baseline.update(0.1, 0, False) for _ in range(3)] == [Mode.NORMAL] * 3


def test_mode_actions_follow_the_paper():
    assert MODE_ACTIONS[Mode.TRACKING_FAILURE_AVOIDANCE][-1] == Action.BACKWARD
    assert Action.BACKWARD not in MODE_ACTIONS[Mode.NORMAL] + MODE_ACTIONS[Mode.COLLISION_AVOIDANCE]


# ---- networks and observations ------------------------------------------------------------------
def _inputs(b=2, h=60, w=80):
    return {
        "rgb": torch.rand(b, 3, h, w),
        "depth": torch.rand(b, 1, h, w),
        "fpm": torch.rand(b, 1, h, w),
        "nonspatial": torch.rand(b, 2),
    }


@pytest.mark.parametrize("mode", list(Mode))
def test_network_shapes_and_attention(mode):
    torch.manual_seed(0)
    net = ModeNetwork(mode, NetworkConfig(width=0.125, pool=(2, 2)))
    logits, value = net(_inputs())
    assert logits.shape == (2, len(MODE_ACTIONS[mode])) and value.shape == (2,)
    for branch in net.spatial.values():
        att = branch.attention.last_attention
        assert att.shape == (2, 4, 4) and torch.allclose(att.sum(-1), torch.ones(2, 4))
    if net.nonspatial is not None:
        assert torch.allclose(net.nonspatial.last_weights.sum(-1), torch.ones(2))
    assert (net.nonspatial is None) == (mode == Mode.TRACKING_FAILURE_AVOIDANCE)


def test_resnet18_has_eight_basic_blocks_and_width_scales_channels():
    full = ResNet18(3, width=1.0)
    assert len(full.layers) == 8 and full.out_channels == 512
    assert ResNet18(3, width=0.25).out_channels == 128


def test_nonlocal_block_starts_as_identity():
    x = torch.rand(1, 16, 3, 3)
    assert torch.equal(NonLocalAttention(16)(x), x)  # gamma = 0 at initialisation (SAGAN)


def test_feature_point_image_is_binary_and_pooled():
    uv = np.array([[0.0, 0.0], [3.9, 3.9], [639.0, 479.0], [320.0, 240.0]])
    img = feature_point_image(uv, (480, 640), (120, 160))
    assert img.shape == (120, 160) and set(np.unique(img)) == {0.0, 1.0}
    assert img[0, 0] == 1 and img.sum() == 3  # the first two fall in the same 4x4 cell


def test_mode_inputs_per_mode():
    rgb = np.zeros((480, 640, 3), np.uint8)
    depth = np.full((480, 640), 5.0, np.float32)
    cfg = ObservationConfig(size=(60, 80))
    x = mode_inputs(Mode.COLLISION_AVOIDANCE, rgb, depth, np.zeros((0, 2)), (0.6, 0.1), 10.0, cfg)
    assert set(x) == {"depth", "nonspatial"} and x["depth"].shape == (1, 60, 80) and np.allclose(x["depth"], 0.5)
    x = mode_inputs(Mode.TRACKING_FAILURE_AVOIDANCE, rgb, depth, np.zeros((0, 2)), None, 10.0, cfg)
    assert set(x) == {"rgb", "depth", "fpm"}
    with pytest.raises(ValueError, match="waypoint"):
        mode_inputs(Mode.NORMAL, rgb, depth, np.zeros((0, 2)), None, 10.0, cfg)


# ---- PPO ----------------------------------------------------------------------------------------
def test_gae_matches_the_recursion_and_respects_terminal_and_cut():
    g, lam = 0.9, 0.8
    r = np.array([1.0, 2.0, 3.0])
    v = np.array([0.5, 1.0, 1.5])
    none = np.zeros(3, bool)
    adv, ret = compute_gae(r, v, none, none, np.zeros(3), 4.0, g, lam)
    d2 = 3 + g * 4.0 - 1.5
    d1 = 2 + g * 1.5 - 1.0
    d0 = 1 + g * 1.0 - 0.5
    expect = [d0 + g * lam * (d1 + g * lam * d2), d1 + g * lam * d2, d2]
    assert np.allclose(adv, expect) and np.allclose(ret, np.array(expect) + v)
    terminal = np.array([False, True, False])
    cut = np.array([True, False, False])
    adv, _ = compute_gae(r, v, terminal, cut, np.array([10.0, 0, 0]), 4.0, g, lam)
    assert np.allclose(adv, [1 + g * 10.0 - 0.5, 2 - 1.0, d2])  # no bootstrap past a terminal; boot at a cut


def test_ppo_loss_by_hand():
    cfg = PPOConfig(clip=0.2, value_coef=0.5, entropy_coef=0.01, normalize_advantages=False, clip_value_loss=False)
    logits = torch.tensor([[0.0, math.log(3.0)], [0.0, 0.0]])  # p = (0.25, 0.75), (0.5, 0.5)
    actions = torch.tensor([1, 0])
    old_logp = torch.log(torch.tensor([0.5, 0.5]))
    adv = torch.tensor([1.0, -1.0])
    values, returns = torch.tensor([0.0, 1.0]), torch.tensor([1.0, 1.0])
    loss, stats = ppo_loss(logits, values, actions, old_logp, values, adv, returns, cfg)
    ratio0 = 0.75 / 0.5  # 1.5: clipped to 1.2 for a positive advantage
    policy = -(min(ratio0 * 1, 1.2 * 1) + min(1.0 * -1, 1.0 * -1)) / 2
    value = 0.5 * ((0 - 1) ** 2 + 0) / 2
    ent = (-(0.25 * math.log(0.25) + 0.75 * math.log(0.75)) + math.log(2)) / 2
    assert stats["policy_loss"] == pytest.approx(policy)
    assert stats["value_loss"] == pytest.approx(value)
    assert loss.item() == pytest.approx(policy + 0.5 * value - 0.01 * ent, rel=1e-5)
    assert stats["clipfrac"] == pytest.approx(0.5)


def test_rollout_buffer_open_close_and_cut():
    b = RolloutBuffer()
    b.add({"x": np.zeros(1)}, 1, -0.5, 0.2)
    assert b.open and len(b) == 0
    b.close(1.0, terminal=False)
    b.cut_last(3.0)
    assert not b.open and b.cut == [True] and b.boot == [3.0]
    b.add({"x": np.zeros(1)}, 0, -0.5, 0.2)
    b.close(1.0, terminal=True)
    b.cut_last(5.0)
    assert b.cut == [True, False]  # a terminal step is never cut


# ---- checkpoints --------------------------------------------------------------------------------
def test_checkpoint_round_trip_and_clear_errors(tmp_path):
    cfg = PolicyConfig(observation=ObservationConfig(size=(60, 80)))
    planner = PolicyPlanner(cfg, seed=1)
    planner.save(tmp_path / "p.pt", {"tasks": 3})
    loaded = load_policy_planner(tmp_path / "p.pt")
    for m, net in planner.networks.items():
        for (k, a), b in zip(net.state_dict().items(), loaded.networks[m].state_dict().values(), strict=True):
            assert torch.equal(a, b), k
    assert read_checkpoint(tmp_path / "p.pt")["meta"] == {"tasks": 3}
    with pytest.raises(DataError, match="safenav train"):
        read_checkpoint(tmp_path / "missing.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes((tmp_path / "p.pt").read_bytes()[:1000])
    with pytest.raises(DataError, match="not a readable"):
        read_checkpoint(bad)
    torch.save({"weights": torch.zeros(1)}, tmp_path / "other.pt")
    with pytest.raises(DataError, match="not a Safe-Nav policy"):
        read_checkpoint(tmp_path / "other.pt")


def test_compact_checkpoint_halves_the_weights_and_loads_as_float32(tmp_path):
    from toolkit.rl.planner import compact_checkpoint

    planner = PolicyPlanner(PolicyConfig(modes=(Mode.COLLISION_AVOIDANCE,)), seed=0)
    planner.save(tmp_path / "p.pt")
    compact_checkpoint(tmp_path / "p.pt", tmp_path / "half.pt")
    assert (tmp_path / "half.pt").stat().st_size < 0.6 * (tmp_path / "p.pt").stat().st_size
    loaded = load_policy_planner(tmp_path / "half.pt").networks[Mode.COLLISION_AVOIDANCE]
    for a, b in zip(planner.networks[Mode.COLLISION_AVOIDANCE].parameters(), loaded.parameters(), strict=True):
        assert b.dtype == torch.float32 and torch.allclose(a, b, atol=2e-3)


def test_export_run_ships_float16_weights_with_the_logs_and_names_a_missing_policy(tmp_path):
    from toolkit.rl.planner import export_run

    run = tmp_path / "runs" / "x"
    run.mkdir(parents=True)
    PolicyPlanner(PolicyConfig(modes=(Mode.NORMAL,)), seed=0).save(run / "policy.pt")
    (run / "config.yaml").write_text("name: x\n")
    (run / "tasks.jsonl").write_text('{"task": 1}\n')
    (run / "tb").mkdir()
    out = export_run(run, tmp_path / "shipped")
    assert sorted(p.name for p in out.iterdir()) == ["config.yaml", "policy.pt", "tasks.jsonl"]
    assert read_checkpoint(out / "policy.pt")["meta"]["weights"] == "float16"
    with pytest.raises(DataError, match="safenav train"):
        export_run(tmp_path / "runs" / "none", tmp_path / "other")


def test_corrupt_empty_or_non_finite_checkpoints_are_refused(tmp_path):
    """A flipped byte or an overwritten block in a shipped checkpoint, NaN weights, no networks: a clear
    DataError naming the file, never a policy that drives with those weights."""
    import io
    import shutil
    from pathlib import Path

    import torch

    from toolkit.errors import DataError
    from toolkit.rl.planner import read_checkpoint, with_digest

    shipped = Path(__file__).parents[1] / "policies" / "trained" / "safenav" / "policy.pt"
    read_checkpoint(shipped)
    data = shipped.read_bytes()
    for where in (len(data) // 3, len(data) // 2, 2 * len(data) // 3):
        bad = bytearray(data)
        bad[where] ^= 0x10
        path = tmp_path / f"flip{where}.pt"
        path.write_bytes(bytes(bad))
        with pytest.raises(DataError, match=str(path.name)):
            read_checkpoint(path)
    block = bytearray(data)
    block[len(data) // 2 : len(data) // 2 + 4096] = bytes(4096)
    (tmp_path / "block.pt").write_bytes(bytes(block))
    with pytest.raises(DataError, match="block.pt"):
        read_checkpoint(tmp_path / "block.pt")

    ck = torch.load(shipped, map_location="cpu", weights_only=True)

    def write(name, ck):
        buf = io.BytesIO()
        torch.save(ck, buf)
        (tmp_path / name).write_bytes(buf.getvalue())
        return tmp_path / name

    first = next(iter(ck["networks"].values()))
    key = next(k for k, t in first.items() if t.is_floating_point())
    first[key] = torch.full_like(first[key], float("nan"))
    with pytest.raises(DataError, match="non-finite"):
        read_checkpoint(write("nan.pt", with_digest({k: v for k, v in ck.items() if k != "digest"})))
    with pytest.raises(DataError, match="no networks"):
        read_checkpoint(write("empty.pt", with_digest({**ck, "networks": {}})))
    shutil.copy(shipped, tmp_path / "copy.pt")
    assert read_checkpoint(tmp_path / "copy.pt")["digest"] == read_checkpoint(shipped)["digest"]


def test_a_corrupt_training_state_is_refused_on_resume(tmp_path):
    """``last.pt`` (what a resumed run continues from: weights, optimiser state, buffers) carries a digest of
    all of it: one flipped tensor byte, NaN weights or a state from before digests is a DataError naming the
    file and the way out, never a run that silently continues from damaged state."""
    import io

    import torch

    from toolkit.errors import DataError
    from toolkit.rl.planner import state_digest
    from toolkit.rl.train import TRAIN_FORMAT, read_train_state

    weights = {"normal": {"w": torch.arange(6, dtype=torch.float32).reshape(2, 3), "n": torch.tensor(3)}}
    st = {
        "format": TRAIN_FORMAT,
        "task": 7,
        "policy": {"networks": weights},
        "optimizers": {"normal": {"state": {0: {"exp_avg": torch.ones(4)}}, "param_groups": [{"lr": 1e-4}]}},
        "buffers": {"normal": {"rewards": torch.zeros(5, dtype=torch.float64)}},
    }

    def write(name: str, state: dict):
        buf = io.BytesIO()
        torch.save(state, buf)
        (tmp_path / name).write_bytes(buf.getvalue())
        return tmp_path / name

    good = write("last.pt", {**st, "state_digest": state_digest(st)})
    assert read_train_state(good)["task"] == 7
    # a value changed after the digest was taken (what a flipped byte in a tensor's storage does)
    damaged = {**st, "optimizers": {"normal": {"state": {0: {"exp_avg": torch.tensor([1.0, 1, 1, 1.0001])}}}}}
    with pytest.raises(DataError, match="flipped.pt.*digest"):
        read_train_state(write("flipped.pt", {**damaged, "state_digest": state_digest(st)}))
    with pytest.raises(DataError, match="old.pt.*no digest"):
        read_train_state(write("old.pt", st))
    nan = {**st, "policy": {"networks": {"normal": {"w": torch.full((2, 3), float("nan"))}}}}
    with pytest.raises(DataError, match="nan.pt.*non-finite"):
        read_train_state(write("nan.pt", {**nan, "state_digest": state_digest(nan)}))
    raw = bytearray(good.read_bytes())
    raw[raw.index(torch.ones(4).numpy().tobytes()) + 5] ^= 0x10  # inside exp_avg's stored bytes
    (tmp_path / "bytes.pt").write_bytes(bytes(raw))
    with pytest.raises(DataError, match="bytes.pt"):
        read_train_state(tmp_path / "bytes.pt")
    assert state_digest(st) != state_digest(damaged)


def test_an_evaluation_can_act_with_only_some_of_a_checkpoints_modes():
    """``methods[].modes: [normal]`` ablates the switching of a Safe-Nav checkpoint (the paper's Baseline
    with the same weights): the planner switches among the named modes only; a mode without a network is a
    clear error."""
    from pathlib import Path

    from toolkit.errors import DataError
    from toolkit.rl.modes import Mode
    from toolkit.rl.planner import load_policy_planner

    shipped = Path(__file__).parents[1] / "policies" / "trained" / "bc-labels-more" / "policy.pt"
    full = load_policy_planner(shipped)
    assert Mode.COLLISION_AVOIDANCE in full.cfg.modes
    normal = load_policy_planner(shipped, modes=(Mode.NORMAL,))
    assert normal.cfg.modes == (Mode.NORMAL,) and normal.switch.enabled == (Mode.NORMAL,)
    near = [
        (planner.switch.update(0.05, 1000, False), planner.switch.update(0.05, 1000, False))[1]
        for planner in (full, normal)
    ]
    assert near == [Mode.COLLISION_AVOIDANCE, Mode.NORMAL]  # 2 steps near an obstacle (D_depth): only one switches
    with pytest.raises(DataError, match="end_to_end"):
        load_policy_planner(shipped, modes=(Mode.END_TO_END,))


def test_collision_avoidance_can_be_given_the_backward_action_and_widened_from_a_three_action_clone():
    """``policy.collision_avoidance_backward`` (not in the paper) gives collision avoidance a fourth action;
    a three-action checkpoint initialises it with every trained weight kept and the old actions' logits
    unchanged, the new action's output row fresh."""
    from pathlib import Path

    import torch

    from toolkit.rl.modes import Mode
    from toolkit.rl.planner import PolicyConfig, networks_from_checkpoint, read_checkpoint
    from toolkit.robot import Action

    paper = PolicyConfig()
    wide = PolicyConfig(collision_avoidance_backward=True)
    assert paper.actions(Mode.COLLISION_AVOIDANCE) == (Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT)
    assert wide.actions(Mode.COLLISION_AVOIDANCE)[-1] == Action.BACKWARD
    assert wide.actions(Mode.NORMAL) == paper.actions(Mode.NORMAL)
    assert wide.make_network(Mode.COLLISION_AVOIDANCE).n_actions == 4

    shipped = Path(__file__).parents[1] / "policies" / "trained" / "bc-labels-more" / "policy.pt"
    ck = read_checkpoint(shipped)
    cfg = PolicyConfig.model_validate(ck["config"]).model_copy(update={"collision_avoidance_backward": True})
    with pytest.raises(RuntimeError, match="size mismatch"):
        networks_from_checkpoint(ck, cfg)
    old = networks_from_checkpoint(ck, PolicyConfig.model_validate(ck["config"]))[Mode.COLLISION_AVOIDANCE]
    new = networks_from_checkpoint(ck, cfg, widen=True)[Mode.COLLISION_AVOIDANCE]
    x = {
        "depth": torch.rand(2, 1, *cfg.observation.size),
        "nonspatial": torch.tensor([[0.5, 0.1], [0.3, -0.4]]),
    }
    with torch.no_grad():
        (a, va), (b, vb) = old(x), new(x)
    assert b.shape == (2, 4) and torch.allclose(a, b[:, :3], atol=1e-5) and torch.allclose(va, vb)


def test_an_evaluation_can_replace_a_checkpoints_switching_thresholds(tmp_path):
    from toolkit.rl.modes import SwitchConfig
    from toolkit.rl.planner import PolicyConfig, PolicyPlanner, load_policy_planner

    cfg = PolicyConfig()
    PolicyPlanner(cfg, {m: cfg.make_network(m) for m in cfg.modes}).save(tmp_path / "p.pt")
    assert load_policy_planner(tmp_path / "p.pt").cfg.switch.th_points == 280  # Table 1
    early = load_policy_planner(tmp_path / "p.pt", switch=SwitchConfig(th_points=500))
    assert early.cfg.switch.th_points == 500 and early.switch.cfg.th_points == 500
