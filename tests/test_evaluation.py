"""Evaluation: metric functions by hand, tables equal to the per-episode CSV, reproducibility, clear errors."""

import csv
import json
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from conftest import kill_and_check_workers, kill_at_random_points, make_tiny_dataset, temporaries

from toolkit.config import validate_model
from toolkit.errors import ConfigError, DataError
from toolkit.evaluation.config import EvalConfig
from toolkit.evaluation.report import aggregate
from toolkit.evaluation.run import evaluate, jittered, trial_seed
from toolkit.metrics.navigation import spl


def test_spl_by_hand():
    assert spl(True, 4.0, 5.0) == pytest.approx(0.8)
    assert spl(True, 4.0, 3.0) == 1.0  # a path shorter than the geodesic cannot score above 1
    assert spl(False, 4.0, 4.0) == 0.0  # failures score 0
    with pytest.raises(ValueError, match="geodesic"):
        spl(True, 0.0, 1.0)


def _row(outcome, spl_value=0.0, steps=10, modes=None):
    return {
        "outcome": outcome,
        "success": outcome == "success",
        "spl": spl_value,
        "ate_cm": 2.0,
        "steps": steps,
        "mode_steps": modes or {},
    }


def test_aggregate_by_hand():
    rows = [
        _row("success", 0.8, modes={"normal": 6, "collision_avoidance": 2}),
        _row("success", 0.6, modes={"normal": 2}),
        _row("collision"),
        _row("tracking_failure", steps=30),
    ]
    a = aggregate(rows)
    assert a["success_rate"] == 0.5 and a["spl"] == pytest.approx(0.35)
    assert a["collision_rate"] == 0.25 and a["tracking_failure_rate"] == 0.25 and a["timeout_rate"] == 0.0
    assert a["steps"] == 15.0 and a["mode_share"] == {"collision_avoidance": 0.2, "normal": 0.8}


def test_trial_seeds_are_distinct_and_the_jitter_is_bounded():
    from toolkit.episodes.episode import EpisodeInfo, Goal, PointNavEpisode

    ep = PointNavEpisode(
        episode_id="e",
        scene_id="s",
        start_position=(0, 0, 0),
        start_rotation=(0, 0, 0, 1),
        goals=[Goal(position=(1, 0, 0))],
        info=EpisodeInfo(geodesic_distance=1, euclidean_distance=1),
    )
    seeds = {trial_seed(0, "e", k) for k in range(5)}
    assert len(seeds) == 5
    yaws = [jittered(ep, s, 5.0).start_yaw for s in seeds]
    assert all(abs(y) <= 0.0873 for y in yaws) and len(set(yaws)) == 5


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return make_tiny_dataset(tmp_path_factory.mktemp("eval"), seed=5, max_geodesic=2.5)


def _cfg(dataset, results, **kw):
    return validate_model(
        {
            "name": "tiny",
            "dataset": str(dataset),
            "trials": 2,
            "results_dir": str(results),
            "methods": [{"name": "DWA", "planner": "dwa"}, {"name": "Oracle", "planner": "oracle"}],
            "compare": [["DWA", "Oracle"]],
            "env": {"max_episode_steps": 15},
            "stack": {"pose": "ground_truth"},
            "workers": 1,
            "figure_episodes": 1,
            "rerun_episodes": 0,
            **kw,
        },
        EvalConfig,
    )


@pytest.mark.slow
def test_tables_equal_the_csv_and_a_rerun_is_identical(dataset, tmp_path):
    results = evaluate(_cfg(dataset, tmp_path))
    out = tmp_path / "tiny"
    rows = list(csv.DictReader((out / "episodes.csv").open()))
    assert len(rows) == 2 * 2 * 2  # methods x episodes x trials
    for method in ("DWA", "Oracle"):
        mine = [r for r in rows if r["method"] == method]
        agg = results["methods"][method]
        assert agg["success_rate"] == pytest.approx(sum(r["success"] == "True" for r in mine) / len(mine))
        assert agg["spl"] == pytest.approx(sum(float(r["spl"]) for r in mine) / len(mine), abs=1e-4)
        assert agg["collision_rate"] == pytest.approx(sum(r["outcome"] == "collision" for r in mine) / len(mine))
    md = (out / "results.md").read_text()
    assert "Table 3: DWA vs Oracle" in md and "| Total |" in md
    assert (out / "figures" / "metrics_per_scene.png").is_file()
    assert list((out / "figures").glob("trajectories_*.png"))
    failed = {r["outcome"] for r in rows} - {"success"}  # one figure per reason some run ended with
    assert {p.stem for p in (out / "figures").glob("failures_*.png")} == {f"failures_{o}" for o in failed}
    first = (out / "results.json").read_text()
    shutil.rmtree(out / "parts")
    evaluate(_cfg(dataset, tmp_path))
    assert (out / "results.json").read_text() == first
    assert json.loads(first)["trials"] == 2


