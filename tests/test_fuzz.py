"""Property tests: what strangers' files and callers' arrays do to the loaders and the tracking API.

Every input either loads or fails with the toolkit's own typed error (ConfigError / DataError /
SlamInputError), which the CLI turns into one line and exit 2 -- never another exception. The examples
are derandomised (the same ones every run) so the suite stays deterministic.
"""

from __future__ import annotations

import contextlib
import math

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from toolkit.bench.reliability import config_model, key_paths, mutate, shipped_configs
from toolkit.config import load_yaml_model
from toolkit.errors import ConfigError, DataError

FUZZ = settings(
    max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


SHIPPED = shipped_configs()

# values a careless or hostile edit puts in a config
ODD_VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**15), max_value=10**15),
    st.sampled_from([0, -1, 1, 10**9, 0.0, -0.5, 1e-9, 1e12, math.inf, -math.inf, math.nan]),
    st.text(max_size=40),
    st.sampled_from(["", "../../etc", "a/b", ".hidden", "x" * 300, "🙂", "1e9", "null", "[1, 2"]),
    st.lists(st.integers(-3, 3), max_size=3),
    st.dictionaries(st.sampled_from(["a", "name", "seed"]), st.integers(-2, 2), max_size=2),
)


@settings(FUZZ, max_examples=200)
@given(
    which=st.integers(0, len(SHIPPED) - 1),
    pick=st.integers(0, 10**6),
    op=st.sampled_from(["replace", "delete", "unknown_key"]),
    value=ODD_VALUES,
)
def test_mutated_shipped_configs_load_or_fail_with_a_config_error(tmp_path, which, pick, op, value):
    src = SHIPPED[which]
    tree = yaml.safe_load(src.read_text())
    paths = list(key_paths(tree))
    mutate(tree, paths[pick % len(paths)], op, value)
    path = tmp_path / src.name
    path.write_text(yaml.safe_dump(tree, allow_unicode=True))
    try:
        load_yaml_model(path, config_model(src))
    except ConfigError as e:
        assert str(path) in str(e) or "--set" in str(e)  # the error names where to look


@FUZZ
@given(content=st.binary(max_size=300))
def test_arbitrary_bytes_as_a_config_fail_with_a_config_error(tmp_path, content):
    from toolkit.episodes.dataset import DatasetConfig

    path = tmp_path / "c.yaml"
    path.write_bytes(content)
    with pytest.raises(ConfigError):
        load_yaml_model(path, DatasetConfig)


TUM_LINE = st.one_of(
    st.text(alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\r\n"), max_size=40),
    st.builds(
        lambda t, a, b: f"{t} rgb/{a}.png {t} depth/{b}.png",
        st.sampled_from(["0.0", "1.5", "nan", "inf", "-1", "x", "1e400", ""]),
        st.sampled_from(["0", "1", "../../x"]),
        st.sampled_from(["0", "1"]),
    ),
)


@FUZZ
@given(lines=st.lists(TUM_LINE, max_size=6), raw=st.one_of(st.none(), st.binary(max_size=80)))
def test_a_malformed_tum_folder_is_a_data_error(tmp_path, lines, raw):
    from toolkit.slam.tum import read_sequence

    folder = tmp_path / "seq"
    folder.mkdir(exist_ok=True)
    (folder / "associations.txt").write_bytes(raw if raw is not None else "\n".join(lines).encode())
    try:
        frames = read_sequence(folder)
    except DataError:
        return
    times = [f.timestamp for f in frames]  # what was read is usable: finite, increasing timestamps
    assert all(math.isfinite(t) for t in times) and times == sorted(set(times))
    for f in frames:
        with contextlib.suppress(DataError):  # the named PNG is missing: one clear error when it is read
            f.load()


def _array(shape, dtype, fill):
    with np.errstate(invalid="ignore", over="ignore"):  # casting NaN / inf fills to integers is the point
        return np.full(shape, fill).astype(dtype) if fill is not None else np.zeros(shape, dtype)


ARRAYS = st.builds(
    _array,
    st.sampled_from([(48, 64), (48, 64, 3), (48, 64, 4), (48, 64, 1), (64, 48, 3), (0, 0), (48,), (48, 64, 3, 1)]),
    st.sampled_from([np.uint8, np.uint16, np.float32, np.float64, np.int32, np.bool_]),
    st.sampled_from([None, 0, 1, 255, 70000, -5, math.nan, math.inf]),
)


@FUZZ
@given(rgb=ARRAYS, depth=ARRAYS, t=st.sampled_from([0.0, 1.0, -1.0, math.nan, math.inf, 1e300]))
def test_adversarial_frames_into_the_tracking_api_are_taken_or_refused_with_a_slam_input_error(rgb, depth, t):
    import warnings

    from toolkit.slam.camera import PinholeCamera
    from toolkit.slam.system import NavSLAM, SlamInputError, TrackingState

    slam = NavSLAM(PinholeCamera(50.0, 50.0, 31.5, 23.5, 64, 48))
    for dt in (0.0, 0.1):  # a second frame exercises the ordering check and tracking after a first
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # casting NaN / inf fills is the point here
                res = slam.track(rgb, depth, t + dt)
        except SlamInputError:
            continue
        assert isinstance(res.state, TrackingState)


def _segfault():
    import ctypes

    ctypes.string_at(0)  # reads address 0: SIGSEGV


def _native_hang():
    import re

    re.match(r"(a+)+$", "a" * 64 + "b")  # exponential backtracking inside C, holding the GIL


def test_the_reliability_probes_tell_crashes_hangs_silent_acceptance_and_clear_errors_apart():
    """Each probe runs in a forked child: a SIGSEGV is a crash (the bench survives it), native code that no
    alarm interrupts is killed as a hang, a typed error or a list of problems is clear."""
    from toolkit.bench.reliability import classify_isolated

    def typed():
        raise DataError("bad file")

    assert classify_isolated(_segfault, 5)[0] == "crash"
    assert classify_isolated(_native_hang, 1)[0] == "hang"
    assert classify_isolated(typed, 5) == ("clear", "bad file")
    assert classify_isolated(lambda: ["missing: x"], 5) == ("clear", "missing: x")
    assert classify_isolated(lambda: 1 / 0, 5)[0] == "traceback"
    assert classify_isolated(lambda: None, 5) == ("ok", "")
    # torch's thread pool, started here, does not survive the fork: the child must not wait for it (a false hang)
    import torch

    big = torch.ones(600, 600)
    assert float((big @ big)[0, 0]) == 600.0
    assert classify_isolated(lambda: float((big @ big).sum()), 20) == ("ok", "")


@pytest.mark.parametrize("kind", ["camera_files", "episode_files", "datasets", "checkpoints"])
def test_damaged_camera_episode_dataset_and_checkpoint_files_are_refused_never_taken(tmp_path, kind):
    """Seeded probes of the bench's damaged-file kinds: each a clear error, or ``ok`` only where the damage
    missed everything the reader returns (zip or parquet metadata nobody reads: the content is the
    undamaged file's); none silent, none a traceback."""
    from toolkit.bench.reliability import PROBES, classify

    outcomes = [classify(fn, 20) for _, fn in PROBES[kind](np.random.default_rng(7), 14, tmp_path)]
    assert len(outcomes) == 14 and all(o in ("clear", "ok") for o, _ in outcomes), outcomes
    assert sum(o == "clear" for o, _ in outcomes) >= (12 if kind != "checkpoints" else 7), outcomes
