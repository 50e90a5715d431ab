"""Learning curves: flat phases that count environment steps, keep checkpoints and stop at a frame budget, and
``safenav curves``, which drives each kept checkpoint on a split's episodes."""

import json

import pytest
import torch
from conftest import flat_dataset, make_tiny_dataset

from toolkit.errors import ConfigError, DataError
from toolkit.rl.map_rays import MapRaysConfig
from toolkit.rl.modes import Mode
from toolkit.rl.observations import ObservationConfig
from toolkit.rl.planner import PolicyConfig, PolicyPlanner, read_checkpoint
from toolkit.rl.scan import ScanConfig

POLICY = PolicyConfig(
    modes=(Mode.NORMAL, Mode.COLLISION_AVOIDANCE),
    observation=ObservationConfig(scan=ScanConfig(bins=8), map_rays=MapRaysConfig(count=8)),
)


def _train(tmp_path, phase: dict, init_from=None) -> dict:
    from toolkit.config import validate_model
    from toolkit.imitate import train
    from toolkit.rl.train import TrainConfig

    cfg = {
        "name": phase["name"],
        "dataset": str(flat_dataset(tmp_path)),
        "runs_dir": str(tmp_path / "runs"),
        "init_from": init_from,
        "policy": POLICY.model_dump(mode="json"),
        "ppo": {"lr": 0.001, "epochs": 1, "minibatches": 2},
        "phases": [{"act": ["normal", "collision_avoidance"], "learn": ["normal", "collision_avoidance"], **phase}],
    }
    return train(validate_model(cfg, TrainConfig))


def _dagger_phase(budget: int, driver: str = "experts") -> dict:
    flat = {"scenes": 2, "episodes_per_scene": 3, "episodes_per_round": 3, "max_steps": 40, "workers": 1}
    flat.update(driver=driver, budget_steps=budget, checkpoint_steps=60)
    imitation = {"rounds": 20, "epochs": 1, "batch_size": 64, "expert": {"experts": {"normal": "search"}}}
    return {"name": "bc", "kind": "flat_dagger", "imitation": imitation, "flat": flat}


