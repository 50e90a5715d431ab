"""Behaviour cloning of the mode networks: cross-entropy on expert labels, per mode.

The same :class:`~toolkit.rl.networks.ModeNetwork` as PPO: the actor's logits are trained to the mode
expert's action (the critic is left as it is; PPO after imitation learns it). A mode learns from the
frames where the paper's switching picks it (``expert_mode``), with its own inputs.
"""

from __future__ import annotations

import numpy as np
import torch
from pydantic import Field, model_validator
from torch import nn

from toolkit.config import StrictModel
from toolkit.robot import Action


class AugmentConfig(StrictModel):
    """Training-batch augmentation of behaviour cloning (validation batches are never augmented)."""

    flip: bool = Field(
        False,
        description="mirror half the frames left-right: images flipped, o_angle negated, left and right swapped in "
        "the label (the experts and the switching are symmetric, so the mirrored frame is labelled too)",
    )
    brightness: float = Field(0.0, ge=0, lt=1, description="RGB scaled by a factor drawn in [1 - b, 1 + b] per frame")
    contrast: float = Field(0.0, ge=0, lt=1, description="RGB contrast about its mean scaled in [1 - c, 1 + c]")

    @property
    def enabled(self) -> bool:
        return self.flip or self.brightness > 0 or self.contrast > 0


class ImitationConfig(StrictModel):
    """A behaviour-cloning (or DAgger) phase of ``safenav train``."""

    datasets: list[str] = Field(default_factory=list, description="recorded datasets with `labels: expert`")
    epochs: int = Field(8, ge=1, le=1000)
    batch_size: int = Field(64, ge=1, le=4096)
    lr: float = Field(5e-4, gt=0)
    weight_decay: float = Field(1e-4, ge=0)
    val_fraction: float = Field(0.15, ge=0, lt=1, description="share of episodes held out for validation")
    max_frames: int | None = Field(None, ge=1, description="at most this many frames per mode (the first)")
    targets: str = Field(
        "mode_experts",
        pattern="^(mode_experts|driver)$",
        description="what each mode learns: mode_experts, its expert's action (the normal mode follows the held "
        "waypoint); driver, the recording driver's action where it is one of the mode's (the Safe expert's route)",
    )
    keep: str = Field(
        "last",
        pattern="^(last|best_val)$",
        description="the weights each mode keeps: last, those of the last epoch; best_val, those of the epoch with "
        "the lowest validation loss (early stopping; needs val_fraction > 0)",
    )
    collision_frames_m: float | None = Field(
        None,
        gt=0,
        le=10,
        description="collision avoidance also learns from frames where the switching picked another mode but the "
        "nearest depth is under this distance, m (every frame carries each mode's expert label); None: only "
        "where the switching picks it (the paper's split)",
    )
    augment: AugmentConfig = AugmentConfig()
    seed: int = 0
    # DAgger
    rounds: int = Field(0, ge=0, le=50, description="dagger: rounds of learner-driven, expert-labelled recording")
    episodes_per_round: int = Field(20, ge=1, le=10000, description="dagger: training episodes per round")
    workers: int = Field(
        2, ge=1, le=64, description="worker processes: those that decode the recorded frames, and DAgger's recording"
    )
    expert: dict = Field(
        default_factory=dict,
        description="dagger: SafeExpertConfig settings of the labels (e.g. {experts: {views: rendered}})",
    )

    @model_validator(mode="after")
    def _best_needs_validation(self) -> ImitationConfig:
        if self.keep == "best_val" and self.val_fraction == 0:
            raise ValueError("keep: best_val picks the epoch by its validation loss: set val_fraction > 0")
        return self


