"""``safenav train policies/<name>.yaml``: PPO training of the mode policies on PointGoal tasks.

A run is a list of *phases* (paper "Training"): each runs ``tasks`` PointGoal tasks of the training
split with the modes in ``act`` switching as in Table 1 and the modes in ``learn`` updating (the
others frozen). The paper's schedule is ``policies/normal.yaml`` (500 tasks, normal mode), then from
that checkpoint ``policies/safenav.yaml`` (1000 tasks: normal frozen, the two other modes learn) or
``policies/baseline.yaml`` (1000 more tasks of the normal mode alone).

Each task runs the navigation loop (:func:`toolkit.planning.loop.run_episode`) with a
:class:`PolicyPlanner` that only acts and collects each learning mode's steps; after the task, every
learning mode whose buffer holds ``ppo.rollout_steps`` steps or more gets one PPO update on all of them
(CleanRL's collect-then-update; a rollout ends at a task boundary, so every step in it has its reward and
its ending, and the episode loop knows nothing of learning). Tasks run in rounds of ``envs`` with the
same weights, on ``workers`` processes (:mod:`toolkit.rl.rollouts`); the updates come between rounds.

Everything goes to ``runs/<name>/``: ``config.yaml``, ``tasks.jsonl`` (one row per task),
``updates.jsonl``, TensorBoard logs in ``tb/``, ``curves.png`` (success / collision / tracking-failure
rate against tasks, the paper's Fig. 8), ``checkpoints/task_<n>.pt`` every ``checkpoint_every`` tasks,
``last.pt`` (resume point, after every round) and ``policy.pt`` (the policy for evaluation). Restarted,
a run resumes from ``last.pt``: the same task sequence continues, each task sampling from its own seed;
the steps collected since the last update are discarded (on-policy data of an older policy).
"""

from __future__ import annotations

import io
import json
import os
import time
from pathlib import Path

import numpy as np
import torch
import yaml
from pydantic import Field, model_validator

from toolkit.config import SafeName, StrictModel
from toolkit.errors import ConfigError, DataError
from toolkit.io import atomic_write_bytes, atomic_write_text, confined, json_text
from toolkit.planning.stack import StackConfig
from toolkit.progress import progress
from toolkit.rl.imitation import FlatConfig, ImitationConfig
from toolkit.rl.modes import Mode
from toolkit.rl.networks import ModeNetwork
from toolkit.rl.planner import PolicyConfig, networks_from_checkpoint, read_checkpoint, state_digest
from toolkit.rl.ppo import PPOConfig, PPOLearner, RolloutBuffer
from toolkit.rl.rollouts import RolloutWorkers, TaskRunner, TaskSource, TaskSpec, merge_buffers
from toolkit.sim.env import EnvConfig

TRAIN_FORMAT = "safenav-train/1"


class PhaseConfig(StrictModel):
    name: SafeName = Field(description="phase name (DAgger rounds record into <run>/dagger/<name>-<round>/)")
    kind: str = Field(
        "ppo",
        pattern="^(ppo|imitation|dagger|flat_dagger|flat_ppo)$",
        description="ppo: PointGoal tasks with PPO updates; imitation: behaviour cloning on recorded expert frames; "
        "dagger: rounds of learner-driven, expert-labelled recording + cloning (toolkit.imitate); flat_dagger: "
        "the same for scan-reading modes in the simulator without a renderer (toolkit.flat); flat_ppo: the paper's PPO "
        "for those modes there (toolkit.flat.ppo)",
    )
    tasks: int = Field(0, ge=0, le=10_000_000, description="ppo: PointGoal tasks of this phase")
    act: tuple[Mode, ...] = Field(description="modes that act (the first is the default mode)")
    learn: tuple[Mode, ...] = Field(description="modes whose networks are updated (the others are frozen)")
    imitation: ImitationConfig = ImitationConfig()
    flat: FlatConfig = Field(
        FlatConfig(), description="flat_dagger, flat_ppo: the simulator's scenes, episodes and workers"
    )

    @model_validator(mode="after")
    def _kind_needs(self) -> PhaseConfig:
        if self.kind == "flat_dagger" and self.imitation.rounds < 1:
            raise ValueError(f"phase '{self.name}' (flat_dagger) needs imitation.rounds >= 1 (round 0: the experts)")
        if self.kind == "flat_ppo" and self.flat.iterations < 1:
            raise ValueError(f"phase '{self.name}' (flat_ppo) needs flat.iterations >= 1")
        if self.kind == "ppo" and self.tasks < 1:
            raise ValueError(f"phase '{self.name}' (ppo) needs tasks >= 1")
        if self.kind == "dagger" and self.imitation.rounds < 1:
            raise ValueError(f"phase '{self.name}' (dagger) needs imitation.rounds >= 1")
        if self.kind == "dagger" and self.imitation.targets == "driver":
            raise ValueError(
                f"phase '{self.name}' (dagger): the learner drives its rounds, so its own actions are no targets; "
                "use imitation.targets: mode_experts"
            )
        if self.kind == "imitation" and not self.imitation.datasets:
            raise ValueError(
                f"phase '{self.name}' (imitation) needs imitation.datasets: recorded datasets with expert labels "
                "(safenav record datasets/record-expert.yaml)"
            )
        return self


