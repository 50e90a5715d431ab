"""PPO on gymnasium's CartPole-v1 with the toolkit's own GAE, loss and learner: a check of the PPO
implementation against a known result (CleanRL's ``ppo.py``: 492 +- 13 mean return at 500k steps).

CleanRL's settings: 4 envs x 128 steps per update, 4 epochs of 4 mini-batches, lr 2.5e-4 annealed to
0, gamma 0.99, lambda 0.95, clip 0.2, entropy 0.01, value 0.5, a 64-64 tanh MLP for actor and critic.
Time-limit truncations bootstrap from the value of the last observation (``cut``).
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from toolkit.rl.ppo import PPOConfig, PPOLearner, compute_gae


def _layer(i: int, o: int, std: float = 2**0.5) -> nn.Linear:
    layer = nn.Linear(i, o)
    nn.init.orthogonal_(layer.weight, std)
    nn.init.zeros_(layer.bias)
    return layer


class MLPActorCritic(nn.Module):
    def __init__(self, obs_dim: int, n_actions: int):
        super().__init__()
        self.actor = nn.Sequential(
            _layer(obs_dim, 64), nn.Tanh(), _layer(64, 64), nn.Tanh(), _layer(64, n_actions, 0.01)
        )
        self.critic = nn.Sequential(_layer(obs_dim, 64), nn.Tanh(), _layer(64, 64), nn.Tanh(), _layer(64, 1, 1.0))

    def forward(self, x: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        return self.actor(x["obs"]), self.critic(x["obs"]).squeeze(-1)


def train_cartpole(total_steps: int = 500_000, n_envs: int = 4, seed: int = 1) -> dict:
    """Train and report the mean return of the last 20 finished episodes (and the learning curve)."""
    cfg = PPOConfig(rollout_steps=128, minibatches=4, epochs=4, lr=2.5e-4, reward_scale=1.0)
    torch.manual_seed(seed)
    envs = [gym.make("CartPole-v1") for _ in range(n_envs)]
    obs = np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(envs)]).astype(np.float32)
    model = MLPActorCritic(4, 2)
    learner = PPOLearner(model, cfg, seed=seed)
    T = cfg.rollout_steps
    n_updates = total_steps // (T * n_envs)
    returns, ep_ret, curve = [], np.zeros(n_envs), []
    gen = torch.Generator().manual_seed(seed)
    t0 = time.perf_counter()
    for u in range(n_updates):
        for g in learner.optimizer.param_groups:  # CleanRL anneals the learning rate linearly to 0
            g["lr"] = cfg.lr * (1 - u / n_updates)
        buf = {k: np.zeros((T, n_envs), np.float32) for k in ("logp", "value", "reward", "boot")}
        obs_buf = np.zeros((T, n_envs, 4), np.float32)
        act_buf = np.zeros((T, n_envs), np.int64)
        term, cut = np.zeros((T, n_envs), bool), np.zeros((T, n_envs), bool)
        for t in range(T):
            with torch.no_grad():
                logits, value = model({"obs": torch.from_numpy(obs)})
            probs = torch.softmax(logits, -1)
            a = torch.multinomial(probs, 1, generator=gen).squeeze(-1)
            obs_buf[t], act_buf[t] = obs, a.numpy()
            buf["logp"][t] = torch.log(probs.gather(1, a[:, None]).squeeze(1)).numpy()
            buf["value"][t] = value.numpy()
            for i, env in enumerate(envs):
                o, r, te, tr, _ = env.step(int(a[i]))
                buf["reward"][t, i], ep_ret[i] = r, ep_ret[i] + r
                term[t, i], cut[t, i] = te, tr and not te
                if cut[t, i]:
                    with torch.no_grad():
                        buf["boot"][t, i] = float(model({"obs": torch.from_numpy(o[None].astype(np.float32))})[1][0])
                if te or tr:
                    returns.append(ep_ret[i])
                    ep_ret[i] = 0
                    o, _ = env.reset()
                obs[i] = o
        with torch.no_grad():
            last = model({"obs": torch.from_numpy(obs)})[1].numpy()
        adv, ret = compute_gae(buf["reward"], buf["value"], term, cut, buf["boot"], last, cfg.gamma, cfg.gae_lambda)
        flat = T * n_envs
        learner.update(
            {"obs": torch.from_numpy(obs_buf.reshape(flat, 4))},
            torch.from_numpy(act_buf.reshape(flat)),
            torch.from_numpy(buf["logp"].reshape(flat)),
            torch.from_numpy(buf["value"].reshape(flat)),
            torch.from_numpy(adv.reshape(flat)),
            torch.from_numpy(ret.reshape(flat)),
        )
        if returns:
            curve.append(((u + 1) * flat, float(np.mean(returns[-20:]))))
    final = float(np.mean(returns[-20:])) if returns else 0.0
    return {
        "benchmark": "ppo-cartpole",
        "env_steps": n_updates * T * n_envs,
        "mean_return_last20": round(final, 1),
        "target": 475,
        "passed": final >= 475,
        "episodes": len(returns),
        "seconds": round(time.perf_counter() - t0, 1),
        "steps_to_475": next((s for s, r in curve if r >= 475), None),
    }