@pytest.mark.slow
def test_a_rerun_reuses_finished_parts_only_while_the_method_and_simulator_are_unchanged(
    dataset, tmp_path, monkeypatch
):
    def run(**kw):
        evaluate(_cfg(dataset, tmp_path, trials=1, **kw))
        return json.loads((tmp_path / "tiny" / "timing.json").read_text())["episodes_run_now"]

    assert run() == 4  # 2 methods x 2 episodes (of one scene: a part per method)
    assert run() == 0
    timing = json.loads((tmp_path / "tiny" / "timing.json").read_text())
    assert timing["last_run_with_episodes"]["episodes_run_now"] == 4  # a report-only pass keeps what it took
    changed = [{"name": "DWA", "planner": "dwa", "dwa": {"v_samples": 5}}, {"name": "Oracle", "planner": "oracle"}]
    assert run(methods=changed) == 2  # DWA's parts were made with other settings: rerun, not reused
    (
        tmp_path
        / "tiny"
        / "parts"
        / "Oracle"
        / next(iter(sorted(p.name for p in (tmp_path / "tiny" / "parts" / "Oracle").iterdir())))
    ).write_text("{trunc")
    assert run(methods=changed) == 2  # an unreadable part (one scene: both episodes) is run again
    import toolkit.evaluation.run as eval_run

    monkeypatch.setattr(eval_run, "SIM_REVISION", eval_run.SIM_REVISION + 1)
    assert run(methods=changed) == 4  # another simulator: nothing made with the old one is reused


def test_a_part_is_stale_when_the_dataset_under_its_folder_holds_other_episodes(tmp_path):
    """The part key names the dataset's folder, not its contents: a regenerated dataset whose episodes differ
    (ids or goals) must not reuse the old rows."""
    from types import SimpleNamespace

    from toolkit.evaluation.run import _read_part

    def episode(eid, x):
        return SimpleNamespace(episode_id=eid, goal=SimpleNamespace(position=[x, 2.0, 0.0]))

    rows = [{"episode_id": "s-0", "goal": [1.0, 2.0]}, {"episode_id": "s-1", "goal": [3.25, 2.0]}]
    path = tmp_path / "part.json"
    path.write_text(json.dumps({"key": "k", "rows": rows}))
    same = [episode("s-0", 1.0), episode("s-1", 3.2500001)]
    assert _read_part(path, "k", same) == rows and _read_part(path, "k") == rows
    assert _read_part(path, "other", same) is None
    assert _read_part(path, "k", [episode("s-0", 1.0), episode("s-1", 3.4)]) is None  # a goal moved
    assert _read_part(path, "k", same[:1]) is None  # fewer episodes than the part holds


def test_a_missing_checkpoint_names_the_file_and_the_training_command(dataset, tmp_path):
    cfg = _cfg(
        dataset,
        tmp_path,
        methods=[
            {
                "name": "Safe-Nav",
                "planner": "policy",
                "checkpoint": str(tmp_path / "nope.pt"),
                "train_config": "policies/safenav.yaml",
            }
        ],
        compare=[],
    )
    with pytest.raises(
        DataError, match=r"nope\.pt does not exist; train it with `safenav train policies/safenav\.yaml`"
    ):
        evaluate(cfg)


