"""``safenav bench reliability``: hostile input through the toolkit's readers, counted by what happened.

Probes, each seeded: shipped configs with one key mutated (an odd value, a deleted key or a misspelt
one) through the config loader of their command; arbitrary bytes as a config; malformed TUM folders
through the TUM reader; adversarial frames (odd shapes, types, NaN / inf, timestamps) through the
tracking API; a shipped policy.pt with a flipped byte or an overwritten block; damaged camera files
(camera.yaml / camera.txt); damaged episode folders (frames.parquet, episode.json) through the episode
readers; damaged recorded datasets (a file changed, deleted or added, a garbled manifest, an interrupted
writer's leftovers) through ``dataset verify``.

Every probe runs in a forked child, so a probe that kills its process is seen. It ends as ``ok`` (taken),
``clear`` (the toolkit's own typed error: one line and exit 2 in the CLI; for ``dataset verify``, a
non-empty list of problems), ``silent`` (a damaged file read as good: its reader returned something other
than the undamaged file's content without an error), ``traceback`` (any other exception), ``hang`` (over
``--timeout`` s) or ``crash`` (the child died of a signal). The target is 0 of the last four; each lists its probe in
``failures``. A checkpoint whose damage left every tensor and the config intact (a byte of zip metadata
that PyTorch does not read) counts as ``ok``: the policy it loads is the shipped one.
"""

from __future__ import annotations

import argparse
import contextlib
import faulthandler
import hashlib
import json
import math
import os
import select
import signal
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[2]

ODD_VALUES: list = [
    None, True, False, 0, -1, 1, 10**9, -(10**15), 0.0, -0.5, 1e-9, 1e12, math.inf, -math.inf, math.nan,
    "", "../../etc", "a/b", ".hidden", "x" * 300, "\U0001f642", "1e9", "null", "[1, 2", [], [1, 2, 3], {}, {"a": 1},
]  # fmt: skip


def key_paths(tree, prefix: tuple = ()) -> Iterator[tuple]:
    """Every key path of a nested dict / list."""
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield (*prefix, k)
            yield from key_paths(v, (*prefix, k))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield (*prefix, i)
            yield from key_paths(v, (*prefix, i))


def mutate(tree, path: tuple, op: str, value) -> None:
    """Apply one edit in place: ``replace`` the value at ``path``, ``delete`` it, or add a misspelt
    ``unknown_key`` beside it."""
    parent = tree
    for k in path[:-1]:
        parent = parent[k]
    last = path[-1]
    if op == "delete":
        del parent[last]
    elif op == "unknown_key" and isinstance(parent, dict):
        parent[f"{last}_typo"] = value
    else:
        parent[last] = value


def config_model(path: Path):
    """The model a shipped config file is read with (by its folder and name)."""
    from toolkit.episodes.dataset import DatasetConfig
    from toolkit.evaluation.config import EvalConfig
    from toolkit.navigate import NavigateConfig
    from toolkit.record.recorder import RecordConfig
    from toolkit.rl.train import TrainConfig

    folder = path.parent.name
    if folder == "policies":
        return TrainConfig
    if folder == "evaluation":
        return NavigateConfig if path.stem.startswith("navigate") else EvalConfig
    return RecordConfig if path.stem.startswith("record") else DatasetConfig


def shipped_configs() -> list[Path]:
    return sorted(p for d in ("datasets", "policies", "evaluation") for p in (ROOT / d).glob("*.yaml"))


class _Timeout(Exception):
    pass


@contextlib.contextmanager
def _deadline(seconds: float):
    def on_alarm(signum, frame):
        raise _Timeout

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def classify(fn: Callable[[], object], timeout: float) -> tuple[str, str]:
    """(outcome, detail) of one probe, in this process. ``fn`` returning a non-empty list (the problems
    ``dataset verify`` found) counts as ``clear``."""
    from toolkit.errors import SafeNavError

    try:
        with _deadline(timeout):
            out = fn()
    except _Timeout:
        return "hang", f"over {timeout} s"
    except SafeNavError as e:
        return "clear", str(e).splitlines()[0][:120]
    except Exception as e:  # noqa: BLE001 (what the probes look for)
        return "traceback", f"{type(e).__name__}: {str(e)[:120]}"
    if isinstance(out, list) and out:
        return "clear", str(out[0])[:120]
    return "ok", ""


