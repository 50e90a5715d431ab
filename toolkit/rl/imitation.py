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
    seed: int = 0
    # DAgger
    rounds: int = Field(0, ge=0, le=50, description="dagger: rounds of learner-driven, expert-labelled recording")
    episodes_per_round: int = Field(20, ge=1, le=10000, description="dagger: training episodes per round")
    workers: int = Field(2, ge=1, le=64, description="dagger: recording processes")
    expert: dict = Field(
        default_factory=dict,
        description="dagger: SafeExpertConfig settings of the labels (e.g. {experts: {views: rendered}})",
    )

    @model_validator(mode="after")
    def _best_needs_validation(self) -> ImitationConfig:
        if self.keep == "best_val" and self.val_fraction == 0:
            raise ValueError("keep: best_val picks the epoch by its validation loss: set val_fraction > 0")
        return self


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
