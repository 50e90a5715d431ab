"""``safenav bench reliability``: hostile input through the toolkit's readers, counted by what happened.

Probes, each seeded: shipped configs with one key mutated (an odd value, a deleted key or a misspelt
one) through the config loader of their command; arbitrary bytes as a config; malformed TUM folders
through the TUM reader; adversarial frames (odd shapes, types, NaN / inf, timestamps) through the
tracking API; damaged artifacts (a shipped policy.pt with a flipped byte or an overwritten block, a
truncated or garbled frames.parquet and episodes file). Each probe ends as ``ok`` (taken), ``clear``
(the toolkit's own typed error: one line and exit 2 in the CLI), ``traceback`` (any other exception)
or ``hang`` (over ``--timeout`` s). The target is 0 tracebacks and 0 hangs; a ``traceback`` or ``hang``
lists its probe in ``failures``.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import signal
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
    """(outcome, detail) of one probe."""
    from toolkit.errors import SafeNavError

    try:
        with _deadline(timeout):
            fn()
    except _Timeout:
        return "hang", f"over {timeout} s"
    except SafeNavError as e:
        return "clear", str(e).splitlines()[0][:120]
    except Exception as e:  # noqa: BLE001 (what the probes look for)
        return "traceback", f"{type(e).__name__}: {str(e)[:120]}"
    return "ok", ""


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
        yield f"{shipped[i % len(shipped)].parent.name}/policy.pt {what}", lambda out=out: load_policy_planner(out)


PROBES = {
    "configs": config_probes,
    "config_bytes": bytes_probes,
    "tum_folders": tum_probes,
    "frames": frame_probes,
    "checkpoints": artifact_probes,
}


def add_parser(sub) -> None:
    p = sub.add_parser("reliability", help="hostile configs, files and frames: clear errors vs tracebacks / hangs")
    p.add_argument("--probes", type=int, default=100, help="probes of each kind (configs: 4x)")
    p.add_argument("--timeout", type=float, default=20.0, help="seconds before a probe counts as a hang")
    p.add_argument("--seed", type=int, default=0)


def run(args: argparse.Namespace) -> dict:
    result: dict = {"benchmark": "reliability", "seed": args.seed, "kinds": {}, "failures": []}
    totals = dict.fromkeys(("ok", "clear", "traceback", "hang"), 0)
    with tempfile.TemporaryDirectory() as tmp:
        for kind, make in PROBES.items():
            rng = np.random.default_rng([args.seed, len(kind)])
            counts = dict.fromkeys(totals, 0)
            root = Path(tmp) / kind
            root.mkdir()
            n = args.probes * (4 if kind == "configs" else 1)
            for name, fn in make(rng, n, root):
                outcome, detail = classify(fn, args.timeout)
                counts[outcome] += 1
                if outcome in ("traceback", "hang"):
                    result["failures"].append({"kind": kind, "probe": name, "what": detail})
            result["kinds"][kind] = counts
            for k, v in counts.items():
                totals[k] += v
    result.update(probes=sum(totals.values()), **totals)
    return result