def classify_isolated(fn: Callable[[], object], timeout: float) -> tuple[str, str]:
    """:func:`classify` in a forked child: a probe that dies of a signal is a ``crash``, one that does not
    return within ``timeout`` (native code that an alarm cannot interrupt included) is killed as a ``hang``."""
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: report and leave without running the parent's exit handlers
        os.close(read_fd)
        faulthandler.disable()  # a crash is the outcome measured, not something to dump
        if "torch" in sys.modules:  # the parent's OpenMP pool does not survive a fork: a parallel op would wait
            sys.modules["torch"].set_num_threads(1)  # forever for its threads (a false "hang")
        try:
            outcome = classify(fn, timeout)
        except BaseException as e:  # noqa: BLE001
            outcome = ("traceback", f"{type(e).__name__}: {str(e)[:120]}")
        os.write(write_fd, json.dumps(outcome).encode())
        os._exit(0)
    os.close(write_fd)
    ready, _, _ = select.select([read_fd], [], [], timeout + 5)
    data = b""
    if ready:
        while chunk := os.read(read_fd, 65536):
            data += chunk
    os.close(read_fd)
    if not ready:
        os.kill(pid, signal.SIGKILL)
    _, status = os.waitpid(pid, 0)
    if not ready:
        return "hang", f"over {timeout} s (killed)"
    if os.WIFSIGNALED(status):
        return "crash", f"killed by {signal.Signals(os.WTERMSIG(status)).name}"
    outcome, detail = json.loads(data) if data else ("crash", f"exit status {os.waitstatus_to_exitcode(status)}")
    return outcome, detail


# ---- probes ------------------------------------------------------------------------------------------
def config_probes(rng: np.random.Generator, n: int, tmp: Path) -> Iterator[tuple[str, Callable]]:
    from toolkit.config import load_yaml_model

    configs = shipped_configs()
    for i in range(n):
        src = configs[int(rng.integers(len(configs)))]
        tree = yaml.safe_load(src.read_text())
        paths = list(key_paths(tree))
        path = paths[int(rng.integers(len(paths)))]
        op = ("replace", "delete", "unknown_key")[int(rng.integers(3))]
        value = ODD_VALUES[int(rng.integers(len(ODD_VALUES)))]
        mutate(tree, path, op, value)
        out = tmp / f"cfg{i}.yaml"
        out.write_text(yaml.safe_dump(tree, allow_unicode=True))
        model = config_model(src)
        yield (
            f"config {src.name} {op} {'.'.join(map(str, path))}={value!r:.30}",
            (lambda out=out, model=model: load_yaml_model(out, model)),
        )


def bytes_probes(rng: np.random.Generator, n: int, tmp: Path) -> Iterator[tuple[str, Callable]]:
    from toolkit.config import load_yaml_model
    from toolkit.episodes.dataset import DatasetConfig

    for i in range(n):
        out = tmp / f"bytes{i}.yaml"
        out.write_bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8).tobytes())
        yield f"config of {out.stat().st_size} random bytes", lambda out=out: load_yaml_model(out, DatasetConfig)


def tum_probes(rng: np.random.Generator, n: int, tmp: Path) -> Iterator[tuple[str, Callable]]:
    from toolkit.slam.tum import read_sequence

    stamps = ["0.0", "1.5", "nan", "inf", "-1", "x", "1e400", ""]
    for i in range(n):
        folder = tmp / f"tum{i}"
        folder.mkdir()
        lines = []
        for _ in range(int(rng.integers(0, 6))):
            t = stamps[int(rng.integers(len(stamps)))]
            lines.append(f"{t} rgb/{i}.png {t} depth/{i}.png"[: int(rng.integers(0, 40))])
        body = "\n".join(lines).encode()
        if rng.random() < 0.3:
            body = rng.integers(0, 256, 80, dtype=np.uint8).tobytes()
        (folder / "associations.txt").write_bytes(body)

        def probe(folder=folder):
            for f in read_sequence(folder):
                f.load()

        yield f"TUM folder {body[:30]!r}", probe


