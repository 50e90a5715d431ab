from pathlib import Path

import pytest

from toolkit.config import load_yaml_model, parse_override
from toolkit.episodes.dataset import DatasetConfig
from toolkit.errors import ConfigError

REPO = Path(__file__).parents[1]


def write(tmp_path, text):
    p = tmp_path / "cfg.yaml"
    p.write_text(text)
    return p


def test_unknown_key_names_file_line_and_suggestion(tmp_path):
    p = write(tmp_path, "name: x\noutput_dir: out\nsplits:\n  train:\n    scene: 2\n")
    with pytest.raises(ConfigError) as e:
        load_yaml_model(p, DatasetConfig)
    msg = str(e.value)
    assert f"{p}:5" in msg
    assert "splits.train.scene" in msg
    assert "did you mean 'scenes'" in msg


def test_ill_typed_value_names_key_and_value(tmp_path):
    p = write(tmp_path, "name: x\noutput_dir: out\nseed: zero\n")
    with pytest.raises(ConfigError) as e:
        load_yaml_model(p, DatasetConfig)
    assert f"{p}:3: seed:" in str(e.value) and "'zero'" in str(e.value)


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_yaml_model(tmp_path / "nope.yaml", DatasetConfig)
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_yaml_model(write(tmp_path, "name: [unclosed\n"), DatasetConfig)


def test_unknown_split_rejected(tmp_path):
    with pytest.raises(ConfigError, match="unknown split"):
        load_yaml_model(write(tmp_path, "name: x\noutput_dir: o\nsplits:\n  training: {scenes: 1}\n"), DatasetConfig)


def test_overrides_apply_and_validate(tmp_path):
    p = write(tmp_path, "name: x\noutput_dir: out\n")
    cfg = load_yaml_model(p, DatasetConfig, dict([parse_override("robot.radius=0.2")]))
    assert cfg.robot.radius == 0.2
    with pytest.raises(ConfigError, match="robot.radius"):
        load_yaml_model(p, DatasetConfig, dict([parse_override("robot.radius=-1")]))


def test_every_shipped_config_validates():
    from pathlib import Path

    from toolkit.episodes.dataset import DatasetConfig
    from toolkit.evaluation.config import EvalConfig
    from toolkit.flat.curves import CurvesConfig
    from toolkit.navigate import NavigateConfig
    from toolkit.record.recorder import RecordConfig
    from toolkit.rl.train import TrainConfig

    root = Path(__file__).parents[1]
    checked = 0
    for path in sorted(root.glob("*/*.yaml")):
        folder = path.parent.name
        if folder == "policies":
            model = TrainConfig
        elif folder == "evaluation" and path.stem.startswith("curves"):
            model = CurvesConfig
        elif folder == "evaluation":
            model = NavigateConfig if path.stem.startswith("navigate") else EvalConfig
        elif folder == "datasets":
            model = RecordConfig if path.stem.startswith("record") else DatasetConfig
        else:
            continue
        assert load_yaml_model(path, model), path
        checked += 1
    assert checked >= 12


def test_overrides_index_lists_and_explain_bad_paths():
    from toolkit.config import _set_dotted
    from toolkit.errors import ConfigError

    data = {"phases": [{"tasks": 5}], "ppo": {"lr": 1}}
    _set_dotted(data, "phases.0.tasks", 60)
    _set_dotted(data, "ppo.clip", 0.1)
    assert data == {"phases": [{"tasks": 60}], "ppo": {"lr": 1, "clip": 0.1}}
    with pytest.raises(ConfigError, match="is a list of 1; use an index 0-0"):
        _set_dotted(data, "phases.3.tasks", 1)
    with pytest.raises(ConfigError, match="is a value, not a section"):
        _set_dotted(data, "ppo.lr.x", 1)


@pytest.mark.parametrize("bad", ["../out", "a/b", "..", ".x", "", "runs/../../etc"])
def test_names_that_become_folders_cannot_escape_their_root(bad):
    from toolkit.config import validate_model
    from toolkit.evaluation.config import EvalConfig, MethodConfig
    from toolkit.rl.train import TrainConfig

    for model, data in (
        (EvalConfig, {"name": bad, "dataset": "d", "methods": [{"name": "DWA", "planner": "dwa"}]}),
        (MethodConfig, {"name": bad, "planner": "dwa"}),
        (TrainConfig, {"name": bad, "dataset": "d"}),
        (TrainConfig, {"name": "ok", "dataset": "d", "phases": [{"name": bad, "tasks": 1}]}),
    ):
        with pytest.raises(ConfigError, match="not a safe name"):
            validate_model(data, model, "test")
    ok = validate_model({"name": "Safe expert (IL)", "planner": "dwa"}, MethodConfig, "test")
    assert ok.name == "Safe expert (IL)"


def test_a_path_built_from_names_is_confined_to_its_root(tmp_path):
    """The second guard behind the name patterns: every folder built from an id or name is checked to lie
    under its root after normalisation, while a user's own symlinked root keeps working."""
    from toolkit.errors import DataError
    from toolkit.io import confined

    assert confined(tmp_path, "run", "x.json") == tmp_path / "run" / "x.json"
    for names in (("..",), ("../x",), ("a/../../x",), ("/etc",), ("",), (".",), ("a", "..")):
        with pytest.raises(DataError, match="rename it"):
            confined(tmp_path, *names)
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    assert confined(tmp_path / "link", "run") == tmp_path / "link" / "run"


