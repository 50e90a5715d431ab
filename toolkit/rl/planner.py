"""The PPO mode policies behind the local-planner interface, for evaluation and for training.

:class:`PolicyPlanner` switches mode every step (``ModeSwitch``), builds that mode's inputs, and acts
with its network. With ``collect`` it also gathers rollouts for training: each step's inputs, action,
log-probability and value go into the buffer of the mode that acted, and its reward (the mode's own
equations) is computed from the next frame in :meth:`feedback`. It never learns: the trainer
(:mod:`toolkit.rl.train`) runs the PPO updates on the buffers between tasks.

Checkpoints (``policy.pt``) are plain dicts of tensors and builtins, loaded with ``weights_only=True``:
``{"format", "config" (PolicyConfig as JSON types), "networks" {mode: state_dict}, "meta"}``.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from pydantic import Field

from toolkit.config import StrictModel
from toolkit.errors import DataError
from toolkit.geometry import relative_distance_angle
from toolkit.io import atomic_write_bytes
from toolkit.planning.local import LocalPlanner, LocalPlannerInput, StepFeedback
from toolkit.planning.shield import ActionShield, ShieldConfig
from toolkit.rl.map_rays import map_rays
from toolkit.rl.modes import MODE_ACTIONS, MODE_INPUTS, Mode, ModeSwitch, SwitchConfig
from toolkit.rl.networks import ModeNetwork, NetworkConfig
from toolkit.rl.observations import ObservationConfig, batch, mode_inputs
from toolkit.rl.ppo import RolloutBuffer
from toolkit.rl.rewards import (
    RewardConfig,
    Signals,
    collision_avoidance_reward,
    depth_stats,
    normal_reward,
    tracking_failure_reward,
)
from toolkit.rl.scan import depth_scan, keypoint_texture
from toolkit.robot import Action, RobotConfig

CHECKPOINT_FORMAT = "safenav-policy/1"
SAFE_NAV_MODES = (Mode.NORMAL, Mode.COLLISION_AVOIDANCE, Mode.TRACKING_FAILURE_AVOIDANCE)


class PolicyConfig(StrictModel):
    """Everything a checkpoint needs to act: modes, inputs, networks, switching, rewards."""

    modes: tuple[Mode, ...] = Field(SAFE_NAV_MODES, description="the modes that act (the first is the default)")
    observation: ObservationConfig = ObservationConfig()
    network: NetworkConfig = NetworkConfig()
    switch: SwitchConfig = SwitchConfig()
    rewards: RewardConfig = RewardConfig()
    k: int = Field(15, ge=1, description="steps of a local-planner episode (Table 1)")
    far: float = Field(10.0, gt=0, description="m: depth normalisation (the camera's far plane)")
    collision_avoidance_backward: bool = Field(
        False,
        description="give collision avoidance the <move backwards> action too (not in the paper, which gives it "
        "to tracking-failure avoidance only: a turn also moves 5 cm forward, so a mode without it cannot leave "
        "a wall it faces; its expert asks for it in about a fifth of the near-obstacle frames)",
    )

    def actions(self, mode: Mode) -> tuple[Action, ...]:
        """The actions of ``mode`` (``MODE_ACTIONS``, plus backward in collision avoidance when enabled)."""
        if mode is Mode.COLLISION_AVOIDANCE and self.collision_avoidance_backward:
            return (*MODE_ACTIONS[mode], Action.BACKWARD)
        return MODE_ACTIONS[mode]

    def make_network(self, mode: Mode) -> ModeNetwork:
        """A fresh network of ``mode`` with this config's inputs and actions."""
        o = self.observation
        scan = o.scan.used_by(mode)
        texture = scan if o.scan.texture else 0
        return ModeNetwork(mode, self.network, len(self.actions(mode)), o.map_rays.used_by(mode), scan, texture)


@dataclass
class _Pending:
    mode: Mode
    signals: Signals
    action: Action


def _signals(inp_obs: dict, perception, target: tuple[float, float], far: float) -> Signals:
    d_min, d_avg = depth_stats(inp_obs["depth"], far)
    return Signals(target[0], target[1], d_min, d_avg, perception.n_features)


