"""The paper's PPO for the scan-reading modes in the flat simulator (``kind: flat_ppo`` phases of ``safenav train``).

Each iteration drives ``episodes_per_round`` training episodes of ``scenes_per_round`` generated apartments
with the current networks, sampling their actions, and collects each learning mode's steps with the
rewards of Table 1 (normal: eq. 7-13; collision avoidance: eq. 14-20, the depth terms from the view's depth
along the optical axis over 33 bearings, :meth:`toolkit.flat.world.FlatWorld.depth_stats`); then each mode is
updated once (:class:`toolkit.rl.ppo.PPOLearner`, the run's ``ppo`` settings) on all its steps of the
iteration. Step endings follow the rendered trainer's (:mod:`toolkit.rl.planner`): terminal at a collision
or the held waypoint reached within D_wp; cut (bootstrapped with the mode's own critic) when the waypoint
was held k steps, another mode takes over, or the episode ends at a timeout. The first ``value_warmup``
iterations fit only the critics, which imitation leaves untrained.

A step here costs about a millisecond, so an hour gives millions of steps where the rendered trainer gets
tens of thousands. What the flat world gives differently (docs/policies.md): tracking-failure avoidance never
fires (its network reads images); a tracking failure is the view's texture share below ``lost_share`` for
``lost_steps`` steps (:meth:`toolkit.flat.world.FlatWorld.texture`, off by default), which pays the normal
reward's tracking term and ends the episode; the average depth of eq. 15 averages bearings, not pixels.
"""

from __future__ import annotations

import io
import math
import multiprocessing as mp
import os
from contextlib import contextmanager

import numpy as np
import torch

from toolkit.experts.safe import SafeExpertConfig
from toolkit.flat.dagger import FlatEpisode, flat_scene, read_dataset_config
from toolkit.flat.world import FlatWorld
from toolkit.geometry import relative_distance_angle
from toolkit.planning.path import Waypoint
from toolkit.rl.imitation import FlatConfig
from toolkit.rl.modes import Mode
from toolkit.rl.networks import ModeNetwork
from toolkit.rl.observations import batch
from toolkit.rl.planner import PolicyConfig
from toolkit.rl.ppo import RolloutBuffer
from toolkit.rl.rewards import Signals, collision_avoidance_reward, normal_reward
from toolkit.rl.rollouts import weights_bytes
from toolkit.sim.kinematics import Pose2D


def ppo_picks(flat: FlatConfig, seed: int, r: int) -> list[tuple[int, int]]:
    """The (scene, episode) pairs iteration ``r`` drives: ``scenes_per_round`` apartments drawn from the
    ``scenes``, ``episodes_per_round`` episodes spread over them."""
    rng = np.random.default_rng([seed, r, 13])
    scenes = rng.choice(flat.scenes, size=min(flat.scenes_per_round, flat.scenes), replace=False)
    picks = []
    for k in range(flat.episodes_per_round):
        scene = int(scenes[k % len(scenes)])
        picks.append((scene, int(rng.integers(flat.episodes_per_scene))))
    return sorted(picks)


class _Critic:
    """The value of a mode's inputs under its network."""

    def __init__(self, nets: dict[Mode, ModeNetwork]):
        self.nets = nets

    def act(self, mode: Mode, x: dict, gen: torch.Generator) -> tuple[int, float, float]:
        """A sampled action index, its log-probability and the state's value."""
        with torch.no_grad():
            logits, value = self.nets[mode](batch([x]))
        probs = torch.softmax(logits[0], -1)
        a = int(torch.multinomial(probs, 1, generator=gen))
        return a, float(torch.log(probs[a] + 1e-12)), float(value[0])

    def value(self, mode: Mode, x: dict) -> float:
        with torch.no_grad():
            return float(self.nets[mode](batch([x]))[1][0])