@pytest.mark.parametrize(
    "content, says",
    [
        (b"name: x\n# caf\xe9\n", "not UTF-8"),
        ("name: x\n".encode("utf-16"), "not UTF-8"),
        (b"name: &r [*r]\n", "refers to itself"),
        (b"a: &a [1]\nb: [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a, *a, *a, *a, *a, *a, *a, *a]\n", "YAML aliases"),
        (b"name: x\nseed: 1\nname: y\n", "appears twice"),
    ],
)
def test_hostile_config_files_get_one_clear_error(tmp_path, content, says):
    from toolkit.episodes.dataset import DatasetConfig

    p = tmp_path / "c.yaml"
    p.write_bytes(content)
    with pytest.raises(ConfigError, match=says) as info:
        load_yaml_model(p, DatasetConfig)
    assert str(p) in str(info.value)


def test_a_set_value_that_is_not_yaml_gets_a_clear_error():
    with pytest.raises(ConfigError, match="--set seed=!!python/object:os.system"):
        parse_override("seed=!!python/object:os.system")
    with pytest.raises(ConfigError, match="not valid YAML"):
        parse_override("seed=[1, 2")


def test_eval_cross_references_are_checked():
    from toolkit.config import validate_model
    from toolkit.evaluation.config import EvalConfig

    base = {"name": "e", "dataset": "d", "methods": [{"name": "DWA", "planner": "dwa"}]}
    assert validate_model(base, EvalConfig, "e.yaml").comparisons() == []  # default pairs: only where both run
    with pytest.raises(ConfigError, match="names \\['Safe-Nav'\\], not a method here"):
        validate_model({**base, "compare": [["DWA", "Safe-Nav"]]}, EvalConfig, "e.yaml")
    bad = {"name": "P", "planner": "policy", "checkpoint": "x.pt", "train_config": "policies/nope.yaml"}
    with pytest.raises(ConfigError, match="train_config policies/nope.yaml does not exist"):
        validate_model({**base, "methods": [bad]}, EvalConfig, "e.yaml")


def test_an_eval_config_survives_a_dump_and_reload_as_its_workers_read_it():
    from toolkit.config import validate_model
    from toolkit.evaluation.config import EvalConfig

    for extra in ({}, {"compare": []}):
        cfg = validate_model(
            {"name": "e", "dataset": "d", "methods": [{"name": "X", "planner": "dwa"}], **extra}, EvalConfig, "e.yaml"
        )
        again = EvalConfig.model_validate(cfg.model_dump(mode="json"))
        assert again.comparisons() == cfg.comparisons() == []


DATASET = ("datasets/pointnav-safenav.yaml", "toolkit.episodes.dataset:DatasetConfig")
EVAL = ("evaluation/safenav-budget.yaml", "toolkit.evaluation.config:EvalConfig")
TRAIN = ("policies/safenav.yaml", "toolkit.rl.train:TrainConfig")


@pytest.mark.parametrize(
    "config, model_path, override",
    [
        (*DATASET, "robot.camera.height=200000"),
        (
            "datasets/pointnav-safenav.yaml",
            "toolkit.episodes.dataset:DatasetConfig",
            "scenes.apartment.size_x=[400, 400]",
        ),
        (*DATASET, "scenes.grid_resolution=0.0005"),
        (
            "datasets/pointnav-safenav.yaml",
            "toolkit.episodes.dataset:DatasetConfig",
            "splits.test.episodes_per_scene=100000",
        ),
        (*EVAL, "dwa.horizon=100000"),
        (
            "evaluation/safenav-budget.yaml",
            "toolkit.evaluation.config:EvalConfig",
            "stack.slam.navmap.resolution=0.0005",
        ),
        (*EVAL, "stack.slam.navmap.size_m=100000"),
        (
            "evaluation/safenav-budget.yaml",
            "toolkit.evaluation.config:EvalConfig",
            "stack.slam.orb.n_features=10000000",
        ),
        (*TRAIN, "policy.observations.size=[200000, 200000]"),
        (*TRAIN, "policy.network.hidden=[100000000, 2]"),
        (*TRAIN, "ppo.rollout_steps=1000000000"),
        (*TRAIN, "tasks_per_scene=1000000000"),
    ],
)
def test_settings_that_would_exhaust_the_machine_are_refused(config, model_path, override):
    """The issue's own resource bombs (and their kin): each a ConfigError naming the key, before any work."""
    import importlib

    module, name = model_path.split(":")
    model = getattr(importlib.import_module(module), name)
    key, value = parse_override(override)
    with pytest.raises(ConfigError, match=key.split(".")[-1]):
        load_yaml_model(REPO / config, model, {key: value})


def test_a_free_form_label_becomes_a_safe_name_that_stays_apart_from_its_neighbours():
    """safenav eval names a method's Rerun recording after its row; a row such as "Safe expert" or one of 140
    characters crashed the evaluation after its last run (session 30)."""
    from toolkit.config import check_safe_name, safe_name_from

    assert safe_name_from("safenav-budget-Safe expert") == "safenav-budget-Safe-expert"
    long_a = "safenav-budget-" + "Safe-Nav-Flat + shield 8 + undo 280 " * 4 + "+ stuck 3 hold"
    long_b = long_a.replace("hold", "stop")
    a, b = safe_name_from(long_a), safe_name_from(long_b)
    assert len(a) <= 128 and a != b and a.startswith("safenav-budget-Safe-Nav-Flat-shield-8")
    for name in (a, b, safe_name_from("..+ odd / label ...x"), safe_name_from("")):
        assert check_safe_name(name) == name