def frame_probes(rng: np.random.Generator, n: int, tmp: Path) -> Iterator[tuple[str, Callable]]:
    from toolkit.slam.camera import PinholeCamera
    from toolkit.slam.system import NavSLAM

    shapes = [(48, 64), (48, 64, 3), (48, 64, 4), (48, 64, 1), (64, 48, 3), (0, 0), (48,), (48, 64, 3, 1)]
    dtypes = [np.uint8, np.uint16, np.float32, np.float64, np.int32, np.bool_]
    fills = [0, 1, 255, 70000, -5, math.nan, math.inf]
    times = [0.0, 1.0, -1.0, math.nan, math.inf, 1e300]

    def array():
        shape, dtype = shapes[int(rng.integers(len(shapes)))], dtypes[int(rng.integers(len(dtypes)))]
        with np.errstate(invalid="ignore", over="ignore"):
            return np.full(shape, fills[int(rng.integers(len(fills)))]).astype(dtype)

    for _ in range(n):
        rgb, depth, t = array(), array(), times[int(rng.integers(len(times)))]

        def probe(rgb=rgb, depth=depth, t=t):
            slam = NavSLAM(PinholeCamera(50.0, 50.0, 31.5, 23.5, 64, 48))
            with np.errstate(all="ignore"):
                slam.track(rgb, depth, t)
                slam.track(rgb, depth, t + 0.1)

        yield f"frame rgb {rgb.shape} {rgb.dtype} depth {depth.shape} {depth.dtype} t={t}", probe


def artifact_probes(rng: np.random.Generator, n: int, tmp: Path) -> Iterator[tuple[str, Callable]]:
    """A shipped checkpoint with a flipped byte or an overwritten 4 KB block."""
    from toolkit.rl.planner import load_policy_planner

    shipped = sorted((ROOT / "policies" / "trained").glob("*/policy.pt"))
    references: dict[Path, str] = {}  # the undamaged weights of each shipped checkpoint
    for i in range(n if shipped else 0):
        data = bytearray(shipped[i % len(shipped)].read_bytes())
        if i % 2 == 0:
            at = int(rng.integers(len(data)))
            data[at] ^= 0xFF
            what = f"flipped byte {at}"
        else:
            at = int(rng.integers(max(len(data) - 4096, 1)))
            data[at : at + 4096] = rng.integers(0, 256, min(4096, len(data) - at), dtype=np.uint8).tobytes()
            what = f"4 KB overwritten at {at}"
        out = tmp / f"policy{i}.pt"
        out.write_bytes(bytes(data))
        src = shipped[i % len(shipped)]
        if src not in references:
            references[src] = _weights_sha(load_policy_planner(src))
        reference = references[src]

        def probe(out=out, reference=reference):
            if _weights_sha(load_policy_planner(out)) == reference:
                return None  # the damage missed every tensor: the shipped policy, intact
            raise _Silent("a damaged checkpoint loaded with changed weights")

        yield f"{shipped[i % len(shipped)].parent.name}/policy.pt {what}", probe


def _weights_sha(planner) -> str:
    h = hashlib.sha256()
    for mode, net in sorted(planner.networks.items(), key=lambda kv: kv[0].value):
        for key, t in sorted(net.state_dict().items()):
            h.update(f"{mode.value}/{key}".encode() + t.detach().contiguous().numpy().tobytes())
    return h.hexdigest()


class _Silent(Exception):
    """Raised by a probe whose damaged input was taken as good."""


CAMERA_YAML = "fx: 525.0\nfy: 525.0\ncx: 319.5\ncy: 239.5\nwidth: 640\nheight: 480\n"