def ppo_episode(
    ep: FlatEpisode,
    nets: dict[Mode, ModeNetwork],
    learn: tuple[Mode, ...],
    gen: torch.Generator,
    max_steps: int,
    success_m: float,
    through_waypoints: bool = False,
) -> tuple[dict[Mode, RolloutBuffer], dict]:
    """Drive one episode sampling the networks' actions (modes without a network: their experts); returns
    the learning modes' closed buffers and the outcome row. ``through_waypoints``: a waypoint's end (reached
    or held k steps) continues the trajectory instead of ending it (:class:`FlatConfig`)."""
    cfg, rc = ep.policy, ep.policy.rewards
    critic = _Critic(nets)
    bufs = {m: RolloutBuffer() for m in learn}
    ep.reset()
    last: Mode | None = None
    outcome = None
    while outcome is None:
        if ep.at_goal(success_m):
            outcome = "success"
            break
        if ep.steps == max_steps:
            outcome = "timeout"
            break
        mode, wp = ep.perceive()
        if last is not None and last != mode and last in bufs:  # another mode takes over: bootstrap the last
            bufs[last].cut_last(critic.value(last, ep.inputs(last, wp)))
        last = mode
        x = ep.inputs(mode, wp)
        actions = cfg.actions(mode)
        prev = Signals(wp.distance, wp.angle, *ep.depth(ep.pose), 0)
        if mode in nets and x is not None:
            a, logp, value = critic.act(mode, x, gen)
            action = actions[a]
            if mode in bufs:
                bufs[mode].add(x, a, logp, value)
        else:
            action = ep.label(mode, ep.pose, wp)
        hit, ended = ep.advance(action)
        lost = not hit and ep.lost
        if hit:
            outcome = "collision"
        elif lost:
            outcome = "tracking_failure"
        buf = bufs.get(mode)
        if buf is None or not buf.open:
            continue
        d, angle = relative_distance_angle(ep.pose.x, ep.pose.y, ep.pose.yaw, float(wp.xy[0]), float(wp.xy[1]))
        cur = Signals(d, angle, *ep.depth(ep.pose), 0)
        if mode is Mode.NORMAL:
            terms = normal_reward(prev, cur, hit, lost, rc)
        else:  # eq. 14-20 have no tracking term; the lost track still ends the trajectory
            terms = collision_avoidance_reward(prev, cur, hit, rc)
        terminal = hit or lost or (d < rc.d_wp and not through_waypoints)
        cut = ended and not terminal and not through_waypoints
        buf.close(sum(terms.values()), terminal, cut, critic.value(mode, ep.inputs(mode, wp)) if cut else 0.0)
    buf = bufs.get(last)
    if buf is not None and buf.rewards and outcome == "success" and not buf.cut[-1]:
        buf.terminal[-1] = True  # at the goal: nothing follows
    elif buf is not None and outcome == "timeout":  # the step limit: the trajectory would go on
        buf.cut_last(critic.value(last, ep.inputs(last, Waypoint(ep.goal, 0.0, 0.0, True))))
    return bufs, ep.row(outcome)


def ppo_job(
    dataset_dir: str,
    policy_json: dict,
    flat_json: dict,
    picks: list[tuple[int, int]],
    weights: bytes,
    learn: list[str],
    seed: int,
) -> dict:
    """Drive ``picks`` with the networks in ``weights``; returns each learning mode's buffer (the episodes'
    steps in pick order) and the outcome rows."""
    torch.set_num_threads(1)
    dataset = read_dataset_config(dataset_dir)
    policy = PolicyConfig.model_validate(policy_json)
    flat = FlatConfig.model_validate(flat_json)
    state = torch.load(io.BytesIO(weights), map_location="cpu", weights_only=True)
    nets = {}
    for name, sd in state.items():
        nets[Mode(name)] = policy.make_network(Mode(name))
        nets[Mode(name)].load_state_dict(sd)
        nets[Mode(name)].eval()
    modes = tuple(Mode(m) for m in learn)
    out = {m: RolloutBuffer() for m in modes}
    rows, worlds = [], {}
    expert = SafeExpertConfig()  # the goal's path field (waypoints) and the experts of modes without a network
    for scene, episode in picks:
        spec, grid, eps = flat_scene(dataset, scene, flat.episodes_per_scene)
        ep = eps[episode % len(eps)]
        if scene not in worlds:
            worlds[scene] = FlatWorld(spec, dataset.robot, grid)
        start = Pose2D(float(ep.start_position[0]), float(ep.start_position[1]), float(ep.start_yaw))
        run = FlatEpisode(worlds[scene], policy, expert, start, ep.goal.position, flat)
        gen = torch.Generator().manual_seed(int(np.random.SeedSequence([seed, scene, episode]).generate_state(1)[0]))
        success_m = dataset.episodes.goal_radius
        bufs, row = ppo_episode(run, nets, modes, gen, flat.max_steps, success_m, flat.through_waypoints)
        for m in modes:
            out[m].extend(bufs[m])
        rows.append({"scene": scene, "episode": episode, "geodesic": ep.info.geodesic_distance, **row})
    return {"buffers": {m.value: b for m, b in out.items()}, "rows": rows}


