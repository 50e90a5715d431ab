"""``safenav train`` with imitation: behaviour cloning and DAgger phases, then the paper's PPO phases.

A training config's phases run in order; ``imitation`` and ``dagger`` phases come first, ``ppo`` phases
after them (:class:`toolkit.rl.train.Trainer`, starting from the imitation weights ``imitation.pt``).

* ``imitation``: each mode in ``learn`` is cloned (cross-entropy) on the frames of
  ``imitation.datasets`` where the switching picks it (:mod:`toolkit.record.mode_frames`).
* ``dagger``: ``imitation.rounds`` rounds; in each, the current policy drives ``episodes_per_round``
  training episodes with the switching rules while the experts label every frame it visits
  (``safenav record`` with ``labels: expert``, into ``<run>/dagger/<phase>-<round>/``), then the modes are
  cloned again on the union of the phase's datasets and every round so far.

Everything goes to ``runs/<name>/``: ``imitation.jsonl`` (per phase, round, mode and epoch: training and
validation loss and accuracy, the validation confusion matrix, frames, seconds), ``imitation.pt`` and
``policy.pt`` after each phase or round, and ``imitation_state.json`` (what is done). Restarted, a run
skips what is done and redoes the interrupted phase or round from the last saved weights; a round's
recording resumes episode by episode.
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
from pydantic import ValidationError

from toolkit.errors import ConfigError
from toolkit.experts.safe import SafeExpertConfig
from toolkit.io import atomic_write_text, confined, json_text
from toolkit.progress import progress
from toolkit.record.mode_frames import load_mode_examples
from toolkit.rl.imitation import augment_batch, cross_entropy_step, evaluate
from toolkit.rl.modes import Mode
from toolkit.rl.planner import PolicyPlanner, networks_from_checkpoint, read_checkpoint
from toolkit.rl.train import PhaseConfig, TrainConfig, Trainer, check_phases, initial_networks
from toolkit.runlock import run_lock


class Imitator:
    """The imitation and DAgger phases of one run."""

    def __init__(self, cfg: TrainConfig, phases: list[PhaseConfig], workers_lock: str | None = None):
        self.cfg, self.phases, self.workers_lock = cfg, phases, workers_lock
        for phase in phases:  # a misspelt label setting fails now, not after a round of driving
            try:
                SafeExpertConfig.model_validate(phase.imitation.expert)
            except ValidationError as e:
                what = "; ".join(f"{'.'.join(map(str, er['loc']))}: {er['msg']}" for er in e.errors())
                raise ConfigError(f"phase '{phase.name}': imitation.expert.{what} (see docs/planning.md)") from e
        self.out = confined(cfg.runs_dir, cfg.name)
        torch.set_num_threads(cfg.torch_threads)
        torch.manual_seed(cfg.seed)
        self.policy_cfg, self.nets = initial_networks(cfg.model_copy(update={"phases": phases}))
        self.state_path = self.out / "imitation_state.json"
        self.log_path = self.out / "imitation.jsonl"

    # ---- state -------------------------------------------------------------------------------------
    def _done(self) -> list[str]:
        return self._state()["done"]

    def _state(self) -> dict:
        """What is done, and the environment steps and seconds the run has driven and trained so far (from
        its ``init_from`` checkpoint's, where that records them: a run that continues another counts on)."""
        if self.state_path.is_file():
            state = json.loads(self.state_path.read_text())
            return {"env_steps": 0, "seconds": 0.0, **state}
        meta = read_checkpoint(self.cfg.init_from).get("meta", {}) if self.cfg.init_from else {}
        return {"done": [], "env_steps": int(meta.get("env_steps", 0)), "seconds": float(meta.get("seconds", 0.0))}

    def _over_budget(self, phase: PhaseConfig) -> bool:
        return bool(phase.flat.budget_steps) and self._state()["env_steps"] >= phase.flat.budget_steps

    def _resume(self) -> list[str]:
        done = self._done()
        if done and (self.out / "imitation.pt").is_file():
            ck = read_checkpoint(self.out / "imitation.pt")
            for m, net in networks_from_checkpoint(ck, self.policy_cfg).items():
                self.nets[m].load_state_dict(net.state_dict())
        if self.log_path.is_file():  # drop the log rows of an interrupted phase or round
            rows = self._rows()
            kept = [r for r in rows if r["step"] in done]
            atomic_write_text(self.log_path, "".join(json_text(r) + "\n" for r in kept))
        return done

    def _save(self, step: str, done: list[str], env_steps: int = 0, seconds: float = 0.0, every: int = 0) -> None:
        """The weights after ``step`` and the state that marks it done, the run's counts grown by the step's
        ``env_steps`` and ``seconds``; with ``every`` (``flat.checkpoint_steps``) a kept copy each time the
        steps pass another multiple of it."""
        state = self._state()
        before, steps = state["env_steps"], state["env_steps"] + env_steps
        secs = round(state["seconds"] + seconds, 1)
        planner = PolicyPlanner(self.policy_cfg, self.nets)
        meta = {
            "run": self.cfg.name,
            "imitation": step,
            "dataset": self.cfg.dataset,
            "seed": self.cfg.seed,
            "env_steps": steps,
            "seconds": secs,
        }
        planner.save(self.out / "imitation.pt", meta)
        planner.save(self.out / "policy.pt", meta)
        if every and steps // every > before // every:
            planner.save(confined(self.out / "checkpoints", f"steps-{steps // every * every:09d}.pt"), meta)
        state = {"done": [*done, step], "env_steps": steps, "seconds": secs}
        atomic_write_text(self.state_path, json_text(state, indent=1) + "\n")

    def _rows(self) -> list[dict]:
        return [json.loads(ln) for ln in self.log_path.read_text().splitlines() if ln.strip()]

    # ---- cloning -----------------------------------------------------------------------------------
    def clone(self, phase: PhaseConfig, datasets: list[str], step: str) -> list[dict]:
        """Behaviour cloning of the phase's learning modes on ``datasets``; returns the log rows."""
        ic = phase.imitation
        t0 = time.perf_counter()
        examples = load_mode_examples(
            datasets,
            phase.learn,
            self.policy_cfg.observation,
            self.policy_cfg.far,
            ic.val_fraction,
            ic.seed,
            ic.max_frames,
            targets=ic.targets,
            collision_frames_m=ic.collision_frames_m,
            workers=ic.workers,
            workers_lock=self.workers_lock,
            actions={m: self.policy_cfg.actions(m) for m in phase.learn},
        )
        rows: list[dict] = []
        with progress() as bar:
            for mode in phase.learn:
                train, val = examples["train"][mode], examples["val"][mode]
                if len(train) == 0:
                    raise ConfigError(
                        f"phase '{phase.name}': no labelled frames where the switching picks {mode.value} in "
                        f"{datasets}; record more episodes (safenav record with labels: expert) or drop the mode "
                        "from 'learn'"
                    )
                rows += self._clone_mode(phase, mode, train, val, step, bar, t0, len(rows))
        return rows

    def _clone_mode(
        self, phase: PhaseConfig, mode: Mode, train, val, step: str, bar, t0: float, rows_before: int
    ) -> list[dict]:
        """The epochs of one mode (logged per epoch; with ``keep: best_val`` the best epoch's weights kept);
        ``rows_before`` (epochs logged before this mode) seeds its shuffling as it always has."""
        ic = phase.imitation
        actions = self.policy_cfg.actions(mode)
        net, n_actions = self.nets[mode], len(actions)
        opt = torch.optim.Adam(net.parameters(), lr=ic.lr, weight_decay=ic.weight_decay)
        best: tuple[float, int, dict] | None = None  # (val loss, epoch, weights) for keep: best_val
        task = bar.add_task(
            f"cloning {mode.value} ({len(train)} frames)", total=ic.epochs * -(-len(train) // ic.batch_size)
        )
        rows = []
        for epoch in range(ic.epochs):
            rng = np.random.default_rng([ic.seed, epoch, rows_before + len(rows)])
            batches = train.batches(ic.batch_size, rng)
            if ic.augment.enabled:
                batches = (augment_batch(b, y, actions, ic.augment, rng) for b, y in batches)
            losses = []
            for b, y in batches:
                losses.append(cross_entropy_step(net, opt, b, y))
                bar.advance(task)
            tr = evaluate(net, train.batches(256), n_actions)
            va = evaluate(net, val.batches(256), n_actions) if len(val) else {}
            row = {
                "step": step,
                "phase": phase.name,
                "mode": mode.value,
                "epoch": epoch + 1,
                "train_loss": round(float(np.mean(losses)), 5),
                "train_eval_loss": round(tr["loss"], 5),
                "train_accuracy": round(tr["accuracy"], 4),
                "frames_train": len(train),
                "val_loss": round(va.get("loss", float("nan")), 5),
                "val_accuracy": round(va.get("accuracy", float("nan")), 4),
                "frames_val": len(val),
                "val_confusion": va.get("confusion"),
                "seconds": round(time.perf_counter() - t0, 1),
            }
            if ic.keep == "best_val" and len(val) and (best is None or va["loss"] < best[0]):
                best = (va["loss"], epoch + 1, {k: v.detach().clone() for k, v in net.state_dict().items()})
            rows.append(row)
            with open(self.log_path, "a") as f:
                f.write(json_text(row) + "\n")
        if best is not None:
            net.load_state_dict(best[2])
            kept = {"step": step, "phase": phase.name, "mode": mode.value, "kept_epoch": best[1]}
            with open(self.log_path, "a") as f:  # which epoch's weights the mode keeps
                f.write(json_text(kept) + "\n")
        return rows

    # ---- DAgger in the flat simulator ---------------------------------------------------------------
    def flat_round(self, phase: PhaseConfig, r: int, step: str) -> tuple[int, float]:
        """Round ``r`` of a ``flat_dagger`` phase: drive (the experts in round 0, then the networks or, with
        ``flat.driver: experts``, the experts again), keep the labelled frames in ``<run>/flat/<phase>-<r>.npz``,
        clone the modes again on every round so far; returns the round's environment steps and seconds."""
        from toolkit.flat.dagger import drive_round, load_examples, round_picks, round_summary, save_round

        ic, flat = phase.imitation, phase.flat
        expert = SafeExpertConfig.model_validate(ic.expert)
        path = confined(self.out / "flat", f"{phase.name}-{r}.npz")
        t0 = time.perf_counter()
        driven_before = path.is_file()  # a round interrupted while cloning keeps its driving
        if not driven_before:
            experts = r == 0 or flat.driver == "experts"
            weights = None if experts else {m.value: self.nets[m].state_dict() for m in phase.learn}
            picks = round_picks(flat, self.cfg.seed, r)
            got = drive_round(
                self.cfg.dataset, self.policy_cfg, expert, flat, picks, weights, self.cfg.seed + r, self.workers_lock
            )
            path.parent.mkdir(parents=True, exist_ok=True)
            row = {"step": step, "phase": phase.name, "round": r, "driver": "experts" if experts else "learner"}
            row.update(round_summary(got["rows"]), seconds=round(time.perf_counter() - t0, 1))
            atomic_write_text(path.with_suffix(".json"), json_text({"summary": row, "episodes": got["rows"]}) + "\n")
            save_round(path, got["frames"])  # last: its presence marks the driving done
        summary = json.loads(path.with_suffix(".json").read_text())["summary"]
        with open(self.log_path, "a") as f:  # the driver's outcomes: the learning curve in the flat world
            f.write(json_text(summary) + "\n")
        paths = [self.out / "flat" / f"{phase.name}-{k}.npz" for k in range(r + 1)]
        examples = load_examples(paths, phase.learn, ic.val_fraction, ic.seed)
        rows: list[dict] = []
        with progress() as bar:
            for mode in phase.learn:
                train, val = examples["train"][mode], examples["val"][mode]
                if len(train):
                    rows += self._clone_mode(phase, mode, train, val, step, bar, t0, len(rows))
        return summary["steps"], time.perf_counter() - t0 + (summary["seconds"] if driven_before else 0.0)

    # ---- PPO in the flat simulator -------------------------------------------------------------------
    def flat_ppo(self, phase: PhaseConfig, done: list[str]) -> list[str]:
        """The iterations of a ``flat_ppo`` phase (:mod:`toolkit.flat.ppo`): drive, then one PPO update per
        learning mode; the weights after each iteration, and the optimisers' state, let a rerun resume."""
        from contextlib import nullcontext

        from toolkit.flat.dagger import round_summary
        from toolkit.flat.ppo import FlatPool, critic_only, drive_iteration, flat_curves, ppo_picks
        from toolkit.io import atomic_write_bytes
        from toolkit.rl.ppo import PPOLearner

        flat = phase.flat
        learners = {m: PPOLearner(self.nets[m], self.cfg.ppo, seed=self.cfg.seed) for m in phase.learn}
        opt_path = confined(self.out / "flat", f"{phase.name}-ppo.pt")
        if any(s.startswith(f"{phase.name}/") for s in done) and opt_path.is_file():
            state = torch.load(opt_path, map_location="cpu", weights_only=True)
            for m, learner in learners.items():
                learner.optimizer.load_state_dict(state[m.value])
        pool = FlatPool(flat.workers, self.workers_lock)
        try:
            for r in range(flat.iterations):
                step = f"{phase.name}/{r}"
                if step in done:
                    continue
                if self._over_budget(phase):
                    break
                t0 = time.perf_counter()
                picks = ppo_picks(flat, self.cfg.seed, r)
                bufs, rows = drive_iteration(
                    pool, self.cfg.dataset, self.policy_cfg, flat, self.nets, phase.learn, picks, self.cfg.seed + r
                )
                row = {"step": step, "phase": phase.name, "round": r, "driver": "ppo", **round_summary(rows)}
                warm = r < flat.value_warmup
                for m, learner in learners.items():
                    n = len(bufs[m])
                    if n < 2:
                        continue
                    with critic_only(self.nets[m]) if warm else nullcontext():
                        stats = learner.update_from_buffer(bufs[m], 0.0)
                    row[m.value] = {"steps": n, "critic_only": warm, **{k: round(v, 5) for k, v in stats.items()}}
                row["seconds"] = round(time.perf_counter() - t0, 1)
                opt_path.parent.mkdir(parents=True, exist_ok=True)
                buf = io.BytesIO()
                torch.save({m.value: lr.optimizer.state_dict() for m, lr in learners.items()}, buf)
                atomic_write_bytes(opt_path, buf.getvalue())
                with open(self.log_path, "a") as f:
                    f.write(json_text(row) + "\n")
                self._save(step, done, row["steps"], row["seconds"], flat.checkpoint_steps)
                done = self._done()
                if r % 10 == 9 or r == flat.iterations - 1:
                    flat_curves(self._rows(), self.out / "curves.png")
        finally:
            pool.close()
        return done

    # ---- DAgger ------------------------------------------------------------------------------------
    def dagger_round(self, phase: PhaseConfig, r: int) -> str:
        """Record ``episodes_per_round`` training episodes driven by the current policy, expert-labelled."""
        from toolkit.episodes.dataset import load_split
        from toolkit.record.recorder import RecordConfig, record

        episodes, _ = load_split(self.cfg.dataset, self.cfg.split)
        if self.cfg.max_geodesic is not None:
            episodes = [e for e in episodes if e.info.geodesic_distance <= self.cfg.max_geodesic]
        rng = np.random.default_rng([self.cfg.seed, r, 7])
        pick = rng.permutation(len(episodes))[: phase.imitation.episodes_per_round]
        out = confined(self.out / "dagger", f"{phase.name}-{r}")
        rec = RecordConfig(
            name=f"{self.cfg.name}-{phase.name}-{r}",
            dataset=self.cfg.dataset,
            split=self.cfg.split,
            episode_ids=[episodes[i].episode_id for i in sorted(pick)],
            output_dir=str(out),
            planner="policy",
            checkpoint=str(self.out / "imitation.pt"),
            deterministic=False,
            seed=self.cfg.seed + r,
            labels="expert",
            expert=phase.imitation.expert,
            slam=self.cfg.stack.pose == "slam",
            workers=phase.imitation.workers,
            env=self.cfg.env,
            stack=self.cfg.stack,
        )
        record(rec)
        return str(out)

    def run(self) -> dict:
        self.out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.out / "config.yaml", yaml.safe_dump(self.cfg.model_dump(mode="json"), sort_keys=False))
        done = self._resume()
        for phase in self.phases:
            if phase.kind == "flat_ppo":
                done = self.flat_ppo(phase, done)
                continue
            if phase.kind == "flat_dagger":
                for r in range(phase.imitation.rounds):
                    step = f"{phase.name}/{r}"
                    if step not in done:
                        if self._over_budget(phase):
                            break
                        env_steps, seconds = self.flat_round(phase, r, step)
                        self._save(step, done, env_steps, seconds, phase.flat.checkpoint_steps)
                        done = self._done()
                continue
            if phase.kind == "imitation":
                if phase.name not in done:
                    self.clone(phase, phase.imitation.datasets, phase.name)
                    self._save(phase.name, done)
                    done = self._done()
                continue
            if f"{phase.name}/0" not in done and not (self.out / "imitation.pt").is_file():
                self._save(f"{phase.name}/init", done)  # the learner that drives round 0
                done = self._done()
            rounds = []
            for r in range(phase.imitation.rounds):
                step = f"{phase.name}/{r}"
                rounds.append(str(self.out / "dagger" / f"{phase.name}-{r}"))
                if step in done:
                    continue
                self.dagger_round(phase, r)
                self.clone(phase, [*phase.imitation.datasets, *rounds], step)
                self._save(step, done)
                done = self._done()
        return {"run": self.cfg.name, "imitation_steps": done}


def train(cfg: TrainConfig) -> dict:
    """Run a training config: its imitation / DAgger phases, then its PPO phases from their weights."""
    check_phases(cfg)
    kinds = [p.kind for p in cfg.phases]
    first_ppo = next((i for i, k in enumerate(kinds) if k == "ppo"), len(kinds))
    if any(k != "ppo" for k in kinds[first_ppo:]):
        raise ConfigError("imitation and dagger phases must come before the PPO phases in 'phases'")
    out = confined(cfg.runs_dir, cfg.name)
    if int(os.environ.get("RANK", 0)) != 0:  # DD-PPO: rank 0 owns the run folder
        return _train(cfg, out, first_ppo, len(kinds))
    with run_lock(out, "train") as workers_lock:
        return _train(cfg, out, first_ppo, len(kinds), str(workers_lock))


def _train(cfg: TrainConfig, out: Path, first_ppo: int, n_phases: int, workers_lock: str | None = None) -> dict:
    summary: dict = {}
    if first_ppo > 0:
        summary.update(Imitator(cfg, cfg.phases[:first_ppo], workers_lock).run())
    if first_ppo < n_phases:
        init = str(out / "imitation.pt") if first_ppo > 0 else cfg.init_from
        ppo_cfg = cfg.model_copy(update={"phases": cfg.phases[first_ppo:], "init_from": init})
        summary.update(Trainer(ppo_cfg, workers_lock).run())
    return summary
