"""Kill-safety: one run per output folder (a live owner refuses a second run, a rerun waits for a killed
run's workers and removes its temporaries), and a `safenav generate` killed mid-run and then at random
points, rerun at once each time, gives the bytes of an uninterrupted one. The kill tests of record, eval
and train live beside their other tests."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from toolkit.errors import ConfigError
from toolkit.runlock import LOCK_NAME, WORKERS_LOCK_NAME, hold_shared, run_lock

REPO = Path(__file__).parents[1]


def _holder(tmp_path: Path, body: str) -> subprocess.Popen:
    """A python process that runs ``body`` (with ``folder`` defined), prints 'ready' and sleeps."""
    script = tmp_path / "holder.py"
    script.write_text(
        textwrap.dedent(
            f"""
            import sys, time
            sys.path.insert(0, {str(REPO)!r})
            from pathlib import Path
            from toolkit.runlock import hold_shared, run_lock
            folder = Path({str(tmp_path / "out")!r})
            """
        )
        + textwrap.dedent(body)
    )
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    return proc


def test_a_second_run_on_a_folder_in_use_is_refused_naming_the_owner(tmp_path):
    owner = _holder(tmp_path, 'with run_lock(folder, "record"):\n    print("ready", flush=True)\n    time.sleep(60)\n')
    try:
        with (
            pytest.raises(ConfigError, match=rf"another run \(`safenav record`, pid {owner.pid} "),
            run_lock(tmp_path / "out", "eval"),
        ):
            pass
    finally:
        owner.kill()
        owner.wait()


def test_a_killed_owner_frees_the_folder_and_its_temporaries_are_removed(tmp_path):
    out = tmp_path / "out"
    owner = _holder(
        tmp_path, 'with run_lock(folder, "generate"):\n    print("ready", flush=True)\n    time.sleep(60)\n'
    )
    (out / "scenes" / "s0").mkdir(parents=True)
    stray = out / "scenes" / "s0" / ".gt_map.yaml.tmp-abc123"
    stray.write_text("half a file")
    keep = out / "scenes" / "s0" / "gt_map.yaml"
    keep.write_text("a whole file")
    owner.send_signal(signal.SIGKILL)
    owner.wait()
    with run_lock(out, "generate") as workers_lock:
        assert workers_lock == out / WORKERS_LOCK_NAME
        assert not stray.exists() and keep.read_text() == "a whole file"
        assert f'"pid": {os.getpid()}' in (out / LOCK_NAME).read_text()
    assert (out / LOCK_NAME).read_text() == ""  # released: emptied, so equal runs leave equal bytes
    with run_lock(out, "generate"):  # released on exit: the same process can take it again
        pass


def test_a_rerun_waits_for_the_workers_of_a_killed_run(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    # an orphaned worker of a dead run: it still holds the workers lock shared
    worker = _holder(
        tmp_path, f'hold_shared({str(out / WORKERS_LOCK_NAME)!r})\nprint("ready", flush=True)\ntime.sleep(60)\n'
    )
    try:
        with (
            pytest.raises(ConfigError, match="worker processes of an earlier run still hold"),
            run_lock(out, "record", wait_s=0.5),
        ):
            pass
        t0 = time.monotonic()
        subprocess.Popen(["sh", "-c", f"sleep 1; kill -9 {worker.pid}"])
        with run_lock(out, "record", wait_s=20):
            waited = time.monotonic() - t0
        assert waited >= 0.9, "the rerun did not wait for the worker"
    finally:
        worker.kill()
        worker.wait()


def test_hold_shared_lets_several_workers_in(tmp_path):
    path = tmp_path / WORKERS_LOCK_NAME
    a, b = hold_shared(path), hold_shared(path)
    os.close(a)
    os.close(b)


GENERATE = """name: kill
seed: 11
output_dir: {out}
scenes:
  apartment: {{size_x: [8, 9], size_y: [6, 7], rooms: [4, 4]}}
  furniture: {{density: 0.1}}
featureless: {{walls: 0.0, floor: 0.0, furniture: 0.0}}
episodes: {{min_geodesic: 1.0, max_geodesic: 3.0}}
splits:
  test: {{scenes: 6, episodes_per_scene: 4}}
trackability: {{enabled: false}}
"""


def _digests(root: Path) -> dict[str, str]:
    from toolkit.io import sha256_file

    return {
        p.relative_to(root).as_posix(): sha256_file(p)
        for p in sorted(root.rglob("*"))
        if p.is_file() and not p.name.startswith(".safenav") and p.name != "dataset.json"
    }


@pytest.mark.slow
def test_a_generate_killed_mid_run_and_rerun_at_once_writes_the_uninterrupted_bytes(tmp_path):
    from conftest import kill_and_check_workers, kill_at_random_points, temporaries

    from toolkit.config import load_yaml_model
    from toolkit.episodes.dataset import DatasetConfig
    from toolkit.generate import generate_dataset

    for name in ("reference", "killed"):
        (tmp_path / f"{name}.yaml").write_text(GENERATE.format(out=tmp_path / name))
    t0 = time.monotonic()
    generate_dataset(load_yaml_model(tmp_path / "reference.yaml", DatasetConfig))
    seconds = time.monotonic() - t0
    proc = subprocess.Popen(
        [sys.executable, "-m", "toolkit.cli", "generate", str(tmp_path / "killed.yaml")], stdout=subprocess.DEVNULL
    )
    deadline = time.time() + 300
    while time.time() < deadline and not list((tmp_path / "killed").glob("scenes/*/scene.json")):
        time.sleep(0.02)
    kill_and_check_workers(proc)  # in the second of 6 scenes
    assert not (tmp_path / "killed" / "dataset.json").exists()
    # then killed again at random points of what is left (about 4 s of start-up on top of the reference run)
    kills = kill_at_random_points(["generate", str(tmp_path / "killed.yaml")], 7, 4, (1.0, seconds + 5.0))
    generate_dataset(load_yaml_model(tmp_path / "killed.yaml", DatasetConfig))
    assert not temporaries(tmp_path / "killed")
    reference, killed = _digests(tmp_path / "reference"), _digests(tmp_path / "killed")
    assert killed == reference, f"after the kills {kills}"

    def meta(name):  # dataset.json names the output folder; everything else in it must match
        m = json.loads((tmp_path / name / "dataset.json").read_text())
        m["config"].pop("output_dir")
        return m

    assert meta("killed") == meta("reference")
