"""The evaluation config (``evaluation/<name>.yaml``)."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, model_validator

from toolkit.config import SafeLabel, SafeName, StrictModel
from toolkit.experts.safe import SafeExpertConfig
from toolkit.experts.viewplan import ViewPlannerConfig
from toolkit.planners import PLANNER_PATTERN
from toolkit.planning.dwa import DWAConfig
from toolkit.planning.shield import ShieldConfig
from toolkit.planning.stack import StackConfig
from toolkit.rl.modes import Mode, SwitchConfig
from toolkit.sim.env import EnvConfig


class MethodConfig(StrictModel):
    name: SafeLabel = Field(description="the row label, e.g. Safe-Nav (also a folder name of its parts)")
    planner: str = Field(pattern=PLANNER_PATTERN)
    checkpoint: str | None = Field(None, description="planner policy: policy.pt")
    train_config: str | None = Field(None, description="the training config that makes the checkpoint (for errors)")
    deterministic: bool = Field(False, description="policies: most likely action instead of sampling")
    learning: bool = Field(False, description="list the method in Table 2 (learning methods)")
    dwa: DWAConfig = DWAConfig()
    expert: SafeExpertConfig = SafeExpertConfig()
    view: ViewPlannerConfig | None = Field(None, description="planner view: the view-aware planner's settings")
    shield: ShieldConfig = Field(
        ShieldConfig(),
        description="discrete planners (not dwa): replace actions that would hit the nav map's obstacles",
    )
    modes: tuple[Mode, ...] | None = Field(
        None,
        description="planner policy: act with only these of the checkpoint's modes (the first is the default; "
        "[normal]: the Safe-Nav switching ablated, the paper's Baseline)",
    )
    switch: SwitchConfig | None = Field(
        None,
        description="planner policy: these switching thresholds instead of the checkpoint's (Table 1's by default; "
        "e.g. th_points higher: tracking-failure avoidance takes over earlier as the features thin out)",
    )
    stack: dict | None = Field(
        None,
        description="this method's stack settings over the evaluation's `stack` (e.g. {clearance_cost: 2}: its A* "
        "paths keep away from walls); None: the evaluation's",
    )


DEFAULT_COMPARE = [("DWA", "Safe-Nav"), ("Baseline", "Safe-Nav")]


class EvalConfig(StrictModel):
    name: SafeName = Field(description="outputs go to <results_dir>/<name>/")
    dataset: str
    split: str = "test"
    scenes: list[str] | None = Field(None, description="only these scenes of the split (default: all)")
    episodes_per_scene: int | None = Field(None, ge=1, le=100000, description="the first N episodes of each scene")
    trials: int = Field(5, ge=1, le=1000, description="runs of every episode, each with its own recorded seed")
    seed: int = 0
    start_yaw_jitter_deg: float = Field(
        5.0, ge=0, description="each trial turns the start heading by a seeded offset within +-this (all methods alike)"
    )
    methods: list[MethodConfig]
    compare: list[tuple[str, str]] | None = Field(
        None,
        description="per-scene tables (paper Tables 3 and 4): pairs of evaluated methods; default: DWA vs Safe-Nav "
        "and Baseline vs Safe-Nav, where both are evaluated",
    )
    env: EnvConfig = EnvConfig()
    stack: StackConfig = StackConfig()
    workers: int = Field(2, ge=1, le=256)
    executor: str = Field("local", pattern="^(local|ray)$")
    ray_address: str | None = None
    results_dir: str = "evaluation/results"
    figure_episodes: int = Field(2, ge=0, description="episodes drawn with every method's trajectory")
    rerun_episodes: int = Field(1, ge=0, description="episodes (trial 0) recorded for `safenav view`")

    @model_validator(mode="after")
    def _names(self) -> EvalConfig:
        names = [m.name for m in self.methods]
        if len(set(names)) != len(names):
            raise ValueError(f"method names must be unique, got {names}")
        if self.compare is not None:  # named pairs must be evaluated; the default ones apply where they are
            for pair in self.compare:
                missing = [n for n in pair if n not in names]
                if missing:
                    raise ValueError(f"compare: {list(pair)} names {missing}, not a method here; methods: {names}")
        for m in self.methods:
            if m.train_config and not Path(m.train_config).is_file():
                raise ValueError(f"method '{m.name}': train_config {m.train_config} does not exist")
            try:
                self.stack_of(m)
            except ValueError as e:
                raise ValueError(f"method '{m.name}': stack: {e}") from None
        return self

    def stack_of(self, method: MethodConfig) -> StackConfig:
        """The stack a method runs with: the evaluation's, with the method's own ``stack`` settings over it."""
        if not method.stack:
            return self.stack
        return StackConfig.model_validate(_merged(self.stack.model_dump(), method.stack))

    def comparisons(self) -> list[tuple[str, str]]:
        """The ``compare`` pairs whose two methods are both evaluated."""
        names = {m.name for m in self.methods}
        pairs = DEFAULT_COMPARE if self.compare is None else self.compare
        return [tuple(c) for c in pairs if c[0] in names and c[1] in names]


def _merged(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merged(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out
