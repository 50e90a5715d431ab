"""Run by habitat-lab's own interpreter (a venv with habitat-lab and its pinned dependencies): load an
exported PointNav-v1 dataset with ``PointNavDatasetV1``, unchanged, and print what it found as JSON.

habitat-sim (with its magnum and corrade) does not install from the package index; habitat-lab imports it at module
level, so those three packages, and nothing else, are stubbed: any attribute is a dummy class.
Usage: python habitat_load.py DATA_PATH SPLIT SCENES_DIR [SCENE ...]
"""

import importlib.abc
import importlib.machinery
import json
import sys
import types


class _Anything(type):
    def __getattr__(cls, name):
        return _Anything(name, (), {})

    def __call__(cls, *a, **k):
        return cls

    def __getitem__(cls, k):
        return cls

    def __or__(cls, other):
        return cls


class _StubModule(types.ModuleType):
    __path__ = []

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return _Anything(name, (), {})


class _StubFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    roots = ("magnum", "habitat_sim", "corrade")

    def find_spec(self, fullname, path, target=None):
        if fullname.split(".")[0] in self.roots:
            return importlib.machinery.ModuleSpec(fullname, self, is_package=True)
        return None

    def create_module(self, spec):
        return _StubModule(spec.name)

    def exec_module(self, module):
        pass


sys.meta_path.insert(0, _StubFinder())

from habitat.config.default_structured_configs import DatasetConfig  # noqa: E402
from habitat.datasets.pointnav.pointnav_dataset import PointNavDatasetV1  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

data_path, split, scenes_dir, *scenes = sys.argv[1:]
cfg = OmegaConf.structured(
    DatasetConfig(
        type="PointNav-v1", split=split, data_path=data_path, scenes_dir=scenes_dir, content_scenes=scenes or ["*"]
    )
)
ds = PointNavDatasetV1(cfg)
print(
    json.dumps(
        {
            "episodes": [
                {
                    "episode_id": e.episode_id,
                    "scene_id": e.scene_id,
                    "start_position": list(map(float, e.start_position)),
                    "start_rotation": list(map(float, e.start_rotation)),
                    "goal": list(map(float, e.goals[0].position)),
                    "radius": float(e.goals[0].radius),
                    "geodesic_distance": float(e.info["geodesic_distance"]),
                }
                for e in ds.episodes
            ],
            "scene_ids": ds.scene_ids,
        }
    )
)