@pytest.mark.slow
def test_a_shielded_policy_method_runs_and_counts_its_overrides(dataset, tmp_path):
    from toolkit.rl.modes import Mode
    from toolkit.rl.planner import PolicyConfig, PolicyPlanner

    PolicyPlanner(PolicyConfig(modes=(Mode.NORMAL,)), seed=0).save(tmp_path / "policy.pt")
    method = {"name": "Shielded", "planner": "policy", "checkpoint": str(tmp_path / "policy.pt")}
    cfg = _cfg(dataset, tmp_path, trials=1, methods=[{**method, "shield": {"enabled": True}}], compare=[])
    evaluate(cfg)
    rows = [
        r
        for part in (tmp_path / "tiny" / "parts" / "Shielded").glob("*.json")
        for r in json.loads(part.read_text())["rows"]
    ]
    assert rows and all(r["planner_stats"]["shield_overrides"] >= 0 for r in rows)


def test_scenes_select_the_evaluated_scenes_and_an_unknown_one_names_the_fix(dataset, tmp_path):
    from toolkit.errors import ConfigError
    from toolkit.evaluation.run import split_scenes

    every, _ = split_scenes(_cfg(dataset, tmp_path))
    first = sorted(every)[0]
    by_scene, paths = split_scenes(_cfg(dataset, tmp_path, scenes=[first], episodes_per_scene=1))
    assert list(by_scene) == [first] and list(paths) == [first] and len(by_scene[first]) == 1
    with pytest.raises(ConfigError, match=r"scenes \['nowhere'\] are not in split .*fix 'scenes'"):
        split_scenes(_cfg(dataset, tmp_path, scenes=["nowhere"]))


def test_mcnemar_exact_agrees_with_scipy_binomial_test():
    from scipy.stats import binomtest

    from toolkit.metrics.navigation import mcnemar_exact

    assert mcnemar_exact(0, 0) == 1.0 and mcnemar_exact(3, 3) == 1.0
    assert mcnemar_exact(0, 6) == pytest.approx(2 * 0.5**6)
    for only_a, only_b in ((10, 2), (1, 9), (7, 12), (0, 20)):
        want = binomtest(only_a, only_a + only_b, 0.5).pvalue
        assert mcnemar_exact(only_a, only_b) == pytest.approx(want, rel=1e-9)


def test_bootstrap_intervals_at_the_extremes_and_near_the_normal_approximation():
    from toolkit.metrics.navigation import bootstrap_mean_interval, paired_bootstrap

    assert bootstrap_mean_interval([0.0] * 20) == (0.0, 0.0) and bootstrap_mean_interval([1.0] * 20) == (1.0, 1.0)
    assert bootstrap_mean_interval([0.4]) == (0.4, 0.4)
    x = np.random.default_rng(1).normal(0.5, 0.2, 400)
    lo, hi = bootstrap_mean_interval(x)
    half = 1.96 * x.std() / np.sqrt(len(x))
    assert lo < x.mean() < hi and abs((hi - lo) / 2 - half) < 0.15 * half
    assert bootstrap_mean_interval(x, seed=3) == bootstrap_mean_interval(x, seed=3)  # reproducible
    same = paired_bootstrap(x, x)
    assert same["mean"] == 0.0 and same["p"] == 1.0
    shifted = paired_bootstrap(x, x + 0.1 + np.random.default_rng(2).normal(0, 0.01, 400))
    assert shifted["mean"] == pytest.approx(0.1, abs=0.005) and shifted["p"] < 0.001
    assert shifted["ci95"][0] < 0.1 < shifted["ci95"][1]


def test_paired_comparison_counts_discordant_runs_and_says_which_is_better():
    from toolkit.evaluation.compare import paired_comparison

    def run(method, k, ok, outcome=None):
        return {
            "method": method,
            "episode_id": f"e{k}",
            "trial": 0,
            "success": ok,
            "spl": 0.9 if ok else 0.0,
            "outcome": "success" if ok else (outcome or "tracking_failure"),
        }

    # A succeeds in 5 of 30, B in 25 of 30; the 5 of A are among B's; B's failures are collisions
    rows = [run("A", k, k < 5) for k in range(30)] + [run("B", k, k < 25, "collision") for k in range(30)]
    c = paired_comparison(rows, "A", "B")
    assert c["pairs"] == 30 and c["success"]["only_a"] == 0 and c["success"]["only_b"] == 20
    assert c["success"]["p"] == pytest.approx(2 * 0.5**20, abs=1e-4)
    assert c["verdicts"][0].startswith("SR: B better than A")
    assert c["verdicts"][1].startswith("TFR: B better than A")  # 25 tracking failures against none
    # CR: B's 5 collisions against none are 5 discordant pairs, p = 2 * 0.5**5 = 0.0625: not yet a difference
    assert c["collision"]["only_b"] == 5 and c["collision"]["p"] == pytest.approx(0.0625, abs=1e-4)
    assert c["verdicts"][2].startswith("CR:") and "not distinguishable" in c["verdicts"][2]
    assert c["spl"]["mean_diff"] == pytest.approx(0.6) and c["verdicts"][3].startswith("SPL: B better than A")
    tie = paired_comparison([run("A", 0, True), run("B", 0, True)], "A", "B")
    assert all("not distinguishable" in v for v in tie["verdicts"])


