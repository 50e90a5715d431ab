"""PPO rollouts: whole PointGoal tasks run with the current weights, in this process or on workers.

A *round* is ``envs`` consecutive tasks of the run's task sequence, all acting with the weights the
trainer holds at the round's start (CleanRL's ``num_envs``): the trainer updates only between rounds.
Each task samples its actions from a generator seeded by (run seed, rank, task), so a run's tasks,
rollouts and weights do not depend on ``workers``, the number of processes that run a round's tasks.

Workers are spawned interpreters (one torch thread each) that keep up to four scenes' renderers open
and exit when the trainer dies (:func:`toolkit.parallel.exit_with_parent`). A task returns its
:class:`~toolkit.planning.loop.EpisodeOutcome` and the steps it collected per learning mode; every
buffer ends closed (terminal, or cut with its bootstrap value), so the buffers of a round's tasks are
concatenated in task order without mixing trajectories.
"""

from __future__ import annotations

import io
import multiprocessing as mp
import os
from dataclasses import dataclass

import numpy as np
import torch

from toolkit.episodes.dataset import load_split
from toolkit.episodes.episode import group_by_scene
from toolkit.errors import ConfigError
from toolkit.planning.loop import EpisodeOutcome, run_episode
from toolkit.planning.stack import StackConfig
from toolkit.rl.modes import Mode
from toolkit.rl.planner import PolicyConfig, PolicyPlanner
from toolkit.rl.ppo import RolloutBuffer
from toolkit.scenes.spec import SceneSpec
from toolkit.sim.env import EnvConfig, make_env

OPEN_SCENES = 4  # renderers kept open per process; the oldest is closed first


class TaskSource:
    """The training split's tasks: which (scene, episode) a task index runs, and the scenes' envs."""

    def __init__(self, dataset: str, split: str, max_geodesic: float | None, env: EnvConfig):
        self.episodes, self.scenes = load_split(dataset, split)
        if max_geodesic is not None:
            self.episodes = [e for e in self.episodes if e.info.geodesic_distance <= max_geodesic]
        if not self.episodes:
            raise ConfigError(f"no '{split}' episodes of {dataset} are within max_geodesic {max_geodesic} m")
        self.by_scene = group_by_scene(self.episodes)
        self.env_cfg = env.model_copy(update={"action_mode": "discrete"})
        self._envs: dict[str, object] = {}

    def task_episode(self, task: int, seed: int, rank: int, tasks_per_scene: int) -> tuple[str, int]:
        """The (scene, episode index) of a task: blocks of ``tasks_per_scene`` tasks share a scene; all drawn
        from the run seed and the block index, so a resumed run continues the same sequence."""
        block = task // tasks_per_scene
        rng = np.random.default_rng([seed, rank, block])
        scene_ids = sorted(self.by_scene)
        scene = scene_ids[int(rng.integers(len(scene_ids)))]
        eps = self.by_scene[scene]
        order = rng.permutation(len(eps))
        return scene, int(order[(task % tasks_per_scene) % len(eps)])

    def env_for(self, scene: str):
        if scene not in self._envs:
            if len(self._envs) >= OPEN_SCENES:
                self._envs.pop(next(iter(self._envs))).close()
            self._envs[scene] = make_env(SceneSpec.load(self.scenes[scene]), self.by_scene[scene], config=self.env_cfg)
        return self._envs[scene]

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()


@dataclass
class TaskSpec:
    """What a worker needs to run one task (picklable)."""

    task: int
    scene: str
    episode_index: int
    act: tuple[Mode, ...]
    collect: tuple[Mode, ...]
    sample_seed: list[int]


@dataclass
class TaskResult:
    task: int
    outcome: EpisodeOutcome
    buffers: dict[Mode, RolloutBuffer]


class TaskRunner:
    """Runs tasks with given weights: one per process (the trainer's own, or a worker's)."""

    def __init__(self, source: TaskSource, policy_cfg: PolicyConfig, networks: dict, stack: StackConfig):
        self.source, self.stack = source, stack
        self.planner = PolicyPlanner(policy_cfg, networks, deterministic=False)
        self._modes: tuple | None = None

    def run(self, spec: TaskSpec) -> TaskResult:
        if self._modes != (spec.act, spec.collect):
            self.planner.set_modes(spec.act, spec.collect)
            self._modes = (spec.act, spec.collect)
        self.planner.generator.manual_seed(int(np.random.SeedSequence(spec.sample_seed).generate_state(1)[0]))
        outcome = run_episode(self.source.env_for(spec.scene), spec.episode_index, self.planner, self.stack)
        buffers = dict(self.planner.buffers)
        self.planner.buffers = {m: RolloutBuffer() for m in spec.collect}
        return TaskResult(spec.task, outcome, buffers)


def merge_buffers(results: list[TaskResult], modes: tuple[Mode, ...], into: dict[Mode, RolloutBuffer]) -> None:
    """Append each task's steps (in task order) to the trainer's buffers of ``modes``."""
    for res in sorted(results, key=lambda r: r.task):
        for m in modes:
            buf = res.buffers.get(m)
            if buf is not None:
                into[m].extend(buf)


# ---- worker processes --------------------------------------------------------------------------------
_RUNNER: TaskRunner | None = None


def _init_worker(parent_pid: int, workers_lock: str | None, cfg_json: dict, policy_json: dict) -> None:
    from toolkit.parallel import exit_with_parent
    from toolkit.rl.train import TrainConfig

    exit_with_parent(parent_pid, workers_lock)
    torch.set_num_threads(1)
    global _RUNNER
    cfg = TrainConfig.model_validate(cfg_json)
    policy_cfg = PolicyConfig.model_validate(policy_json)
    source = TaskSource(cfg.dataset, cfg.split, cfg.max_geodesic, cfg.env)
    nets = {m: policy_cfg.make_network(m) for m in policy_cfg.modes}
    _RUNNER = TaskRunner(source, policy_cfg, nets, cfg.stack)


def weights_bytes(networks: dict) -> bytes:
    """The networks' state dicts by mode name, serialised for worker processes."""
    buf = io.BytesIO()
    torch.save({m.value: net.state_dict() for m, net in networks.items()}, buf)
    return buf.getvalue()


def _run_in_worker(weights: bytes, spec: TaskSpec) -> TaskResult:
    assert _RUNNER is not None
    state = torch.load(io.BytesIO(weights), map_location="cpu", weights_only=True)
    for name, sd in state.items():
        _RUNNER.planner.networks[Mode(name)].load_state_dict(sd)
    return _RUNNER.run(spec)


class RolloutWorkers:
    """Run a round's tasks: in this process (``workers == 1``) or on a pool of persistent workers."""

    def __init__(
        self, runner: TaskRunner, workers: int, cfg_json: dict, policy_json: dict, workers_lock: str | None = None
    ):
        self.runner, self.pool = runner, None
        if workers > 1:
            ctx = mp.get_context("spawn")
            args = (os.getpid(), workers_lock, cfg_json, policy_json)
            self.pool = ctx.Pool(workers, initializer=_init_worker, initargs=args)

    def run(self, specs: list[TaskSpec]) -> list[TaskResult]:
        if self.pool is None:
            return [self.runner.run(s) for s in specs]
        weights = weights_bytes(self.runner.planner.networks)
        return self.pool.starmap(_run_in_worker, [(weights, s) for s in specs])

    def close(self) -> None:
        if self.pool is not None:
            self.pool.close()
            self.pool.join()
        self.runner.source.close()