class PolicyPlanner(LocalPlanner):
    """Safe-Nav (three modes), Baseline (normal only) or end-to-end PPO, as a local planner."""

    def __init__(
        self,
        cfg: PolicyConfig,
        networks: dict[Mode, ModeNetwork] | None = None,
        deterministic: bool = True,
        seed: int = 0,
        collect: tuple[Mode, ...] = (),
        shield: ActionShield | None = None,
        robot: RobotConfig | None = None,
    ):
        self.cfg = cfg
        self.shield = shield
        self.robot = robot or RobotConfig()  # the camera the depth scan is read with (observation.scan)
        self._scan: np.ndarray | None = None
        self._texture: np.ndarray | None = None
        # the loop then passes the nav map every step
        self.needs_navmap = shield is not None or cfg.observation.map_rays.count > 0
        self.needs_landmarks = shield is not None and shield.needs_landmarks
        self._rays: np.ndarray | None = None
        self.networks = networks or {m: cfg.make_network(m) for m in cfg.modes}
        missing = [m.value for m in cfg.modes if m not in self.networks]
        if missing:
            raise DataError(f"the policy has no network for mode(s) {missing}")
        self.deterministic = deterministic
        self.generator = torch.Generator().manual_seed(seed)
        self.buffers = {m: RolloutBuffer() for m in collect}
        self.end_to_end = Mode.END_TO_END in cfg.modes
        self.waypoint_hold = 10**9 if self.end_to_end else cfg.k
        self.waypoint_radius = 0.0 if self.end_to_end else cfg.rewards.d_wp
        self.switch = ModeSwitch(cfg.switch, tuple(cfg.modes))
        self.reset()

    # ---- episode state ---------------------------------------------------------------------------
    def reset(self) -> None:
        self.switch.reset()
        self._pending: _Pending | None = None
        self._goal: tuple[float, float] | None = None
        self._backward_run = 0
        self._mode_steps = {m.value: 0 for m in self.cfg.modes}
        self._mode_rewards = {m.value: 0.0 for m in self.cfg.modes}
        self.last_mode: Mode | None = None
        self.last_terms: dict[str, float] = {}
        if self.shield is not None:
            self.shield.reset()

    @property
    def blank_spots(self) -> list[tuple[float, float, float]]:
        """Where the shield undid a forward step that blanked the view, (x, y, heading) (for ``stack.blank_cost``)."""
        return self.shield.blank_spots if self.shield is not None else []

    def stats(self) -> dict[str, Any]:
        out = {
            "mode_steps": dict(self._mode_steps),
            "mode_rewards": {k: round(v, 3) for k, v in self._mode_rewards.items()},
        }
        if self.shield is not None:
            out.update(self.shield.stats())
        return out

    def step_info(self) -> dict[str, Any]:
        return {
            "mode": self.last_mode.value if self.last_mode is not None else "",
            "reward": float(sum(self.last_terms.values())) if self.last_terms else float("nan"),
            "reward_terms": dict(self.last_terms),
        }

    def set_modes(self, modes: tuple[Mode, ...], collect: tuple[Mode, ...]) -> None:
        """Change which modes act and whose steps are collected (the phases of the training schedule)."""
        self.buffers = {m: self.buffers.get(m, RolloutBuffer()) for m in collect}
        self.switch = ModeSwitch(self.cfg.switch, modes)
        self.cfg = self.cfg.model_copy(update={"modes": modes})
        self.reset()

    # ---- acting ----------------------------------------------------------------------------------
    def _target(self, inp_pose, waypoint, goal) -> tuple[float, float]:
        if self.end_to_end:
            return relative_distance_angle(*inp_pose, float(goal[0]), float(goal[1]))
        return waypoint.distance, waypoint.angle

    def _inputs(self, mode: Mode, obs: dict, perception, target) -> dict[str, np.ndarray]:
        uv = perception.features.uv if "fpm" in MODE_INPUTS[mode][0] else np.zeros((0, 2))
        o = self.cfg.observation
        return mode_inputs(
            mode, obs["rgb"], obs["depth"], uv, target, self.cfg.far, o, self._rays, self._scan, self._texture
        )

    def _value(self, mode: Mode, x: dict[str, np.ndarray]) -> float:
        with torch.no_grad():
            return float(self.networks[mode](batch([x]))[1][0])

    def act(self, inp: LocalPlannerInput) -> Action:
        p = inp.perception
        self._goal = inp.goal
        target = self._target(inp.pose, inp.waypoint, inp.goal)
        sig = _signals(inp.obs, p, target, self.cfg.far)
        mode = self.switch.update(sig.d_min, sig.n_features, inp.waypoint.is_goal)
        tfa = Mode.TRACKING_FAILURE_AVOIDANCE
        handed = self.shield is not None and self.shield.hands_over and not inp.waypoint.is_goal  # as the switching
        if handed and mode == Mode.NORMAL and tfa in self.cfg.modes:  # shield.undo_handover
            mode = tfa
        bold = self.shield is not None and self.shield.note_progress(inp.pose, inp.goal)
        if bold and Mode.NORMAL in self.cfg.modes:  # shield.patience: the switching suspended for the spell
            mode = Mode.NORMAL
        if self.cfg.observation.map_rays.count:
            self._rays = map_rays(inp.navmap, inp.pose, self.cfg.observation.map_rays)
        if self.cfg.observation.scan.bins:
            self._scan = depth_scan(inp.obs["depth"], self.robot, self.cfg.observation.scan)
            if self.cfg.observation.scan.texture:
                f = p.features
                self._texture = keypoint_texture(f.uv, f.depth, self.robot.camera, self.cfg.observation.scan)
        x = self._inputs(mode, inp.obs, p, target)
        prev = self._pending
        if prev is not None and prev.mode != mode and prev.mode in self.buffers:
            self.buffers[prev.mode].cut_last(self._value(prev.mode, self._inputs(prev.mode, inp.obs, p, target)))
        buf = self.buffers.get(mode)
        net = self.networks[mode]
        net.eval()
        with torch.no_grad():
            logits, value = net(batch([x]))
        probs = torch.softmax(logits[0], -1)
        a = int(probs.argmax()) if self.deterministic else int(torch.multinomial(probs, 1, generator=self.generator))
        actions = self.cfg.actions(mode)
        action = actions[a]
        if self.shield is not None:  # the policy's choice first, then the rest by probability
            order = [a] + [int(i) for i in torch.argsort(probs, descending=True) if int(i) != a]
            reverse = self.shield.bold_ranking(inp.waypoint.angle)  # shield.bold: reverse drives the spell
            action = self.shield.choose(
                inp.navmap,
                inp.pose,
                reverse or [actions[i] for i in order],
                inp.landmarks,
                p.n_features if p is not None else None,
            )
            if action not in actions and buf is not None:  # an escape: an action outside the mode's policy
                raise ValueError(
                    "shield.escape and shield.undo_forward are for evaluation: a learning mode cannot take an "
                    "action it lacks"
                )
            a = actions.index(action) if action in actions else a
        if buf is not None:
            buf.add(x, a, float(torch.log(probs[a] + 1e-12)), float(value[0]))
        self._backward_run = self._backward_run + 1 if action == Action.BACKWARD else 0
        self._pending = _Pending(mode, sig, action)
        self._mode_steps[mode.value] += 1
        self.last_mode = mode
        return action

    # ---- learning --------------------------------------------------------------------------------
    def reward_terms(self, mode: Mode, prev: Signals, cur: Signals, fb: StepFeedback) -> dict[str, float]:
        """The reward terms of ``mode`` for the step that led to ``fb`` (eq. 7-24; end-to-end: the env's)."""
        c = self.cfg.rewards
        if mode == Mode.NORMAL:
            return normal_reward(prev, cur, fb.collided, fb.tracking_failure, c)
        if mode == Mode.COLLISION_AVOIDANCE:
            return collision_avoidance_reward(prev, cur, fb.collided, c)
        if mode == Mode.TRACKING_FAILURE_AVOIDANCE:
            return tracking_failure_reward(prev, cur, fb.collided, fb.tracking_failure, self._backward_run, c)
        return {"env": fb.env_reward}

    def feedback(self, fb: StepFeedback) -> None:
        pend = self._pending
        if pend is None:
            return
        target = self._target(fb.perception.pose, fb.waypoint, self._goal)
        cur = _signals(fb.obs, fb.perception, target, self.cfg.far)
        terms = self.reward_terms(pend.mode, pend.signals, cur, fb)
        reward = float(sum(terms.values()))
        self.last_terms = terms  # the reward received on arriving at fb's frame
        self._mode_rewards[pend.mode.value] += reward
        failed = fb.collided or fb.tracking_failure
        terminal = failed or fb.success if self.end_to_end else failed or fb.reached
        buf = self.buffers.get(pend.mode)
        if buf is not None and buf.open:
            cut = fb.local_end and not terminal
            boot = self._value(pend.mode, self._inputs(pend.mode, fb.obs, fb.perception, target)) if cut else 0.0
            buf.close(reward, terminal, cut, boot)
        if fb.local_end:
            self._pending = None

    # ---- persistence -----------------------------------------------------------------------------
    def state_dict(self, meta: dict | None = None) -> dict:
        return with_digest(
            {
                "format": CHECKPOINT_FORMAT,
                "config": self.cfg.model_dump(mode="json"),
                "networks": {m.value: net.state_dict() for m, net in self.networks.items()},
                "meta": meta or {},
            }
        )

    def save(self, path: str | Path, meta: dict | None = None) -> None:
        buf = io.BytesIO()
        torch.save(self.state_dict(meta), buf)
        atomic_write_bytes(Path(path), buf.getvalue())