def split_picks(picks: list[tuple[int, int]], jobs: int) -> list[list[tuple[int, int]]]:
    """``picks`` (sorted) in up to ``jobs`` contiguous chunks of about equal size, a scene's episodes together
    where the sizes allow (each job generates the apartments it drives)."""
    size = math.ceil(len(picks) / jobs)
    return [picks[i : i + size] for i in range(0, len(picks), size)]


class FlatPool:
    """Persistent worker processes for the iterations of a phase (spawned once: a PPO iteration takes
    seconds, and a fresh interpreter with torch takes a few)."""

    def __init__(self, workers: int, workers_lock: str | None = None):
        from toolkit.parallel import exit_with_parent

        self.pool = None
        if workers > 1:
            ctx = mp.get_context("spawn")
            self.pool = ctx.Pool(workers, initializer=exit_with_parent, initargs=(os.getpid(), workers_lock))

    def map(self, fn, jobs: list[tuple]) -> list:
        if self.pool is None:
            return [fn(*args) for args in jobs]
        return self.pool.starmap(fn, jobs)

    def close(self) -> None:
        if self.pool is not None:
            self.pool.close()
            self.pool.join()


def drive_iteration(
    pool: FlatPool,
    dataset_dir: str,
    policy: PolicyConfig,
    flat: FlatConfig,
    nets: dict[Mode, ModeNetwork],
    learn: tuple[Mode, ...],
    picks: list[tuple[int, int]],
    seed: int,
) -> tuple[dict[Mode, RolloutBuffer], list[dict]]:
    """An iteration's episodes on the pool: each learning mode's steps (in pick order) and the rows."""
    acting = {m: n for m, n in nets.items() if policy.observation.scan.used_by(m)}
    args = (dataset_dir, policy.model_dump(mode="json"), flat.model_dump(mode="json"))
    w = weights_bytes(acting)
    jobs = [(*args, chunk, w, [m.value for m in learn], seed) for chunk in split_picks(picks, max(1, flat.workers))]
    bufs = {m: RolloutBuffer() for m in learn}
    rows: list[dict] = []
    for res in pool.map(ppo_job, jobs):
        for m in learn:
            bufs[m].extend(res["buffers"][m.value])
        rows += res["rows"]
    return bufs, rows


@contextmanager
def critic_only(net: ModeNetwork):
    """Within: only the critic's parameters take gradients (the actor and the shared input layers are fixed)."""
    critic = {id(p) for p in net.critic.parameters()}
    saved = [(p, p.requires_grad) for p in net.parameters()]
    for p, _ in saved:
        p.requires_grad_(id(p) in critic)
    try:
        yield
    finally:
        for p, flag in saved:
            p.requires_grad_(flag)


def flat_curves(rows: list[dict], path) -> None:
    """The drivers' success and collision rates in the flat world per round or iteration (a running mean over
    5), against the environment steps driven so far, the wall time in the title: ``curves.png`` of a run."""
    import matplotlib

    from toolkit.io import atomic_write_bytes

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in rows if "driver" in r]
    if not rows:
        return
    steps = np.cumsum([r["steps"] for r in rows])
    hours = sum(r.get("seconds", 0.0) for r in rows) / 3600
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    for ax, key in zip(axes, ("success_rate", "collision_rate"), strict=True):
        y = np.array([r[key] for r in rows])
        k = np.arange(1, len(y) + 1)
        run = np.convolve(y, np.ones(5), "full")[: len(y)] / np.minimum(k, 5)
        ax.plot(steps, y, ".", alpha=0.3)
        ax.plot(steps, run)
        ax.set_title(f"{key.replace('_', ' ')} (flat world)")
        ax.set_xlabel("environment steps")
        ax.set_ylim(-0.02, 1.02)
    fig.suptitle(f"{len(rows)} rounds, {int(steps[-1]):,} steps, {hours:.2f} h", fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
