"""PPO (Schulman et al. 2017) with the clipped objective of the paper's eq. 4, GAE, a value loss and an
entropy bonus, following CleanRL's ``ppo.py`` (advantage normalisation per mini-batch, clipped value
loss, global gradient-norm clipping, Adam with eps 1e-5).

A :class:`RolloutBuffer` holds the steps of one mode only ("each mode learns only from its own steps").
Its steps need not be contiguous in time, so each one carries how it ended:

* ``terminal``: the state after it is terminal (waypoint reached, collision, tracking failure): no
  bootstrap;
* ``cut``: the trajectory of this mode stops here without a terminal state (the local-planner episode
  hit its k steps, the task hit its step limit, or another mode took over): bootstrap with ``boot``,
  the value this mode's critic gives the next frame;
* neither: the next step of the buffer follows it directly.

With ``torch.distributed`` initialised (``torchrun``), gradients are averaged over the processes after
every backward pass: DD-PPO (Wijmans et al. 2020) without its preemption of stragglers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
import torch.distributed as dist
from pydantic import Field
from torch import nn

from toolkit.config import StrictModel
from toolkit.rl.observations import batch


class PPOConfig(StrictModel):
    lr: float = Field(2.5e-4, gt=0)
    gamma: float = Field(0.99, gt=0, le=1)
    gae_lambda: float = Field(0.95, ge=0, le=1)
    clip: float = Field(0.2, gt=0, description="epsilon of eq. 4")
    epochs: int = Field(4, ge=1, le=100, description="passes over each rollout")
    minibatches: int = Field(4, ge=1, le=4096)
    rollout_steps: int = Field(128, ge=2, le=1_000_000, description="steps of a mode per update")
    value_coef: float = Field(0.5, ge=0)
    entropy_coef: float = Field(0.01, ge=0)
    max_grad_norm: float = Field(0.5, gt=0)
    reward_scale: float = Field(
        0.1,
        gt=0,
        description="rewards are multiplied by this before GAE: the paper's terms reach +-20 per step, "
        "and values of that size would swamp the policy gradient in the shared trunks",
    )
    clip_value_loss: bool = True
    normalize_advantages: bool = True


def compute_gae(
    rewards: np.ndarray,
    values: np.ndarray,
    terminal: np.ndarray,
    cut: np.ndarray,
    boot: np.ndarray,
    last_value: np.ndarray | float,
    gamma: float,
    lam: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Advantages and returns of a rollout (T, ...) under the terminal/cut convention above.

    ``last_value`` bootstraps the last step when it is neither terminal nor cut (the rollout was
    interrupted by the update itself)."""
    T = len(rewards)
    adv = np.zeros_like(values, dtype=np.float64)
    next_adv = np.zeros_like(values[0], dtype=np.float64)
    next_value = np.asarray(last_value, dtype=np.float64) * np.ones_like(values[0], dtype=np.float64)
    for t in reversed(range(T)):
        if t < T - 1:
            next_value = values[t + 1]
        nv = np.where(terminal[t], 0.0, np.where(cut[t], boot[t], next_value))
        na = np.where(terminal[t] | cut[t], 0.0, next_adv)
        delta = rewards[t] + gamma * nv - values[t]
        adv[t] = delta + gamma * lam * na
        next_adv = adv[t]
    return adv.astype(np.float32), (adv + values).astype(np.float32)


def ppo_loss(
    logits: torch.Tensor,
    values: torch.Tensor,
    actions: torch.Tensor,
    old_logp: torch.Tensor,
    old_values: torch.Tensor,
    advantages: torch.Tensor,
    returns: torch.Tensor,
    cfg: PPOConfig,
) -> tuple[torch.Tensor, dict[str, float]]:
    """The PPO loss of a mini-batch: -eq. 4 + value_coef * value loss - entropy_coef * entropy."""
    logp_all = torch.log_softmax(logits, dim=-1)
    logp = logp_all.gather(-1, actions.long().unsqueeze(-1)).squeeze(-1)
    entropy = -(logp_all.exp() * logp_all).sum(-1).mean()
    ratio = (logp - old_logp).exp()
    if cfg.normalize_advantages and len(advantages) > 1:
        advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
    policy_loss = -torch.min(ratio * advantages, ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * advantages).mean()
    if cfg.clip_value_loss:
        clipped = old_values + (values - old_values).clamp(-cfg.clip, cfg.clip)
        value_loss = 0.5 * torch.max((values - returns) ** 2, (clipped - returns) ** 2).mean()
    else:
        value_loss = 0.5 * ((values - returns) ** 2).mean()
    loss = policy_loss + cfg.value_coef * value_loss - cfg.entropy_coef * entropy
    with torch.no_grad():
        approx_kl = ((ratio - 1) - (logp - old_logp)).mean().item()
        clipfrac = ((ratio - 1).abs() > cfg.clip).float().mean().item()
    stats = {
        "policy_loss": policy_loss.item(),
        "value_loss": value_loss.item(),
        "entropy": entropy.item(),
        "approx_kl": approx_kl,
        "clipfrac": clipfrac,
    }
    return loss, stats