def checkpoint_digest(ck: dict) -> str:
    """SHA-256 of a checkpoint's config and every tensor's name, dtype, shape and bytes (what a flipped byte
    or an overwritten block changes even where the zip container still reads)."""
    import hashlib
    import json

    h = hashlib.sha256(json.dumps(ck.get("config", {}), sort_keys=True).encode())
    for mode, sd in sorted(ck["networks"].items()):
        for key, t in sorted(sd.items()):
            t = t.detach().cpu().contiguous()
            h.update(f"{mode}/{key}:{t.dtype}:{tuple(t.shape)}".encode())
            h.update(t.view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    return h.hexdigest()


def state_digest(obj) -> str:
    """SHA-256 of a nested training state (dicts, lists, tensors, numbers, strings): every tensor's path, dtype,
    shape and bytes and every other leaf's path and repr, in key order (a flipped byte anywhere changes it)."""
    import hashlib

    h = hashlib.sha256()

    def walk(path: str, x) -> None:
        if isinstance(x, dict):
            for k in sorted(x, key=str):
                walk(f"{path}/{k}", x[k])
        elif isinstance(x, (list, tuple)):
            for i, v in enumerate(x):
                walk(f"{path}[{i}]", v)
        elif isinstance(x, (torch.Tensor, np.ndarray)):
            t = torch.from_numpy(np.ascontiguousarray(x)) if isinstance(x, np.ndarray) else x.detach().cpu()
            t = t.contiguous()
            h.update(f"{path}:{t.dtype}:{tuple(t.shape)}".encode())
            h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes() if t.numel() else b"")
        else:
            h.update(f"{path}={x!r}".encode())

    walk("", obj)
    return h.hexdigest()