def test_failure_breakdown_by_reason_step_mode_and_sparse_views():
    from toolkit.evaluation.failures import failure_breakdown, failures_markdown

    def run(k, outcome, steps, feats, mode):
        return {
            "scene": f"s{k % 2}",
            "outcome": outcome,
            "steps": steps,
            "path_length": steps * 0.05,
            "modes": ["normal"] * (steps - 1) + [mode],
            "features": feats,
        }

    rows = [run(0, "success", 50, [900] * 50, "normal")]
    rows += [run(k, "tracking_failure", 10 + k, [900, 100, 0], "tracking_failure_avoidance") for k in range(3)]
    rows += [run(1, "collision", 30, [900, 900, 900], "collision_avoidance")]
    b = failure_breakdown(rows, 280)
    assert set(b) == {"tracking_failure", "collision"}
    tf = b["tracking_failure"]
    assert tf["runs"] == 3 and tf["share"] == 0.6 and tf["median_step"] == 11.0
    assert tf["last_mode"] == "tracking_failure_avoidance" and tf["sparse_view_share"] == pytest.approx(0.67, abs=0.01)
    assert tf["scenes"] == {"s0": 2, "s1": 1} and b["collision"]["sparse_view_share"] == 0.0
    assert "| M | tracking_failure | 3 | 0.60 | 11 |" in failures_markdown({"M": b}, 280)


@pytest.fixture(scope="module")
def reference(dataset, tmp_path_factory):
    """results.json of an uninterrupted local run of :func:`_cfg` (without its results_dir)."""
    results = evaluate(_cfg(dataset, tmp_path_factory.mktemp("reference")))
    results["config"].pop("results_dir")
    return results


@pytest.mark.slow
def test_an_eval_killed_mid_run_and_rerun_at_once_equals_an_uninterrupted_one(dataset, reference, tmp_path):
    """SIGKILL to the main process while its two workers run parts, then at random points; each rerun starts
    immediately."""
    cfg = _cfg(dataset, tmp_path / "killed", workers=2)
    path = tmp_path / "eval.yaml"
    path.write_text(yaml.safe_dump(cfg.model_dump(mode="json")))
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "toolkit.cli", "eval", str(path)], stdout=subprocess.DEVNULL)
    parts = tmp_path / "killed" / "tiny" / "parts"
    deadline = time.time() + 300
    while time.time() < deadline and not list(parts.glob("*/*.json")):  # kill once the first of 4 parts is in
        time.sleep(0.1)
    first_part = time.monotonic() - t0
    kill_and_check_workers(proc)
    assert not (tmp_path / "killed" / "tiny" / "results.json").exists()
    # then killed again at random points of the 3 parts left (the first took start-up plus one part's time)
    kills = kill_at_random_points(["eval", str(path)], 3, 2, (0.5, 2.5 * first_part))
    rerun = evaluate(cfg)
    if kills[-1] != "finished":
        assert json.loads((tmp_path / "killed" / "tiny" / "timing.json").read_text())["episodes_run_now"] < 8
    assert not temporaries(tmp_path / "killed")
    rerun["config"].pop("results_dir")
    assert rerun == reference, f"after the kills {kills}"


def test_p_values_below_a_thousandth_are_not_printed_as_zero():
    from toolkit.evaluation.compare import p_text

    assert p_text(0.0001) == "p < 0.001" and p_text(0.004) == "p = 0.004" and p_text(0.5) == "p = 0.500"