def test_an_experts_driven_flat_phase_keeps_a_checkpoint_per_step_multiple_stops_at_its_budget_and_resumes(tmp_path):
    torch.manual_seed(0)
    _train(tmp_path, _dagger_phase(budget=100))
    run = tmp_path / "runs/bc"
    rows = [json.loads(ln) for ln in (run / "imitation.jsonl").read_text().splitlines()]
    drives = [r for r in rows if "driver" in r]
    assert {r["driver"] for r in drives} == {"experts"}  # flat.driver: experts drives every round
    state = json.loads((run / "imitation_state.json").read_text())
    steps = [r["steps"] for r in drives]
    assert state["env_steps"] == sum(steps) >= 100 > sum(steps[:-1])  # the round that reached the budget ended it
    assert state["seconds"] > 0
    kept = sorted(p.name for p in (run / "checkpoints").glob("steps-*.pt"))
    assert kept == [f"steps-{k * 60:09d}.pt" for k in range(1, state["env_steps"] // 60 + 1)]
    meta = read_checkpoint(run / "checkpoints" / kept[-1])["meta"]
    assert meta["env_steps"] >= int(kept[-1][6:15]) and meta["seconds"] > 0
    # a rerun with a larger budget goes on from the counts, with the learner driving the new rounds
    _train(tmp_path, _dagger_phase(budget=state["env_steps"] + 1, driver="learner"))
    later = json.loads((run / "imitation_state.json").read_text())
    rows = [json.loads(ln) for ln in (run / "imitation.jsonl").read_text().splitlines()]
    assert later["env_steps"] > state["env_steps"] and [r["driver"] for r in rows if "driver" in r][-1] == "learner"
    assert len(later["done"]) == len(state["done"]) + 1


def test_a_flat_ppo_run_counts_on_from_its_init_checkpoint_and_stops_at_the_budget(tmp_path):
    torch.manual_seed(0)
    nets = {m: POLICY.make_network(m) for m in POLICY.modes}
    PolicyPlanner(POLICY, nets).save(tmp_path / "init.pt", {"env_steps": 1000, "seconds": 60.0})
    flat = {"scenes": 2, "episodes_per_scene": 3, "episodes_per_round": 2, "scenes_per_round": 2, "max_steps": 30}
    flat.update(workers=1, iterations=50, budget_steps=1040, checkpoint_steps=20)
    _train(tmp_path, {"name": "ppo", "kind": "flat_ppo", "flat": flat}, init_from=str(tmp_path / "init.pt"))
    run = tmp_path / "runs/ppo"
    state = json.loads((run / "imitation_state.json").read_text())
    iterations = [json.loads(ln) for ln in (run / "imitation.jsonl").read_text().splitlines()]
    assert len(iterations) < 50 and state["env_steps"] == 1000 + sum(r["steps"] for r in iterations) >= 1040
    assert state["seconds"] > 60.0
    first = sorted((run / "checkpoints").glob("steps-*.pt"))[0]
    assert int(first.stem[6:]) > 1000  # the multiples count from the init checkpoint's steps


@pytest.fixture(scope="module")
def val_dataset(tmp_path_factory):
    return make_tiny_dataset(tmp_path_factory.mktemp("curves"), episodes=3, split="val")


def _curves_cfg(tmp_path, dataset, runs: list[dict]):
    from toolkit.flat.curves import CurvesConfig

    return CurvesConfig(
        name="c",
        dataset=str(dataset),
        split="val",
        runs=runs,
        max_steps=40,
        workers=1,
        results_dir=str(tmp_path / "results"),
    )


def test_curves_drive_each_kept_checkpoint_on_the_split_and_compare_runs_paired(tmp_path, val_dataset):
    from toolkit.flat.curves import curves

    for run, seeds in (("a", (0, 1)), ("b", (2,))):
        for k, seed in enumerate(seeds):
            torch.manual_seed(seed)
            nets = {m: POLICY.make_network(m) for m in POLICY.modes}
            path = tmp_path / run / "checkpoints" / f"steps-{(k + 1) * 100:09d}.pt"
            PolicyPlanner(POLICY, nets).save(path, {"env_steps": (k + 1) * 100 + 3, "seconds": 10.0 * (k + 1)})
    cfg = _curves_cfg(
        tmp_path,
        val_dataset,
        [{"label": "A", "run": str(tmp_path / "a")}, {"label": "B b", "run": str(tmp_path / "b")}],
    )
    summary = curves(cfg)
    assert summary["checkpoints"] == 3 and summary["evaluated"] == 3
    out = tmp_path / "results/c"
    result = json.loads((out / "curves.json").read_text())
    a, b = result["runs"]
    assert [p["env_steps"] for p in a["points"]] == [103, 203] and [p["seconds"] for p in a["points"]] == [10.0, 20.0]
    for p in a["points"] + b["points"]:
        assert p["episodes"] == 3
        assert sum(p[k] for k in ("success", "collision", "tracking_failure", "timeout")) == pytest.approx(1.0)
        assert p["success_ci95"][0] <= p["success"] <= p["success_ci95"][1]
    table = (out / "curves.md").read_text()
    assert "on passing 100 environment steps" in table  # the largest multiple both runs passed
    assert "| A | 103 |" in table and "| B b | 103 |" in table and "| A | 203 |" not in table
    assert (out / "curves.png").stat().st_size > 10_000
    assert curves(cfg)["evaluated"] == 0  # every point is kept under its checkpoint's digest
    torch.manual_seed(5)  # a retrained checkpoint is evaluated again
    nets = {m: POLICY.make_network(m) for m in POLICY.modes}
    PolicyPlanner(POLICY, nets).save(tmp_path / "b/checkpoints/steps-000000100.pt", {"env_steps": 103})
    assert curves(cfg)["evaluated"] == 1


def test_curves_name_the_fix_for_a_run_without_checkpoints_or_without_scan_networks(tmp_path, val_dataset):
    from toolkit.flat.curves import curves

    cfg = _curves_cfg(tmp_path, val_dataset, [{"label": "A", "run": str(tmp_path / "none"), "config": "p.yaml"}])
    with pytest.raises(DataError, match=r"safenav train p.yaml.*checkpoint_steps"):
        curves(cfg)
    images = PolicyConfig(modes=(Mode.NORMAL,))
    PolicyPlanner(images, {Mode.NORMAL: images.make_network(Mode.NORMAL)}).save(
        tmp_path / "img/checkpoints/steps-000000001.pt"
    )
    with pytest.raises(ConfigError, match="reads the scan"):
        curves(_curves_cfg(tmp_path, val_dataset, [{"label": "A", "run": str(tmp_path / "img")}]))


def test_safenav_curves_runs_a_config_file_and_prints_the_table(tmp_path, val_dataset, capsys):
    import yaml

    from toolkit.cli import main

    torch.manual_seed(0)
    nets = {m: POLICY.make_network(m) for m in POLICY.modes}
    PolicyPlanner(POLICY, nets).save(tmp_path / "r/checkpoints/steps-000000050.pt", {"env_steps": 51})
    cfg = {"name": "cli", "dataset": str(val_dataset), "runs": [{"label": "R", "run": str(tmp_path / "r")}]}
    cfg.update(max_steps=20, workers=1, results_dir=str(tmp_path / "results"))
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    assert main(["curves", str(tmp_path / "c.yaml"), "--set", "world.lost_share=0.1"]) == 0
    out = capsys.readouterr().out
    assert "| R | 51 |" in out and "wrote curves.json, curves.md and curves.png" in out
    point = json.loads((tmp_path / "results/cli/curves.json").read_text())
    assert point["world"]["lost_share"] == 0.1 and len(point["runs"][0]["points"]) == 1