def with_digest(ck: dict) -> dict:
    """The checkpoint with its ``digest`` (call after the last change to its tensors)."""
    return {**ck, "digest": checkpoint_digest(ck)}


def read_checkpoint(path: str | Path) -> dict:
    """A policy checkpoint, with clear errors for a missing, foreign or corrupt file."""
    path = Path(path)
    if not path.is_file():
        raise DataError(
            f"policy checkpoint {path} does not exist: train it with `safenav train policies/<name>.yaml` "
            "(the run writes runs/<name>/policy.pt) or point `checkpoint:` at an existing file"
        )
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises several types for truncated / foreign files
        msg = f"{path} is not a readable torch checkpoint ({type(e).__name__}: {e}); re-train or re-copy it"
        raise DataError(msg) from e
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        raise DataError(f"{path} is not a Safe-Nav policy checkpoint (expected format '{CHECKPOINT_FORMAT}')")
    nets = ck.get("networks")
    if not isinstance(nets, dict) or not nets or not all(isinstance(sd, dict) and sd for sd in nets.values()):
        raise DataError(f"{path} holds no networks: it is not a trained policy; re-train it (safenav train CONFIG)")
    if "digest" not in ck:
        raise DataError(
            f"{path} carries no digest of its weights (written before digests existed): re-export it with "
            "`safenav export RUN_DIR OUT_DIR` or re-train it"
        )
    if checkpoint_digest(ck) != ck["digest"]:
        raise DataError(f"{path} is corrupt: its weights do not match their digest; re-copy or re-train it")
    for mode, sd in nets.items():
        bad = [k for k, t in sd.items() if t.is_floating_point() and not torch.isfinite(t).all()]
        if bad:
            raise DataError(f"{path}: network '{mode}' has non-finite weights ({', '.join(bad[:3])}); re-train it")
    return ck


def networks_from_checkpoint(ck: dict, cfg: PolicyConfig, widen: bool = False) -> dict[Mode, ModeNetwork]:
    """The checkpoint's networks as ``cfg`` builds them. ``widen``: a mode that ``cfg`` gives more actions
    than the checkpoint had (``collision_avoidance_backward``) keeps every trained weight and the logits of
    the old actions; the new actions' output rows start as a fresh network's (a small logit: rarely chosen
    until learnt)."""
    nets = {}
    for name, sd in ck["networks"].items():
        mode = Mode(name)
        net = cfg.make_network(mode)
        if widen:
            sd = _widened(sd, net.state_dict())
        net.load_state_dict(sd)
        nets[mode] = net
    return nets