@pytest.mark.slow
def test_a_ray_cluster_on_loopback_that_loses_a_worker_gives_the_local_results(dataset, reference, tmp_path):
    """A head with no CPUs and one worker node on 127.0.0.1; the worker node is killed once the first part
    is in, a second one joins, Ray retries the lost job there: results.json equals a local run's."""
    pytest.importorskip("ray")
    import os
    import signal

    from toolkit.ray_cluster import free_port, loopback_token, ray_node, stop_nodes

    port = free_port()
    address = f"127.0.0.1:{port}"
    cfg = _cfg(dataset, tmp_path / "ray", executor="ray", ray_address=address)
    path = tmp_path / "eval.yaml"
    path.write_text(yaml.safe_dump(cfg.model_dump(mode="json")))
    nodes = []
    token = loopback_token()
    token.__enter__()  # the nodes and the eval subprocess inherit RAY_AUTH_TOKEN_PATH
    try:
        ray_node("--head", f"--port={port}", "--num-cpus=0", "--include-dashboard=false")
        nodes.append(ray_node(f"--address={address}", "--num-cpus=1", block=True))
        run = subprocess.Popen([sys.executable, "-m", "toolkit.cli", "eval", str(path)], stdout=subprocess.DEVNULL)
        parts = tmp_path / "ray" / "tiny" / "parts"
        deadline = time.time() + 300
        while time.time() < deadline and not list(parts.glob("*/*.json")):
            time.sleep(0.2)
        os.killpg(nodes[0].pid, signal.SIGKILL)  # the worker node and the job it was running
        nodes.append(ray_node(f"--address={address}", "--num-cpus=1", block=True))
        assert run.wait(timeout=600) == 0
    finally:
        for n in nodes:
            if n.poll() is None:
                os.killpg(n.pid, signal.SIGKILL)
        stop_nodes()
        token.__exit__(None, None, None)
    result = json.loads((tmp_path / "ray" / "tiny" / "results.json").read_text())
    result["config"].pop("results_dir")
    result["config"].pop("ray_address")
    assert result == {**reference, "config": {k: v for k, v in reference["config"].items() if k != "ray_address"}}


@pytest.mark.slow
def test_a_replay_renders_the_evaluated_runs_again_from_their_actions_or_their_positions(dataset, tmp_path):
    """Nav-SLAM in the loop: each replayed run ends as its row did, the recorded base positions are the row's
    trajectory, and rows without actions (before 2026-12-18) are replayed from their positions alone."""
    from toolkit.evaluation.replay import replay
    from toolkit.record.frames import read_frames_table

    cfg = _cfg(dataset, tmp_path, trials=1, stack={"pose": "slam"}, compare=[])
    evaluate(cfg)
    parts = tmp_path / "tiny" / "parts"
    rows = {p.parent.name: json.loads(p.read_text())["rows"] for p in parts.glob("*/*_t0.json")}
    for method in ("DWA", "Oracle"):
        ids = [r["episode_id"] for r in rows[method]]
        s = replay(cfg, method, tmp_path / f"replay-{method}", episode_ids=ids)
        assert all(r["reproduced"] for r in s["episodes"].values()), s["episodes"]
        for r in rows[method]:
            t = read_frames_table(tmp_path / f"replay-{method}" / "episodes" / r["episode_id"]).to_pandas()
            xy = np.c_[t["gt_base_x"], t["gt_base_y"]]
            assert np.allclose(xy, r["trajectory"], atol=6e-4) and len(t) == r["steps"] + 1
    oracle = next(parts.glob("Oracle/*_t0.json"))
    part = json.loads(oracle.read_text())
    for r in part["rows"]:
        r.pop("actions")
    oracle.write_text(json.dumps(part))
    s = replay(cfg, "Oracle", tmp_path / "replay-positions")
    assert s["episodes"] == {} or all(r["reproduced"] for r in s["episodes"].values())
    s = replay(cfg, "Oracle", tmp_path / "replay-positions", episode_ids=[r["episode_id"] for r in part["rows"]])
    assert all(r["reproduced"] for r in s["episodes"].values()), s["episodes"]


