"""Training from config files: a smoke run on a trivial scene writes its run folder and resumes."""

import json
import subprocess
import sys
import time

import numpy as np
import pytest
import torch
import yaml
from conftest import kill_and_check_workers, kill_at_random_points, make_tiny_dataset, temporaries

from toolkit.config import validate_model
from toolkit.errors import ConfigError
from toolkit.rl.modes import Mode
from toolkit.rl.networks import ModeNetwork, NetworkConfig
from toolkit.rl.observations import batch
from toolkit.rl.planner import load_policy_planner
from toolkit.rl.ppo import PPOConfig, PPOLearner, RolloutBuffer
from toolkit.rl.train import TrainConfig, Trainer, train


def test_ppo_and_the_normal_network_learn_to_turn_towards_the_waypoint():
    """A contextual bandit on the normal mode's inputs: turn left when the waypoint is left (random images)."""
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    net = ModeNetwork(Mode.NORMAL, NetworkConfig())
    learner = PPOLearner(net, PPOConfig(rollout_steps=64, minibatches=2, reward_scale=1.0))
    buf, rates = RolloutBuffer(), []
    for _ in range(15):
        correct = 0
        for _ in range(64):
            angle = rng.uniform(-np.pi, np.pi)
            x = {
                "rgb": rng.random((3, 30, 40), dtype=np.float32),
                "depth": rng.random((1, 30, 40), dtype=np.float32),
                "fpm": (rng.random((1, 30, 40)) < 0.05).astype(np.float32),
                "nonspatial": np.array([0.6, angle], np.float32),
            }
            with torch.no_grad():
                logits, v = net(batch([x]))
            p = torch.softmax(logits[0], -1)
            a = int(torch.multinomial(p, 1))
            r = float(a == (1 if angle > 0 else 2))
            correct += r
            buf.add(x, a, float(torch.log(p[a])), float(v[0]))
            buf.close(r, terminal=True)
        learner.update_from_buffer(buf, 0.0)
        rates.append(correct / 64)
    assert np.mean(rates[:2]) < 0.5 and np.mean(rates[-3:]) > 0.8, rates


@pytest.fixture(scope="module")
def trivial(tmp_path_factory):
    root = tmp_path_factory.mktemp("trivial")
    return make_tiny_dataset(
        root, max_geodesic=2.5, episodes=8, split="train", rooms=1, furniture=0.0, size_x=(5, 5.5), size_y=(4, 4.5)
    )


def _cfg(dataset, runs, tasks: int, **kw) -> TrainConfig:
    return validate_model(
        {
            "name": "smoke",
            "dataset": str(dataset),
            "runs_dir": str(runs),
            "phases": [{"name": "normal", "tasks": tasks, "act": ["normal"], "learn": ["normal"]}],
            "policy": {"observation": {"size": [48, 64]}},
            "ppo": {"rollout_steps": 16, "minibatches": 2, "epochs": 1},
            "env": {"max_episode_steps": 20},
            "stack": {"pose": "ground_truth"},
            "tasks_per_scene": 4,
            "checkpoint_every": 2,
            **kw,
        },
        TrainConfig,
    )


