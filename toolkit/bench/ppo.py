"""``safenav bench ppo-cartpole``: the toolkit's PPO on CartPole-v1 (target: mean return >= 475 in 500k steps)."""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    p = sub.add_parser("ppo-cartpole", help="PPO on CartPole-v1 against CleanRL's result (>= 475 in 500k steps)")
    p.add_argument("--steps", type=int, default=500_000)
    p.add_argument("--seed", type=int, default=1)


def run(args: argparse.Namespace) -> dict:
    from toolkit.rl.cartpole import train_cartpole

    return train_cartpole(args.steps, seed=args.seed)