def camera_probes(rng: np.random.Generator, n: int, tmp: Path) -> Iterator[tuple[str, Callable]]:
    """Damaged camera files: a key dropped or renamed, a value made non-numeric, non-positive or
    non-finite, binary or truncated content, a text file with the wrong count of numbers."""
    from toolkit.slam.camera import PinholeCamera

    bad_values = ["-525", "0", ".nan", ".inf", "abc", "[1, 2]", "{}", "''", "null"]
    for i in range(n):
        lines = CAMERA_YAML.splitlines()
        kind = i % 5
        if kind == 0:
            k = int(rng.integers(len(lines)))
            what = f"drops {lines[k].split(':')[0]}"
            lines.pop(k)
            text = "\n".join(lines).encode()
        elif kind == 1:
            k = int(rng.integers(len(lines)))
            key = lines[k].split(":")[0]
            value = bad_values[int(rng.integers(len(bad_values)))]
            if key in ("cx", "cy") and value in ("-525", "0"):  # a principal point may be anywhere
                value = "abc"
            lines[k] = f"{key}: {value}"
            what = f"{key}: {value}"
            text = "\n".join(lines).encode()
        elif kind == 2:
            text = rng.integers(0, 256, int(rng.integers(1, 120)), dtype=np.uint8).tobytes()
            what = f"{len(text)} random bytes"
        elif kind == 3:
            text = CAMERA_YAML.encode()[: int(rng.integers(1, len(CAMERA_YAML) - 12))]
            what = f"truncated to {len(text)} bytes"
        else:
            count = int(rng.choice([1, 3, 5, 7]))
            text = (" ".join(str(v) for v in (525, 525, 319.5, 239.5, 640, 480, 1)[:count]) + "\n").encode()
            what = f"camera.txt with {count} numbers"
        out = tmp / f"camera{i}.{'txt' if kind == 4 else 'yaml'}"
        out.write_bytes(text)

        def probe(out=out):
            PinholeCamera.from_file(out)
            raise _Silent("a damaged camera file was read")

        yield f"camera file {what}", probe


def _episode_folder(folder: Path) -> None:
    """A minimal episode folder of the recording format: an empty frames table and an episode.json."""
    import pyarrow.parquet as pq

    from toolkit.record.frames import SCHEMA

    folder.mkdir(parents=True)
    pq.write_table(SCHEMA.empty_table(), folder / "frames.parquet")
    (folder / "episode.json").write_text(json.dumps({"episode_id": folder.name, "outcome": {"reason": "success"}}))


def episode_probes(rng: np.random.Generator, n: int, tmp: Path) -> Iterator[tuple[str, Callable]]:
    """frames.parquet and episode.json truncated, garbled or replaced by another schema / shape."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from toolkit.record.frames import read_episode_info, read_frames_table

    for i in range(n):
        folder = tmp / f"ep{i}"
        _episode_folder(folder)
        target = folder / ("frames.parquet" if i % 2 == 0 else "episode.json")
        parquet = target.suffix == ".parquet"
        original = read_frames_table(folder) if parquet else read_episode_info(folder)
        data = bytearray(target.read_bytes())
        kind = int(rng.integers(4))
        if kind == 0:
            data = data[: int(rng.integers(0, max(len(data) - 1, 1)))]
            what = f"truncated to {len(data)} bytes"
        elif kind == 1:
            at = int(rng.integers(len(data)))
            data[at : at + 16] = rng.integers(0, 256, len(data[at : at + 16]), dtype=np.uint8).tobytes()
            what = f"16 bytes garbled at {at}"
        elif kind == 2 and parquet:
            buf = pa.BufferOutputStream()
            pq.write_table(pa.table({"x": [1, 2, 3]}), buf)
            data = bytearray(buf.getvalue().to_pybytes())
            what = "a parquet of another schema"
        else:
            data = bytearray(rng.choice([b"[1, 2]", b"{}", b'{"outcome": 3}', b"\xff\xfe"]).tobytes())
            what = f"content {bytes(data)[:16]!r}"
        target.write_bytes(bytes(data))

        def probe(folder=folder, parquet=parquet, original=original):
            read = read_frames_table(folder) if parquet else read_episode_info(folder)
            if not (read.equals(original) if parquet else read == original):
                raise _Silent("a damaged episode file was read as other content")

        yield f"{target.name} {what}", probe


def dataset_probes(rng: np.random.Generator, n: int, tmp: Path) -> Iterator[tuple[str, Callable]]:
    """Recorded datasets with one fault, through ``dataset verify``: a listed file changed or deleted, a file
    added, the manifest garbled or pointing outside, an interrupted writer's partial episode or temporary."""
    from toolkit.io import sha256_file
    from toolkit.record.manifest import MANIFEST_FORMAT, verify

    for i in range(n):
        root = tmp / f"ds{i}"
        _episode_folder(root / "episodes" / "ep-0")
        files = {
            f.relative_to(root).as_posix(): sha256_file(f)
            for f in sorted((root / "episodes").rglob("*"))
            if f.is_file()
        }
        manifest = {"format": MANIFEST_FORMAT, "files": files, "episodes": ["ep-0"]}
        kind = i % 7
        victim = root / sorted(files)[int(rng.integers(len(files)))]
        if kind == 0:
            raw = bytearray(victim.read_bytes())
            raw[int(rng.integers(len(raw)))] ^= 0x01
            victim.write_bytes(bytes(raw))
            what = f"a byte of {victim.name} flipped"
        elif kind == 1:
            victim.unlink()
            what = f"{victim.name} deleted"
        elif kind == 2:
            (root / "episodes" / "ep-0" / "extra.bin").write_bytes(b"x")
            what = "an unlisted file"
        elif kind == 3:
            manifest["files"]["../../outside"] = "0" * 64
            what = "a manifest entry outside the dataset"
        elif kind == 4:
            (root / "episodes" / ".partial-ep-1").mkdir()
            what = "a partial episode"
        elif kind == 5:
            (root / "episodes" / "ep-0" / ".frames.parquet.tmp-x1").write_bytes(b"half")
            what = "a temporary of an interrupted write"
        else:
            manifest = rng.choice(["[1, 2]", "{}", "\xff", "null", '{"format": 1}'])
            what = f"manifest {manifest!r}"
        text = manifest if isinstance(manifest, str) else json.dumps(manifest)
        (root / "manifest.json").write_text(text, encoding="latin-1")

        def probe(root=root):
            problems = verify(root)
            if not problems:
                raise _Silent("dataset verify passed a damaged dataset")
            return problems

        yield f"dataset with {what}", probe