@pytest.mark.slow
def test_smoke_training_improves_the_return_on_a_trivial_scene(trivial, tmp_path):
    """80 tasks (about 2,500 steps, 1.5 min) in one empty textured room: the normal mode's reward per step and
    its successes rise between the first 16 and the last 16 tasks (the same 8 episodes twice each)."""
    cfg = _cfg(trivial, tmp_path, 80, tasks_per_scene=80, checkpoint_every=80).model_dump(mode="json")
    cfg["policy"]["observation"]["size"] = [60, 80]
    cfg["ppo"] = {"rollout_steps": 64, "minibatches": 2, "epochs": 4, "lr": 1e-3}
    cfg["env"]["max_episode_steps"] = 40
    # a small camera (the observation is 60 x 80 anyway) renders about 4 times faster than the default 640 x 480;
    # at the base's centre, as when this budget was set. Measured on seeds 0-3 under simulator revision 2:
    # per step -0.93 -> 4.39, 0.15 -> 5.00, -0.86 -> 4.29, -0.24 -> 4.89; successes 1 -> 9, 1 -> 13, 1 -> 9, 1 -> 11
    cfg["env"]["robot"] = {"camera": {"width": 160, "height": 120, "mount_forward": 0.0}}
    train(validate_model(cfg, TrainConfig))
    rows = [json.loads(ln) for ln in (tmp_path / "smoke" / "tasks.jsonl").read_text().splitlines()]
    assert [r["episode"] for r in rows[:16]] == [r["episode"] for r in rows[-16:]]  # like for like

    def per_step(chunk):
        return sum(r["mode_rewards"]["normal"] for r in chunk) / sum(r["steps"] for r in chunk)

    def successes(chunk):
        return sum(r["outcome"] == "success" for r in chunk)

    first, last = rows[:16], rows[-16:]
    assert per_step(last) > per_step(first) + 1.5, (per_step(first), per_step(last))
    assert successes(last) >= successes(first) + 4, (successes(first), successes(last))


@pytest.mark.slow
def test_smoke_training_writes_the_run_and_resumes_where_it_stopped(trivial, tmp_path):
    first = train(_cfg(trivial, tmp_path, 2))
    run = tmp_path / "smoke"
    for name in ("config.yaml", "tasks.jsonl", "policy.pt", "last.pt", "curves.png", "checkpoints/task_00002.pt"):
        assert (run / name).is_file(), name
    assert any((run / "tb").iterdir())
    rows = [json.loads(ln) for ln in (run / "tasks.jsonl").read_text().splitlines()]
    assert [r["task"] for r in rows] == [1, 2] and not first["resumed"]
    assert all(r["outcome"] in {"success", "collision", "tracking_failure", "timeout"} for r in rows)
    assert all((r["outcome"] == "timeout") == (r["steps"] == 20) for r in rows), rows  # the step limit, only it
    planner = load_policy_planner(run / "policy.pt")
    assert set(planner.networks) == {Mode.NORMAL}
    # more tasks in the same run: it resumes at task 2 with the same task sequence
    second = train(_cfg(trivial, tmp_path, 3))
    assert second["resumed"] and second["tasks"] == 3
    rows2 = [json.loads(ln) for ln in (run / "tasks.jsonl").read_text().splitlines()]
    assert rows2[:2] == rows and rows2[2]["task"] == 3
    fresh = Trainer(_cfg(trivial, tmp_path / "other", 3))
    scene, index = fresh.task_episode(2)  # a fresh run's third task is the episode the resumed run ran
    assert rows2[2]["episode"] == fresh.source.by_scene[scene][index].episode_id


@pytest.mark.slow
def test_a_train_killed_mid_task_and_rerun_at_once_resumes_the_same_task_sequence(trivial, tmp_path):
    """SIGKILL in the last of 3 tasks, then at a random point: the rerun (started at once) keeps the finished
    tasks, redoes the interrupted one and ends bitwise where an uninterrupted run ends (the steps not yet
    learnt from and the learner's shuffling state are in last.pt), leaving no temporary files."""
    reference = tmp_path / "reference"
    t0 = time.monotonic()
    train(_cfg(trivial, reference, 3))
    seconds = time.monotonic() - t0
    cfg = _cfg(trivial, tmp_path / "killed", 3)
    path = tmp_path / "train.yaml"
    path.write_text(yaml.safe_dump(cfg.model_dump(mode="json")))
    proc = subprocess.Popen([sys.executable, "-m", "toolkit.cli", "train", str(path)], stdout=subprocess.DEVNULL)
    saved = tmp_path / "killed" / "smoke" / "checkpoints" / "task_00002.pt"  # last.pt of task 2 is written first
    deadline = time.time() + 300
    while time.time() < deadline and not saved.is_file():
        time.sleep(0.1)
    time.sleep(1.0)  # into task 3
    kill_and_check_workers(proc)
    kills = kill_at_random_points(["train", str(path)], 11, 1, (0.5, seconds / 3 + 3.0))  # about a task's time
    summary = train(cfg)
    assert summary["resumed"] and summary["tasks"] == 3, kills
    assert not temporaries(tmp_path / "killed")

    def rows(run):
        return [json.loads(ln) for ln in (run / "smoke" / "tasks.jsonl").read_text().splitlines()]

    a, b = rows(reference), rows(tmp_path / "killed")
    assert [r["episode"] for r in a] == [r["episode"] for r in b] and [r["task"] for r in b] == [1, 2, 3]
    assert a[:2] == b[:2]  # the tasks finished before the kill are kept as they were
    assert [r["mode_rewards"] for r in a] == [r["mode_rewards"] for r in b]  # the redone task ran alike
    from toolkit.rl.train import weights_digest

    def weights(run):
        return weights_digest(load_policy_planner(run / "smoke" / "policy.pt").networks)

    assert weights(tmp_path / "killed") == weights(reference), f"after {kills}"  # bitwise: same updates