class TrainConfig(StrictModel):
    name: SafeName = Field(description="run name: outputs go to <runs_dir>/<name>/")
    dataset: str = Field(description="a generated dataset (safenav generate) with a training split")
    split: str = "train"
    max_geodesic: float | None = Field(None, gt=0, description="train only on tasks up to this geodesic length, m")
    runs_dir: str = "runs"
    seed: int = 0
    init_from: str | None = Field(None, description="policy.pt of an earlier run to start from")
    init_modes: dict[Mode, str] = Field(
        default_factory=dict,
        description="per mode, the policy.pt whose network of that mode it starts from instead (e.g. one mode "
        "from a flat_dagger run, the others from init_from); the same observation and network settings",
    )
    phases: list[PhaseConfig]
    policy: PolicyConfig = PolicyConfig()
    ppo: PPOConfig = PPOConfig()
    env: EnvConfig = EnvConfig()
    stack: StackConfig = StackConfig()
    tasks_per_scene: int = Field(10, ge=1, le=1_000_000, description="tasks run in one scene before drawing another")
    envs: int = Field(
        1, ge=1, le=64, description="tasks of a round, run with the same weights (updates come between rounds)"
    )
    workers: int = Field(1, ge=1, le=64, description="processes that run a round's tasks (results do not depend on it)")
    checkpoint_every: int = Field(50, ge=1, le=10_000_000, description="tasks between checkpoints")
    curves_every: int = Field(10, ge=1, le=10_000_000, description="tasks between refreshes of curves.png")
    torch_threads: int = Field(2, ge=1, le=256)