PROBES = {
    "configs": config_probes,
    "config_bytes": bytes_probes,
    "tum_folders": tum_probes,
    "frames": frame_probes,
    "checkpoints": artifact_probes,
    "camera_files": camera_probes,
    "episode_files": episode_probes,
    "datasets": dataset_probes,
}
OUTCOMES = ("ok", "clear", "silent", "traceback", "hang", "crash")


def add_parser(sub) -> None:
    p = sub.add_parser("reliability", help="hostile configs, files and frames: clear errors vs tracebacks / hangs")
    p.add_argument("--probes", type=int, default=100, help="probes of each kind (configs: 4x)")
    p.add_argument("--timeout", type=float, default=20.0, help="seconds before a probe counts as a hang")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--kinds", default=",".join(PROBES), help=f"comma-separated probe kinds (default: all of {list(PROBES)})"
    )


def run(args: argparse.Namespace) -> dict:
    from toolkit.errors import ConfigError

    result: dict = {"benchmark": "reliability", "seed": args.seed, "kinds": {}, "failures": []}
    totals = dict.fromkeys(OUTCOMES, 0)
    with tempfile.TemporaryDirectory() as tmp:
        kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
        unknown = sorted(set(kinds) - set(PROBES))
        if unknown:
            raise ConfigError(f"--kinds: unknown probe kinds {unknown}; use some of {list(PROBES)}")
        for kind, make in ((k, PROBES[k]) for k in kinds):
            rng = np.random.default_rng([args.seed, len(kind)])
            counts = dict.fromkeys(totals, 0)
            root = Path(tmp) / kind
            root.mkdir()
            n = args.probes * (4 if kind == "configs" else 1)
            for name, fn in make(rng, n, root):
                outcome, detail = classify_isolated(fn, args.timeout)
                if outcome == "traceback" and detail.startswith("_Silent"):
                    outcome, detail = "silent", detail.split(": ", 1)[-1]
                counts[outcome] += 1
                if outcome not in ("ok", "clear"):
                    result["failures"].append({"kind": kind, "probe": name, "what": detail})
            result["kinds"][kind] = counts
            for k, v in counts.items():
                totals[k] += v
    result.update(probes=sum(totals.values()), **totals)
    return result