def test_a_mode_that_learns_must_act(trivial, tmp_path):
    cfg = _cfg(trivial, tmp_path, 1)
    cfg.phases[0].learn = (Mode.COLLISION_AVOIDANCE,)
    with pytest.raises(ConfigError, match="learn but do not act"):
        train(cfg)


def test_missing_init_checkpoint_names_the_training_command(trivial, tmp_path):
    from toolkit.errors import DataError

    with pytest.raises(DataError, match="safenav train"):
        Trainer(_cfg(trivial, tmp_path, 1, init_from=str(tmp_path / "runs/normal/policy.pt")))


@pytest.mark.slow
def test_dd_ppo_with_torchrun_updates_in_lockstep_and_stops_together(trivial, tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    import yaml

    cfg = _cfg(trivial, tmp_path, 2).model_dump(mode="json")
    cfg["name"] = "e2e"
    cfg["phases"] = [{"name": "e2e", "tasks": 2, "act": ["end_to_end"], "learn": ["end_to_end"]}]
    cfg["ppo"]["reward_scale"] = 1.0
    (tmp_path / "e2e.yaml").write_text(yaml.safe_dump(cfg))
    torchrun = Path(sys.executable).parent / "torchrun"
    cmd = [str(torchrun), "--nproc_per_node", "2", "-m", "toolkit.cli", "train", str(tmp_path / "e2e.yaml")]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads((tmp_path / "e2e" / "summary.json").read_text())
    assert summary["processes"] == 2 and summary["updates"]["end_to_end"] >= 1
    digests = summary["weights_sha256"]  # gathered from both processes after their last update
    assert len(digests) == 2 and digests[0] == digests[1], digests
    assert set(load_policy_planner(tmp_path / "e2e" / "policy.pt").networks) == {Mode.END_TO_END}


@pytest.mark.slow
def test_rounds_on_two_worker_processes_match_one_process(trivial, tmp_path):
    """envs=2: tasks run in rounds of two with the same weights; on 2 workers or in-process the tasks,
    their sampled actions (seeded per task) and the PPO updates between rounds are the same."""
    runs = {}
    for workers in (1, 2):
        cfg = _cfg(trivial, tmp_path / f"w{workers}", 4, envs=2, workers=workers)
        summary = train(cfg)
        rows = [json.loads(ln) for ln in (tmp_path / f"w{workers}" / "smoke" / "tasks.jsonl").read_text().splitlines()]
        runs[workers] = (summary, rows, load_policy_planner(tmp_path / f"w{workers}" / "smoke" / "policy.pt"))
    (s1, r1, p1), (s2, r2, p2) = runs[1], runs[2]
    assert [r["task"] for r in r1] == [1, 2, 3, 4]
    strip = [{k: v for k, v in r.items() if k != "seconds"} for r in r1]
    assert strip == [{k: v for k, v in r.items() if k != "seconds"} for r in r2]
    assert s1["updates"] == s2["updates"] and s1["updates"]["normal"] >= 1
    for key, t in p1.networks[Mode.NORMAL].state_dict().items():
        assert torch.allclose(t, p2.networks[Mode.NORMAL].state_dict()[key], atol=1e-5), key