def _widened(stored: dict, fresh: dict) -> dict:
    """``stored`` with each actor tensor that has fewer output rows than ``fresh``'s filled up from ``fresh``;
    and, for a network that ``fresh`` gives the nav-map rays (``observation.map_rays``) or the scan's texture
    (``observation.scan.texture``) the stored one lacks, that layer taken from ``fresh`` and the first actor
    and critic layers widened by zero columns, so that the widened network acts exactly as the stored one
    until the new input is learnt."""
    out = dict(stored)
    for key, t in stored.items():
        want = fresh.get(key)
        if key.startswith("actor.") and want is not None and t.shape[1:] == want.shape[1:] and len(t) < len(want):
            out[key] = torch.cat([t.to(want.dtype), want[len(t) :]])
    for branch in ("rays.", "texture."):  # each is last among the features of the networks that lack it
        if any(k.startswith(branch) for k in fresh) and not any(k.startswith(branch) for k in stored):
            out.update({k: v for k, v in fresh.items() if k.startswith(branch)})
            for key in ("actor.0.weight", "critic.0.weight"):
                t, want = out[key], fresh[key]
                if t.dim() == 2 and len(t) == len(want) and t.shape[1] < want.shape[1]:
                    zeros = torch.zeros(len(t), want.shape[1] - t.shape[1])
                    out[key] = torch.cat([t.to(want.dtype), zeros], dim=1)
    return out


def compact_checkpoint(src: str | Path, dst: str | Path) -> Path:
    """A copy of a policy checkpoint with float16 weights (half the size, for shipping); loading casts
    them back to float32 (``load_state_dict`` copies into the float32 parameters)."""
    ck = read_checkpoint(src)
    ck["networks"] = {
        m: {k: v.half() if v.is_floating_point() else v for k, v in sd.items()} for m, sd in ck["networks"].items()
    }
    ck["meta"] = {**ck["meta"], "weights": "float16"}
    buf = io.BytesIO()
    torch.save(with_digest(ck), buf)
    return atomic_write_bytes(Path(dst), buf.getvalue())


RUN_FILES = ("config.yaml", "tasks.jsonl", "updates.jsonl", "summary.json", "curves.png", "imitation.jsonl")


def export_run(run_dir: str | Path, out_dir: str | Path) -> Path:
    """A trained run made small enough to ship: ``policy.pt`` with float16 weights plus the run's config,
    logs and curves (no TensorBoard events, no numbered checkpoints)."""
    run_dir, out_dir = Path(run_dir), Path(out_dir)
    src = run_dir / "policy.pt"
    if not src.is_file():
        raise DataError(f"{src} does not exist: train the run first (safenav train <config>)")
    out_dir.mkdir(parents=True, exist_ok=True)
    compact_checkpoint(src, out_dir / "policy.pt")
    for name in RUN_FILES:
        if (run_dir / name).is_file():
            atomic_write_bytes(out_dir / name, (run_dir / name).read_bytes())
    return out_dir


def load_policy_planner(
    path: str | Path,
    deterministic: bool = True,
    seed: int = 0,
    shield: ShieldConfig | None = None,
    robot: RobotConfig | None = None,
    modes: tuple[Mode, ...] | None = None,
    switch: SwitchConfig | None = None,
) -> PolicyPlanner:
    """A planner acting with a saved policy (``safenav navigate`` / ``safenav eval``); with an enabled
    ``shield``, its actions are checked against the nav map (:mod:`toolkit.planning.shield`); ``modes``
    restricts the acting modes to some of the checkpoint's (e.g. ``[normal]``: the switching ablated); ``switch``
    replaces its switching thresholds."""
    ck = read_checkpoint(path)
    cfg = PolicyConfig.model_validate(ck["config"])
    if modes is not None:
        missing = [m.value for m in modes if m not in cfg.modes or m.value not in ck["networks"]]
        if missing:
            have = [m.value for m in cfg.modes]
            raise DataError(f"{path} has no network for modes {missing}: it acts with {have}")
        cfg = cfg.model_copy(update={"modes": tuple(modes)})
    if switch is not None:
        cfg = cfg.model_copy(update={"switch": switch})
    guard = ActionShield(robot or RobotConfig(), shield) if shield is not None and shield.enabled else None
    nets = networks_from_checkpoint(ck, cfg)
    return PolicyPlanner(cfg, nets, deterministic=deterministic, seed=seed, shield=guard, robot=robot)
