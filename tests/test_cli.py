import json
import subprocess
import sys

import pytest

from toolkit.cli import main
from toolkit.config import load_yaml_model
from toolkit.episodes.dataset import DatasetConfig
from toolkit.generate import generate_dataset

TINY = """name: tiny
seed: 4
output_dir: {out}
scenes:
  apartment: {{size_x: [6, 7], size_y: [5, 6], rooms: [3, 3]}}
episodes: {{min_geodesic: 1.0, max_geodesic: 8.0}}
splits:
  train: {{scenes: 2, episodes_per_scene: 3}}
  test: {{scenes: 1, episodes_per_scene: 2, featureless_schedule: linspace}}
trackability: {{resolution: 1.5, headings: 4, check_slam_turns: 1}}
"""


def tiny(tmp_path, name="d"):
    p = tmp_path / "tiny.yaml"
    p.write_text(TINY.format(out=tmp_path / name))
    return p


def files(root):
    return {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_generate_is_deterministic_and_resumes(tmp_path):
    cfg = load_yaml_model(tiny(tmp_path), DatasetConfig)
    a = generate_dataset(cfg, tmp_path / "a")
    b = generate_dataset(cfg, tmp_path / "b")
    fa, fb = files(a), files(b)
    assert fa == fb
    assert {"dataset.json", "summary.md"} <= {str(p) for p in fa}
    # an interrupted run: one scene lost its completion marker, another has a half-written temp file
    (b / "scenes/train_001/scene.json").unlink()
    (b / "scenes/train_000/.scene.json.tmp-x").write_text("partial")
    generate_dataset(cfg, b)
    assert not (b / "scenes/train_000/.scene.json.tmp-x").exists()  # the rerun removed it
    assert files(b) == fa


def test_cli_generate_prints_summary_and_output(tmp_path, capsys):
    assert main(["generate", str(tiny(tmp_path)), "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "wrote dataset to" in out and "| train | 2 | 6 |" in out
    meta = json.loads((tmp_path / "o/dataset.json").read_text())
    assert meta["summary"]["test"]["episodes"] == 2


def test_cli_bad_config_exits_2_with_message(tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    p.write_text("name: x\noutput_dir: o\nscenes:\n  apartmnt: {}\n")
    assert main(["generate", str(p)]) == 2
    err = capsys.readouterr().err
    assert f"{p}:4" in err and "did you mean 'apartment'" in err


def test_console_script_runs():
    r = subprocess.run([sys.executable, "-m", "toolkit.cli", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "generate" in r.stdout


@pytest.mark.slow
def test_demo_writes_pictures(tmp_path):
    cfg = load_yaml_model(tiny(tmp_path), DatasetConfig)
    data = generate_dataset(cfg, tmp_path / "data")
    assert main(["demo", "--dataset", str(data), "--out", str(tmp_path / "demo"), "--steps", "20"]) == 0
    names = {p.name for p in (tmp_path / "demo").iterdir()}
    assert {"rgb_000.png", "depth_000.png", "topdown.png", "frames.png", "summary.json"} <= names


def test_a_bad_set_is_blamed_on_the_command_line_not_the_file(tmp_path, capsys):
    cfg = tiny(tmp_path)
    assert main(["generate", str(cfg), "--set", "seed=abc"]) == 2
    err = capsys.readouterr().err
    assert "--set seed=abc: seed:" in err and "tiny.yaml:" not in err
    assert main(["generate", str(cfg), "--set", "nosuch.key=1"]) == 2
    assert "--set nosuch.key=1: nosuch: unknown key" in capsys.readouterr().err


def test_cli_misuse_gets_a_message_not_a_traceback(tmp_path, capsys):
    assert main(["slam", "sequences", "nosuchseq", "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert "unknown sequence(s) nosuchseq" in err and "Traceback" not in err
    assert not (tmp_path / "s").exists()


def test_help_texts_are_plain_and_every_set_is_explained():
    from toolkit.cli import build_parser

    parser = build_parser()
    assert "``" not in parser.format_help()
    subs = next(a for a in parser._actions if a.dest == "command").choices
    for name, sub in subs.items():
        for action in sub._actions:
            if "--set" in action.option_strings:
                assert action.help and "--set" in action.help, name


def test_an_output_path_under_a_file_is_one_error_line(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["generate", str(tiny(tmp_path)), "--out", str(blocker / "ds")]) == 2
    err = capsys.readouterr().err
    assert str(blocker) in err and "a file stands where a folder is needed" in err and "Traceback" not in err
    with pytest.raises(OSError):
        main(["--debug", "generate", str(tiny(tmp_path)), "--out", str(blocker / "ds")])


def test_progress_without_a_terminal_prints_plain_lines_with_rate_and_eta():
    import io

    from toolkit.progress import PlainProgress

    out = io.StringIO()
    with PlainProgress(out, every_s=0.0) as bar:
        task = bar.add_task("recording demo", total=4)
        for _ in range(4):
            bar.advance(task)
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("recording demo: 0/4 (0 %)") and "elapsed" in lines[0]
    assert lines[-1].startswith("recording demo: 4/4 (100 %)") and "eta" in lines[-1]
    assert not any("\x1b" in ln or "\r" in ln for ln in lines)  # no cursor control in a log
    quiet = io.StringIO()
    with PlainProgress(quiet, every_s=3600) as bar:  # at most one line per interval, and the last one
        task = bar.add_task("x", total=100)
        for _ in range(100):
            bar.advance(task)
    assert len(quiet.getvalue().splitlines()) == 2
    rich_style = io.StringIO()
    with PlainProgress(rich_style, every_s=0.0) as bar:  # update(advance=, description=) as rich takes it
        task = bar.add_task("record", total=10)
        bar.update(task, advance=5, description="record (3.1 frames/s)")
    assert rich_style.getvalue().splitlines()[-1].startswith("record (3.1 frames/s): 5/10 (50 %)")


@pytest.mark.parametrize("command,config", [("eval", "evaluation/demo.yaml"), ("record", "datasets/record-demo.yaml")])
def test_ray_address_on_the_command_line_sets_the_executor(command, config):
    from toolkit.cli import _ray, build_parser

    args = build_parser().parse_args([command, config, "--ray", "10.0.0.5:6379"])
    assert _ray(args) == {"executor": "ray", "ray_address": "10.0.0.5:6379"}
    assert _ray(build_parser().parse_args([command, config])) == {}


def test_bench_render_runs_and_prints_one_json_line(tmp_path, capsys):
    """The README's `safenav bench render` (it once failed at start on a config bound)."""
    assert main(["bench", "render", "--config", str(tiny(tmp_path)), "--steps", "2", "--rounds", "1"]) == 0
    line = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("{")][-1]
    out = json.loads(line)
    assert out["benchmark"] == "render" and out["env_steps_per_s"] > 0 and out["raw_fps"] > 0