def test_replaying_a_trajectory_no_action_reaches_names_the_mismatch(dataset, tmp_path):
    from toolkit.episodes.dataset import load_split
    from toolkit.planning.replay import ReplayPlanner
    from toolkit.scenes.spec import SceneSpec
    from toolkit.sim.env import make_env

    episodes, scenes = load_split(dataset, "test")
    ep = episodes[0]
    env = make_env(SceneSpec.load(scenes[ep.scene_id]), [ep])
    try:
        env.reset(options={"episode_index": 0})
        x, y = ep.start_position[:2]
        planner = ReplayPlanner(env, {ep.episode_id: {"episode_id": ep.episode_id, "trajectory": [[x, y], [x + 1, y]]}})
        planner.reset()
        with pytest.raises(DataError, match="no action reaches the recorded position"):
            planner.act(None)
        with pytest.raises(DataError, match="no recorded run of episode"):
            ReplayPlanner(env, {}).reset()
    finally:
        env.close()


def test_a_method_option_added_later_keeps_committed_parts_valid_while_it_holds_its_old_default():
    from toolkit.evaluation.config import MethodConfig
    from toolkit.evaluation.run import part_key

    base = {"name": "P", "planner": "policy", "checkpoint": "p.pt", "shield": {"enabled": True}}
    before = MethodConfig.model_validate(base).model_dump(mode="json")
    before["shield"].pop("escape")  # a method as dumped before `shield.escape` existed
    same = MethodConfig.model_validate(base).model_dump(mode="json")
    escaping = MethodConfig.model_validate({**base, "shield": {"enabled": True, "escape": True}})
    assert part_key({}, same, "d") == part_key({}, before, "d")
    assert part_key({}, escaping.model_dump(mode="json"), "d") != part_key({}, before, "d")


def test_a_method_runs_on_its_own_stack_settings_over_the_evaluations(dataset, tmp_path):
    """methods[].stack: merged over the evaluation's stack for that method alone (a new part key), and a wrong
    setting names the method and the field."""
    from toolkit.evaluation.run import part_key

    own = {"name": "DWA far from walls", "planner": "dwa", "stack": {"clearance_cost": 2.0}}
    cfg = _cfg(dataset, tmp_path, methods=[{"name": "DWA", "planner": "dwa"}, own], compare=[])
    plain, far = cfg.methods
    assert cfg.stack_of(far).clearance_cost == 2.0 and cfg.stack_of(far).pose == "ground_truth"
    assert cfg.stack_of(plain) is cfg.stack and cfg.stack.clearance_cost == 0.0
    dumped = cfg.model_dump(mode="json")
    assert part_key(dumped, far.model_dump(mode="json"), None) != part_key(
        dumped, {**far.model_dump(mode="json"), "stack": None}, None
    )
    with pytest.raises(ConfigError, match=r"(?s)DWA far from walls.*clearence_cost"):
        _cfg(dataset, tmp_path, methods=[{**own, "stack": {"clearence_cost": 2.0}}], compare=[])


def test_every_committed_evaluation_part_is_current_under_todays_keys():
    """A config field added later (e.g. slam.navmap.worker) must not silently invalidate the committed parts:
    each one's key is what the code computes for its config today, or a rerun would redo hours of runs."""
    from pathlib import Path

    from toolkit.config import load_yaml_model
    from toolkit.evaluation.run import check_methods, part_key

    root = Path(__file__).parents[1]
    checked = 0
    for path in sorted((root / "evaluation").glob("*.yaml")):
        data = yaml.safe_load(path.read_text())
        if not isinstance(data, dict) or "methods" not in data:
            continue  # a navigate config
        cfg = load_yaml_model(path, EvalConfig)
        parts = root / cfg.results_dir / cfg.name / "parts"
        if not parts.is_dir():
            continue
        # the Safe expert's and the label driver's digests are of the dataset's trackability maps, which a fresh
        # clone has not generated: those methods are left out
        methods = [m for m in cfg.methods if m.planner not in ("expert", "labels")]
        digests = check_methods(cfg.model_copy(update={"methods": methods}))
        cfg_json = cfg.model_dump(mode="json")
        for m in methods:
            key = part_key(cfg_json, m.model_dump(mode="json"), digests.get(m.name))
            for part in sorted((parts / m.name).glob("*.json")) if (parts / m.name).is_dir() else []:
                assert json.loads(part.read_text())["key"] == key, f"{path.name}: {m.name} {part.name} is stale"
                checked += 1
    assert checked >= 100