@dataclass
class RolloutBuffer:
    """Steps of one policy: inputs (dict of arrays), action, log-prob, value, reward and how it ended."""

    inputs: list[dict[str, np.ndarray]] = field(default_factory=list)
    actions: list[int] = field(default_factory=list)
    logp: list[float] = field(default_factory=list)
    values: list[float] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    terminal: list[bool] = field(default_factory=list)
    cut: list[bool] = field(default_factory=list)
    boot: list[float] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.rewards)

    def add(self, inputs, action: int, logp: float, value: float) -> None:
        """A new step; its reward and ending come with :meth:`close`."""
        self.inputs.append(inputs)
        self.actions.append(int(action))
        self.logp.append(float(logp))
        self.values.append(float(value))

    @property
    def open(self) -> bool:
        """The last step has no reward yet."""
        return len(self.actions) > len(self.rewards)

    def close(self, reward: float, terminal: bool, cut: bool = False, boot: float = 0.0) -> None:
        self.rewards.append(float(reward))
        self.terminal.append(bool(terminal))
        self.cut.append(bool(cut))
        self.boot.append(float(boot))

    def cut_last(self, boot: float) -> None:
        """The last closed step ends this policy's trajectory (another mode took over)."""
        if self.rewards and not self.terminal[-1] and not self.cut[-1]:
            self.cut[-1], self.boot[-1] = True, float(boot)

    def extend(self, other: RolloutBuffer) -> None:
        """Append another buffer's closed steps (its trajectories must end terminal or cut)."""
        if other.open or (other.rewards and not (other.terminal[-1] or other.cut[-1])):
            raise ValueError("a buffer is appended only when its last step is closed and ends its trajectory")
        for name, values in self.__dict__.items():
            values.extend(getattr(other, name))

    def clear(self) -> None:
        for v in self.__dict__.values():
            v.clear()

    _SCALARS = {"actions": torch.int64, "logp": torch.float64, "values": torch.float64, "rewards": torch.float64,
                "terminal": torch.bool, "cut": torch.bool, "boot": torch.float64}  # fmt: skip

    def state(self) -> dict:
        """The closed steps as tensors (exact: inputs as stored, floats as float64), for a checkpoint."""
        if self.open:
            raise ValueError("a buffer with an open step cannot be checkpointed")
        keys = sorted(self.inputs[0]) if self.inputs else []
        out = {"inputs": {k: torch.from_numpy(np.stack([np.asarray(x[k]) for x in self.inputs])) for k in keys}}
        out.update({name: torch.tensor(getattr(self, name), dtype=dtype) for name, dtype in self._SCALARS.items()})
        return out

    @classmethod
    def from_state(cls, state: dict) -> RolloutBuffer:
        buf = cls()
        n = len(state["rewards"])
        buf.inputs = [{k: v[i].numpy() for k, v in state["inputs"].items()} for i in range(n)]
        for name in cls._SCALARS:
            setattr(buf, name, state[name].tolist())
        return buf


def _average_gradients(model: nn.Module) -> None:
    if dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1:
        n = dist.get_world_size()
        for p in model.parameters():
            if p.grad is not None:
                dist.all_reduce(p.grad, op=dist.ReduceOp.SUM)
                p.grad /= n


class PPOLearner:
    """Adam + PPO updates of one actor-critic (a module returning ``(logits, values)``)."""

    def __init__(self, model: nn.Module, cfg: PPOConfig, seed: int = 0):
        self.model, self.cfg = model, cfg
        self.optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr, eps=1e-5)
        self.rng = np.random.default_rng(seed)
        self.updates = 0

    def update(self, inputs: dict[str, torch.Tensor], actions, logp, values, advantages, returns) -> dict[str, float]:
        """``epochs`` passes of shuffled mini-batches over one rollout; returns the mean statistics."""
        n = len(actions)
        mb = max(1, n // self.cfg.minibatches)
        stats: dict[str, list[float]] = {}
        self.model.train()
        for _ in range(self.cfg.epochs):
            order = self.rng.permutation(n)
            for start in range(0, n - mb + 1, mb):
                idx = torch.from_numpy(order[start : start + mb])
                logits, v = self.model({k: x[idx] for k, x in inputs.items()})
                loss, s = ppo_loss(
                    logits, v, actions[idx], logp[idx], values[idx], advantages[idx], returns[idx], self.cfg
                )
                self.optimizer.zero_grad()
                loss.backward()
                _average_gradients(self.model)
                nn.utils.clip_grad_norm_(self.model.parameters(), self.cfg.max_grad_norm)
                self.optimizer.step()
                for k, val in s.items():
                    stats.setdefault(k, []).append(val)
        self.updates += 1
        return {k: float(np.mean(v)) for k, v in stats.items()}

    def update_from_buffer(self, buf: RolloutBuffer, last_value: float) -> dict[str, float]:
        """GAE over a closed buffer, one PPO update, and the buffer cleared."""
        adv, ret = compute_gae(
            np.array(buf.rewards, np.float32) * self.cfg.reward_scale,
            np.array(buf.values, np.float32),
            np.array(buf.terminal),
            np.array(buf.cut),
            np.array(buf.boot, np.float32),
            last_value,
            self.cfg.gamma,
            self.cfg.gae_lambda,
        )
        stats = self.update(
            batch(buf.inputs),
            torch.tensor(buf.actions),
            torch.tensor(buf.logp),
            torch.tensor(buf.values),
            torch.from_numpy(adv),
            torch.from_numpy(ret),
        )
        stats["mean_reward"] = float(np.mean(buf.rewards))
        buf.clear()
        return stats