class FlatConfig(StrictModel):
    """The flat simulator's share of a ``flat_dagger`` phase (cloning settings: the phase's ``imitation``) or of
    a ``flat_ppo`` phase (PPO settings: the run's ``ppo``)."""

    scenes: int = Field(40, ge=1, le=100_000, description="generated training apartments (the dataset's train stream)")
    episodes_per_scene: int = Field(20, ge=1, le=10_000, description="PointGoal episodes sampled in each")
    episodes_per_round: int = Field(200, ge=1, le=1_000_000, description="episodes driven in each round")
    max_steps: int = Field(300, ge=1, le=100_000, description="steps before an episode times out")
    expert_noise: float = Field(0.1, ge=0, lt=1, description="round 0: share of steps with a random free action")
    workers: int = Field(2, ge=1, le=64, description="processes that drive a round's episodes")
    waypoints: str = Field(
        "path",
        pattern="^(path|seen_map)$",
        description="where the held waypoint comes from: path, the ground-truth path to the goal (keeping 0.1 m "
        "beyond the radius); seen_map, A* on the map of what the robot has seen (occupied, free where its rays "
        "crossed, unknown at cost 2, inflated by the radius + 0.05 m), as the navigation loop plans on its own map",
    )
    expert_knowledge: str = Field(
        "world",
        pattern="^(world|seen)$",
        description="what the mode experts search over: world, the scene's ground-truth obstacles (privileged: they "
        "turn from walls the camera has not seen); seen, the seen map's occupied cells within 2 m, unknown as free, "
        "their paths to the held waypoint (toolkit.flat.known)",
    )
    lost_share: float = Field(
        0.0,
        ge=0,
        le=1,
        description="a tracking failure in the flat world: the view's texture share (the mean of its texture bins, "
        "FlatWorld.texture) below this for lost_steps steps in a row ends the episode as one; 0: never",
    )
    lost_steps: int = Field(2, ge=1, le=100, description="steps of too little texture that lose the track")
    iterations: int = Field(
        0, ge=0, le=1_000_000, description="flat_ppo: PPO iterations (drive episodes_per_round, then update each mode)"
    )
    scenes_per_round: int = Field(
        8, ge=1, le=10_000, description="flat_ppo: apartments an iteration draws its episodes from (each generated)"
    )
    through_waypoints: bool = Field(
        False,
        description="flat_ppo: a reached or expired waypoint does not end a mode's trajectory (the paper's does: each "
        "waypoint is an episode), so the critic values the rest of the episode and a collision after the waypoint "
        "costs the steps before it too; only collisions are terminal",
    )
    value_warmup: int = Field(
        0,
        ge=0,
        le=1_000_000,
        description="flat_ppo: first iterations that fit only the critics (imitation leaves them untrained; a "
        "policy gradient on their values would first undo what the actors learnt)",
    )
    driver: str = Field(
        "learner",
        pattern="^(learner|experts)$",
        description="flat_dagger: who drives the rounds after round 0: learner, the current networks (DAgger); "
        "experts, the mode experts again with expert_noise (behaviour cloning on more demonstrations: the "
        "imitation-only learning curve at the same frame budget)",
    )
    budget_steps: int = Field(
        0,
        ge=0,
        le=10**9,
        description="the phase ends once the run has driven this many environment steps (counted from its "
        "init_from checkpoint's, which a flat run records), before its rounds or iterations run out; 0: no budget",
    )
    checkpoint_steps: int = Field(
        0,
        ge=0,
        le=10**9,
        description="keep the policy in <run>/checkpoints/steps-<N>.pt each time the run's environment steps pass "
        "another multiple N of this (the learning curves of `safenav curves`); 0: only the latest policy.pt",
    )


_MIRRORED = {Action.TURN_LEFT: Action.TURN_RIGHT, Action.TURN_RIGHT: Action.TURN_LEFT}


def augment_batch(
    batch: dict[str, torch.Tensor],
    labels: torch.Tensor,
    actions: tuple[Action, ...],
    cfg: AugmentConfig,
    rng: np.random.Generator,
) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
    """A training batch augmented by ``cfg`` (new tensors; ``labels`` index ``actions``)."""
    n = len(labels)
    out = dict(batch)
    if cfg.flip:
        mirror = torch.from_numpy(rng.random(n) < 0.5)
        swap = torch.tensor([actions.index(_MIRRORED.get(a, a)) for a in actions])
        for name, x in batch.items():
            if name == "nonspatial":  # (o_dis, o_angle): the mirrored waypoint is at -o_angle
                x = x.clone()
                x[mirror, 1] = -x[mirror, 1]
                out[name] = x
            elif name == "rays":  # counter-clockwise bearings from the heading: bearing k mirrors to -k
                k = x.shape[1]
                out[name] = torch.where(mirror.view(-1, 1), x[:, (-torch.arange(k)) % k], x)
            else:
                out[name] = torch.where(mirror.view(-1, *[1] * (x.dim() - 1)), x.flip(-1), x)
        labels = torch.where(mirror, swap[labels], labels)
    if "rgb" in out and (cfg.brightness > 0 or cfg.contrast > 0):
        rgb = out["rgb"]
        b = torch.from_numpy(rng.uniform(1 - cfg.brightness, 1 + cfg.brightness, n).astype(np.float32))
        c = torch.from_numpy(rng.uniform(1 - cfg.contrast, 1 + cfg.contrast, n).astype(np.float32))
        mean = rgb.mean(dim=(1, 2, 3), keepdim=True)
        rgb = (rgb - mean) * c.view(-1, 1, 1, 1) + mean * b.view(-1, 1, 1, 1)
        out["rgb"] = rgb.clamp(0, 1)
    return out, labels


def cross_entropy_step(
    net: nn.Module, opt: torch.optim.Optimizer, batch: dict[str, torch.Tensor], labels: torch.Tensor
) -> float:
    net.train()
    logits, _ = net(batch)
    loss = nn.functional.cross_entropy(logits, labels)
    opt.zero_grad()
    loss.backward()
    nn.utils.clip_grad_norm_(net.parameters(), 1.0)
    opt.step()
    return float(loss.detach())


@torch.no_grad()
def evaluate(net: nn.Module, batches, n_actions: int) -> dict:
    """Mean loss, accuracy and the confusion matrix (rows: expert action, columns: predicted)."""
    net.eval()
    confusion = np.zeros((n_actions, n_actions), int)
    total, loss_sum = 0, 0.0
    for batch, labels in batches:
        logits, _ = net(batch)
        loss_sum += float(nn.functional.cross_entropy(logits, labels, reduction="sum"))
        pred = logits.argmax(1)
        np.add.at(confusion, (labels.numpy(), pred.numpy()), 1)
        total += len(labels)
    acc = float(np.trace(confusion) / total) if total else float("nan")
    return {
        "loss": loss_sum / total if total else float("nan"),
        "accuracy": acc,
        "frames": total,
        "confusion": confusion.tolist(),
    }