def _curves(rows: list[dict], path: Path, window: int = 50) -> None:
    """Fig. 8: running success, collision and tracking-failure rates against tasks."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2))
    x = np.arange(1, len(rows) + 1)
    for ax, (key, title) in zip(
        axes,
        [("success", "success rate"), ("collision", "collision rate"), ("tracking_failure", "TF rate")],
        strict=True,
    ):
        y = np.array([r["outcome"] == key for r in rows], float)
        run = np.convolve(y, np.ones(window), "full")[: len(y)] / np.minimum(x, window)
        ax.plot(x, run)
        ax.set_title(title)
        ax.set_xlabel("tasks")
        ax.set_ylim(-0.02, 1.02)
        for r0 in {r["phase_start"] for r in rows if r["phase_start"] > 0}:
            ax.axvline(r0, color="grey", ls="--", lw=0.8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def initial_networks(cfg: TrainConfig) -> tuple[PolicyConfig, dict[Mode, ModeNetwork]]:
    """The policy config of a run (the modes of all its phases) and its starting networks: those of
    ``init_from`` (which must share the network and observation settings, except that a checkpoint without
    ``map_rays`` may start one with them, one without ``scan`` one whose scan modes then start fresh, and one
    without the scan's ``texture`` one with it),
    fresh for modes it lacks."""
    networks = {}
    if cfg.init_from:
        ck = read_checkpoint(cfg.init_from)
        theirs = PolicyConfig.model_validate(ck["config"])
        # a checkpoint without the nav-map rays can start a run that adds them (its networks widen)
        theirs_obs = theirs.observation
        if theirs_obs.map_rays.count == 0:
            theirs_obs = theirs_obs.model_copy(update={"map_rays": cfg.policy.observation.map_rays})
        # a checkpoint of image networks can start a run whose scan modes start fresh (observation.scan)
        fresh = (
            cfg.policy.observation.scan.modes if theirs_obs.scan.bins == 0 and cfg.policy.observation.scan.bins else ()
        )
        if fresh:
            theirs_obs = theirs_obs.model_copy(update={"scan": cfg.policy.observation.scan})
        # a checkpoint of scan networks without the texture bins can start a run that adds them (they widen)
        ours_scan = cfg.policy.observation.scan
        if theirs_obs.scan.bins and not theirs_obs.scan.texture and ours_scan.texture:
            update = {"texture": True, "texture_full": ours_scan.texture_full}
            theirs_obs = theirs_obs.model_copy(update={"scan": theirs_obs.scan.model_copy(update=update)})
        theirs = theirs.model_copy(update={"observation": theirs_obs})
        for part in ("network", "observation"):
            if getattr(theirs, part) != getattr(cfg.policy, part):
                raise ConfigError(
                    f"init_from {cfg.init_from} was trained with policy.{part} = "
                    f"{getattr(theirs, part).model_dump()}; set the same in this config"
                )
        try:
            ck = {**ck, "networks": {m: sd for m, sd in ck["networks"].items() if Mode(m) not in fresh}}
            networks = networks_from_checkpoint(ck, cfg.policy, widen=True)
        except (RuntimeError, KeyError, ValueError) as e:
            raise ConfigError(
                f"init_from {cfg.init_from} holds networks that do not fit this config's ({e}); "
                "start from a checkpoint of the same networks, or drop init_from"
            ) from e
    for mode, path in cfg.init_modes.items():
        ck = read_checkpoint(path)
        if mode.value not in ck["networks"]:
            raise ConfigError(f"init_modes: {path} has no {mode.value} network (it has {sorted(ck['networks'])})")
        theirs = PolicyConfig.model_validate(ck["config"])
        net = cfg.policy.make_network(mode)
        try:
            net.load_state_dict(ck["networks"][mode.value])
        except RuntimeError as e:
            raise ConfigError(
                f"init_modes: the {mode.value} network of {path} (trained with policy.observation = "
                f"{theirs.observation.model_dump()}) does not fit this config's ({str(e).splitlines()[0]})"
            ) from e
        networks[mode] = net
    all_modes = tuple(dict.fromkeys(m for ph in cfg.phases for m in ph.act))
    for m in all_modes:  # modes the initial checkpoint lacks start fresh
        if m not in networks:
            networks[m] = cfg.policy.make_network(m)
    return cfg.policy.model_copy(update={"modes": all_modes}), networks


def read_train_state(path: Path) -> dict:
    """A run's ``last.pt``, checked: readable, a training state, matching its digest, finite weights; else a
    DataError naming the file and the way out."""
    try:
        st = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        msg = f"{path} is corrupt ({e}); copy the newest checkpoints/task_*.pt over it, or delete it to restart"
        raise DataError(msg) from e
    if not isinstance(st, dict) or st.get("format") != TRAIN_FORMAT:
        raise DataError(f"{path} is not a Safe-Nav training checkpoint")
    fix = "copy the newest checkpoints/task_*.pt over it to resume from there, or delete it to restart the run"
    if "state_digest" not in st:
        raise DataError(f"{path} carries no digest (written before digests existed): {fix}")
    if state_digest({k: v for k, v in st.items() if k != "state_digest"}) != st["state_digest"]:
        raise DataError(f"{path} is corrupt: its contents do not match their digest; {fix}")
    bad = [
        f"{name}/{k}"
        for name, sd in st["policy"]["networks"].items()
        for k, t in sd.items()
        if t.is_floating_point() and not torch.isfinite(t).all()
    ]
    if bad:
        raise DataError(f"{path}: non-finite weights ({', '.join(bad[:3])}); {fix}")
    return st


class Trainer:
    """One training run; :meth:`run` trains until every phase is done (resuming if a run exists)."""

    def __init__(self, cfg: TrainConfig, workers_lock: str | None = None):
        self.cfg, self.workers_lock = cfg, workers_lock
        self.out = confined(cfg.runs_dir, cfg.name)
        self.source = TaskSource(cfg.dataset, cfg.split, cfg.max_geodesic, cfg.env)
        self.rank = int(os.environ.get("RANK", 0))
        self.world = int(os.environ.get("WORLD_SIZE", 1))
        torch.set_num_threads(cfg.torch_threads)
        torch.manual_seed(cfg.seed + self.rank)
        self.policy_cfg, nets = initial_networks(cfg)
        learned = tuple(dict.fromkeys(m for ph in cfg.phases for m in ph.learn))
        self.learners = {m: PPOLearner(nets[m], cfg.ppo, seed=cfg.seed + self.rank) for m in learned}
        self.runner = TaskRunner(self.source, self.policy_cfg, nets, cfg.stack)
        self.planner = self.runner.planner
        self.buffers: dict[Mode, RolloutBuffer] = {}  # each learning mode's steps since its last update
        self.task = 0
        self.stopped = False  # DD-PPO: every process has finished its share of the tasks
        self._setup_distributed(learned)
        self._writer = None

    # ---- DD-PPO --------------------------------------------------------------------------------------
    @property
    def distributed(self) -> bool:
        return self.world > 1

    def _setup_distributed(self, learned: tuple[Mode, ...]) -> None:
        """Under ``torchrun``: gloo process group, one learning mode, identical initial weights.

        Each process runs its own share of the tasks (its own task sequence) and the gradients of every
        mini-batch are averaged (:mod:`toolkit.rl.ppo`), so updates happen in lockstep; after each update
        the processes agree whether all have finished their share, and then stop together."""
        if not self.distributed:
            return
        import torch.distributed as dist

        if len(self.cfg.phases) != 1 or len(learned) != 1:
            raise ConfigError(
                "DD-PPO (torchrun) needs one phase with one learning mode: the buffers of several modes fill at "
                "different rates on each process, so their updates could not run in lockstep"
            )
        if not dist.is_initialized():
            dist.init_process_group("gloo")
        for net in self.planner.networks.values():
            for p in net.parameters():
                dist.broadcast(p.data, 0)

    def _weights_digests(self) -> list[str]:
        """Every process's weights digest (one entry without DD-PPO), gathered on all of them."""
        mine = weights_digest(self.planner.networks)
        if not self.distributed:
            return [mine]
        import torch.distributed as dist

        out: list = [None] * self.world
        dist.all_gather_object(out, mine)
        return out

    @property
    def share(self) -> int:
        """Tasks this process runs (all of them without DD-PPO)."""
        return -(-self.total_tasks // self.world)

    def _agree_to_stop(self) -> None:
        import torch.distributed as dist

        flag = torch.tensor([1 if self.task >= self.share else 0])
        dist.all_reduce(flag, op=dist.ReduceOp.MIN)
        if flag.item() == 1:
            self.stopped = True  # no more updates: they would wait for processes that stopped

    # ---- bookkeeping -----------------------------------------------------------------------------
    @property
    def total_tasks(self) -> int:
        return sum(p.tasks for p in self.cfg.phases)

    def phase_at(self, task: int) -> tuple[PhaseConfig, int]:
        start = 0
        for p in self.cfg.phases:
            if task < start + p.tasks:
                return p, start
            start += p.tasks
        return self.cfg.phases[-1], start - self.cfg.phases[-1].tasks

    def task_episode(self, task: int) -> tuple[str, int]:
        """The (scene, episode index) of a task (:meth:`TaskSource.task_episode`)."""
        return self.source.task_episode(task, self.cfg.seed, self.rank, self.cfg.tasks_per_scene)

    def round_specs(self) -> list[TaskSpec]:
        """The tasks of the round that starts at ``self.task``: up to ``envs`` tasks, none past this process's
        share (DD-PPO: a process that has finished its share runs single tasks until all agree to stop) and
        none past the end of the current phase."""
        ph, start = self.phase_at(self.task)
        end = start + ph.tasks
        n = min(self.cfg.envs, max(1, min(self.share, end) - self.task))
        specs = []
        for task in range(self.task, self.task + n):
            scene, index = self.task_episode(task)
            seed = [self.cfg.seed, self.rank, task]
            specs.append(TaskSpec(task, scene, index, ph.act, ph.learn, seed))
        return specs

    def _log_task(self, ph: PhaseConfig, start: int, outcome) -> None:
        row = {
            "task": self.task,
            "phase": ph.name,
            "phase_start": start,
            "episode": outcome.episode_id,
            "outcome": outcome.outcome,
            "steps": outcome.steps,
            **outcome.extra,
        }
        if self.rank == 0:
            with open(self.out / "tasks.jsonl", "a") as f:
                f.write(json_text(row) + "\n")
        if self.writer is not None:
            for k in ("success", "collision", "tracking_failure"):
                self.writer.add_scalar(f"tasks/{k}", float(outcome.outcome == k), self.task)
            self.writer.add_scalar("tasks/steps", outcome.steps, self.task)

    def update(self, phase: PhaseConfig) -> None:
        """PPO updates of the phase's learning modes whose buffers hold a rollout (between tasks, so every
        step in them is closed: its reward and how it ended are known)."""
        for mode in phase.learn:
            buf = self.buffers[mode]
            if self.stopped or len(buf) < self.cfg.ppo.rollout_steps:
                continue
            stats = self.learners[mode].update_from_buffer(buf, 0.0)
            if self.distributed:
                self._agree_to_stop()
            self._log_update(mode, stats)

    def _log_update(self, mode: Mode, stats: dict) -> None:
        row = {"task": self.task, "mode": mode.value, **{k: round(v, 5) for k, v in stats.items()}}
        if self.rank == 0:
            with open(self.out / "updates.jsonl", "a") as f:
                f.write(json_text(row) + "\n")
            if self.writer is not None:
                for k, v in stats.items():
                    self.writer.add_scalar(f"{mode.value}/{k}", v, self.learners[mode].updates)

    @property
    def writer(self):
        if self._writer is None and self.rank == 0:
            from torch.utils.tensorboard import SummaryWriter

            self._writer = SummaryWriter(str(self.out / "tb"))
        return self._writer

    # ---- checkpoints -----------------------------------------------------------------------------
    def _state(self) -> dict:
        st = {
            "format": TRAIN_FORMAT,
            "task": self.task,
            "policy": self.planner.state_dict(self._meta()),
            "optimizers": {m.value: lr.optimizer.state_dict() for m, lr in self.learners.items()},
            "updates": {m.value: lr.updates for m, lr in self.learners.items()},
            "torch_rng": torch.get_rng_state(),
            # what the next update also learns from, and how it shuffles: a resumed run updates bitwise alike
            "buffers": {m.value: b.state() for m, b in self.buffers.items() if len(b)},
            "learner_rng": {m.value: json.dumps(lr.rng.bit_generator.state) for m, lr in self.learners.items()},
        }
        return {**st, "state_digest": state_digest(st)}

    def _meta(self) -> dict:
        return {
            "run": self.cfg.name,
            "tasks": self.task,
            "pose_source": ("ORB-SLAM3" if self.cfg.stack.slam.backend == "orbslam3" else "Nav-SLAM")
            if self.cfg.stack.pose == "slam"
            else "ground-truth pose + feature proxy",
            "dataset": self.cfg.dataset,
            "seed": self.cfg.seed,
        }

    def save(self, before: int) -> None:
        """``last.pt`` after every round (``before``: the task count at its start); each time the task count
        passes a multiple of ``checkpoint_every`` and at the end (the last task, or DD-PPO's agreed stop) also
        a numbered checkpoint and ``policy.pt``; ``curves.png`` every ``curves_every`` tasks and at those."""
        buf = io.BytesIO()
        torch.save(self._state(), buf)
        atomic_write_bytes(self.out / "last.pt", buf.getvalue())

        def passed(every: int) -> bool:
            return self.task // every > before // every or self.task >= self.total_tasks or self.stopped

        if passed(self.cfg.checkpoint_every):
            atomic_write_bytes(self.out / "checkpoints" / f"task_{self.task:05d}.pt", buf.getvalue())
            self.planner.save(self.out / "policy.pt", self._meta())
        if self.rank == 0 and (passed(self.cfg.curves_every) or passed(self.cfg.checkpoint_every)):
            _curves(self._rows(), self.out / "curves.png")

    def resume(self) -> bool:
        path = self.out / "last.pt"
        if not path.exists():
            return False
        st = read_train_state(path)
        for name, sd in st["policy"]["networks"].items():
            self.planner.networks[Mode(name)].load_state_dict(sd)
        for name, sd in st["optimizers"].items():
            self.learners[Mode(name)].optimizer.load_state_dict(sd)
            self.learners[Mode(name)].updates = st["updates"][name]
        torch.set_rng_state(st["torch_rng"])
        self.buffers = {Mode(name): RolloutBuffer.from_state(b) for name, b in st.get("buffers", {}).items()}
        for name, rng_state in st.get("learner_rng", {}).items():
            self.learners[Mode(name)].rng.bit_generator.state = json.loads(rng_state)
        self.task = int(st["task"])
        rows = self._rows()[: self.task]  # tasks after the checkpoint are redone
        if self.rank == 0:
            atomic_write_text(self.out / "tasks.jsonl", "".join(json_text(r) + "\n" for r in rows))
        return True

    def _rows(self) -> list[dict]:
        p = self.out / "tasks.jsonl"
        return [json.loads(ln) for ln in p.read_text().splitlines() if ln.strip()] if p.exists() else []

    # ---- the loop --------------------------------------------------------------------------------
    def run(self) -> dict:
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "checkpoints").mkdir(exist_ok=True)
        if self.rank == 0:
            atomic_write_text(
                self.out / "config.yaml", yaml.safe_dump(self.cfg.model_dump(mode="json"), sort_keys=False)
            )
        resumed = self.resume()
        t0, steps = time.perf_counter(), 0
        rollouts = RolloutWorkers(
            self.runner,
            self.cfg.workers,
            self.cfg.model_dump(mode="json"),
            self.policy_cfg.model_dump(mode="json"),
            self.workers_lock,
        )
        try:
            with progress() as bar:
                job = bar.add_task(f"train {self.cfg.name}", total=self.share, completed=self.task)
                while self.task < self.share or (self.distributed and not self.stopped):
                    ph, start = self.phase_at(self.task)
                    before = self.task
                    results = rollouts.run(self.round_specs())
                    self.buffers = {m: self.buffers.get(m, RolloutBuffer()) for m in ph.learn}
                    merge_buffers(results, ph.learn, self.buffers)
                    for res in results:
                        steps += res.outcome.steps
                        self.task += 1
                        self._log_task(ph, start, res.outcome)
                    self.update(ph)
                    rate = steps / max(time.perf_counter() - t0, 1e-9)
                    desc = f"train {self.cfg.name} [{ph.name}] {rate:.1f} steps/s"
                    bar.update(job, completed=self.task, description=desc)
                    if self.rank == 0:
                        self.save(before)
        finally:
            rollouts.close()
        rows = self._rows()
        last = rows[-min(len(rows), 50) :]
        summary = {
            "run": self.cfg.name,
            "tasks": self.task,
            "resumed": resumed,
            "steps_per_s_this_session": round(steps / max(time.perf_counter() - t0, 1e-9), 2),
            "last50_success_rate": round(np.mean([r["outcome"] == "success" for r in last]), 3) if last else 0.0,
            "updates": {m.value: lr.updates for m, lr in self.learners.items()},
            "pose_source": self._meta()["pose_source"],
            "processes": self.world,
            "weights_sha256": self._weights_digests(),
        }
        if self.rank == 0:
            atomic_write_text(self.out / "summary.json", json_text(summary, indent=1) + "\n")
        if self._writer is not None:
            self._writer.close()
        return summary


def weights_digest(nets) -> str:
    """SHA-256 (16 hex) of the networks' parameters, in name order: equal on every DD-PPO process that
    updated in lockstep."""
    import hashlib

    h = hashlib.sha256()
    for mode in sorted(nets, key=lambda m: m.value):
        for name, t in sorted(nets[mode].state_dict().items()):
            h.update(name.encode())
            h.update(t.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


def check_phases(cfg: TrainConfig) -> None:
    for ph in cfg.phases:
        bad = [m.value for m in ph.learn if m not in ph.act]
        if bad:
            raise ConfigError(f"phase '{ph.name}': modes {bad} learn but do not act; add them to 'act'")
        scan = cfg.policy.observation.scan
        blind = [m.value for m in ph.learn if not scan.used_by(m)]
        if ph.kind in ("flat_dagger", "flat_ppo") and blind:
            raise ConfigError(
                f"phase '{ph.name}' ({ph.kind}): modes {blind} read images, which the flat simulator does not "
                "render; give them policy.observation.scan (bins > 0, modes) or learn them in another phase"
            )


def train(cfg: TrainConfig) -> dict:
    """PPO phases only (``safenav train`` runs imitation and DAgger phases first: :mod:`toolkit.imitate`)."""
    check_phases(cfg)
    other = [ph.name for ph in cfg.phases if ph.kind != "ppo"]
    if other:
        raise ConfigError(f"phases {other} are not PPO phases: run the config with `safenav train` (toolkit.imitate)")
    return Trainer(cfg).run()
